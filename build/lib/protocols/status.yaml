# study status (schema: study.verbs.status).
defaults:
  - base_status
  - storage: sqlite
  - _hydra_quiet
  - override hydra/job_logging: stdout
  - _self_
