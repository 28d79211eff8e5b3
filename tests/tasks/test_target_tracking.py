"""3D target tracking task logic: target motion, connectivity, rewards, metrics, configs."""

from __future__ import annotations

import numpy as np
import pytest

from auvlab.config import validate
from auvlab.errors import ConfigError
from auvlab.tasks import target_tracking as tt
from auvlab.tasks.rewards import algebraic_connectivity

CFG = tt.TargetTrackingConfig()


def run_target(seed: int, n_envs: int = 32, steps: int = 1000) -> np.ndarray:
    rng = np.random.default_rng(seed)
    state, _ = tt.reset(CFG, rng, n_envs)
    out = [state.position]
    for _ in range(steps):
        state = tt.step_target(CFG, state, rng, CFG.rl_step_s)
        out.append(state.position)
    return np.stack(out, axis=1)  # (n_envs, steps + 1, 3)


def test_target_stays_in_region_clear_of_obstacles_and_near_20_m() -> None:
    traj = run_target(0)
    xy = traj[..., :2]
    assert xy[..., 0].min() >= 0.0 and xy[..., 0].max() <= 350.0
    assert xy[..., 1].min() >= 0.0 and xy[..., 1].max() <= 300.0
    # the steering (not only the final clip) keeps it well inside: within 30 m of the border rarely
    b = np.minimum(xy, np.array([350.0, 300.0]) - xy).min(axis=-1)
    assert b.min() > 5.0
    s = tt.obstacle_surface_distance(CFG, xy)
    assert s.min() >= CFG.target_obstacle_clearance_m - 1e-9
    assert traj[..., 2].min() >= 18.0 - 1e-9 and traj[..., 2].max() <= 22.0 + 1e-9
    step = np.linalg.norm(np.diff(xy, axis=1), axis=-1)
    assert step.max() <= 1.5 + 1e-9 and step.min() >= 0.0


def test_target_turns_and_changes_speed() -> None:
    rng = np.random.default_rng(5)
    state, _ = tt.reset(CFG, rng, 4)
    speeds, headings = [], []
    for _ in range(300):
        state = tt.step_target(CFG, state, rng, 1.0)
        speeds.append(state.speed)
        headings.append(state.heading)
    speeds_a = np.array(speeds)
    assert all(len(np.unique(speeds_a[:, e])) >= 4 for e in range(4))  # ≥ 4 manoeuvres in 300 s
    turn = np.abs(np.diff(np.unwrap(np.array(headings), axis=0), axis=0)).sum(axis=0)
    assert np.all(turn > np.pi)


def test_target_deterministic_and_seed_dependent() -> None:
    a, b, c = run_target(3, 8, 200), run_target(3, 8, 200), run_target(4, 8, 200)
    np.testing.assert_array_equal(a, b)
    assert np.abs(a - c).max() > 10.0


def test_start_positions() -> None:
    cfg = tt.TargetTrackingConfig(n_auvs=4)
    target, p = tt.reset(cfg, np.random.default_rng(1), 64)
    d = np.linalg.norm(p[..., :2] - target.position[:, None, :2], axis=-1)
    assert d.min() >= 10.0 - 1e-9 and d.max() <= 25.0 + 1e-9
    np.testing.assert_array_equal(p[..., 2], np.repeat(target.position[:, 2:3], 4, axis=1))
    gaps = np.linalg.norm(p[:, :, None, :2] - p[:, None, :, :2], axis=-1) + np.eye(4) * 1e9
    assert gaps.min() >= 10.0
    assert tt.obstacle_surface_distance(cfg, p[..., :2]).min() >= 5.0


def test_connectivity_of_hand_made_3_auv_graphs() -> None:
    # path 0-1-2 (80 m links, 160 m ends > 100 m): L = [[1,-1,0],[-1,2,-1],[0,-1,1]],
    # eigenvalues 0, 1, 3 -> λ2 = 1; complete graph λ2 = 3; one AUV cut off: λ2 = 0
    path = [[0, 0, 20], [80, 0, 20], [160, 0, 20]]
    tri = [[0, 0, 20], [50, 0, 20], [25, 40, 20]]
    cut = [[0, 0, 20], [80, 0, 20], [300, 0, 20]]
    pos = np.array([path, tri, cut], dtype=float)
    np.testing.assert_allclose(algebraic_connectivity(pos, 100.0), [1.0, 3.0, 0.0], atol=1e-12)
    cfg = tt.TargetTrackingConfig(n_auvs=3)
    np.testing.assert_allclose(tt.connectivity_term(cfg, pos), [1 / 3 - 1, 0.0, -1.0], atol=1e-12)
    assert tt.connectivity_term(CFG, pos[:, :2]).tolist() == [0.0, 0.0, 0.0]  # N = 2: off


def test_reward_terms_by_hand() -> None:
    target = np.array([[100.0, 150.0, 20.0]])
    # AUV 0: 20 m from the target, AUV 1: 45 m from it and 2 m from obstacle 0's surface
    obs = CFG.obstacles[0]
    p = np.array([[[120.0, 150.0, 20.0], [obs.north - obs.radius - 2.0, obs.east, 20.0]]])
    d1 = float(np.linalg.norm(p[0, 1] - target[0]))
    seabed = np.array([[45.0, 45.0]])
    terms = tt.reward_terms(CFG, target, p, seabed, np.array([[100.0, 50.0]]))
    np.testing.assert_allclose(terms["tracking"], [[1.0, -(d1 - 30.0) / 30.0]])
    np.testing.assert_allclose(terms["collision"], [[0.0, -3.0]])
    np.testing.assert_allclose(terms["depth_band"], [[0.0, 0.0]])
    gap = float(np.linalg.norm(p[0, 0] - p[0, 1]))
    want = -max(gap - 100.0, 0.0) / 100.0
    np.testing.assert_allclose(terms["communication"], [[want, want]])
    np.testing.assert_array_equal(terms["connectivity"], [[0.0, 0.0]])
    np.testing.assert_array_equal(terms["energy"], [[-100.0, -50.0]])
    r = tt.reward(CFG, terms)
    np.testing.assert_allclose(r[0, 0], 1.0 + want - CFG.weights.energy * 100.0)


