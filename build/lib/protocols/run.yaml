# study run: a participant's session (schema: study.session.runner.RunConfig).
defaults:
  - base_run
  - protocol: seed
  - apparatus: default
  - operator: synthetic
  - assistance: assist
  - storage: sqlite
  - _hydra_quiet
  - override hydra/job_logging: stdout
  - _self_

study: ???
participant: ???
seed: 0
resume: false
new_session: false
# Study trials keep kinematics, labels and segmenter timings but not the pixels (14 MB per
# simulated minute); apparatus.frames.enabled=true keeps them too.
apparatus:
  frames:
    enabled: false
