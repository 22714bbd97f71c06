# The simulated pick-and-place apparatus (schema: study.sim.config.ApparatusConfig).
defaults:
  - base_apparatus
  - _self_

timestep: 0.002      # physics step, s
control_hz: 50       # operator commands, IK and recording, Hz
realtime: false      # synthetic trials run in simulated time
frames:
  enabled: true
  hz: 10
  width: 224
  height: 224
