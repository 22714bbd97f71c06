# Shared Hydra settings: no output folders or log files in the user's directory for plain runs.
# @package _global_
hydra:
  output_subdir: null
  run:
    dir: .
  sweep:
    dir: .hydra-multirun/${now:%Y-%m-%d_%H-%M-%S}
  job:
    chdir: false
  # PyOpenGL announces at INFO that its optional accelerator is missing; nothing to act on.
  job_logging:
    loggers:
      OpenGL:
        level: WARNING
