# study power: sample size from a pilot, by simulation (schema: study.verbs.power.PowerConfig):
#   study power study=NAME [n=[4,6,8] replicates=5000 mixed_replicates=200 trials=[3,5,10]
#                           effect=-10% outcomes=[completion_time_s] overwrite=true]
defaults:
  - base_power
  - storage: sqlite
  - _hydra_quiet
  - override hydra/job_logging: stdout
  - _self_
