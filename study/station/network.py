"""UDP command input for external devices, and a small sender for bridges and tests.

:class:`NetworkInput` binds a non-blocking UDP socket (loopback by default), drains it each control
step and keeps the newest accepted command. The message format is in :mod:`study.station.netmsg`.
"""
from __future__ import annotations

import errno
import socket
import time
from typing import Callable, Optional, Sequence

import numpy as np

from contracts.interfaces import Command
from study.errors import UserError
from study.sim.operators.config import NetworkConfig
from study.station.netmsg import (
    MAX_DATAGRAM, MalformedMessage, NetCommand, decode, encode_binary, encode_json,
)

#: At most this many datagrams are read per control step (the rest wait for the next one).
MAX_PER_POLL = 512


class NetworkInput:
    """The newest valid command from the network; stale and malformed datagrams are counted."""

    kind = "network"

    def __init__(self, cfg: NetworkConfig, wall_clock: Callable[[], float] = time.time,
                 mono_clock: Callable[[], float] = time.perf_counter) -> None:
        self.cfg = cfg
        self._wall = wall_clock
        self._mono = mono_clock
        self.sock: Optional[socket.socket] = None
        self.address: Optional[tuple[str, int]] = None
        self._last_seq: dict[tuple, int] = {}
        self.latest: Optional[NetCommand] = None
        self.latest_at: Optional[float] = None  # monotonic receive time of ``latest``
        self.stats = {"received": 0, "accepted": 0, "malformed": 0, "stale": 0,
                      "dead_man_stops": 0}
        self.last_rejection: Optional[str] = None
        self._holding = False

    # --- lifecycle ----------------------------------------------------------------------------
    def open(self) -> None:
        if self.sock is not None:
            return
        family = socket.AF_INET6 if ":" in self.cfg.host else socket.AF_INET
        s = socket.socket(family, socket.SOCK_DGRAM)
        try:
            s.bind((self.cfg.host, self.cfg.port))
        except OSError as exc:
            s.close()
            why = "in use" if exc.errno == errno.EADDRINUSE else exc.strerror
            raise UserError(f"operator.network.port={self.cfg.port} is invalid: cannot bind "
                            f"{self.cfg.host}:{self.cfg.port} ({why}); choose another port")
        s.setblocking(False)
        self.sock = s
        self.address = s.getsockname()[:2]

    def close(self) -> None:
        if self.sock is not None:
            self.sock.close()
            self.sock = None

    def reset(self) -> None:
        """A new trial: forget the held command and the senders' sequence numbers."""
        self.drain_silently()
        self._last_seq.clear()
        self.latest = None
        self.latest_at = None
        self._holding = False
        self.stats = {k: 0 for k in self.stats}
        self.last_rejection = None

    def drain_silently(self) -> None:
        """Drop what is queued (messages sent before the trial started are not acted on)."""
        if self.sock is None:
            return
        for _ in range(100 * MAX_PER_POLL):
            try:
                self.sock.recvfrom(MAX_DATAGRAM + 1)
            except (BlockingIOError, InterruptedError):
                return

    # --- input --------------------------------------------------------------------------------
    def poll(self) -> int:
        """Read what has arrived; returns the number of datagrams read."""
        if self.sock is None:
            self.open()
        n = 0
        while n < MAX_PER_POLL:
            try:
                data, addr = self.sock.recvfrom(MAX_DATAGRAM + 1)
            except (BlockingIOError, InterruptedError):
                break
            except ConnectionResetError:  # ICMP port unreachable on some platforms
                continue
            n += 1
            self.stats["received"] += 1
            self._accept(data, addr)
        return n

    def _reject(self, kind: str, reason: str) -> None:
        self.stats[kind] += 1
        self.last_rejection = f"{kind}: {reason}"

    def _accept(self, data: bytes, addr) -> None:
        try:
            msg = decode(data, self.cfg.format)
        except MalformedMessage as exc:
            self._reject("malformed", exc.reason)
            return
        key = tuple(addr[:2])
        last = self._last_seq.get(key)
        if last is not None and msg.seq <= last:
            self._reject("stale", f"seq {msg.seq} not above {last}")
            return
        if msg.t is not None:
            age = self._wall() - msg.t
            if abs(age) > self.cfg.max_age_s:
                self._reject("stale", f"message {'age' if age > 0 else 'lead'} {abs(age):.3f} s")
                return
        self._last_seq[key] = msg.seq
        self.latest = msg
        self.latest_at = self._mono()
        self.stats["accepted"] += 1

    def command(self) -> Optional[Command]:
        """The command to act on now, or None before any message arrived (hold still). After
        ``hold_s`` without an accepted message the velocities are zero (the jaws hold)."""
        if self.latest is None:
            return None
        age = self._mono() - self.latest_at
        if age > self.cfg.hold_s:
            if not self._holding:
                self.stats["dead_man_stops"] += 1
                self._holding = True
            return Command(np.zeros(3), np.zeros(3), self.latest.grip)
        self._holding = False
        m = self.latest
        return Command(np.array(m.v), np.array(m.w), m.grip)

    def status(self) -> str:
        where = f"{self.address[0]}:{self.address[1]}" if self.address else "closed"
        bad = self.stats["malformed"] + self.stats["stale"]
        if self.latest_at is None:
            return f"network {where}: waiting for a device ({bad} rejected)"
        age_ms = 1000 * (self._mono() - self.latest_at)
        state = "STOPPED (no messages)" if age_ms > 1000 * self.cfg.hold_s else "live"
        return f"network {where}: {state}, last {age_ms:.0f} ms ago, {bad} rejected"


class NetworkSender:
    """Sends command messages to the station (what a device bridge does); for tools and tests."""

    def __init__(self, host: str = "127.0.0.1", port: int = 47800, fmt: str = "json",
                 stamp: bool = True) -> None:
        if fmt not in ("json", "binary"):
            raise ValueError("fmt must be json or binary")
        self.target = (host, port)
        self.fmt = fmt
        self.stamp = stamp
        self.seq = 0
        self.sock = socket.socket(socket.AF_INET6 if ":" in host else socket.AF_INET,
                                  socket.SOCK_DGRAM)

    def send(self, v: Sequence[float], w: Sequence[float], grip: float,
             t: Optional[float] = None) -> int:
        self.seq += 1
        if t is None and self.stamp:
            t = time.time()
        enc = encode_json if self.fmt == "json" else encode_binary
        self.sock.sendto(enc(self.seq, v, w, grip, t), self.target)
        return self.seq

    def send_raw(self, data: bytes) -> None:
        self.sock.sendto(data, self.target)

    def close(self) -> None:
        self.sock.close()
