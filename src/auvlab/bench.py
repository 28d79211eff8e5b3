"""Benchmarks behind ``auvlab bench sim [--json]``.

Each benchmark case is a function ``case(settings) -> list[record]`` registered in
:data:`SIM_CASES` with :func:`sim_case`; :func:`bench_sim` runs them in order and adds to every
record its speed ratio against the PVS-style baseline measured in the same run. To add a case
(waves on, controller cost, ...), write a function below the existing ones and decorate it::

    @sim_case("waves")
    def _waves(s: BenchSettings) -> list[dict[str, Any]]:
        ...
        return [record("dynamics+waves", batch=1024, backend="numba", waves=True,
                       vehicle_substeps_per_s=rate)]

Every record holds at least ``case`` (str), ``batch`` (int), ``waves`` (bool), ``backend``
(``"numba"`` or ``"numpy"``) and ``vehicle_substeps_per_s`` (float); extra keys are welcome.
Timings are the best of ``settings.repeats`` windows of ``settings.min_time`` seconds each, after
a warm-up call that compiles the kernels (numba caches them on disk).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
from numba import njit

from auvlab import timing
from auvlab.control.s_surface import LANES, N_CS, N_LX, lanes_scratch
from auvlab.envs.kernels import lane_vehicle_in, lanes_in, lanes_state_out
from auvlab.sim.sea.kernels import water_velocity_point, wave_work

__all__ = [
    "BenchSettings",
    "SIM_CASES",
    "sim_case",
    "record",
    "best_rate",
    "bench_sim",
    "PVS_MEASURED_CALLS_PER_S",
]

#: PVS ``remus100.dynamics`` + ``attitudeEuler`` on the project's 2-core machine (FACTS.md,
#: research/speed-limit.md): the figure the issue's ">= 150x / >= 1500x PVS" goals refer to.
PVS_MEASURED_CALLS_PER_S = 13_400.0


@dataclass(frozen=True, slots=True)
class BenchSettings:
    """How long to time each measurement.

    Attributes:
        quick: shorter windows and fewer sizes (noisier numbers; what the tests run).
        min_time: length of one timing window [s].
        repeats: windows per measurement; the best is reported.
        batches: batch sizes of the throughput cases.
    """

    quick: bool
    min_time: float
    repeats: int
    batches: tuple[int, ...]

    @classmethod
    def make(cls, quick: bool) -> BenchSettings:
        """Settings for a quick (about 10 s) or a full (about a minute) run."""
        if quick:
            return cls(quick=True, min_time=0.05, repeats=2, batches=(1, 1024))
        return cls(quick=False, min_time=0.5, repeats=5, batches=(1, 64, 1024))


SimCase = Callable[[BenchSettings], list[dict[str, Any]]]

#: Registered cases of :func:`bench_sim`, run in insertion order.
SIM_CASES: dict[str, SimCase] = {}


def sim_case(name: str) -> Callable[[SimCase], SimCase]:
    """Register a benchmark case under ``name`` (decorator)."""

    def deco(fn: SimCase) -> SimCase:
        SIM_CASES[name] = fn
        return fn

    return deco


def record(case: str, *, batch: int, backend: str, vehicle_substeps_per_s: float,
           waves: bool = False, **extra: Any) -> dict[str, Any]:
    """A benchmark record with the fields every consumer can rely on, then ``extra``."""
    return {"case": case, "batch": int(batch), "waves": bool(waves), "backend": backend,
            "vehicle_substeps_per_s": float(vehicle_substeps_per_s), **extra}


def _threads(batch: int, backend: str = "numba") -> int:
    """Threads a batch runs on: numba's pool from :data:`SERIAL_BELOW` vehicles on, else one."""
    import numba

    from auvlab.sim.vehicle.remus100 import SERIAL_BELOW

    return numba.get_num_threads() if backend == "numba" and batch >= SERIAL_BELOW else 1


def best_rate(fn: Callable[[], object], work_per_call: float, s: BenchSettings) -> float:
    """Best throughput of ``fn`` in work units per second over ``s.repeats`` windows."""
    return best_rates({"fn": fn}, work_per_call, s)["fn"]


def best_rates(fns: dict[str, Callable[[], object]], work_per_call: float, s: BenchSettings,
               rounds: int = 1) -> dict[str, float]:
    """Best throughput of each function, ``rounds`` x ``s.repeats`` windows of ``s.min_time``
    each, interleaved across the functions (:func:`auvlab.timing.best_rates`)."""
    return timing.best_rates(fns, work_per_call, s.min_time, s.repeats * rounds)


