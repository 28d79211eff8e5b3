"""A/B timing of this checkout against another one, in strict alternation (``auvlab bench ab``).

On a shared 2-core machine the same benchmark swings by up to 2x within minutes, so two runs
one after the other (or side by side, one per core) cannot resolve a 1.2x change. Here two
long-lived worker processes, one importing the baseline's ``auvlab`` (``PYTHONPATH`` = its
``src``) and one this checkout's, run the same workload in turns of ``seconds`` each, the order
swapped every round (ABBA), and the result is the median of the per-round ratios
current / baseline with its quartiles: drift slower than a round cancels in each ratio.

Workloads use only APIs that older checkouts have too (``sonar`` needs ``seabed_bounds``, from
1245357 on): ``single-env`` (DataCollectionEnv, 2 AUVs, ES, random actions; RL steps/s),
``vector-env`` (the batched VectorEnv; RL steps/s summed over ``n_envs``), ``env-kernel`` (one
RL step's sub-steps of that VectorEnv without the task and the observation: the ADCP noise
draws and the compiled kernel, ``BatchedCore._simulate`` with the references of
``BatchedCore.references``, both there since 190609a, from the same state every call; vehicle
sub-steps/s), ``closed-loop``
(``run_closed_loop``: 20 S-surface sub-steps of one vehicle in the ES sea per call; vehicle
sub-steps/s), ``in-sea`` (the ``vehicle_in_sea`` case of ``auvlab bench sim`` at batch
1024, its inputs and call: ``step_in_sea``, 20 sub-steps in the ES sea under held commands;
vehicle sub-steps/s) and ``sonar`` (``sonar_ranges`` of the 2 ``n_envs`` AUVs of a VectorEnv
over the default seabed, after one call for 2 AUVs, as a single env makes before a VectorEnv in
``auvlab bench env``; vehicles/s). The baseline worker compiles its
numba kernels into a fresh cache directory: a worktree's on-disk caches can be stale after a
checkout (numba does not track inlined dependencies), and a stale cache can crash the process.
"""

from __future__ import annotations

import os
import select
import statistics
import subprocess
import sys
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import IO, Any, NoReturn

__all__ = ["WORKLOADS", "compare"]

WORKLOADS = ("single-env", "vector-env", "env-kernel", "closed-loop", "in-sea", "sonar")
_UNITS = {"single-env": "rl_steps_per_s", "vector-env": "rl_steps_per_s",
          "env-kernel": "vehicle_substeps_per_s",
          "closed-loop": "vehicle_substeps_per_s", "in-sea": "vehicle_substeps_per_s",
          "sonar": "vehicles_per_s"}


def compare(baseline_src: Path, workload: str = "single-env", *, rounds: int = 20,
            seconds: float = 0.5, n_envs: int = 256, threads: int = 1,
            on_round: Callable[[int, int], None] | None = None) -> dict[str, Any]:
    """Time ``workload`` under the baseline and this checkout in alternation.

    Args:
        baseline_src: the baseline checkout's ``src`` folder (holding ``auvlab/``).
        workload: one of :data:`WORKLOADS`.
        rounds: alternations (each runs both sides once).
        seconds: length of one side's turn [s].
        n_envs: environments of ``vector-env``.
        threads: ``NUMBA_NUM_THREADS`` of both workers.
        on_round: called with (round done, rounds) after each round.

    Returns:
        ``workload``, ``unit``, ``baseline``, ``rounds``, ``seconds``, ``threads``, ``n_envs``,
        ``baseline_median``, ``current_median``, ``ratio_median`` (current / baseline, per
        round), ``ratio_q1``, ``ratio_q3``.

    Raises:
        ConfigError: unknown workload, a bad count, or no ``auvlab`` package under
            ``baseline_src``.
        AuvlabError: a worker failed, hung or imported another ``auvlab`` than its checkout's
            (its last stderr line is quoted).
    """
    from auvlab.errors import AuvlabError, ConfigError

    if workload not in WORKLOADS:
        raise ConfigError("workload", f"must be one of {', '.join(WORKLOADS)}, got {workload!r}")
    for field, value, low in (("rounds", rounds, 2), ("seconds", seconds, 1e-3),
                              ("n_envs", n_envs, 1), ("threads", threads, 1)):
        if not value >= low:
            raise ConfigError(field, f"must be >= {low:g}, got {value}")
    baseline_src = Path(baseline_src).resolve()
    if not (baseline_src / "auvlab" / "__init__.py").is_file():
        raise ConfigError("baseline", f"{baseline_src} has no auvlab package (give its src folder)")
    current_src = Path(__file__).resolve().parents[1]
    script = str(Path(__file__).resolve())
    turn_timeout = 60.0 + 20.0 * seconds  # one turn, generously (a slow hour is 2x slower)
    with tempfile.TemporaryDirectory(prefix="auvlab-ab-") as tmp:
        sides: dict[str, subprocess.Popen[str]] = {}
        errs: dict[str, IO[str]] = {}
        try:
            for name, src in (("baseline", baseline_src), ("current", current_src)):
                env = dict(os.environ, PYTHONPATH=str(src), NUMBA_NUM_THREADS=str(threads),
                           AUVLAB_AB_SRC=str(src))
                if name == "baseline":
                    env["NUMBA_CACHE_DIR"] = str(Path(tmp) / "numba")
                # stderr to a file, not a pipe: a chatty worker must not block on a full pipe
                errs[name] = open(Path(tmp) / f"{name}.err", "w+")  # noqa: SIM115 - closed below
                sides[name] = subprocess.Popen(
                    [sys.executable, script, workload, repr(seconds), str(n_envs)], env=env,
                    stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=errs[name], text=True,
                    cwd=tempfile.gettempdir())
            for name, p in sides.items():  # compiling from a cold cache can take minutes
                _expect(p, errs[name], name, _READY_TIMEOUT_S, "ready")
            rates = _rounds(sides, errs, rounds, turn_timeout, on_round)
        except (OSError, _WorkerError) as exc:
            raise AuvlabError(f"bench ab: a worker failed: {exc}") from exc
        finally:
            for p in sides.values():
                p.kill()
                p.wait()
            for f in errs.values():
                f.close()
    ratios = [c / b for c, b in zip(rates["current"], rates["baseline"], strict=True)]
    q1, _, q3 = statistics.quantiles(ratios, n=4)
    return {"workload": workload, "unit": _UNITS[workload], "baseline": str(baseline_src),
            "rounds": rounds, "seconds": seconds, "threads": threads,
            "n_envs": n_envs if workload in ("vector-env", "env-kernel", "sonar") else 1,
            "baseline_median": statistics.median(rates["baseline"]),
            "current_median": statistics.median(rates["current"]),
            "ratio_median": statistics.median(ratios), "ratio_q1": q1, "ratio_q3": q3}


