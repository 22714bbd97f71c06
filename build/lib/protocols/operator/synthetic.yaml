# The synthetic operator (schema: study.sim.operators.config.SyntheticOperatorConfig).
#
# A human-like teleoperator built from textbook motor-control results. It perceives the tool and
# tube poses through noise and acts on them; it never receives the condition, the assistance state
# or the labels. These values were fixed before any assisted run, from the sources cited, and the
# free ones (Fitts intercept/slope for a teleoperated reach, decision time) set so that unassisted
# trials last about as long as the seed's unassisted trials (about a minute). They are never tuned
# against the study's outcome (assisted vs unassisted).
defaults:
  - base_synthetic
  - _self_

kind: synthetic
skill: 1.0
# Simple reaction time ~0.2-0.3 s (Luce, Response Times, 1986); longer for a teleoperated display.
reaction_time_s: 0.30
reaction_sd_s: 0.06
# Fitts' law MT = a + b log2(2D/W) (Fitts, 1954). Teleoperation through a master device and a 2-D
# endoscope view raises both a and b well above direct pointing (b ~0.1 s/bit); values for
# telemanipulation are several times larger (e.g. Hoffmann, Ergonomics 1991; Zhai & Milgram 1998).
fitts_a_s: 0.35
fitts_b_s_per_bit: 0.30
fitts_width_m: 0.004
# Submovement amplitude errors of several per cent give overshoot and corrective submovements
# (Meyer et al., Psychological Review 1988).
gain_sd: 0.08
# Signal-dependent noise: SD proportional to the motor command (Harris & Wolpert, Nature 1998).
motor_noise: 0.10
position_tolerance_m: 0.0012
perception_pos_sd_m: 0.0006
# Orientation judged from a monocular 2-D view is much less precise than position.
perception_rot_sd_deg: 1.5
rot_threshold_deg: 7.0
# Rotations are slower than translations and follow a Fitts-like law in angle
# (Stoelen & Akin, J Motor Behavior 2010: rotation adds its own index of difficulty).
rot_a_s: 0.6
rot_b_s_per_bit: 0.45
rot_gain_sd: 0.15
rot_drift_deg_per_sqrt_m: 30.0
# People coordinate translation and rotation poorly when both are needed: they slow one down
# (Masliah & Milgram, CHI 2000, on allocation of control across degrees of freedom).
dual_task_speed: 0.5
decision_time_s: 0.30
grip_time_s: 0.45
# Power law of practice (Newell & Rosenbloom 1981): exponent well below 1 over a few trials.
learning_rate: 0.08
hover_m: 0.020
carry_height_m: 0.045
