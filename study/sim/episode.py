"""One trial: operator input -> controller (RCM IK, assistance override) -> physics -> recorder.

:func:`run_episode` plays a trial of the apparatus with an operator and, in assisted trials, an
online segmenter whose predictions drive the assistance after a simulated delay (so compute time
never gives the assistance a head start). It returns a :class:`study.trialfile.TrialRecord`
(manifest + arrays); writing it is the trial-file module's job.

Time: synthetic trials run in simulated time; with ``apparatus.realtime`` the loop is paced to the
wall clock (a person's trials), and stretches that fell below real time are flagged.
"""
from __future__ import annotations

import platform
import time
from dataclasses import asdict, dataclass, field
from typing import Any, Callable, Optional

import numpy as np

from contracts.interfaces import Command, OnlineSegmenter, Operator, Perception
from contracts.labels import vocabulary
from contracts.outcomes import Outcome, SUCCESS
from study.sim.apparatus import Apparatus, UnstablePhysics
from study.sim.assistance import Assistance, SegmentDelay
from study.sim.config import AssistanceConfig
from study.sim.oracle import OracleSegmenter
from study.sim.task import PickAndPlaceTask
from study.trialfile import KINEMATIC_FIELDS, KINEMATIC_UNITS, TrialRecord

EVENT_NAMES: tuple[str, ...] = (
    "first_motion", "grasp", "grasp_failed", "release", "drop", "task_complete", "tube_lost",
    "assist_engaged", "assist_released",
    *(f"segment_{k}" for k in range(1, 9)),
)
_EVENT_CODE = {n: i for i, n in enumerate(EVENT_NAMES)}


@dataclass(frozen=True)
class TrialSpec:
    """What distinguishes one trial: its id, pegs, seed, condition and place in the session."""

    trial_id: str
    origin: int            # left peg index
    target: int            # right peg index
    seed: int              # the operator's noise seed
    condition: str = "unassisted"
    trial_index: int = 0   # how many trials this operator has done before (learning)
    extra: dict = field(default_factory=dict)


class AbortTrial(Exception):
    """Raised by an operator (a person's device, the experimenter) to abort the trial."""

    def __init__(self, reason: str = "experimenter") -> None:
        super().__init__(reason)
        self.reason = reason