# --------------------------------------------------------------------------------------------
# cases
# --------------------------------------------------------------------------------------------
@sim_case("pvs_compat_call")
def _pvs_baseline(s: BenchSettings) -> list[dict[str, Any]]:
    """Baseline: PVS's per-step call pattern, one vehicle, ``dynamics`` + ``attitudeEuler``.

    Runs :mod:`auvlab.pvs_compat` (auvlab's numpy model, batch of one), since PVS itself is not a
    dependency; PVS measured on the project machine: :data:`PVS_MEASURED_CALLS_PER_S`.
    """
    from auvlab.pvs_compat import attitude_euler, dynamics

    eta = np.array([0.0, 0.0, 10.0, 0.0, 0.0, 0.0])
    nu = np.array([1.5, 0.0, 0.0, 0.0, 0.0, 0.0])
    ua = np.array([0.0, 0.0, 1000.0])
    uc = np.array([0.1, -0.05, 1200.0])

    def call() -> None:
        n1, _ = dynamics(eta, nu, ua, uc, 0.05, 0.5, 0.3)
        attitude_euler(eta, n1, 0.05)

    rate = best_rate(call, 1.0, s)
    return [record("pvs_compat_call", batch=1, backend="numpy", vehicle_substeps_per_s=rate,
                   n_sub=1, threads=1, integrator="euler")]


def _dynamics_inputs(batch: int) -> tuple[Any, np.ndarray, np.ndarray]:
    from auvlab.sim.vehicle.remus100 import VehicleState

    rng = np.random.default_rng(0)
    eta = np.zeros((batch, 6))
    eta[:, 2] = rng.uniform(10.0, 30.0, batch)
    eta[:, 5] = rng.uniform(-np.pi, np.pi, batch)
    nu = np.zeros((batch, 6))
    nu[:, 0] = 1.5
    state = VehicleState.create(eta, nu, np.tile([0.0, 0.0, 1000.0], (batch, 1)))
    uc = np.column_stack([rng.uniform(-0.2, 0.2, batch), rng.uniform(-0.1, 0.1, batch),
                          rng.uniform(800.0, 1525.0, batch)])
    vw = np.column_stack([rng.uniform(-1.0, 1.0, (batch, 2)), np.zeros(batch)])
    return state, uc, vw


@sim_case("dynamics")
def _dynamics(s: BenchSettings) -> list[dict[str, Any]]:
    """Vehicle sub-steps/s through :func:`auvlab.sim.vehicle.remus100.step`, waves off.

    ``n_sub = 20`` sub-steps of 0.05 s per call: one 1 s RL step of the paper per call.
    """
    from auvlab.sim.vehicle.remus100 import Remus100Params, VehicleConfig, step

    out = []
    n_sub = 20
    for integrator in ("euler", "rk4"):
        params = Remus100Params(config=VehicleConfig(integrator=integrator))
        for backend in ("numba", "numpy"):
            if integrator == "rk4" and (backend == "numpy" or s.quick):
                continue
            for batch in s.batches:
                state, uc, vw = _dynamics_inputs(batch)
                rate = best_rate(lambda pa=params, st=state, u=uc, w=vw, b=backend: step(
                    pa, st, u, w, n_sub=n_sub, backend=b), batch * n_sub, s)
                threads = _threads(batch, backend)
                out.append(record("dynamics" if integrator == "euler" else "dynamics_rk4",
                                  batch=batch, backend=backend, vehicle_substeps_per_s=rate,
                                  n_sub=n_sub, threads=threads, integrator=integrator))
    return out


@sim_case("top_speed")
def _top_speed(s: BenchSettings) -> list[dict[str, Any]]:
    """Sanity figure: still-water speed after 120 s at 1525 rpm (default config)."""
    from auvlab.sim.vehicle.remus100 import Remus100Params, VehicleState, step

    params = Remus100Params()
    start = VehicleState.zeros(1, depth=20.0)
    n = round(120.0 / params.config.dt)
    step(params, start, [0.0, 0.0, 1525.0], n_sub=1)  # compile
    t0 = time.perf_counter()
    end = step(params, start, [0.0, 0.0, 1525.0], n_sub=n)
    el = time.perf_counter() - t0
    speed = float(np.linalg.norm(end.nu[0, :3]))
    return [record("top_speed_1525rpm", batch=1, backend="numba", vehicle_substeps_per_s=n / el,
                   n_sub=n, threads=1, integrator=params.config.integrator,
                   top_speed_m_s=speed)]