def test_a_step_in_range_at_cruise_earns_reward() -> None:
    """The default weights must not pay for crashing: a step alive near the target at cruise
    power (~480 W per AUV under ES) earns more than the 0 of the steps a terminated episode no
    longer has. At the earlier 0.01 / W it earned 1 - 4.8 < 0."""
    target = np.array([[100.0, 150.0, 20.0]])
    p = np.array([[[120.0, 150.0, 14.5], [100.0, 165.0, 25.5]]])  # one above, one below it
    terms = tt.reward_terms(CFG, target, p, np.full((1, 2), 45.0), np.full((1, 2), 480.0))
    assert (terms["tracking"] == 1.0).all() and (terms["collision"] == 0.0).all()
    assert (tt.reward(CFG, terms) > 0.0).all()


def test_communication_term_beyond_range() -> None:
    p = np.array([[[0.0, 0.0, 20.0], [150.0, 0.0, 20.0]]])
    terms = tt.reward_terms(CFG, np.array([[75.0, 0.0, 20.0]]), p, np.full((1, 2), 45.0), 0.0)
    np.testing.assert_allclose(terms["communication"], [[-0.5, -0.5]])


def test_metrics() -> None:
    k = CFG.n_substeps
    m = tt.init_metrics(1, 2)
    target = np.array([[60.0, 250.0, 20.0]])
    end = np.array([[[70.0, 250.0, 20.0], [60.0, 200.0, 20.0]]])  # 10 m and 50 m away
    pos = np.repeat(end[:, :, None], k + 1, axis=2)
    alt = np.full((1, 2, k), 25.0)
    alt[0, 1, :4] = 8.0
    for _ in range(10):
        m = tt.update_metrics(
            CFG, m, target_pos=target, power_w=np.full((1, 2, k), 111.0), altitude_m=alt,
            positions=pos,
        )
    far = np.array([[[0.0, 0.0, 20.0], [300.0, 0.0, 20.0]]])
    m = tt.update_metrics(
        CFG, m, target_pos=target, power_w=np.full((1, 2, k), 111.0), altitude_m=alt,
        positions=np.repeat(far[:, :, None], k + 1, axis=2),
    )
    out = tt.summary(m)
    assert out["time_in_range_s"][0] == pytest.approx(5.0)  # AUV 0 in range 10 of 11 s
    assert out["time_connected_s"][0] == pytest.approx(10.0)
    d_far = [np.linalg.norm(far[0, i] - target[0]) for i in range(2)]
    want = ((10 * 10 + d_far[0]) / 11 + (10 * 50 + d_far[1]) / 11) / 2
    assert out["mean_tracking_distance_m"][0] == pytest.approx(want)
    assert out["dt_s"][0] == pytest.approx(11 * 4 * 0.05)
    assert out["ec_w"][0] == pytest.approx(111.0)
    assert out["collisions"][0] == 0.0


def test_metrics_collisions_obstacle_and_seabed() -> None:
    k = CFG.n_substeps
    obs = CFG.obstacles[1]
    end = np.array([[[obs.north, obs.east, 20.0], [10.0, 10.0, 20.0]]])
    alt = np.full((1, 2, k), 25.0)
    alt[0, 1, 3] = 0.5
    m = tt.update_metrics(
        CFG, tt.init_metrics(1, 2), target_pos=np.zeros((1, 3)),
        power_w=np.zeros((1, 2, k)), altitude_m=alt,
        positions=np.repeat(end[:, :, None], k + 1, axis=2),
    )
    np.testing.assert_array_equal(m.common.collisions, [[1, 1]])


@pytest.mark.parametrize(
    ("data", "field"),
    [
        ({"n_auvs": 0}, "n_auvs"),
        ({"weights": {"tracking": -1.0}}, "weights.tracking"),
        ({"weights": {"connectivity": -0.5}}, "weights.connectivity"),
        ({"target_speed_min_mps": 2.0, "target_speed_max_mps": 1.0}, "target_speed_max_mps"),
        ({"obstacles": [{"north": 400, "east": 10, "radius": 5}]}, "obstacles"),
        ({"obstacles": [{"north": 40, "east": 10, "radius": 0}]}, "obstacles.0.radius"),
    ],
)
def test_invalid_configs_name_the_field(data: dict, field: str) -> None:
    with pytest.raises(ConfigError) as exc:
        validate(tt.TargetTrackingConfig, data)
    assert exc.value.field == field


def test_task_features_target_velocity_in_body_frame() -> None:
    target, _ = tt.reset(CFG, np.random.default_rng(0), 1)
    target = tt.TargetState(
        target.position, np.array([0.0]), np.array([1.5]), target.turn_rate, target.depth_goal,
        target.segment_left_s,
    )
    eta = np.zeros((1, 2, 6))
    eta[0, 1, 5] = np.pi / 2  # AUV 1 heads east: a target going north moves to its port
    np.testing.assert_allclose(tt.task_features(CFG, target, eta), [[[1, 0, 0], [0, -1, 0]]],
                               atol=1e-15)
