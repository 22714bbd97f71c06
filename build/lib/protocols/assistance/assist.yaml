# Orientation assistance, mode 'assist' (schema: study.sim.config.AssistanceConfig).
defaults:
  - base_assistance
  - _self_

mode: assist
source: segmenter
