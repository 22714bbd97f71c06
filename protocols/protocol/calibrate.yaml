# The population of `study calibrate` (schema: study.protocol.schema.ProtocolConfig): every
# condition the calibration compares with unassisted. placebo cannot act (its rejection rate is
# the type-I error of the analysis); assisted_oracle (ground truth) and assisted (the study's
# segmenter) give the power. trial_seeds: per_condition gives every condition the same peg
# pairs with its own operator noise seeds, so placebo differs from unassisted as two people's
# trials do (with shared seeds the two repeat each other's noise and differ only by learning).
# Learning across trials and the counterbalanced condition order (a balanced Latin square of
# four rows) stay as in a study.
defaults:
  - base_protocol
  - _self_

name: calibrate
description: "Calibration population: unassisted, placebo, assisted_oracle, assisted; 3 test trials each, independent operator seeds per condition"
counterbalance: latin_square
same_trials_across_conditions: true
trial_seeds: per_condition
n_left_pegs: 3
n_right_pegs: 3
rest_between_blocks_s: 0.0
blocks:
  - {phase: familiarisation, condition: unassisted, trials: 2, tlx: false}
  - {phase: test, condition: unassisted, trials: 3, tlx: true}
  - {phase: test, condition: placebo, trials: 3, tlx: true}
  - {phase: test, condition: assisted_oracle, trials: 3, tlx: true}
  - {phase: test, condition: assisted, trials: 3, tlx: true}
participant_id_pattern: "^[A-Za-z]{1,3}[-_]?[0-9]{1,6}$"
participant_fields: []
