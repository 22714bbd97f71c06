# study plan: show a participant's session plan (schema: study.verbs.plan.PlanConfig).
defaults:
  - base_plan
  - protocol: seed
  - _hydra_quiet
  - override hydra/job_logging: stdout
  - _self_

participant_index: 0
seed: 0
json: false
