"""Seeded synthetic episode records for tests and demos (no environment involved).

The AUVs here are kinematic point vehicles (bounded speed and yaw rate, a first-order depth
approach): they exist so that every renderer has something realistic-looking to draw before the
real environments write records. Every record made here says ``metadata["synthetic"] = True``
and must never be reported as a result.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np
from numpy.typing import NDArray

from auvlab.errors import ConfigError
from auvlab.viz.record import EpisodeRecord, bilinear

__all__ = ["TASKS", "synthetic_record", "procedural_seabed"]

_F64 = NDArray[np.float64]

YAW_RATE_MAX = 0.26
"""REMUS 100 yaw-rate limit [rad/s] (paper: 15 deg/s)."""
SPEED_MAX = 2.0
"""Synthetic AUV cruise speed cap [m/s] (below the paper's 2.3 m/s)."""
DEPTH_RATE_MAX = 0.5
"""Synthetic vertical speed cap [m/s]."""
SERVICE_RADIUS = 18.0
"""3D distance [m] at which a node counts as served (FACTS: data collection task)."""
ALTITUDE = 10.0
"""Height [m] above the seabed the synthetic data-collection AUVs fly at."""
RPM_MAX = 1525.0
"""REMUS 100 propeller limit [rpm] (paper)."""
SPEED_TOP = 2.3
"""REMUS 100 still-water top speed [m/s] at RPM_MAX (paper)."""


def procedural_seabed(
    rng: np.random.Generator, x: _F64, y: _F64, depth_min: float, depth_max: float
) -> _F64:
    """A smooth random seabed: a few Gaussian hills and a tilt, scaled to a depth range.

    Args:
        rng: source of randomness.
        x: (nx,) north coordinates [m].
        y: (ny,) east coordinates [m].
        depth_min: shallowest depth [m] (positive down).
        depth_max: deepest depth [m].

    Returns:
        (ny, nx) depth, positive down [m], spanning exactly [depth_min, depth_max].
    """
    X, Y = np.meshgrid(x, y)
    span = max(x[-1] - x[0], y[-1] - y[0])
    h = 0.3 * ((X - x[0]) / span) + 0.2 * ((Y - y[0]) / span)
    for _ in range(7):
        cx, cy = rng.uniform(x[0], x[-1]), rng.uniform(y[0], y[-1])
        width = rng.uniform(0.12, 0.3) * span
        h = h + rng.uniform(-1.0, 1.0) * np.exp(-((X - cx) ** 2 + (Y - cy) ** 2) / (2 * width**2))
    h = (h - h.min()) / (h.max() - h.min())
    return depth_min + (depth_max - depth_min) * h


def _steer(psi: float, desired: float, dt: float) -> float:
    """New heading [rad] turning towards ``desired`` at most YAW_RATE_MAX."""
    err = (desired - psi + np.pi) % (2 * np.pi) - np.pi
    return psi + float(np.clip(err, -YAW_RATE_MAX * dt, YAW_RATE_MAX * dt))


def _move(p: _F64, psi: float, speed: float, z_goal: float, dt: float) -> tuple[_F64, float]:
    """Advance one kinematic step; return the new NED position and the pitch [rad]."""
    dz = float(np.clip(z_goal - p[2], -DEPTH_RATE_MAX * dt, DEPTH_RATE_MAX * dt))
    step = np.array([speed * dt * np.cos(psi), speed * dt * np.sin(psi), dz])
    theta = -np.arctan2(dz, max(speed * dt, 1e-6))  # nose down (theta < 0) when diving (dz > 0)
    return p + step, float(theta)


def _commands(dpsi: float, theta: float, speed: float, dt: float) -> tuple[float, float, float]:
    """Illustrative command channels: (yaw rate [rad/s], pitch [rad], propeller [rpm])."""
    rate = float(np.clip(dpsi / dt, -YAW_RATE_MAX, YAW_RATE_MAX))
    return rate, theta, RPM_MAX * speed / SPEED_TOP


def _avoid(p: _F64, goal_dir: _F64, obstacles: _F64 | None, margin: float = 25.0) -> _F64:
    """Goal direction (2,) bent away from cylinders closer than ``margin`` [m] to their wall."""
    v = goal_dir / max(float(np.linalg.norm(goal_dir)), 1e-9)
    if obstacles is None:
        return v
    for ox, oy, r in obstacles:
        d = p[:2] - np.array([ox, oy])
        dist = float(np.linalg.norm(d))
        gap = dist - r
        if gap < margin:
            v = v + 2.0 * (1 - max(gap, 0.0) / margin) * d / max(dist, 1e-9)
    return v


def _data_collection(rng: np.random.Generator, n_steps: int, dt: float) -> dict[str, Any]:
    x = np.linspace(0.0, 200.0, 41)
    y = np.linspace(0.0, 200.0, 41)
    depth = procedural_seabed(rng, x, y, 39.3, 58.2)
    xy = rng.uniform(10.0, 190.0, size=(60, 2))
    nodes = np.column_stack([xy, bilinear(x, y, depth, xy[:, 0], xy[:, 1])])
    start = np.array([[20.0, 20.0], [20.0, 60.0]]) + rng.uniform(-5, 5, size=(2, 2))
    p = np.column_stack([start, bilinear(x, y, depth, start[:, 0], start[:, 1]) - ALTITUDE])
    psi = rng.uniform(0, np.pi / 2, size=2)
    theta = np.zeros(2)
    pos, euler, cmd = (np.zeros((n_steps, 2, 3)) for _ in range(3))
    goal = [-1, -1]
    hover = [0, 0]
    visited: set[int] = set()
    services: list[tuple[float, int, int]] = []
    for k in range(n_steps):
        for a in range(2):
            if goal[a] < 0:
                free = [m for m in range(60) if m not in visited and m not in goal]
                dist = np.linalg.norm(nodes[free, :2] - p[a, :2], axis=1)
                goal[a] = free[int(np.argmin(dist - 10.0 * rng.random(len(free))))]
            psi_old = psi[a]
            if hover[a] > 0:
                hover[a] -= 1
                speed = 0.0
            else:
                d = nodes[goal[a], :2] - p[a, :2]
                psi[a] = _steer(psi[a], float(np.arctan2(d[1], d[0])), dt)
                speed = SPEED_MAX * 0.75
            z_goal = float(bilinear(x, y, depth, p[a, 0], p[a, 1])) - ALTITUDE
            p[a], theta[a] = _move(p[a], psi[a], speed, z_goal, dt)
            if np.linalg.norm(nodes[goal[a]] - p[a]) < SERVICE_RADIUS:
                services.append((k * dt, goal[a], a))
                visited.add(goal[a])
                goal[a], hover[a] = -1, int(rng.integers(3, 9))
            pos[k, a] = p[a]
            euler[k, a] = (0.0, theta[a], (psi[a] + np.pi) % (2 * np.pi) - np.pi)
            cmd[k, a] = _commands(psi[a] - psi_old, theta[a], speed, dt)
    svc = np.array(services, dtype=np.float64).reshape(-1, 3)
    return {
        "seabed_x": x,
        "seabed_y": y,
        "seabed_depth": depth,
        "pos": pos,
        "euler": euler,
        "commands": cmd,
        "nodes": nodes,
        "service_t": svc[:, 0],
        "service_node": svc[:, 1].astype(np.int64),
        "service_auv": svc[:, 2].astype(np.int64),
    }


def _target_tracking(rng: np.random.Generator, n_steps: int, dt: float) -> dict[str, Any]:
    x = np.linspace(0.0, 350.0, 36)
    y = np.linspace(0.0, 300.0, 31)
    depth = procedural_seabed(rng, x, y, 40.0, 55.0)
    obstacles = np.array([[150.0, 90.0, 10.0], [200.0, 200.0, 12.0], [270.0, 120.0, 9.0]])
    obstacles[:, :2] += rng.uniform(-15, 15, size=(3, 2))
    tgt = np.array([60.0, 60.0, 20.0])
    tgt_psi, tgt_goal_psi, next_turn = 0.6, 0.6, 30
    p = np.array([[30.0, 40.0, 15.0], [40.0, 20.0, 15.0]])
    psi = np.array([0.6, 0.6])
    theta = np.zeros(2)
    usv = np.array([40.0, 30.0])
    pos, euler, cmd = (np.zeros((n_steps, 2, 3)) for _ in range(3))
    target, usv_path = np.zeros((n_steps, 3)), np.zeros((n_steps, 2))
    centre = np.array([175.0, 150.0])
    for k in range(n_steps):
        if k == next_turn:  # the unpredictable turns of Fig. 6b
            tgt_goal_psi = tgt_psi + rng.choice([-1, 1]) * rng.uniform(0.5, 1.5)
            next_turn = k + int(rng.integers(40, 90))
        to_centre = centre - tgt[:2]
        if np.any(np.abs(to_centre) > centre - 40.0):  # near a border: head back in
            tgt_goal_psi = float(np.arctan2(to_centre[1], to_centre[0]))
        v = _avoid(tgt, np.array([np.cos(tgt_goal_psi), np.sin(tgt_goal_psi)]), obstacles)
        tgt_psi = tgt_psi + float(
            np.clip((np.arctan2(v[1], v[0]) - tgt_psi + np.pi) % (2 * np.pi) - np.pi, -0.05, 0.05)
        )
        tgt, _ = _move(tgt, tgt_psi, 1.0, 20.0 + 2.0 * np.sin(k * dt / 40.0), dt)
        normal = np.array([-np.sin(tgt_psi), np.cos(tgt_psi)])
        for a in range(2):
            ahead = 10.0 * np.array([np.cos(tgt_psi), np.sin(tgt_psi)])  # lead the target
            goal = tgt[:2] + ahead + (1 if a == 0 else -1) * 15.0 * normal
            d = goal - p[a, :2]
            v = _avoid(p[a], d, obstacles)
            psi_old = psi[a]
            psi[a] = _steer(psi[a], float(np.arctan2(v[1], v[0])), dt)
            speed = float(np.clip(0.05 * np.linalg.norm(d) + 0.8, 0.5, SPEED_MAX))
            p[a], theta[a] = _move(p[a], psi[a], speed, tgt[2] + 3.0 * (2 * a - 1), dt)
            pos[k, a] = p[a]
            euler[k, a] = (0.0, theta[a], (psi[a] + np.pi) % (2 * np.pi) - np.pi)
            cmd[k, a] = _commands(psi[a] - psi_old, theta[a], speed, dt)
        to_fleet = pos[k, :, :2].mean(axis=0) - usv
        usv = usv + to_fleet * min(1.0, 2.5 * dt / max(float(np.linalg.norm(to_fleet)), 1e-9))
        target[k], usv_path[k] = tgt, usv
    t_end = (n_steps - 1) * dt
    wave_t = np.linspace(0.0, t_end, min(n_steps, 24))
    wave_x, wave_y = np.linspace(0.0, 350.0, 15), np.linspace(0.0, 300.0, 13)
    wave_eta = _wave_samples(rng, wave_t, wave_x, wave_y)
    return {
        "seabed_x": x,
        "seabed_y": y,
        "seabed_depth": depth,
        "pos": pos,
        "euler": euler,
        "commands": cmd,
        "obstacles": obstacles,
        "target": target,
        "usv": usv_path,
        "wave_t": wave_t,
        "wave_x": wave_x,
        "wave_y": wave_y,
        "wave_eta": wave_eta,
    }


def _wave_samples(rng: np.random.Generator, t: _F64, x: _F64, y: _F64) -> _F64:
    """(Tw, gy, gx) elevation [m] of three long-crested deep-water components (illustrative)."""
    X, Y = np.meshgrid(x, y)
    eta = np.zeros((t.size, y.size, x.size))
    for amp, period in ((1.2, 12.0), (0.7, 9.0), (0.4, 7.0)):
        omega = 2 * np.pi / period
        k = omega**2 / 9.81  # deep-water dispersion, Airy
        beta = rng.uniform(-np.pi / 2, np.pi / 2)
        phase = rng.uniform(0, 2 * np.pi)
        arg = k * (X * np.cos(beta) + Y * np.sin(beta))
        eta += amp * np.cos(arg[None] - omega * t[:, None, None] + phase)
    return eta


_Builder = Callable[[np.random.Generator, int, float], dict[str, Any]]
TASKS: dict[str, _Builder] = {
    "data_collection": _data_collection,
    "target_tracking": _target_tracking,
}
"""Synthetic episode builders by task name."""


def synthetic_record(
    task: str = "data_collection", seed: int = 0, n_steps: int = 300, dt: float = 1.0
) -> EpisodeRecord:
    """A small seeded synthetic episode of two kinematic AUVs (for tests and demos only).

    Args:
        task: ``"data_collection"`` (200 x 200 m, 60 seabed nodes, service events) or
            ``"target_tracking"`` (350 x 300 m, target, USV, three cylinders, wave samples).
        seed: seed of the ``np.random.Generator`` that draws the seabed, nodes and paths.
        n_steps: number of samples T.
        dt: sample interval [s].

    Returns:
        An :class:`EpisodeRecord` with ``metadata["synthetic"] = True``.

    Raises:
        ConfigError: unknown task, or ``n_steps``/``dt`` not positive.
    """
    if task not in TASKS:
        raise ConfigError("task", f"unknown synthetic task {task!r}; choose from {sorted(TASKS)}")
    if n_steps < 2:
        raise ConfigError("n_steps", "must be at least 2")
    if not dt > 0:
        raise ConfigError("dt", "must be positive")
    rng = np.random.default_rng(seed)
    parts = TASKS[task](rng, n_steps, dt)
    return EpisodeRecord(
        task=task,
        t=np.arange(n_steps) * dt,
        command_names=("yaw_rate_ref [rad/s]", "theta [rad]", "n [rpm]"),
        metadata={
            "synthetic": True,
            "generator": "auvlab.viz.synthetic.synthetic_record",
            "seed": seed,
            "controller": "synthetic-kinematic",
            "sea": "none",
            "config": {"task": task, "n_steps": n_steps, "dt": dt},
        },
        **parts,
    )
