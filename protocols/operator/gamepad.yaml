defaults:
  - base_device
  - _self_

kind: gamepad
