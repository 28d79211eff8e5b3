"""3D data collection task logic: service radius, hovering, targets, rewards, metrics, configs."""

from __future__ import annotations

import math

import numpy as np
import pytest

from auvlab.config import validate
from auvlab.errors import ConfigError
from auvlab.tasks import data_collection as dc

SEABED = 45.0


def flat(xy: np.ndarray) -> np.ndarray:
    return np.full(np.shape(xy)[:-1], SEABED)


def hand_state(
    cfg: dc.DataCollectionConfig, buffers: float = 2500.0
) -> dc.DataCollectionState:
    """One env, nodes on a line 30 m apart at (10 + 30 k, 100, 45)."""
    n = cfg.n_nodes
    pos = np.stack([10.0 + 30.0 * np.arange(n), np.full(n, 100.0), np.full(n, SEABED)], -1)
    nodes = dc.NodeField(pos[None], np.full((1, n), 4.0), np.full((1, n), buffers))
    return dc.DataCollectionState(
        nodes=nodes,
        targets=np.array([[0, 3]]),
        hover_s=np.zeros((1, cfg.n_auvs)),
        time_s=np.zeros(1),
    )


CFG = dc.DataCollectionConfig(n_nodes=6)


@pytest.mark.parametrize(("gap", "served"), [(17.9, True), (18.1, False)])
def test_service_radius(gap: float, served: bool) -> None:
    state = hand_state(CFG)
    node0 = state.nodes.positions[0, 0]
    # AUV 0 straight above node 0 (3-D distance = gap); AUV 1 far from everything
    p = np.array([[node0 - [0.0, 0.0, gap], [100.0, 190.0, 20.0]]])
    rng = np.random.default_rng(0)
    new, ev = dc.step(CFG, state, rng, p)
    assert bool(ev.served[0, 0]) is served
    assert not ev.served[0, 1]
    if served:
        assert new.nodes.buffers[0, 0] == 0.0
        assert ev.served_node[0, 0] == 0
        # buffer before the service: 2500 + this step's Poisson(4) arrivals (same draws)
        arrivals = np.random.default_rng(0).poisson(np.full((1, 6), 4.0))
        fill = (2500.0 + arrivals[0, 0]) / 5000.0
        rate = float(ev.link_rate_bps[0, 0])
        assert rate == pytest.approx(29090.76, rel=1e-6)  # R(17.9 m)
        assert ev.hover_assigned_s[0, 0] == math.ceil(2e6 * fill / rate)  # ≈ 35 s
        assert new.hover_s[0, 0] == ev.hover_assigned_s[0, 0]
        assert new.hovering[0, 0] and not new.hovering[0, 1]
    else:
        assert new.nodes.buffers[0, 0] > 2500.0


def test_hover_duration_is_ceil_of_q_fill_over_rate() -> None:
    d, rate = dc.hover_duration(CFG, np.array([0.5, 1.0, 0.0]), np.array([10.0, 10.0, 10.0]))
    np.testing.assert_allclose(rate, 30361.545, rtol=1e-6)
    np.testing.assert_array_equal(d, [math.ceil(1e6 / 30361.545), math.ceil(2e6 / 30361.545), 0])


def test_hover_counts_down_then_retargets_to_a_free_node() -> None:
    state = hand_state(CFG)
    node0 = state.nodes.positions[0, 0]
    p = np.array([[node0 - [0, 0, 5.0], [100.0, 190.0, 20.0]]])
    rng = np.random.default_rng(1)
    state, ev = dc.step(CFG, state, rng, p)
    hover = int(ev.hover_assigned_s[0, 0])
    assert hover > 1
    for k in range(hover):
        state, ev = dc.step(CFG, state, rng, p)
        assert not ev.served[0, 0]  # no second service while hovering
        if k < hover - 1:
            assert state.hovering[0, 0] and state.targets[0, 0] == 0
    assert not state.hovering[0, 0] and ev.retargeted[0, 0]
    assert state.targets[0, 0] not in (0, 3)  # neither its old node nor AUV 1's
    assert state.targets[0, 1] == 3


def test_targets_are_never_shared() -> None:
    cfg = dc.DataCollectionConfig(n_auvs=4, n_nodes=5)
    rng = np.random.default_rng(2)
    state, p = dc.reset(cfg, rng, 16, flat)
    for _ in range(30):
        assert all(len(set(row)) == cfg.n_auvs for row in state.targets.tolist())
        p = p + rng.normal(0.0, 20.0, p.shape)
        tgt = np.take_along_axis(state.nodes.positions, state.targets[..., None], axis=1)
        p = np.where(rng.random(p.shape[:2])[..., None] < 0.3, tgt - [0, 0, 5], p)
        state, _ = dc.step(cfg, state, rng, p)


