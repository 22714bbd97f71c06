# study verify (schema: study.verbs.verify.VerifyConfig):
#   study verify study=NAME [repair=true by=INITIALS]
defaults:
  - base_verify
  - storage: sqlite
  - _hydra_quiet
  - override hydra/job_logging: stdout
  - _self_
