# study calibrate: calibrate the primary analysis on a simulated population (schema:
# study.verbs.calibrate.CalibrateConfig).
#   the population:  study calibrate --multirun study=NAME participant=range(1,41) \
#                        hydra/launcher=joblib hydra.launcher.n_jobs=2
#   the calibration: study calibrate study=NAME [n=[4,8,12] replicates=1000 overwrite=true]
defaults:
  - base_calibrate
  - protocol: calibrate
  - apparatus: default
  - operator: synthetic
  - assistance: assist
  - storage: sqlite
  - _hydra_quiet
  - override hydra/job_logging: stdout
  - _self_

# Population trials keep kinematics, labels and segmenter timings, not the pixels.
apparatus:
  frames:
    enabled: false
