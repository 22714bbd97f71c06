"""The network input: message format, rejection of stale and malformed datagrams, and a whole
trial driven by a sender on loopback."""
import json
import math
import socket
import time

import numpy as np
import pytest

from station_helpers import small_cfg, start
from contracts.errors import ConfigError
from study.errors import UserError
from study.sim.config import AssistanceConfig
from study.sim.episode import TrialSpec, run_episode
from study.sim.operators.config import NetworkConfig
from study.station import NetworkInput, NetworkSender
from study.station.netmsg import (
    BINARY, MAGIC, MalformedMessage, decode, encode_binary, encode_json,
)
from study.station.scripted import NetDriver, ScriptedParticipant


def _free_port() -> int:
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind(("127.0.0.1", 0))
    port = s.getsockname()[1]
    s.close()
    return port


def test_messages_round_trip_in_both_encodings():
    for enc in (encode_json, encode_binary):
        m = decode(enc(7, [0.01, -0.02, 0.003], [0.1, 0.0, -0.3], 0.4, t=1234.5))
        assert m.seq == 7 and m.t == 1234.5 and m.grip == pytest.approx(0.4)
        assert np.allclose(m.v, [0.01, -0.02, 0.003]) and np.allclose(m.w, [0.1, 0.0, -0.3])
        assert decode(enc(8, [0, 0, 0], [0, 0, 0], 0.0)).t is None
    assert len(encode_binary(1, [0, 0, 0], [0, 0, 0], 0.0)) == BINARY.size == 48
    assert json.loads(encode_json(3, [0, 0, 0], [0, 0, 0], 0.2)) == {
        "seq": 3, "v": [0.0, 0.0, 0.0], "w": [0.0, 0.0, 0.0], "grip": 0.2}


GOOD = {"seq": 1, "v": [0, 0, 0], "w": [0, 0, 0], "grip": 0.1}
MALFORMED = {
    "not json": b"hello",
    "truncated json": b'{"seq": 1, "v": [0, 0',
    "json list": b"[1, 2, 3]",
    "missing grip": json.dumps({k: v for k, v in GOOD.items() if k != "grip"}).encode(),
    "unknown key": json.dumps({**GOOD, "speed": 3}).encode(),
    "short vector": json.dumps({**GOOD, "v": [0, 0]}).encode(),
    "string component": json.dumps({**GOOD, "w": [0, "1", 0]}).encode(),
    "bool grip": json.dumps({**GOOD, "grip": True}).encode(),
    "nan": b'{"seq": 1, "v": [NaN, 0, 0], "w": [0, 0, 0], "grip": 0.1}',
    "too fast": json.dumps({**GOOD, "v": [5.0, 0, 0]}).encode(),
    "grip out of range": json.dumps({**GOOD, "grip": 2.0}).encode(),
    "negative seq": json.dumps({**GOOD, "seq": -1}).encode(),
    "float seq": json.dumps({**GOOD, "seq": 1.5}).encode(),
    "bad utf8": b'{"seq": 1, \xff}',
    "empty": b"",
    "huge": b"{" + b" " * 2000 + b"}",
    "binary short": encode_binary(1, [0, 0, 0], [0, 0, 0], 0.1)[:40],
    "binary bad magic": b"XXXX" + encode_binary(1, [0, 0, 0], [0, 0, 0], 0.1)[4:],
    "binary bad version": MAGIC + bytes([9]) + encode_binary(1, [0, 0, 0], [0, 0, 0], 0.1)[5:],
    "binary nan": encode_binary(1, [math.nan, 0, 0], [0, 0, 0], 0.1),
}


@pytest.mark.parametrize("name", sorted(MALFORMED))
def test_malformed_messages_are_rejected_with_a_reason(name):
    with pytest.raises(MalformedMessage) as exc:
        decode(MALFORMED[name])
    assert exc.value.reason


