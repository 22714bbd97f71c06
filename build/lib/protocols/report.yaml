# study report: a study's report (schema: study.verbs.report.ReportConfig).
defaults:
  - base_report
  - storage: sqlite
  - _hydra_quiet
  - override hydra/job_logging: stdout
  - _self_

study: null
overwrite: false
include_familiarisation: false