# --------------------------------------------------------------------------------------------
# sea and closed loop (issues 3 and 4)
# --------------------------------------------------------------------------------------------
def _es_sea(depth: float = 45.0) -> Any:
    from auvlab.sim.sea.states import build_sea, sea_preset

    return build_sea(sea_preset("es"), depth, np.random.default_rng(0))


@njit(cache=True)
def _point_loop(sea_arr: np.ndarray, n: int, dt: float) -> float:
    """``n`` point queries along a moving track, as a fused vehicle kernel makes them."""
    acc, x = 0.0, 10.0
    work = wave_work(sea_arr)
    for i in range(n):
        vn, ve, _ = water_velocity_point(sea_arr, x, 20.0, 10.0, i * dt, work)
        x += 0.1 * dt  # the vehicle moves, so nothing is loop-invariant
        acc += vn + ve
    return acc


@sim_case("water_velocity")
def _water_velocity(s: BenchSettings) -> list[dict[str, Any]]:
    """Cost of the water-velocity query alone (ES: 100 components + current).

    ``vehicle_substeps_per_s`` here is the rate at which one query per vehicle sub-step could be
    sustained, i.e. queries per second; ``ns_per_vehicle_substep`` is its inverse.
    """
    from auvlab.sim.sea.kernels import water_velocity_batch_into

    sea = _es_sea()
    packed = sea.packed
    out = []

    n_point = 20_000
    rate = best_rate(lambda: _point_loop(packed, n_point, 0.05), n_point, s)
    out.append(record("water_velocity", batch=1, backend="numba", waves=True,
                      vehicle_substeps_per_s=rate, ns_per_vehicle_substep=1e9 / rate))
    rng = np.random.default_rng(1)
    for batch in s.batches[-1:]:
        pos = np.column_stack([rng.uniform(0, 200, (batch, 2)), rng.uniform(0, 50, batch)])
        res = np.empty_like(pos)
        for backend, fn in (
            ("numba", lambda p=pos, r=res: water_velocity_batch_into(packed, p, 1.0, r)),
            ("numpy", lambda p=pos: sea.water_velocity(p, 1.0)),
        ):
            rate = best_rate(fn, batch, s)
            out.append(record("water_velocity", batch=batch, backend=backend, waves=True,
                              vehicle_substeps_per_s=rate, ns_per_vehicle_substep=1e9 / rate))
    return out


_IN_SEA_SUB = 20  # sub-steps per call of the vehicle_in_sea case


def _in_sea_call(batch: int) -> Callable[[], object]:
    """One call of the ``vehicle_in_sea`` case: ``step_in_sea`` of ``batch`` vehicles, ES sea,
    held commands, ``_IN_SEA_SUB`` sub-steps (``auvlab bench ab --workload in-sea`` times it too).
    """
    from auvlab.sim.in_sea import step_in_sea
    from auvlab.sim.vehicle.remus100 import Remus100Params

    params, sea = Remus100Params(), _es_sea()
    state, uc, _ = _dynamics_inputs(batch)
    return lambda: step_in_sea(params, sea, state, uc, 0.0, _IN_SEA_SUB)


@sim_case("vehicle_in_sea")
def _vehicle_in_sea(s: BenchSettings) -> list[dict[str, Any]]:
    """The full vehicle sub-step with waves: sea -> vehicle, commands held, no controller.

    :func:`auvlab.sim.in_sea.step_in_sea`, 20 sub-steps per call, the ES sea evaluated at every
    vehicle and sub-step. Next to the ``dynamics`` case (still water, same kernel otherwise) the
    difference is the wave sum; the ``closed_loop`` case adds the ADCP and the control law.
    """
    from auvlab.sim.vehicle.remus100 import Remus100Params

    out = []
    for batch in s.batches:
        rate = best_rate(_in_sea_call(batch), batch * _IN_SEA_SUB, s)
        out.append(record("vehicle_in_sea", batch=batch, backend="numba", waves=True,
                          vehicle_substeps_per_s=rate, n_sub=_IN_SEA_SUB,
                          threads=_threads(batch),
                          integrator=Remus100Params().config.integrator))
    return out


