# study demos: record a demonstration dataset (schema: study.config.schema.DemosConfig).
defaults:
  - base_demos
  - apparatus: default
  - operator: synthetic
  - _hydra_quiet
  - override hydra/job_logging: stdout
  - _self_

n: 14
out: demos
seed: 0
skill_spread: 0.35
