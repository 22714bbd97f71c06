# Orientation assistance, mode 'none' (schema: study.sim.config.AssistanceConfig).
defaults:
  - base_assistance
  - _self_

mode: none
source: segmenter
