# study trial: one trial of the apparatus (schema: study.config.schema.TrialVerbConfig).
defaults:
  - base_trial
  - apparatus: default
  - operator: synthetic
  - assistance: none
  - _hydra_quiet
  - override hydra/job_logging: stdout
  - _self_

origin: 0
target: 0
seed: 0
trial_index: 0
out: trials