@sim_case("closed_loop")
def _closed_loop(s: BenchSettings) -> list[dict[str, Any]]:
    """One RL step of the paper per call: 20 x (sea -> ADCP -> controller -> vehicle) sub-steps.

    Run through :func:`auvlab.control.closed_loop.run_closed_loop` (one compiled call over the
    batch). ``waves=False`` uses the calm sea, so the difference to the ``dynamics`` case is the
    controller's cost; ``waves=True`` is the full sub-step under ES.
    """
    from auvlab.control import make_controller, pack_reference
    from auvlab.control.closed_loop import run_closed_loop
    from auvlab.sim.sea.states import build_sea, sea_preset
    from auvlab.sim.vehicle.remus100 import Remus100Params

    params = Remus100Params()
    n_sub = 20
    seas = {False: build_sea(sea_preset("calm"), 45.0, np.random.default_rng(0)), True: _es_sea()}
    out = []
    for controller in ("s-surface", "pid", "pvs"):
        for waves, sea in seas.items():
            if s.quick and controller != "s-surface":
                continue
            for batch in s.batches:
                state, _, _ = _dynamics_inputs(batch)
                ctrl = make_controller(controller, batch=batch)
                ref = pack_reference(batch, 1200.0, theta=0.05, psi_dot=0.02)
                rate = best_rate(lambda c=ctrl, st=state, r=ref, se=sea: run_closed_loop(
                    c, params, se, st, r, 0.0, n_sub), batch * n_sub, s)
                threads = _threads(batch)
                out.append(record(f"closed_loop_{controller}", batch=batch, backend="numba",
                                  waves=waves, vehicle_substeps_per_s=rate, n_sub=n_sub,
                                  threads=threads, integrator=params.config.integrator))
    return out


@njit
def _law_loop(law, cp, cs, eta, nu, ua, ref, vw, dt, out, n_rep):  # type: ignore[no-untyped-def]
    # row views once per vehicle, then the sub-steps: as the closed-loop and env kernels call it
    for b in range(eta.shape[0]):
        c, e, v, a, r, w, o = cs[b], eta[b], nu[b], ua[b], ref[b], vw[b], out[b]
        for _ in range(n_rep):
            law(cp, c, e, v, a, r, w, dt, o)


@njit(_nrt=False)
def _lanes_loop(lanes, cp, cs, eta, nu, ua, ref, vw, dt, out, n_rep, X, S, U, R):  # type: ignore[no-untyped-def]
    # the S-surface law over lanes as the env kernel calls it (auvlab.envs.kernels, compiled
    # the same way): per chunk of LANES vehicles the state and references into the lanes once,
    # then every sub-step the pose, velocity, actuators and ADCP reading in, the law, the
    # commands out
    L = LANES
    for lo in range(0, eta.shape[0], L):
        lanes_in(cs, eta, nu, ua, ref, lo, L, X, S)
        for _ in range(n_rep):
            for j in range(L):
                b = lo + j
                lane_vehicle_in(X, j, eta[b], nu[b], ua[b], vw[b, 0], vw[b, 1], vw[b, 2])
            lanes(cp, X, S, U, dt, L, R)
            for j in range(L):
                for k in range(3):
                    out[lo + j, k] = U[k * L + j]
        lanes_state_out(S, cs, lo, L)


@njit
def _libm_loop(eta, nu, n_rep):  # type: ignore[no-untyped-def]
    # the libm calls of one vehicle sub-step (auvlab.sim.vehicle.kernels): cos/sin of the three
    # Euler angles (LLVM pairs them into sincos), the angle of attack's atan2 and the damping's
    # exp; the arguments move with the repetition so that none is hoisted out of the loop
    s = 0.0
    for b in range(eta.shape[0]):
        for i in range(n_rep):
            d = 1e-9 * i
            ph, th, ps = eta[b, 3] + d, eta[b, 4] + d, eta[b, 5] + d
            s += (math.cos(ph) + math.sin(ph) + math.cos(th) + math.sin(th) + math.cos(ps)
                  + math.sin(ps) + math.atan2(nu[b, 2] + d, nu[b, 0]) + math.exp(-0.3 - d))
    return s