_READY_TIMEOUT_S = 900.0


class _WorkerError(Exception):
    """A worker died, hung, or answered something else."""


def _rounds(sides: dict[str, subprocess.Popen[str]], errs: dict[str, IO[str]], rounds: int,
            timeout_s: float, on_round: Callable[[int, int], None] | None
            ) -> dict[str, list[float]]:
    """The alternation: each round times both sides, the order swapped every round (ABBA)."""
    rates: dict[str, list[float]] = {name: [] for name in sides}
    for i in range(rounds):
        order = ("baseline", "current") if i % 2 == 0 else ("current", "baseline")
        for name in order:
            p = sides[name]
            try:
                p.stdin.write("go\n")  # type: ignore[union-attr]
                p.stdin.flush()  # type: ignore[union-attr]
            except OSError:
                _fail(p, errs[name], name, "")
            line = _expect(p, errs[name], name, timeout_s)
            try:
                rates[name].append(float(line))
            except ValueError:
                _fail(p, errs[name], name, f"printed {line[:200]!r}, not a rate")
        if on_round is not None:
            on_round(i + 1, rounds)
    return rates


def _expect(p: subprocess.Popen[str], err: IO[str], name: str, timeout_s: float,
            want: str | None = None) -> str:
    """One line from worker ``p`` within ``timeout_s`` (and equal to ``want`` if given)."""
    assert p.stdout is not None
    if not select.select([p.stdout], [], [], timeout_s)[0]:
        _fail(p, err, name, f"no answer within {timeout_s:g} s")
    line = p.stdout.readline().strip()
    if not line:
        _fail(p, err, name, "")
    if want is not None and line != want:
        _fail(p, err, name, f"printed {line[:200]!r}, not {want!r}")
    return line


def _fail(p: subprocess.Popen[str], err: IO[str], name: str, why: str) -> NoReturn:
    """Kill worker ``p`` and raise; without a ``why``, its last line on ``err`` is the reason."""
    p.kill()
    p.wait()
    err.seek(0)
    lines = [s for s in err.read().splitlines() if s.strip()]
    raise _WorkerError(f"{name}: {why or (lines[-1] if lines else 'exited without output')}")


