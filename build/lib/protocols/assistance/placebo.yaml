# Orientation assistance, mode 'placebo' (schema: study.sim.config.AssistanceConfig).
defaults:
  - base_assistance
  - _self_

mode: placebo
source: segmenter
