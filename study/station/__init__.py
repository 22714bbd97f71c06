"""The participant's station: a window showing the endoscope view with a small overlay, ready and
trial-complete screens, the experimenter's pause and abort keys, and the inputs that drive the tool
(keyboard, gamepad, or a network device over UDP). See ``study/station/README.md``.

Public API:

- :class:`DeviceOperator` (the Operator protocol, from the station's input),
  :func:`device_operator` (one in the process's window, paced to the wall clock) and
  :func:`run_station_trial` (one trial with the ready and complete screens, for session runners);
- :class:`Station` (the window), :func:`shared_station` (the process's one window) and
  :func:`require_display` (fail before a session starts when no screen can be opened);
- :class:`KeyboardInput`, :class:`GamepadInput`, :class:`NetworkInput`, :class:`NetworkSender`,
  :mod:`study.station.netmsg` (the network message format);
- :class:`AsyncSegmenter` (an online segmenter in its own thread: the view never waits for it).
"""
from study.station.async_segmenter import AsyncSegmenter
from study.station.inputs import GamepadInput, Intent, KeyboardInput, resolve_key_map
from study.station.network import NetworkInput, NetworkSender
from study.station.operator import DeviceOperator, PausableClock, device_operator, view_axes
from study.station.session import run_station_trial
from study.station.window import Station, StationTimeout, require_display, shared_station

__all__ = [
    "AsyncSegmenter", "DeviceOperator", "device_operator", "GamepadInput", "Intent",
    "KeyboardInput", "NetworkInput", "NetworkSender", "PausableClock", "Station", "StationTimeout",
    "require_display", "resolve_key_map", "run_station_trial", "shared_station", "view_axes",
]