def test_initial_targets_are_the_most_urgent() -> None:
    state = hand_state(CFG)
    rates = np.array([[4.0, 12.0, 6.0, 9.0, 4.0, 4.0]])
    nodes = dc.NodeField(state.nodes.positions, rates, np.full((1, 6), 1000.0))
    np.testing.assert_array_equal(dc.initial_targets(CFG, nodes), [[1, 3]])


def test_arrivals_and_overflow_counting() -> None:
    state = hand_state(CFG, buffers=4999.0)
    rng = np.random.default_rng(3)
    nodes, over = dc.add_arrivals(CFG, state.nodes, rng)
    assert np.all(nodes.buffers == 5000.0)
    assert over[0] == 6  # Poisson(4) ≥ 2 for all six with this seed, all lose data
    empty = dc.NodeField(state.nodes.positions, state.nodes.rates, np.zeros((1, 6)))
    _, over = dc.add_arrivals(CFG, empty, rng)
    assert over[0] == 0


def test_reset_is_deterministic_and_respects_constants() -> None:
    cfg = dc.DataCollectionConfig()
    a, pa = dc.reset(cfg, np.random.default_rng(7), 8, flat)
    b, pb = dc.reset(cfg, np.random.default_rng(7), 8, flat)
    c, _ = dc.reset(cfg, np.random.default_rng(8), 8, flat)
    np.testing.assert_array_equal(pa, pb)
    np.testing.assert_array_equal(a.nodes.positions, b.nodes.positions)
    np.testing.assert_array_equal(a.nodes.rates, b.nodes.rates)
    assert not np.array_equal(a.nodes.positions, c.nodes.positions)
    xy = a.nodes.positions[..., :2]
    assert xy.min() >= 10.0 and xy.max() <= 190.0
    assert set(np.unique(a.nodes.rates)) <= {4.0, 6.0, 9.0, 12.0}
    np.testing.assert_array_equal(a.nodes.positions[..., 2], SEABED)
    np.testing.assert_allclose(pa[..., 2], SEABED - 10.0)
    gap = np.linalg.norm(pa[:, 0, :2] - pa[:, 1, :2], axis=-1)
    assert gap.min() >= 20.0
    # stepping is deterministic too
    ra, rb = np.random.default_rng(9), np.random.default_rng(9)
    sa, ea = dc.step(cfg, a, ra, pa)
    sb, eb = dc.step(cfg, b, rb, pb)
    np.testing.assert_array_equal(sa.nodes.buffers, sb.nodes.buffers)


def test_collision_term_only_inside_safe_distance() -> None:
    state = hand_state(CFG)
    _, ev = dc.step(CFG, state, np.random.default_rng(0), np.zeros((1, 2, 3)) + 100.0)
    seabed = np.full((1, 2), SEABED)
    power = np.full((1, 2), 100.0)
    for gap, want in [(12.0, 0.0), (10.0, 0.0), (7.0, -3.0)]:
        p = np.array([[[100.0, 100.0, 25.0], [100.0 + gap, 100.0, 25.0]]])
        terms = dc.reward_terms(CFG, state, ev, p, seabed, power, p)
        np.testing.assert_allclose(terms["collision"], [[want, want]])  # both AUVs charged


def test_reward_terms_and_weighted_sum() -> None:
    state = hand_state(CFG)
    node0, node3 = state.nodes.positions[0, 0], state.nodes.positions[0, 3]
    # AUV 0 serves node 0 from 5 m above; AUV 1 at x = 5 (10 m inside the 15 m margin),
    # 3 m above the seabed (7 m inside the 10 m seabed band), 30 m from AUV 0 (no collision)
    p = np.array([[node0 - [0, 0, 5.0], [5.0, 130.0, SEABED - 3.0]]])
    # during the step AUV 0 came 12 m closer to node 0, AUV 1 drifted 2 m away from node 3
    p0 = p.copy()
    p0[0, 0, 0] -= 12.0
    away = (p[0, 1] - node3) / np.linalg.norm(p[0, 1] - node3)
    p0[0, 1] -= 2.0 * away
    new, ev = dc.step(CFG, state, np.random.default_rng(0), p)
    terms = dc.reward_terms(CFG, new, ev, p, np.full((1, 2), SEABED), np.array([[105.0, 111.0]]),
                            p0)
    d0_prev = np.hypot(12.0, 5.0)
    np.testing.assert_allclose(terms["waypoint"], [[(d0_prev - 5.0) / 285.6, -2.0 / 285.6]])
    np.testing.assert_array_equal(terms["service"], [[1.0, 0.0]])
    np.testing.assert_array_equal(terms["energy"], [[-105.0, -111.0]])
    np.testing.assert_allclose(terms["border"], [[-5.0, -10.0]])  # node 0 is at x = 10
    np.testing.assert_allclose(terms["depth_band"], [[-5.0, -7.0]])
    np.testing.assert_array_equal(terms["collision"], [[0.0, 0.0]])
    np.testing.assert_array_equal(terms["crash"], [[0.0, 0.0]])  # no termination
    r = dc.reward(CFG, terms)
    w = CFG.weights
    hand0 = (4000 * (d0_prev - 5.0) / 285.6 + 4000 - 0.1 * 105 - 6 * 5 - 12 * 5) / 100
    hand1 = (-4000 * 2.0 / 285.6 - 0.1 * 111 - 6 * 10 - 12 * 7) / 100
    np.testing.assert_allclose(r, [[hand0, hand1]])
    assert w.scale == 0.01


