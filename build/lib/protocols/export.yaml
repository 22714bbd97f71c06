# study export (schema: study.verbs.export).
defaults:
  - base_export
  - storage: sqlite
  - _hydra_quiet
  - override hydra/job_logging: stdout
  - _self_