def run_episode(apparatus: Apparatus, spec: TrialSpec, operator: Operator,
                assistance_cfg: AssistanceConfig,
                segmenter: Optional[OnlineSegmenter] = None,
                on_step: Optional[Callable[[float, dict], None]] = None) -> TrialRecord:
    """Run one trial to success, failure or abort; return its record.

    ``on_step(t, info)`` is called after every control step with ``info``: ``segment`` (the true
    segment id), ``assist`` (whether the assistance shows as active), ``predicted`` (the segment
    the assistance acts on, -1 when none drives it) and ``first_motion_t`` (when the
    completion-time clock started, None before the first motion). Only the session's observers
    read it; the operator never does."""
    ap = apparatus
    cfg = ap.cfg
    ap.reset(ap.pegs["left"][spec.origin])
    origin, target = ap.pegs["left"][spec.origin], ap.pegs["right"][spec.target]
    task = PickAndPlaceTask(ap, origin, target)
    dt = ap.dt
    assist = Assistance(assistance_cfg, origin, target, ap.view_centre, dt)
    use_assist = assistance_cfg.mode != "none"
    if use_assist and assistance_cfg.source == "oracle":
        seg_source: Optional[OnlineSegmenter] = OracleSegmenter(lambda: task.state.segment)
    else:
        seg_source = segmenter if use_assist else None
    if use_assist and seg_source is None:
        raise ValueError("an assisted trial needs an online segmenter (or source: oracle)")
    if seg_source is not None:
        seg_source.reset()
    delay = SegmentDelay(assistance_cfg.prediction_delay_s, initial=-1)
    operator.reset(spec.trial_index, np.random.default_rng(spec.seed))

    frames_cfg = cfg.frames
    wants_frames = bool(getattr(operator, "wants_frames", False))
    oracle = isinstance(seg_source, OracleSegmenter)
    reads_frames = seg_source is not None and not oracle  # an online segmenter of frames
    need_frames = frames_cfg.enabled or wants_frames or reads_frames
    frame_period = 1.0 / frames_cfg.hz
    next_frame_t = 0.0

    rec: dict[str, list] = {k: [] for k in (
        "t", "kinematics", "labels", "rcm_error", "tip_error", "assist_active", "predicted",
        "frame_t", "frames", "frame_labels", "frame_kinematics", "event_t", "event_code",
        "seg_timings", "seg_predicted")}
    events_log: list[tuple[float, str]] = []

    def log(t: float, name: str) -> None:
        events_log.append((t, name))
        rec["event_t"].append(t)
        rec["event_code"].append(_EVENT_CODE[name])

    t_first: Optional[float] = None
    outcome: Optional[Outcome] = None
    predicted = -1
    was_active = False
    wall0 = time.perf_counter()
    lag_stretches: list[list[float]] = []
    frame: Optional[np.ndarray] = None
    n_steps = 0
    try:
        while outcome is None:
            t = ap.time
            if need_frames and t + 1e-9 >= next_frame_t:
                frame = ap.render(frames_cfg.width, frames_cfg.height)
                next_frame_t += frame_period
                kin = ap.kinematics()
                # frame times, labels and kinematics are kept whenever frames are rendered; the
                # pixels only with apparatus.frames.enabled
                rec["frame_t"].append(t)
                rec["frame_labels"].append(task.state.segment)
                rec["frame_kinematics"].append(kin)
                if frames_cfg.enabled:
                    rec["frames"].append(frame)
                if reads_frames:
                    seg, _, timings = seg_source.step(frame, kin, t)
                    delay.push(t, int(seg))
                    rec["seg_predicted"].append(int(seg))
                    rec["seg_timings"].append([timings.features, timings.standardization,
                                               timings.prediction, timings.delivery])
                else:
                    rec["seg_predicted"].append(-1)
                    rec["seg_timings"].append([np.nan] * 4)
            else:
                frame = frame if wants_frames else None
            if oracle:
                seg, _, _ = seg_source.step(None, None, t)
                delay.push(t, int(seg))
            perception = Perception(
                t=t, tool_position=ap.tip_position, tool_rotation=ap.tip_rotation, grip=ap.grip,
                tube_position=ap.tube_position, tube_rotation=ap.tube_rotation,
                frame=frame if wants_frames else None)
            cmd: Command = operator.act(perception)
            if t_first is None and cmd.is_motion():
                t_first = t
                log(t, "first_motion")
            predicted = delay.at(t) if seg_source is not None else -1
            override, shown = assist.step(predicted, ap.R_des, cmd.angular_velocity) \
                if predicted >= 0 else (None, False)
            if shown and not was_active:
                log(t, "assist_engaged")
            elif was_active and not shown:
                log(t, "assist_released")
            was_active = shown
            for name in ap.step(cmd.linear_velocity, cmd.angular_velocity, cmd.grip, override):
                log(ap.time, name)
            for name in task.update(ap.time):
                log(ap.time, name)
            n_steps += 1
            rec["t"].append(ap.time)
            rec["kinematics"].append(ap.kinematics())
            rec["labels"].append(task.state.segment)
            rcm = ap.rcm_error()
            rec["rcm_error"].append(rcm)
            rec["tip_error"].append(ap.tip_error())
            rec["assist_active"].append(1 if override is not None else 0)
            rec["predicted"].append(predicted)
            if on_step is not None:
                on_step(ap.time, {"segment": task.state.segment, "assist": shown,
                                  "predicted": predicted, "first_motion_t": t_first})
            if cfg.realtime:
                ahead = ap.time - (time.perf_counter() - wall0)
                if ahead > 0:
                    time.sleep(ahead)
                elif ahead < -2 * dt:
                    if lag_stretches and ap.time - lag_stretches[-1][1] <= 2 * dt:
                        lag_stretches[-1][1] = ap.time
                    else:
                        lag_stretches.append([ap.time, ap.time])
            if task.state.done:
                outcome = SUCCESS
            elif task.state.failed:
                outcome = Outcome("failed", task.state.failed)
            elif rcm > cfg.task.rcm_fail_m:
                outcome = Outcome("failed", "rcm_violation")
            elif ap.time >= cfg.task.timeout_s:
                outcome = Outcome("failed", "timeout")
    except UnstablePhysics:
        outcome = Outcome("failed", "unstable_physics")
    except AbortTrial as exc:
        outcome = Outcome("aborted", exc.reason)
    except KeyboardInterrupt:
        outcome = Outcome("aborted", "interrupted")
    wall = time.perf_counter() - wall0

    t_end = ap.time
    completion = (t_end - t_first) if (outcome.is_success and t_first is not None) else None
    arrays = _arrays(rec, frames_cfg)
    stats = dict(getattr(operator, "stats", {}))
    manifest: dict[str, Any] = {
        "trial_id": spec.trial_id,
        "seed": int(spec.seed),
        "condition": spec.condition,
        "trial_index": int(spec.trial_index),
        "pegs": {"origin": int(spec.origin), "target": int(spec.target),
                 "origin_xy": origin.position[:2].tolist(),
                 "target_xy": target.position[:2].tolist()},
        "vocabulary": vocabulary(),
        "rates": {"kinematics_hz": cfg.control_hz,
                  "frames_hz": frames_cfg.hz if frames_cfg.enabled else None,
                  "physics_hz": 1.0 / cfg.timestep},
        "frame_size": [frames_cfg.height, frames_cfg.width] if frames_cfg.enabled else None,
        "kinematic_fields": list(KINEMATIC_FIELDS),
        "kinematic_units": list(KINEMATIC_UNITS),
        "units": {"time": "s", "length": "m", "angle": "rad"},
        "event_names": list(EVENT_NAMES),
        "outcome": outcome.to_dict(),
        "completion_time_s": completion,
        "t_first_motion_s": t_first,
        "duration_s": t_end,
        "wall_time_s": wall,
        "realtime_factor": (t_end / wall) if wall > 0 else None,
        "paced_realtime": bool(cfg.realtime),
        "below_realtime_stretches_s": lag_stretches,
        "rcm_error_max_m": float(np.max(arrays["rcm_error"])) if n_steps else None,
        "tip_error_max_m": float(np.max(arrays["tip_error"])) if n_steps else None,
        "drops": task.state.drops,
        "grasp_attempts": ap.grasp_attempts,
        "grasp_failures": ap.failed_grasps,
        "grasp_log": ap.grasp_log,
        "operator_stats": stats,
        "assistance": asdict(assistance_cfg),
        "segment_transitions": [list(x) for x in task.state.transitions],
        "software": {"python": platform.python_version()},
        **({"extra": spec.extra} if spec.extra else {}),
    }
    return TrialRecord(manifest=manifest, arrays=arrays)


