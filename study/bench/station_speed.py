"""Benchmark of the participant's station: ``python -m study.bench.station_speed``.

1. Frame rate of the window in trials paced to the wall clock (``apparatus.realtime``), driven by
   the scripted participant through posted key events, recording 224x224 frames at 10 Hz as every
   trial does (``apparatus.frames``): unassisted, and assisted with a segmenter
   that costs ``--segmenter-ms`` of CPU per frame (numpy work that releases the GIL, like feature
   extraction; default 22 ms, the fast preset's mean per frame on this machine, one thread), or
   with a real model file (``--model studies/main/segmenter.pt``), run in its own thread (:class:`study.station.AsyncSegmenter`) reading those frames. Reports
   frames per second, frame-interval percentiles, render time, and how much of the trial ran
   more than two control steps behind real time.
2. Input-to-motion latency: with the tool at rest, a thread posts a key press (or sends a network
   message) at a random moment; the latency is the time from that event to the first view frame
   on screen in which the tool has moved (frames compared pixel by pixel with the one before the
   event). Split into event -> first moving command and command -> moved frame.

Without a display the window uses SDL's dummy driver (no compositor), so a real screen adds its
own presentation time (typically one refresh, ~16 ms at 60 Hz) to the latency. The machine may be
shared: run it twice and compare.
"""  # noqa: E501 (--help prints this text as it is: line 8 stays whole)
from __future__ import annotations

import argparse
import json
import os
import platform
import threading
import time
from pathlib import Path

if not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")):
    os.environ.setdefault("SDL_VIDEODRIVER", "dummy")
os.environ.setdefault("SDL_AUDIODRIVER", "dummy")
os.environ.setdefault("MUJOCO_GL", "egl")
# one BLAS thread: the segmenter's thread must leave a core to the view and the control loop
# (as torch.set_num_threads(1) does for a real one)
os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np  # noqa: E402

from contracts.interfaces import SegmenterTimings  # noqa: E402
from study.sim.apparatus import Apparatus  # noqa: E402
from study.sim.config import ApparatusConfig, AssistanceConfig  # noqa: E402
from study.sim.episode import TrialSpec, run_episode  # noqa: E402
from study.sim.operators.config import DeviceOperatorConfig  # noqa: E402
from study.station import _pygame  # noqa: E402
from study.station.async_segmenter import AsyncSegmenter  # noqa: E402
from study.station.network import NetworkSender  # noqa: E402
from study.station.operator import DeviceOperator  # noqa: E402
from study.station.scripted import KeyDriver, ScriptedParticipant  # noqa: E402
from study.station.window import Station  # noqa: E402

pygame = _pygame.pygame


class BusySegmenter:
    """Stands in for a segmenter: ``ms`` of this thread's CPU time per frame (counted with
    ``time.thread_time``, so a loaded machine stretches it as it would a real forward pass) in
    small matrix products that release the GIL, and a fixed prediction (the reach segment, so the
    assistance engages)."""

    def __init__(self, ms: float) -> None:
        self.ms = ms
        rng = np.random.default_rng(0)
        self.a = rng.standard_normal((160, 160))
        self.out = np.empty((160, 160))

    def reset(self) -> None:
        pass

    def step(self, frame, kinematics, t):
        t0 = time.perf_counter()
        c0 = time.thread_time()
        while time.thread_time() - c0 < self.ms / 1000.0:
            np.matmul(self.a, self.a, out=self.out)
        return 0, None, SegmenterTimings(features=time.perf_counter() - t0)


def _segmenter(args):
    """The assisted trial's segmenter: a real model file (``--model``, e.g. a study's
    ``segmenter.pt``), torch on one thread as in a session, or the CPU-burning stand-in."""
    if not args.model:
        return BusySegmenter(args.segmenter_ms)
    import torch

    from study.session.runner import load_online_segmenter

    torch.set_num_threads(1)
    return load_online_segmenter(Path(args.model))


def _post_key(key: int, down: bool) -> None:
    pygame.event.post(pygame.event.Event(pygame.KEYDOWN if down else pygame.KEYUP, key=key,
                                         mod=0))


