"""Synthetic pick-and-place demonstrations for tests and benchmarks (not the apparatus).

The real data come from ``study demos`` (the MuJoCo apparatus). These stand in where that is not
available or too slow: a tool tip follows minimum-jerk moves through the seed task's 9 segments
(reach the tube on a left peg, grasp and lift, carry it right, place it, return to the centre,
reach it again, grasp, carry it back, place it), with operator speed, pauses, peg choice and motion
noise drawn from a seeded generator, and optional drops (the tube falls during a carry, the label
returns to the reach segment of that half, and the operator picks it up from where it fell).
Frames are rendered top-down in numpy: board, pegs, tube (red), tool (dark disc, larger when
higher) with jaws (yellow, apart when open), shaft, lighting and pixel noise. Kinematics are the 14
trial-file fields; labels are the segment ids.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Optional

import numpy as np

# SEGMENTS is re-exported: segmenter.bench and the tests import it from here
from contracts.labels import SEGMENTS  # noqa: F401
from segmenter.data import Demonstration

LEFT_PEGS = ((-0.055, -0.035), (-0.060, 0.0), (-0.055, 0.035))
RIGHT_PEGS = ((0.055, -0.035), (0.060, 0.0), (0.055, 0.035))
CENTRE = np.array([0.0, 0.0, 0.045])
GRASP_Z, CARRY_Z, OPEN, CLOSED = 0.012, 0.045, 0.6, 0.05


@dataclass
class _Move:
    label: int
    duration: float
    target: np.ndarray        # tip position at the end, m
    grip: float               # grip angle at the end, rad
    yaw: float                # tool yaw at the end, rad
    tube: str                 # "held" or "free" during the move
    tube_at: Optional[np.ndarray] = None  # where a free tube lies


def _min_jerk(s: np.ndarray) -> np.ndarray:
    return 10 * s ** 3 - 15 * s ** 4 + 6 * s ** 5


def _plan(rng: np.random.Generator, skill: float, scale: float, p_drop: float) -> list[_Move]:
    lp = np.array(LEFT_PEGS[rng.integers(len(LEFT_PEGS))])
    rp = np.array(RIGHT_PEGS[rng.integers(len(RIGHT_PEGS))])
    dur = lambda base: scale * base / skill * rng.uniform(0.8, 1.25)  # noqa: E731
    moves: list[_Move] = []

    def half(first: int, src: np.ndarray, dst: np.ndarray, yaw_src: float, yaw_dst: float,
             tube_pos: np.ndarray) -> None:
        reach, grasp, carry, place = first, first + 1, first + 2, first + 3
        drops = 0
        while True:
            moves.append(_Move(reach, dur(2.5), np.r_[tube_pos, GRASP_Z], OPEN, yaw_src, "free",
                               np.r_[tube_pos, 0.0]))
            moves.append(_Move(grasp, dur(0.7), np.r_[tube_pos, GRASP_Z], CLOSED, yaw_src,
                               "free", np.r_[tube_pos, 0.0]))
            moves.append(_Move(grasp, dur(0.8), np.r_[tube_pos, CARRY_Z], CLOSED, yaw_src,
                               "held"))
            if drops < 2 and rng.random() < p_drop:  # drop part-way through the carry
                drops += 1
                f = rng.uniform(0.3, 0.7)
                where = tube_pos + f * (dst - tube_pos)
                moves.append(_Move(carry, dur(2.5) * f, np.r_[where, CARRY_Z], CLOSED,
                                   yaw_src + f * (yaw_dst - yaw_src), "held"))
                moves.append(_Move(reach, dur(0.4), np.r_[where, CARRY_Z], OPEN,
                                   yaw_src, "free", np.r_[where, 0.0]))
                tube_pos = where
                continue
            moves.append(_Move(carry, dur(2.5), np.r_[dst, CARRY_Z], CLOSED, yaw_dst, "held"))
            moves.append(_Move(place, dur(0.9), np.r_[dst, GRASP_Z + 0.004], CLOSED, yaw_dst,
                               "held"))
            moves.append(_Move(place, dur(0.6), np.r_[dst, GRASP_Z + 0.004], OPEN, yaw_dst,
                               "free", np.r_[dst, 0.0]))
            return

    half(0, lp, rp, -0.35, 0.35, lp)
    moves.append(_Move(4, dur(2.2), CENTRE.copy(), OPEN, 0.0, "free", np.r_[rp, 0.0]))
    half(5, rp, lp, 0.35, -0.35, rp)
    return moves


def _quat_z(yaw: np.ndarray) -> np.ndarray:
    return np.stack([np.cos(yaw / 2), np.zeros_like(yaw), np.zeros_like(yaw), np.sin(yaw / 2)], 1)


def make_demonstration(name: str, rng: np.random.Generator, *, image_size: int = 64,
                       frame_hz: float = 10.0, duration_scale: float = 1.0, skill: float = 1.0,
                       p_drop: float = 0.0, noise: float = 1.0,
                       render: bool = True) -> Demonstration:
    """One demonstration (see the module docstring); ``noise`` scales every noise source."""
    moves = _plan(rng, skill, duration_scale, p_drop)
    dt = 1.0 / frame_hz
    pos, grip, yaw = CENTRE.copy(), OPEN, 0.0
    P, G, Y, L, T, TUBE = [], [], [], [], [], []
    t = 0.0
    for mv in moves:
        pause = rng.exponential(0.25 * duration_scale) if rng.random() < 0.5 else 0.0
        n = max(1, int(round((mv.duration + pause) / dt)))
        s = np.clip((np.arange(1, n + 1) * dt - pause) / max(mv.duration, dt), 0, 1)
        w = _min_jerk(s)[:, None]
        p = pos + w * (mv.target - pos)
        g = grip + w[:, 0] * (mv.grip - grip)
        yw = yaw + w[:, 0] * (mv.yaw - yaw)
        P.append(p)
        G.append(g)
        Y.append(yw)
        L.append(np.full(n, mv.label))
        T.append(t + np.arange(1, n + 1) * dt)
        tube = p - np.array([0, 0, 0.004]) if mv.tube == "held" else \
            np.repeat(mv.tube_at[None], n, 0)
        TUBE.append(tube)
        t += n * dt
        pos, grip, yaw = mv.target.copy(), mv.grip, mv.yaw
    P = np.concatenate(P)
    G = np.concatenate(G)
    Y = np.concatenate(Y)
    L = np.concatenate(L).astype(np.int64)
    T = np.concatenate(T) - dt
    TUBE = np.concatenate(TUBE)
    F = len(P)
    P = P + noise * rng.normal(0, 0.0005, P.shape)
    G = np.clip(G + noise * rng.normal(0, 0.02, F), 0, None)
    Y = Y + noise * rng.normal(0, 0.02, F)
    vel = np.gradient(P, dt, axis=0) + noise * rng.normal(0, 0.003, P.shape)
    angvel = np.zeros((F, 3))
    angvel[:, 2] = np.gradient(Y, dt)
    angvel += noise * rng.normal(0, 0.02, angvel.shape)
    K = np.hstack([P, vel, angvel, _quat_z(Y), G[:, None]])
    frames = render_frames(P, G, TUBE, rng, image_size, noise) if render else None
    return Demonstration(name=name, frames=frames, kinematics=K, labels=L, t=T)


def render_frames(tip: np.ndarray, grip: np.ndarray, tube: np.ndarray, rng: np.random.Generator,
                  size: int, noise: float = 1.0) -> np.ndarray:
    """Top-down (F, size, size, 3) uint8 frames of the board, tube and tool."""
    F = len(tip)
    yy, xx = np.mgrid[0:size, 0:size].astype(np.float32)
    to_px = lambda x, y: ((x + 0.1) / 0.2 * size, (y + 0.1) / 0.2 * size)  # noqa: E731
    base = np.empty((size, size, 3), np.float32)
    base[:] = np.array([88, 112, 92], np.float32) * rng.uniform(0.85, 1.15)
    base[(yy < size * 0.04) | (yy > size * 0.96)] *= 0.6
    for px, py in LEFT_PEGS + RIGHT_PEGS:
        cx, cy = to_px(px, py)
        base[(xx - cx) ** 2 + (yy - cy) ** 2 < (0.035 * size) ** 2] = (200, 200, 205)
    out = np.empty((F, size, size, 3), np.uint8)
    r_tube = 0.055 * size
    for f in range(F):
        img = base.copy()
        cx, cy = to_px(*tube[f, :2])
        r = r_tube * (1 + 6 * tube[f, 2])
        d2 = (xx - cx) ** 2 + (yy - cy) ** 2
        img[(d2 < r ** 2) & (d2 > (0.45 * r) ** 2)] = (200, 40, 40)
        tx, ty = to_px(*tip[f, :2])
        rt = 0.04 * size * (1 + 10 * tip[f, 2])
        shaft = (np.abs(xx - tx) < 0.02 * size) & (yy < ty)
        img[shaft] = (60, 60, 66)
        img[(xx - tx) ** 2 + (yy - ty) ** 2 < rt ** 2] = (40, 40, 46)
        half = 0.5 * rt + grip[f] * 0.08 * size
        for sgn in (-1, 1):
            jx = tx + sgn * half
            img[(np.abs(xx - jx) < 0.02 * size + 0.5) & (np.abs(yy - ty) < 0.9 * rt)] = \
                (230, 210, 40)
        img += noise * rng.normal(0, 5.0, img.shape).astype(np.float32)
        out[f] = np.clip(img, 0, 255).astype(np.uint8)
    return out


def make_demonstrations(n: int, seed: int = 0, *, image_size: int = 64, frame_hz: float = 10.0,
                        duration_scale: float = 1.0, skill_spread: float = 0.35,
                        p_drop: float = 0.0, noise: float = 1.0, render: bool = True,
                        prefix: str = "demo") -> list[Demonstration]:
    """``n`` demonstrations with their own operators (skill in 1 +- skill_spread) and seeds."""
    root = np.random.default_rng(seed)
    demos = []
    for i in range(n):
        rng = np.random.default_rng(root.integers(2 ** 63))
        skill = float(rng.uniform(1 - skill_spread, 1 + skill_spread))
        demos.append(make_demonstration(f"{prefix}_{i:02d}", rng, image_size=image_size,
                                        frame_hz=frame_hz, duration_scale=duration_scale,
                                        skill=skill, p_drop=p_drop, noise=noise, render=render))
    return demos