def _workload(kind: str, n_envs: int) -> Callable[[], int]:
    """The work of one call and how many units (RL steps or sub-steps) it did."""
    import numpy as np

    rng = np.random.default_rng(0)
    if kind == "single-env":
        from auvlab.envs.data_collection import DataCollectionEnv

        env = DataCollectionEnv(sea="es", n_auvs=2)
        env.reset(seed=0)
        acts = rng.uniform(-1.0, 1.0, (64, 6))
        count = [0]

        def single() -> int:
            _, _, term, trunc, _ = env.step(acts[count[0] % 64])
            count[0] += 1
            if term or trunc:
                env.reset()
            return 1

        return single
    if kind == "vector-env":
        from auvlab.envs.vector import DataCollectionVectorEnv

        venv = DataCollectionVectorEnv(num_envs=n_envs, sea="es", n_auvs=2)
        venv.reset(seed=0)
        vacts = rng.uniform(-1.0, 1.0, (8, n_envs, 6))
        count = [0]

        def vector() -> int:
            venv.step(vacts[count[0] % 8])
            count[0] += 1
            return n_envs

        return vector
    if kind == "env-kernel":
        return _env_kernel_workload(rng, n_envs)
    if kind == "sonar":
        return _sonar_workload(rng, 2 * n_envs)
    if kind == "in-sea":
        return _in_sea_workload()
    from auvlab.control import make_controller, pack_reference
    from auvlab.control.closed_loop import run_closed_loop
    from auvlab.sim.sea.states import build_sea, sea_preset
    from auvlab.sim.vehicle.remus100 import Remus100Params, VehicleState

    params = Remus100Params()
    sea = build_sea(sea_preset("es"), 45.0, np.random.default_rng(0))
    state = VehicleState.zeros(1, depth=20.0)
    ctrl = make_controller("s-surface", batch=1)
    ref = pack_reference(1, 1200.0, theta=0.05, psi_dot=0.02)

    def closed_loop() -> int:
        run_closed_loop(ctrl, params, sea, state, ref, 0.0, 20)
        return 20

    return closed_loop


def _env_kernel_workload(rng: Any, n_envs: int) -> Callable[[], int]:
    import numpy as np

    from auvlab.envs.vector import DataCollectionVectorEnv

    core = DataCollectionVectorEnv(num_envs=n_envs, sea="es", n_auvs=2).core
    core.reset(list(range(n_envs)), [np.random.default_rng(i) for i in range(n_envs)])
    ref = core.references(rng.uniform(-1.0, 1.0, (n_envs, 2, 3)), core._hovering())
    active = np.ones(n_envs, dtype=bool)
    arrays = (core.eta, core.nu, core.ua, core.controller.state.data)
    start = tuple(a.copy() for a in arrays)

    def kernel() -> int:
        for a, a0 in zip(arrays, start, strict=True):  # the same sub-steps every call
            a[...] = a0
        core._simulate(ref, active)
        return 2 * n_envs * core.n_sub

    return kernel


def _in_sea_workload(batch: int = 1024) -> Callable[[], int]:
    # the call of ``auvlab bench sim``'s vehicle_in_sea case at batch 1024
    from auvlab.bench import _IN_SEA_SUB, _in_sea_call

    call = _in_sea_call(batch)

    def in_sea() -> int:
        call()
        return _IN_SEA_SUB * batch

    return in_sea


def _sonar_workload(rng: Any, n: int) -> Callable[[], int]:
    import numpy as np

    from auvlab.envs.kernels import seabed_bounds, sonar_ranges
    from auvlab.sim.sensors.sonar import Sonar
    from auvlab.sim.terrain import TerrainConfig, make_bathymetry

    bt, sonar = make_bathymetry(TerrainConfig()), Sonar()
    bounds = seabed_bounds(bt.depth, bt.dx, bt.dy)

    def call_for(batch: int) -> Callable[[], None]:
        eta = np.column_stack([rng.uniform(0, 200, (batch, 2)), rng.uniform(5, 40, batch),
                               rng.uniform(-0.2, 0.2, (batch, 2)), rng.uniform(-3, 3, batch)])
        out = np.empty((batch, sonar.n_beams))
        args = (eta, sonar.beams, bt.depth, bt.x0, bt.y0, bt.dx, bt.dy, np.zeros((0, 2)),
                np.zeros(0), sonar.cfg.max_range, sonar.cfg.step, out)
        return lambda: sonar_ranges(*args, bounds=bounds)

    call_for(2)()  # the one-thread kernel compiles first
    big = call_for(n)

    def ranges() -> int:
        big()
        return n

    return ranges


def _worker(kind: str, seconds: float, n_envs: int) -> None:
    """Answer each ``go`` on stdin with the rate of one ``seconds``-long turn (a script, run by
    :func:`compare` under either checkout)."""
    import time

    work = _workload(kind, n_envs)
    for _ in range(5):  # compilation and caches
        work()
    sys.stdout.write("ready\n")
    sys.stdout.flush()
    for line in sys.stdin:
        if line.strip() != "go":
            return
        n, t0 = 0, time.perf_counter()
        while True:
            n += work()
            dt = time.perf_counter() - t0
            if dt >= seconds:
                break
        sys.stdout.write(f"{n / dt!r}\n")
        sys.stdout.flush()


if __name__ == "__main__":
    # this file's folder (src/auvlab) is sys.path[0] unless Python runs with -P/PYTHONSAFEPATH:
    # its modules must not shadow top-level ones
    if sys.path and Path(sys.path[0]).resolve() == Path(__file__).resolve().parent:
        sys.path.pop(0)
    import auvlab

    want = Path(os.environ["AUVLAB_AB_SRC"]).resolve()
    got = Path(auvlab.__file__).resolve().parents[1]
    if got != want:  # e.g. an installed auvlab that PYTHONPATH does not override
        sys.stderr.write(f"RuntimeError: imported auvlab from {got}, not from {want}\n")
        sys.exit(1)
    _worker(sys.argv[1], float(sys.argv[2]), int(sys.argv[3]))
