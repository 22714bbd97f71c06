"""The network command message: what an external device (a haptic master, a ROS bridge) sends to
the station over UDP, one message per datagram. Version 1.

A message carries the same command an operator returns (:class:`contracts.interfaces.Command`), in
the world frame and SI units, plus a sequence number and, optionally, the sender's clock:

JSON (UTF-8, one object, at most ``MAX_DATAGRAM`` bytes; unknown keys are malformed)::

    {"seq": 17, "t": 1767225600.125, "v": [0.01, 0.0, -0.005], "w": [0.0, 0.0, 0.3],
     "grip": 0.4}

``seq``  unsigned integer, strictly increasing per sender (address and port); required.
``t``    sender's wall clock, Unix seconds (``time.time()``); optional; when given, a message
         more than ``operator.network.max_age_s`` from the receiver's clock is stale.
``v``    tip linear velocity [vx, vy, vz], m/s, world frame; each |component| <= 1.
``w``    orientation rate [wx, wy, wz], rad/s, world frame; each |component| <= 20.
``grip`` jaw opening target, rad, in [0, 0.7] (0 closed).

Binary (little-endian, exactly 48 bytes, ``BINARY``)::

    offset  type     field
    0       4s       magic b"STDV"
    4       u8       version (1)
    5       u8       flags (bit 0: t is valid)
    6       u16      reserved (0)
    8       u32      seq
    12      f64      t
    20      3 x f32  v
    32      3 x f32  w
    44      f32      grip

The receiver (:class:`study.station.network.NetworkInput`) ignores and counts what it cannot use:
malformed (bad encoding, missing or unknown fields, wrong types, non-finite or out-of-range
numbers, wrong size or magic or version) and stale (``seq`` not above the last accepted from that
sender, or ``t`` too old or ahead). Nothing ignored is ever acted on. With no accepted message for
``operator.network.hold_s`` the tool stops (a dead-man rule), so a crashed bridge cannot leave it
moving.
"""
from __future__ import annotations

import json
import math
import struct
from dataclasses import dataclass
from typing import Optional, Sequence

VERSION = 1
MAGIC = b"STDV"
BINARY = struct.Struct("<4sBBHId7f")
MAX_DATAGRAM = 1024
MAX_LINEAR = 1.0     # m/s, per component
MAX_ANGULAR = 20.0   # rad/s, per component
GRIP_RANGE = (0.0, 0.7)
_JSON_KEYS = {"seq", "t", "v", "w", "grip"}


class MalformedMessage(ValueError):
    """A datagram that is not a valid command message; ``reason`` says what was wrong."""

    def __init__(self, reason: str) -> None:
        super().__init__(reason)
        self.reason = reason


@dataclass(frozen=True)
class NetCommand:
    seq: int
    t: Optional[float]
    v: tuple[float, float, float]
    w: tuple[float, float, float]
    grip: float


def _vec(x, name: str, bound: float) -> tuple[float, float, float]:
    if not isinstance(x, (list, tuple)) or len(x) != 3:
        raise MalformedMessage(f"{name} must be a list of 3 numbers")
    out = []
    for c in x:
        if isinstance(c, bool) or not isinstance(c, (int, float)):
            raise MalformedMessage(f"{name} must be a list of 3 numbers")
        c = float(c)
        if not math.isfinite(c) or abs(c) > bound:
            raise MalformedMessage(f"{name} component {c!r} outside [-{bound}, {bound}]")
        out.append(c)
    return tuple(out)  # type: ignore[return-value]


def _grip(g) -> float:
    if isinstance(g, bool) or not isinstance(g, (int, float)):
        raise MalformedMessage("grip must be a number")
    g = float(g)
    if not math.isfinite(g) or not GRIP_RANGE[0] <= g <= GRIP_RANGE[1]:
        raise MalformedMessage(f"grip {g!r} outside [{GRIP_RANGE[0]}, {GRIP_RANGE[1]}]")
    return g


def _seq(s) -> int:
    if isinstance(s, bool) or not isinstance(s, int) or not 0 <= s < 2 ** 32:
        raise MalformedMessage("seq must be an integer in [0, 2**32)")
    return s


def decode_json(data: bytes) -> NetCommand:
    try:
        obj = json.loads(data.decode("utf-8"))
    except (UnicodeDecodeError, ValueError) as exc:
        raise MalformedMessage(f"not JSON: {exc.__class__.__name__}") from None
    if not isinstance(obj, dict):
        raise MalformedMessage("not a JSON object")
    extra = set(obj) - _JSON_KEYS
    if extra:
        raise MalformedMessage(f"unknown keys {sorted(extra)}")
    for k in ("seq", "v", "w", "grip"):
        if k not in obj:
            raise MalformedMessage(f"missing {k}")
    t = obj.get("t")
    if t is not None:
        if isinstance(t, bool) or not isinstance(t, (int, float)) or not math.isfinite(t):
            raise MalformedMessage("t must be a number (Unix seconds)")
        t = float(t)
    return NetCommand(_seq(obj["seq"]), t, _vec(obj["v"], "v", MAX_LINEAR),
                      _vec(obj["w"], "w", MAX_ANGULAR), _grip(obj["grip"]))


def decode_binary(data: bytes) -> NetCommand:
    if len(data) != BINARY.size:
        raise MalformedMessage(f"binary message must be {BINARY.size} bytes, got {len(data)}")
    magic, version, flags, _reserved, seq, t, *f = BINARY.unpack(data)
    if magic != MAGIC:
        raise MalformedMessage("bad magic")
    if version != VERSION:
        raise MalformedMessage(f"unsupported version {version}")
    if not math.isfinite(t) and flags & 1:
        raise MalformedMessage("t is not finite")
    return NetCommand(seq, float(t) if flags & 1 else None, _vec(f[0:3], "v", MAX_LINEAR),
                      _vec(f[3:6], "w", MAX_ANGULAR), _grip(f[6]))


def decode(data: bytes, fmt: str = "auto") -> NetCommand:
    """Decode one datagram (``fmt``: auto, json or binary); raises :class:`MalformedMessage`."""
    if len(data) > MAX_DATAGRAM:
        raise MalformedMessage(f"datagram of {len(data)} bytes exceeds {MAX_DATAGRAM}")
    if not data:
        raise MalformedMessage("empty datagram")
    is_binary = data[:4] == MAGIC
    if fmt == "binary" or (fmt == "auto" and is_binary):
        return decode_binary(data)
    if fmt == "json" or (fmt == "auto" and data.lstrip()[:1] == b"{"):
        return decode_json(data)
    raise MalformedMessage("neither a JSON object nor a binary message")


def encode_json(seq: int, v: Sequence[float], w: Sequence[float], grip: float,
                t: Optional[float] = None) -> bytes:
    obj = {"seq": int(seq), "v": [float(x) for x in v], "w": [float(x) for x in w],
           "grip": float(grip)}
    if t is not None:
        obj["t"] = float(t)
    return json.dumps(obj, separators=(",", ":")).encode("utf-8")


def encode_binary(seq: int, v: Sequence[float], w: Sequence[float], grip: float,
                  t: Optional[float] = None) -> bytes:
    return BINARY.pack(MAGIC, VERSION, 1 if t is not None else 0, 0, int(seq),
                       float(t) if t is not None else 0.0, *map(float, v), *map(float, w),
                       float(grip))
