# An external device (a haptic master, a ROS bridge) driving the tool over UDP (schema:
# study.sim.operators.config.DeviceOperatorConfig). The participant still watches the station's
# window; the experimenter keys (P, Escape twice) still work.
#
# One datagram per command, JSON or a 48-byte binary message, world frame, SI units: the format
# is in study/station/netmsg.py and study/station/README.md. Stale messages (sequence number not
# increasing, or sender time older than max_age_s) and malformed ones are ignored and counted in
# the trial's operator_stats.network; with no valid message for hold_s the tool stops.
defaults:
  - base_device
  - _self_

kind: network
network:
  host: 127.0.0.1       # loopback; another address needs allow_remote: true
  port: 47800
  format: auto          # auto | json | binary
  max_age_s: 0.25
  hold_s: 0.2
  allow_remote: false