def test_metrics_ssn_dt_collisions() -> None:
    state = hand_state(CFG)
    node0 = state.nodes.positions[0, 0]
    p_end = np.array([[node0 - [0, 0, 5.0], [100.0, 190.0, 20.0]]])
    _, ev = dc.step(CFG, state, np.random.default_rng(0), p_end)
    k = CFG.n_substeps
    pos = np.repeat(p_end[:, :, None, :], k + 1, axis=2)
    alt = np.full((1, 2, k), 25.0)
    alt[0, 0, :7] = 5.0  # 7 sub-steps below 10 m
    m = dc.update_metrics(
        CFG, dc.init_metrics(1, 2), ev, power_w=np.full((1, 2, k), 105.0), altitude_m=alt,
        positions=pos,
    )
    out = dc.summary(m)
    assert out["ssn"][0] == 1.0
    assert out["dt_s"][0] == pytest.approx(7 * 0.05)
    assert out["ec_w"][0] == pytest.approx(105.0)
    assert out["collisions"][0] == 0.0
    pos2 = pos.copy()
    pos2[0, 1, 5] = pos2[0, 0, 5] + [3.0, 0, 0]  # 3 m apart at one sub-step
    m = dc.update_metrics(
        CFG, m, ev, power_w=np.full((1, 2, k), 105.0), altitude_m=alt, positions=pos2
    )
    assert dc.summary(m)["collisions"][0] == 2.0  # both AUVs of the pair


@pytest.mark.parametrize(
    ("data", "field"),
    [
        ({"n_auvs": 0}, "n_auvs"),
        ({"n_auvs": 3, "n_nodes": 3}, "n_nodes"),
        ({"weights": {"energy": -0.1}}, "weights.energy"),
        ({"weights": {"collision": -1}}, "weights.collision"),
        ({"weights": {"scale": 0}}, "weights.scale"),
        ({"arrival_rates": [4, -1]}, "arrival_rates"),
        ({"control_step_s": 0.3}, "control_step_s"),
        ({"node_margin_m": 100}, "node_margin_m"),
        ({"link": {"bandwidth_hz": -1}}, "link.bandwidth_hz"),
        ({"bogus": 1}, "bogus"),
    ],
)
def test_invalid_configs_name_the_field(data: dict, field: str) -> None:
    with pytest.raises(ConfigError) as exc:
        validate(dc.DataCollectionConfig, data)
    assert exc.value.field == field


def test_defaults_match_facts() -> None:
    cfg = dc.DataCollectionConfig()
    assert (cfg.n_auvs, cfg.n_nodes, cfg.n_substeps, cfg.n_steps) == (2, 60, 20, 1000)
    assert cfg.service_radius_m == 18.0 and cfg.buffer_capacity == 5000.0
    w = cfg.weights
    assert (w.waypoint, w.service, w.energy, w.border, w.depth_band, w.collision) == (
        4000.0, 4000.0, 0.1, 6.0, 12.0, 500.0,
    )
    assert w.crash == 10000.0 and w.scale == 0.01  # −100 per termination caused


def test_waypoint_is_the_potential_difference_to_the_held_target() -> None:
    """R_waypoint = (d_prev − d_now) / 285.6 to the target held during the step: over an
    approach the terms sum to the distance closed, and the retarget after a service makes no
    jump (the demo's −d would jump to the new target's distance)."""
    state = hand_state(CFG, buffers=0.0)  # near-empty buffers: a 1 s hover
    node0 = state.nodes.positions[0, 0]
    far = np.array([100.0, 190.0, 20.0])
    stop = node0 + [-10.0, 0.0, -8.0]
    path = [node0 + [-60.0, 0.0, -8.0], node0 + [-35.0, 0.0, -8.0], stop, stop, stop]
    seabed = np.full((1, 2), SEABED)
    total, log = 0.0, []
    rng = np.random.default_rng(0)
    for a, b in zip(path[:-1], path[1:], strict=True):
        p0, p1 = np.array([[a, far]]), np.array([[b, far]])
        held = state.targets.copy()
        new, ev = dc.step(CFG, state, rng, p1)
        np.testing.assert_array_equal(ev.held_targets, held)
        terms = dc.reward_terms(CFG, new, ev, p1, seabed, np.zeros((1, 2)), p0)
        g = state.nodes.positions[0, held[0]]
        want = (np.linalg.norm(p0[0] - g, axis=-1) - np.linalg.norm(p1[0] - g, axis=-1)) / 285.6
        np.testing.assert_allclose(terms["waypoint"][0], want)
        assert terms["waypoint"][0, 1] == 0.0  # AUV 1 did not move
        total += float(terms["waypoint"][0, 0])
        log.append((bool(ev.served[0, 0]), bool(ev.retargeted[0, 0]),
                    float(terms["waypoint"][0, 0])))
        state = new
    # served on arrival (step 2), hovered 1 s, retargeted at the end of step 3: no jump there
    assert [x[:2] for x in log] == [(False, False), (True, False), (False, True), (False, False)]
    assert log[2][2] == 0.0 and log[3][2] == 0.0 and state.targets[0, 0] != 0
    assert total == pytest.approx((np.linalg.norm(path[0] - node0) - np.hypot(10, 8)) / 285.6)


