# Orientation assistance, mode 'wrong_target' (schema: study.sim.config.AssistanceConfig).
defaults:
  - base_assistance
  - _self_

mode: wrong_target
source: segmenter
