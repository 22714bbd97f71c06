# Where a study's records live (schema: study.storage.config.StorageConfig): one SQLite database
# per study at <root>/<study>/study.sqlite, trial files beside it under <root>/<study>/trials/.
# root is relative to the current directory unless absolute.
defaults:
  - base_storage
  - _self_

root: studies
busy_timeout_s: 60.0
