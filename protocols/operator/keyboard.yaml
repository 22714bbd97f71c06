# A person at the keyboard (the participant's station is its own issue).
defaults:
  - base_device
  - _self_

kind: keyboard
