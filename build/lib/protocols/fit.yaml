# study fit (schema: study.verbs.fit).
defaults:
  - base_fit
  - segmenter: fast
  - storage: sqlite
  - _hydra_quiet
  - override hydra/job_logging: stdout
  - _self_

study: null
demos: demos
overwrite: false
