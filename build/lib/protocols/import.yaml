# study import (schema: study.verbs.import_records.ImportConfig):
#   study import study=NAME trials=FILE [tlx=FILE] [participants=FILE] [trial_files=FOLDER]
defaults:
  - base_import
  - storage: sqlite
  - _hydra_quiet
  - override hydra/job_logging: stdout
  - _self_
