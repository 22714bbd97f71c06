# study tlx (schema: study.verbs.tlx).
defaults:
  - base_tlx
  - storage: sqlite
  - _hydra_quiet
  - override hydra/job_logging: stdout
  - _self_
