# study import (schema: study.verbs.import_records.ImportConfig):
#   study import study=NAME trials=FILE [tlx=FILE] [participants=FILE] [trial_files=FOLDER]
# The protocol names the participant ID pattern and the participant fields the tables may hold.
defaults:
  - base_import
  - protocol: seed
  - storage: sqlite
  - _hydra_quiet
  - override hydra/job_logging: stdout
  - _self_
