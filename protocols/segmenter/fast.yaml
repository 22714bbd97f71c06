# A faster segmenter for CI and the main job (schema: segmenter.config.SegmenterConfig): the paper
# preset with frames resized to 64x64, a shorter backbone training, no Optuna tuning.
defaults:
  - base_segmenter
  - _self_

preset: fast
seed: 0
visual:
  image_size: 64
  epochs: 3
  frames_per_epoch: 1500
autoencoder:
  epochs: 40
  tune_trials: 0