@sim_case("controller_cost")
def _controller_cost(s: BenchSettings) -> list[dict[str, Any]]:
    """One thread, batch of 1024: a control-law call against a vehicle sub-step.

    ``controller_law_*`` records time the controller's per-vehicle law alone (held pose, so they
    measure the law's arithmetic), ``controller_lanes_s-surface`` the S-surface law over lanes of
    16 vehicles as the environment kernels run it (the inputs copied into the lanes every call,
    the commands out; the same bits); the ``dynamics_serial`` record is the vehicle sub-step alone
    on one thread, for the same batch and pose, and ``libm_substep`` the libm calls that sub-step
    makes (three sin/cos pairs, an atan2, an exp) alone: the part of the sub-step that no
    rewrite keeping its bits can vectorise. Roll and pitch are drawn away from 0 (libm's sin
    and cos have a fast path at 0 that would flatter both), the timing windows of all records
    are interleaved (:func:`best_rates`), and ``cost_vs_dynamics`` is each record's time per
    call over the sub-step's.
    """
    from auvlab.control import make_controller, pack_reference
    from auvlab.sim.vehicle.kernels import step_batch_serial
    from auvlab.sim.vehicle.remus100 import Remus100Params

    batch, n_rep = 1024, 20
    state, uc, vw = _dynamics_inputs(batch)
    p = Remus100Params().pack()
    ref = pack_reference(batch, 1200.0, theta=0.05, psi_dot=0.02)
    eta, nu, ua = (np.ascontiguousarray(a) for a in (state.eta, state.nu, state.u_actual))
    rng = np.random.default_rng(1)
    eta[:, 3], eta[:, 4] = rng.uniform(-0.2, 0.2, batch), rng.uniform(-0.3, 0.3, batch)
    fns: dict[str, Callable[[], object]] = {"dynamics_serial": lambda: step_batch_serial(
        p, eta.copy(), nu.copy(), ua.copy(), uc, vw, 0.05, n_rep, 0)}
    for name in ("s-surface", "pid", "pvs"):
        ctrl = make_controller(name, batch=batch)
        cmd = np.empty((batch, 3))
        fns[f"controller_law_{name}"] = lambda c=ctrl, o=cmd: _law_loop(
            c.law, c._cp, c.state.data, eta, nu, ua, ref, vw, 0.05, o, n_rep)
        if ctrl.lanes is not None:  # the law over lanes, as the env kernels run it
            scratch = (np.empty(N_LX * LANES), np.empty(N_CS * LANES), np.empty(3 * LANES),
                       lanes_scratch())
            fns[f"controller_lanes_{name}"] = lambda c=ctrl, o=cmd, sc=scratch: _lanes_loop(
                c.lanes, c._cp, c.state.data, eta, nu, ua, ref, vw, 0.05, o, n_rep, *sc)
    fns["libm_substep"] = lambda: _libm_loop(eta, nu, n_rep)
    rates = best_rates(fns, batch * n_rep, s, rounds=1 if s.quick else 3)
    dyn = rates["dynamics_serial"]
    return [record(case, batch=batch, backend="numba", vehicle_substeps_per_s=rate, threads=1,
                   ns_per_vehicle_substep=1e9 / rate, cost_vs_dynamics=dyn / rate)
            for case, rate in rates.items()]


def bench_sim(quick: bool = False) -> list[dict[str, Any]]:
    """Run every registered case; add ratios against the baselines.

    Args:
        quick: shorter timing windows and fewer sizes.

    Returns:
        Records (see the module docstring), each with ``x_pvs_compat`` (ratio to the
        ``pvs_compat_call`` record of this run) and ``x_pvs`` (ratio to PVS's measured
        :data:`PVS_MEASURED_CALLS_PER_S`).
    """
    s = BenchSettings.make(quick)
    records: list[dict[str, Any]] = []
    for case in SIM_CASES.values():
        records.extend(case(s))
    base = next((r["vehicle_substeps_per_s"] for r in records
                 if r["case"] == "pvs_compat_call"), float("nan"))
    keys: dict[str, None] = {}
    for r in records:
        r["x_pvs_compat"] = r["vehicle_substeps_per_s"] / base
        r["x_pvs"] = r["vehicle_substeps_per_s"] / PVS_MEASURED_CALLS_PER_S
        keys.update(dict.fromkeys(r))
    # one schema for every record (missing fields are None), so tables and JSON line up
    return [{k: r.get(k) for k in keys} for r in records]
