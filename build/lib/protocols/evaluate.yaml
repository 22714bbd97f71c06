# study evaluate (schema: study.verbs.evaluate).
defaults:
  - base_evaluate
  - segmenter: fast
  - storage: sqlite
  - _hydra_quiet
  - override hydra/job_logging: stdout
  - _self_

study: null
demos: demos
overwrite: false