def test_receiver_counts_and_never_acts_on_stale_or_malformed():
    cfg = NetworkConfig(port=_free_port(), max_age_s=0.2, hold_s=0.15)
    rx = NetworkInput(cfg)
    rx.open()
    tx = NetworkSender("127.0.0.1", cfg.port, "json")
    try:
        assert rx.command() is None  # nothing yet: hold still
        tx.send([0.01, 0, 0], [0, 0, 0], 0.3)
        _poll_until(rx, 1)
        assert np.allclose(rx.command().linear_velocity, [0.01, 0, 0])
        for data in MALFORMED.values():
            tx.send_raw(data)
        tx.send_raw(encode_json(1, [0.05, 0, 0], [0, 0, 0], 0.0))         # old seq: stale
        tx.send_raw(encode_json(99, [0.05, 0, 0], [0, 0, 0], 0.0, t=time.time() - 5))  # old
        tx.send_raw(encode_json(100, [0.05, 0, 0], [0, 0, 0], 0.0, t=time.time() + 5))  # ahead
        _poll_until(rx, 1 + len(MALFORMED) + 3)
        assert rx.stats["malformed"] == len(MALFORMED) and rx.stats["stale"] == 3
        assert rx.stats["accepted"] == 1
        assert np.allclose(rx.command().linear_velocity, [0.01, 0, 0])  # unchanged
        # a second sender (its own address) has its own sequence
        tx2 = NetworkSender("127.0.0.1", cfg.port, "binary")
        tx2.send([0.0, 0.02, 0], [0, 0, 0], 0.2)
        _poll_until(rx, len(MALFORMED) + 5)
        assert np.allclose(rx.command().linear_velocity, [0, 0.02, 0])
        tx2.close()
        # dead man: no valid message for hold_s stops the tool, the jaws hold
        time.sleep(0.2)
        c = rx.command()
        assert np.allclose(c.linear_velocity, 0) and c.grip == pytest.approx(0.2)
        assert rx.stats["dead_man_stops"] == 1
    finally:
        tx.close()
        rx.close()


def _poll_until(rx, received, timeout=2.0):
    t0 = time.perf_counter()
    while rx.stats["received"] < received and time.perf_counter() - t0 < timeout:
        rx.poll()
        time.sleep(0.002)
    assert rx.stats["received"] == received


def test_a_sender_on_loopback_completes_a_trial_and_junk_is_counted(apparatus, operator):
    cfg = small_cfg("network")
    cfg.network.port = _free_port()
    op = operator(cfg)
    port = op.station.network.address[1]
    sender = NetworkSender("127.0.0.1", port, "binary")
    junk = NetworkSender("127.0.0.1", port, "json")
    driver = NetDriver(ScriptedParticipant(apparatus, 2, 1), sender)
    n = [0]

    def on_step(t, info):
        driver.on_step(t, info)
        n[0] += 1
        if n[0] % 50 == 0:  # junk that would fling the tool if it were acted on
            junk.send_raw(b'{"seq": 1, "v": [0.9, 0.9, 0.9], "w": [0, 0, 0], "grip": 9}')
            junk.send_raw(b"\x00" * 48)
            junk.send_raw(encode_json(1, [0.9, 0.9, 0.9], [0, 0, 0], 0.0, t=time.time() - 60))

    start()
    try:
        rec = run_episode(apparatus, TrialSpec("net", 2, 1, 0), op, AssistanceConfig(),
                          on_step=on_step)
    finally:
        sender.close()
        junk.close()
    m = rec.manifest
    assert m["outcome"] == {"kind": "success", "reason": "completed"}
    net = m["operator_stats"]["network"]
    k = n[0] // 50
    assert net["malformed"] == 2 * k and net["stale"] == k
    assert net["accepted"] >= len(rec.arrays["t"]) - 5
    assert np.abs(rec.arrays["kinematics"][:, 3:6]).max() < 0.2  # never flung


def test_network_config_is_checked():
    with pytest.raises(ConfigError, match="operator.network.host='192.168.1.5' is invalid"):
        NetworkConfig(host="192.168.1.5")
    NetworkConfig(host="0.0.0.0", allow_remote=True)
    with pytest.raises(ConfigError, match="operator.network.format"):
        NetworkConfig(format="xml")
    busy = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    busy.bind(("127.0.0.1", 0))
    try:
        rx = NetworkInput(NetworkConfig(port=busy.getsockname()[1]))
        with pytest.raises(UserError, match=r"operator.network.port=\d+ is invalid: cannot bind"):
            rx.open()
    finally:
        busy.close()
