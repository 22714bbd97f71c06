# A faster segmenter for CI and the main job (schema: segmenter.config.SegmenterConfig): the paper
# preset with frames resized to 64x64 (about a third of the paper preset's per-frame time on this
# machine), more but cheaper backbone epochs with their weights averaged over the last three
# (visual.swa_fraction), no Optuna tuning.
defaults:
  - base_segmenter
  - _self_

preset: fast
seed: 0
visual:
  image_size: 64
  epochs: 6
  frames_per_epoch: 1500
  swa_fraction: 0.5
autoencoder:
  epochs: 40
  tune_trials: 0
