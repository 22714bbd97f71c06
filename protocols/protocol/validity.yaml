# A validity check of the harness itself (schema: study.protocol.schema.ProtocolConfig): no
# segmenter involved. placebo must show no effect against unassisted, assisted_oracle the largest
# effect the assistance can have, wrong_target none or a harmful one. Four conditions are
# counterbalanced by a balanced Latin square.
defaults:
  - base_protocol
  - _self_

name: validity
description: "Harness validity: unassisted, placebo, assisted_oracle, wrong_target; 3 test trials each"
counterbalance: latin_square
same_trials_across_conditions: true
n_left_pegs: 3
n_right_pegs: 3
rest_between_blocks_s: 0.0
blocks:
  - {phase: familiarisation, condition: unassisted, trials: 2, tlx: false}
  - {phase: test, condition: unassisted, trials: 3, tlx: true}
  - {phase: test, condition: placebo, trials: 3, tlx: true}
  - {phase: test, condition: assisted_oracle, trials: 3, tlx: true}
  - {phase: test, condition: wrong_target, trials: 3, tlx: true}
# The NASA-TLX form (study.protocol.schema.TlxFormConfig): ratings 0-100 in steps of 5 (step5;
# or step1, continuous), weighted by the 15 pairwise comparisons (weighted; or raw: raw TLX, no
# comparisons), the six ratings recorded (scales; or score: only each block's WWL or raw TLX).
tlx:
  resolution: step5
  weighting: weighted
  record: scales
  # where a person fills it in: participant_screen (the station's window) or
  # experimenter_prompt (typed at the terminal)
  where: participant_screen
participant_id_pattern: "^[A-Za-z]{1,3}[-_]?[0-9]{1,6}$"
participant_fields: []
