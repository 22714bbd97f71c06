# The seed paper's protocol (schema: study.protocol.schema.ProtocolConfig).
#
# Each participant first gets 3 familiarisation trials per condition, then 3 test trials per
# condition, with a NASA-TLX form after each test condition. The blocks are written as participant
# index 0 does them (unassisted first); counterbalance=latin_square gives odd indices the reverse
# order (AB/BA). Within each phase both conditions get the same peg pairs and operator seeds,
# shuffled, so the conditions differ only in the assistance.
defaults:
  - base_protocol
  - _self_

name: seed
description: "Seed study: 3 familiarisation + 3 test trials per condition, NASA-TLX after each test condition"
counterbalance: latin_square
same_trials_across_conditions: true
n_left_pegs: 3
n_right_pegs: 3
rest_between_blocks_s: 0.0
blocks:
  - {phase: familiarisation, condition: unassisted, trials: 3, tlx: false}
  - {phase: familiarisation, condition: assisted, trials: 3, tlx: false}
  - {phase: test, condition: unassisted, trials: 3, tlx: true}
  - {phase: test, condition: assisted, trials: 3, tlx: true}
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
# One to three letters, then digits (P01, S12, SUB-7): a pseudonym, never a name (JaneDoe1 is
# refused).
participant_id_pattern: "^[A-Za-z]{1,3}[-_]?[0-9]{1,6}$"
participant_fields:
  - name: age_band
    prompt: "Age band"
    allowed: ["18-24", "25-34", "35-44", "45-54", "55-64", "65+", "prefer_not_to_say"]
  - name: handedness
    prompt: "Handedness"
    allowed: [right, left, ambidextrous, prefer_not_to_say]
  - name: surgical_experience
    prompt: "Prior surgical experience"
    allowed: [none, observed, assisted, performed]
  - name: teleoperation_experience
    prompt: "Prior teleoperation experience (robots, drones, games with remote manipulators)"
    allowed: [none, under_10h, over_10h]
