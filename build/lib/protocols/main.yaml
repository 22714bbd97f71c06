# study main: the whole pipeline on the embedded defaults (schema: study.verbs.main.MainConfig).
defaults:
  - base_main
  - protocol: seed
  - apparatus: default
  - operator: synthetic
  - assistance: assist
  - segmenter: fast
  - storage: sqlite
  - _hydra_quiet
  - override hydra/job_logging: stdout
  - _self_

study: main
n_demos: 14
participants: 4
seed: 0
workers: 2
