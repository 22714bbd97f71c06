# study correct (schema: study.verbs.correct).
defaults:
  - base_correct
  - storage: sqlite
  - _hydra_quiet
  - override hydra/job_logging: stdout
  - _self_