def frame_rate(args, assisted: bool) -> dict:
    cfg = ApparatusConfig()
    cfg.realtime = True
    # the recorded 224x224 frames at 10 Hz, as in every real trial (apparatus default)
    cfg.task.timeout_s = args.seconds
    ap = Apparatus(cfg)
    oc = _op_cfg(args)
    st = Station(oc, max_wait_s=10)
    op = DeviceOperator(oc, ap, st)
    p = ScriptedParticipant(ap, 0, 0)
    kd = KeyDriver(p, st, oc)
    seg = AsyncSegmenter(_segmenter(args)) if assisted else None
    acfg = AssistanceConfig(mode="assist", source="segmenter", prediction_delay_s=0.0) \
        if assisted else AssistanceConfig()
    _post_key(pygame.K_SPACE, True)
    n0 = len(st.frame_times)
    rec = run_episode(ap, TrialSpec("bench", 0, 0, 0), op, acfg, segmenter=seg,
                      on_step=kd.on_step)
    if seg is not None:
        seg_stats = dict(seg.stats)
        seg.close()
    ft = np.array(list(st.frame_times)[n0:])
    m = rec.manifest
    iv = np.diff(ft) * 1000
    lag = sum(b - a for a, b in m["below_realtime_stretches_s"])
    out = {
        "assisted": assisted,
        "segmenter_ms": None if not assisted or args.model else args.segmenter_ms,
        "segmenter_model": args.model if assisted else None,
        "outcome": m["outcome"]["kind"], "sim_s": m["duration_s"], "wall_s": m["wall_time_s"],
        "fps": (len(ft) - 1) / (ft[-1] - ft[0]) if len(ft) > 1 else 0.0,
        "target_fps": ap.cfg.control_hz / op.frame_every,
        "frame_interval_ms": {"p50": float(np.percentile(iv, 50)),
                              "p95": float(np.percentile(iv, 95)), "max": float(iv.max())},
        "render_ms_mean": 1000 * float(np.mean(list(st.render_s)[-len(ft):])),
        "draw_ms_mean": 1000 * float(np.mean(list(st.draw_s)[-len(ft):])),
        "behind_realtime_s": lag,
        "view_frames_skipped": m["operator_stats"]["view_frames_skipped"],
        "realtime_factor": m["realtime_factor"],
    }
    if assisted:
        out["segmenter"] = seg_stats
        t = rec.arrays["seg_timings"]
        out["segmenter_features_ms_mean"] = 1000 * float(np.nanmean(t[:, 0])) if len(t) else None
        out["segmenter_delivery_ms_mean"] = 1000 * float(np.nanmean(t[:, 3])) if len(t) else None
    st.close()
    ap.close()
    return out


def latency(args, source: str) -> dict:
    cfg = ApparatusConfig()
    cfg.realtime = True
    cfg.frames.enabled = False
    cfg.task.timeout_s = 600
    ap = Apparatus(cfg)
    oc = _op_cfg(args, kind="keyboard" if source == "keyboard" else "network")
    oc.network.port = args.port
    st = Station(oc, max_wait_s=10)
    op = DeviceOperator(oc, ap, st)
    lock = threading.Lock()
    state = {"ref": None, "armed": None, "moved": None, "cmd": None}
    results: list[dict] = []

    def hook(img, t_flip):
        with lock:
            small = img[::2, ::2]  # half resolution keeps the check cheap (~1 ms)
            if state["armed"] is None:
                state["ref"] = small.astype(np.int16)
                return
            if state["moved"] is None and t_flip > state["armed"]:
                diff = np.abs(small.astype(np.int16) - state["ref"]).max(axis=2)
                if int((diff > 40).sum()) >= 3:
                    state["moved"] = t_flip

    st.frame_hook = hook
    act = op.act

    def timed_act(perception):
        cmd = act(perception)
        with lock:
            if state["armed"] is not None and state["cmd"] is None and cmd.is_motion():
                state["cmd"] = time.perf_counter()
        return cmd

    op.act = timed_act
    sender = NetworkSender("127.0.0.1", st.network.address[1], "binary") \
        if source == "network" else None
    rng = np.random.default_rng(1)

    def probe() -> None:
        time.sleep(1.5)
        for i in range(args.probes):
            time.sleep(0.6 + rng.uniform(0, 0.1))   # at rest; random phase
            key = pygame.K_d if i % 2 == 0 else pygame.K_a
            with lock:
                state["moved"] = state["cmd"] = None
                state["armed"] = time.perf_counter()
            if sender is None:
                _post_key(key, True)
            else:
                v = [0.03 if i % 2 == 0 else -0.03, 0.0, 0.0]
                for _ in range(10):
                    sender.send(v, [0.0, 0.0, 0.0], 0.0)
                    time.sleep(0.02)
            t_end = time.perf_counter() + 1.0
            while time.perf_counter() < t_end and state["moved"] is None:
                time.sleep(0.005)
            with lock:
                a, c, mv = state["armed"], state["cmd"], state["moved"]
                state["armed"] = None
            time.sleep(0.2 if sender is None else 0.0)
            if sender is None:
                _post_key(key, False)
            else:
                sender.send([0.0, 0.0, 0.0], [0.0, 0.0, 0.0], 0.0)
            if mv is not None:
                results.append({"total_ms": 1000 * (mv - a),
                                "to_command_ms": 1000 * (c - a) if c else None,
                                "command_to_frame_ms": 1000 * (mv - c) if c else None})
            time.sleep(0.8)  # settle
        _post_key(pygame.K_ESCAPE, True)
        _post_key(pygame.K_ESCAPE, True)

    _post_key(pygame.K_SPACE, True)
    th = threading.Thread(target=probe, daemon=True)
    th.start()
    rec = run_episode(ap, TrialSpec("latency", 0, 0, 0), op, AssistanceConfig())
    th.join(timeout=5)
    if sender is not None:
        sender.close()
    st.close()
    ap.close()
    tot = np.array([r["total_ms"] for r in results])
    to_c = np.array([r["to_command_ms"] for r in results if r["to_command_ms"] is not None])
    c_f = np.array([r["command_to_frame_ms"] for r in results
                    if r["command_to_frame_ms"] is not None])
    return {
        "source": source, "probes": args.probes, "detected": len(results),
        "outcome": rec.manifest["outcome"],
        "total_ms": _summary(tot), "event_to_command_ms": _summary(to_c),
        "command_to_moved_frame_ms": _summary(c_f),
    }