def _arrays(rec: dict[str, list], frames_cfg) -> dict[str, np.ndarray]:
    nk = len(KINEMATIC_FIELDS)
    out = {
        "t": np.asarray(rec["t"], np.float64),
        "kinematics": np.asarray(rec["kinematics"], np.float64).reshape(-1, nk),
        "labels": np.asarray(rec["labels"], np.int16),
        "rcm_error": np.asarray(rec["rcm_error"], np.float64),
        "tip_error": np.asarray(rec["tip_error"], np.float64),
        "assist_active": np.asarray(rec["assist_active"], np.int8),
        "predicted": np.asarray(rec["predicted"], np.int16),
        "frame_t": np.asarray(rec["frame_t"], np.float64),
        "frame_labels": np.asarray(rec["frame_labels"], np.int16),
        "frame_kinematics": np.asarray(rec["frame_kinematics"], np.float64).reshape(-1, nk),
        "event_t": np.asarray(rec["event_t"], np.float64),
        "event_code": np.asarray(rec["event_code"], np.int16),
        "seg_timings": np.asarray(rec["seg_timings"], np.float64).reshape(-1, 4),
        "frame_predicted": np.asarray(rec["seg_predicted"], np.int16),
    }
    if frames_cfg.enabled:
        out["frames"] = (np.stack(rec["frames"]) if rec["frames"] else
                         np.zeros((0, frames_cfg.height, frames_cfg.width, 3), np.uint8))
    return out
