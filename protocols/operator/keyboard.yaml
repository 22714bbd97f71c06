# A person at the keyboard of the participant's station (schema:
# study.sim.operators.config.DeviceOperatorConfig; the station: study/station/README.md).
#
# Hold a key to move, release it to stop (at the next control step). Translation is in the view's
# frame (x right on screen, y away from you along the board, z up); the wrist turns in the jaw
# frame (pitch about the jaw-opening axis, yaw about the axis the jaws swing about, roll about the
# approach axis). Slow and fast are held modes. Experimenter: P pauses and resumes; Escape asks to
# abort the trial, Escape again aborts it (recorded as aborted, reason experimenter).
# Override one action from the command line, e.g. operator.key_map.open=[z] (pygame key names).
defaults:
  - base_device
  - _self_

kind: keyboard
linear_speed: 0.03      # m/s while a translation key is held
angular_speed: 0.8      # rad/s while a wrist key is held
slow_factor: 0.3        # held slow mode
fast_factor: 2.0        # held fast mode
grip_rate: 1.2          # rad/s jaw ramp while open/close is held
grip_open_rad: 0.55     # widest jaw opening commanded
translation_frame: view # view | world
rotation_frame: tool    # tool | view
key_map:
  x_pos: [d, right]     # tip right on screen
  x_neg: [a, left]
  y_pos: [w, up]        # tip away from the viewer
  y_neg: [s, down]
  z_pos: [r]            # tip up
  z_neg: [f]
  pitch_pos: [i]
  pitch_neg: [k]
  yaw_pos: [l]
  yaw_neg: [j]
  roll_pos: [o]
  roll_neg: [u]
  open: [q]             # open the jaws (hold)
  close: [e]            # close the jaws (hold)
  slow: [left shift]
  fast: [left ctrl]
  ready: [space, return]  # start a trial; continue after one
  pause: [p]            # experimenter: pause / resume
  abort: [escape]       # experimenter: twice aborts the trial; on the complete screen, stops
  help: [h, f1]         # show / hide the controls diagram over the view
window:
  width: 640            # initial window size (resizable; the view scales to fit)
  height: 480
  render_width: 640     # rendered view size (<= 640x480 by default); smaller renders faster
  render_height: 480
  display_hz: 25        # view frames per second (one every round(control_hz / display_hz) steps)
  show_time: true       # elapsed time in the overlay and the time on the complete screen
  ready_screen: true
  complete_screen: true
