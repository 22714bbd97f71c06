# A person with a gamepad at the participant's station (schema:
# study.sim.operators.config.DeviceOperatorConfig; see study/station/README.md).
#
# Defaults suit an XInput pad under SDL on Linux (axes 0/1 left stick, 3/4 right stick, 2/5
# triggers; buttons A=0 B=1 X=2 Y=3 LB=4 RB=5 Back=6 Start=7 Guide=8); check yours with
# `python -m study.station.padtest` and remap here. The keyboard's experimenter keys (P pause,
# Escape twice abort) still work.
# Unplugging the gamepad mid-trial pauses the trial and says so on screen; it resumes once the
# gamepad is back and the participant presses Start (or Space). Aborting then records reason
# "device".
defaults:
  - base_device
  - _self_

kind: gamepad
linear_speed: 0.03      # m/s at full stick deflection
angular_speed: 0.8      # rad/s at full deflection
slow_factor: 0.3        # while the slow button is held
fast_factor: 2.0        # while the fast button is held
deadzone: 0.12          # of full deflection, per axis (triggers too)
grip_rate: 1.2
grip_open_rad: 0.55
gamepad:
  index: 0
  exponent: 1.5         # response curve after the dead zone: fine control near the centre
  scale: 1.0            # overall speed scale of the pad
  axes:                 # action axis: stick axis index, '-' inverts
    x: "0"              # left stick right = tip right
    y: "-1"             # left stick up = tip away
    yaw: "3"            # right stick x
    pitch: "-4"         # right stick y
  triggers:             # analog triggers push one direction
    z_pos: 5            # right trigger raises the tip
    z_neg: 2            # left trigger lowers it
  buttons:
    roll_neg: 4         # LB
    roll_pos: 5         # RB
    close: 0            # A (hold)
    open: 1             # B (hold)
    slow: 2             # X (hold)
    fast: 3             # Y (hold)
    help: 6             # Back: show / hide the controls diagram
    ready: 7            # Start
    pause: 8            # Guide (the centre button; was Back before the help overlay)
