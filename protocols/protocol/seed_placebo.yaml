# The seed study's design with placebo in place of the assistance (schema:
# study.protocol.schema.ProtocolConfig): the population on which `study calibrate` measures the
# type-I error of the main study's analysis. The blocks, trial counts, AB/BA counterbalancing and
# NASA-TLX forms are those of protocols/protocol/seed.yaml; placebo is shown active in the same
# segments and never overrides, so no effect can exist. trial_seeds: per_condition gives both
# conditions the same peg pairs with their own operator noise seeds (with shared seeds a placebo
# trial repeats the unassisted trial of its pegs bit for bit and differs only by learning).
defaults:
  - base_protocol
  - _self_

name: seed_placebo
description: "Seed study's design, placebo for assisted: 3 familiarisation + 3 test trials per condition, independent operator seeds per condition"
counterbalance: latin_square
same_trials_across_conditions: true
trial_seeds: per_condition
n_left_pegs: 3
n_right_pegs: 3
rest_between_blocks_s: 0.0
blocks:
  - {phase: familiarisation, condition: unassisted, trials: 3, tlx: false}
  - {phase: familiarisation, condition: placebo, trials: 3, tlx: false}
  - {phase: test, condition: unassisted, trials: 3, tlx: true}
  - {phase: test, condition: placebo, trials: 3, tlx: true}
participant_id_pattern: "^[A-Za-z]{1,3}[-_]?[0-9]{1,6}$"
participant_fields: []