def test_crash_term_marks_the_culprits() -> None:
    state = hand_state(CFG)
    p = np.array([[[100.0, 100.0, 25.0], [150.0, 100.0, 25.0]]])
    new, ev = dc.step(CFG, state, np.random.default_rng(0), p)
    args = (CFG, new, ev, p, np.full((1, 2), SEABED), np.zeros((1, 2)), p)
    np.testing.assert_array_equal(dc.reward_terms(*args)["crash"], [[0.0, 0.0]])
    terms = dc.reward_terms(*args, crashed=np.array([[False, True]]))
    np.testing.assert_array_equal(terms["crash"], [[0.0, -1.0]])
    r = dc.reward(CFG, terms) - dc.reward(CFG, dc.reward_terms(*args))
    np.testing.assert_allclose(r, [[0.0, -100.0]])


def test_task_features() -> None:
    state = hand_state(CFG)
    node0 = state.nodes.positions[0, 0]
    p = np.array([[node0 - [0, 0, 5.0], [100.0, 190.0, 20.0]]])
    new, ev = dc.step(CFG, state, np.random.default_rng(0), p)
    f = dc.task_features(CFG, new, ev)
    assert f.shape == (1, 2, 3) and f.min() >= -1 and f.max() <= 1
    assert f[0, 0, 1] == 1.0 and f[0, 1, 1] == -1.0  # AUV 0 hovers
    assert f[0, 0, 0] == pytest.approx(2 * new.nodes.buffers[0, 0] / 5000 - 1)


def test_border_term_is_bounded_outside_the_area() -> None:
    state = hand_state(CFG)
    new, ev = dc.step(CFG, state, np.random.default_rng(0), np.full((1, 2, 3), 100.0))
    # inside the margin: linear; at the border: -margin; outside (any distance): -margin - 1
    xs = [20.0, 5.0, 0.0, -1.0, -50.0, -5000.0]
    got = []
    for x in xs:
        p = np.array([[[x, 100.0, 30.0], [100.0, 100.0, 30.0]]])
        t = dc.reward_terms(CFG, new, ev, p, np.full((1, 2), SEABED), np.zeros((1, 2)), p)
        got.append(t["border"][0, 0])
    np.testing.assert_allclose(got, [0.0, -10.0, -15.0, -16.0, -16.0, -16.0])
    corner = np.array([[[-900.0, 900.0, 30.0], [100.0, 100.0, 30.0]]])
    t = dc.reward_terms(CFG, new, ev, corner, np.full((1, 2), SEABED), np.zeros((1, 2)), corner)
    assert t["border"][0, 0] == -(2 * CFG.border_margin_m + 1)


def test_select_targets_per_environment_as_alone() -> None:
    """select_targets scores only the environments that retarget; each environment's choice must
    be the one it makes alone, and the others keep their targets."""
    cfg = dc.DataCollectionConfig(n_auvs=3, n_nodes=7)
    rng = np.random.default_rng(4)
    state, p = dc.reset(cfg, rng, 12, flat)
    mask = rng.random((12, 3)) < 0.3
    mask[5] = True
    mask[7] = False
    got = dc.select_targets(cfg, state.nodes, p, state.targets, mask)
    for e in range(12):
        one = dc.NodeField(state.nodes.positions[e:e + 1], state.nodes.rates[e:e + 1],
                           state.nodes.buffers[e:e + 1])
        alone = dc.select_targets(cfg, one, p[e:e + 1], state.targets[e:e + 1], mask[e:e + 1])
        np.testing.assert_array_equal(got[e], alone[0])
        np.testing.assert_array_equal(got[e][~mask[e]], state.targets[e][~mask[e]])
    assert (got[mask] != state.targets[mask]).any()
