# The largest effect there can be: assistance driven by the simulator's ground-truth segments.
defaults:
  - base_assistance
  - _self_

mode: assist
source: oracle
prediction_delay_s: 0.0