def _summary(x: np.ndarray) -> dict:
    if len(x) == 0:
        return {}
    return {"mean": float(x.mean()), "p50": float(np.median(x)), "min": float(x.min()),
            "max": float(x.max())}


def _op_cfg(args, kind: str = "keyboard") -> DeviceOperatorConfig:
    oc = DeviceOperatorConfig(kind=kind)
    w, h = (int(v) for v in args.render.split("x"))
    oc.window.width, oc.window.height = (int(v) for v in args.window.split("x"))
    oc.window.render_width, oc.window.render_height = w, h
    oc.window.display_hz = args.display_hz
    oc.window.ready_screen = True
    return oc


def main(argv: list[str] | None = None) -> dict:
    ap = argparse.ArgumentParser(prog="python -m study.bench.station_speed", description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--seconds", type=float, default=20.0,
                    help="simulated (= wall) seconds per frame-rate trial")
    ap.add_argument("--window", default="640x480", help="window size WxH")
    ap.add_argument("--render", default="640x480", help="render size WxH (scaled to the window)")
    ap.add_argument("--display-hz", type=float, default=25.0)
    ap.add_argument("--segmenter-ms", type=float, default=22.0,
                    help="CPU per frame of the stand-in segmenter in the assisted trial (22: the "
                         "fast preset's mean per frame here, from `python -m segmenter.bench "
                         "--preset fast --skip-eval --latency-presets fast --latency-untrained`; "
                         "45: the seed's Table II)")
    ap.add_argument("--model", default=None,
                    help="a segmenter model file (e.g. studies/main/segmenter.pt) for the "
                         "assisted trial instead of the stand-in")
    ap.add_argument("--probes", type=int, default=12, help="latency probes per input")
    ap.add_argument("--port", type=int, default=47899)
    ap.add_argument("--skip", default="", help="comma list of: unassisted,assisted,keyboard,"
                                               "network")
    ap.add_argument("--json", default=None, help="also write the figures here")
    a = ap.parse_args(argv)
    skip = set(filter(None, a.skip.split(",")))
    out: dict = {"machine": {"python": platform.python_version(), "cpus": os.cpu_count(),
                             "load_avg": os.getloadavg(),
                             "video_driver": os.environ.get("SDL_VIDEODRIVER", "default"),
                             "mujoco_gl": os.environ.get("MUJOCO_GL")},
                 "window": a.window, "render": a.render, "display_hz": a.display_hz}
    if "unassisted" not in skip:
        out["unassisted"] = frame_rate(a, assisted=False)
        _print("unassisted", out["unassisted"])
    if "assisted" not in skip:
        out["assisted"] = frame_rate(a, assisted=True)
        _print("assisted", out["assisted"])
    for src in ("keyboard", "network"):
        if src not in skip:
            out[f"latency_{src}"] = latency(a, src)
            _print(f"latency {src}", out[f"latency_{src}"])
    if a.json:
        with open(a.json, "w") as f:
            json.dump(out, f, indent=2, default=float)
    return out


def _print(name: str, d: dict) -> None:
    if "fps" in d:
        fi = d["frame_interval_ms"]
        print(f"{name:>11}: {d['fps']:.1f} fps (target {d['target_fps']:.0f}), frame interval "
              f"p50 {fi['p50']:.1f} / p95 {fi['p95']:.1f} / max {fi['max']:.1f} ms, render "
              f"{d['render_ms_mean']:.1f} ms, draw {d['draw_ms_mean']:.1f} ms, behind real time "
              f"{d['behind_realtime_s']:.2f} s of {d['sim_s']:.1f} s, "
              f"{d['view_frames_skipped']} frames dropped"
              + (f", segmenter {d['segmenter_features_ms_mean']:.0f} ms/frame in its thread, "
                 f"{d['segmenter']['completed']}/{d['segmenter']['submitted']} frames done"
                 if d.get("segmenter") else ""))
    else:
        t = d["total_ms"]
        print(f"{name:>11}: input -> moved frame mean {t.get('mean', float('nan')):.0f} ms "
              f"(p50 {t.get('p50', float('nan')):.0f}, {t.get('min', float('nan')):.0f}-"
              f"{t.get('max', float('nan')):.0f}); event -> command "
              f"{d['event_to_command_ms'].get('mean', float('nan')):.0f} ms, command -> frame "
              f"{d['command_to_moved_frame_ms'].get('mean', float('nan')):.0f} ms "
              f"({d['detected']}/{d['probes']} detected)")


if __name__ == "__main__":
    main()
