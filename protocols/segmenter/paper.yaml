# The seed paper's segmenter (schema: segmenter.config.SegmenterConfig).
# Frames resized to 224x224, fp32, ResNet18 (512-d) -> autoencoder FC 256-256-448 -> 128 (ReLU,
# RMSprop, Optuna-tuned), hierarchical GMMs with k by silhouette. No ImageNet weights exist on this
# machine: without visual.weights the backbone is trained on the training demonstrations' frames
# with segment labels ("no ImageNet"); visual.weights=PATH fine-tunes a torchvision ResNet18 state
# dict instead ("ImageNet").
defaults:
  - base_segmenter
  - _self_

preset: paper
seed: 0
visual:
  enabled: true
  image_size: 224
  weights: null
  backbone_training: supervised
  epochs: 3              # backbone epochs over frames_per_epoch sampled training frames
  lr: 0.001
  batch_size: 32
  frames_per_epoch: 1000
  augment_shift: 0.0     # > 0: random translation of training images (fraction of the side)
  lr_schedule: constant  # onecycle: warm-up then annealing
  recalibrate_batchnorm: true  # after training, batch-norm statistics from training frames
  swa_fraction: 0.0      # > 0: weights averaged over that last part of the steps (fast: 0.5)
autoencoder:
  code_dim: 128
  hidden: [256, 256, 448]
  lr: 0.001
  epochs: 60
  batch_size: 64
  weight_decay: 0.0
  val_fraction: 0.2      # whole training demonstrations held out for tuning
  tune_trials: 20        # Optuna TPE trials (the seed tuned with Optuna)
  tune_epochs: 20
kinematic:
  enabled: true
  fields: [tip_x, tip_y, tip_z, vel_x, vel_y, vel_z, angvel_x, angvel_y, angvel_z,
           quat_w, quat_x, quat_y, quat_z, grip]
  canonical_quaternion: true
clustering:
  visual_k_min: 1
  visual_k_max: 20       # 12 was binding (chosen every time); docs/segmenter.md
  kinematic_k_min: 1
  kinematic_k_max: 4
  flat_k_max: 24
  covariance_type: diag   # full: see segmenter.config.ClusteringConfig
  reg_covar: 0.001
  max_iter: 100
  n_init: 1
  k1_rule: bic
  k1_silhouette_threshold: 0.1
  silhouette_max_samples: 2000
  min_cluster_frames: 10
  name_every_segment: true  # the chosen k's model must name every segment; docs/segmenter.md
decoder:
  mode: task_order       # task_order (HMM filter) | persistence | argmax
  switch_frames: 3
  max_skip: 1
  start_segment: 0
  emission_floor: 0.05
  drop_returns_to: null  # null: the seed task's rule (0..4 -> 0, 5..8 -> 5)
  min_duration_fraction: 0.5  # each segment lasts >= 0.5 x its shortest training occurrence
evaluation:
  n_test: 5              # the seed: 14 demonstrations, 5 held out
  min_train: 2
  split_seed: 0
  cv_folds: 0            # >= 2: leave-demonstrations-out cross-validation
  tolerance_s: 1.0
  latency_frames: 1000
  methods: [all]
