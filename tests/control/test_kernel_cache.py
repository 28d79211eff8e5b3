"""Kernels that take the control law as an argument work when processes share numba's cache.

Several processes, each with a different law and batch size (serial and threaded kernels), run
one after the other on one fresh cache folder, as users' and CI's successive runs do.
"""

from __future__ import annotations

import os
import subprocess
import sys

SCRIPT = """
import sys
import numpy as np
from auvlab.control import make_controller, pack_reference
from auvlab.control.closed_loop import run_closed_loop
from auvlab.sim.sea.states import build_sea, sea_preset
from auvlab.sim.vehicle.remus100 import Remus100Params, VehicleState
name, batch = sys.argv[1], int(sys.argv[2])
sea = build_sea(sea_preset("es"), 45.0, np.random.default_rng(0))
ctrl = make_controller(name, batch=batch)
state = VehicleState.zeros(batch, depth=10.0)
out, _ = run_closed_loop(ctrl, Remus100Params(), sea, state,
                         pack_reference(batch, 1000.0, theta=0.0, psi_dot=0.01), 0.0, 5)
assert np.all(np.isfinite(out.eta))
"""


def test_law_kernels_across_processes(tmp_path) -> None:
    env = {**os.environ, "NUMBA_CACHE_DIR": str(tmp_path / "numba")}
    for name, batch in (("s-surface", 1), ("pid", 1), ("s-surface", 128), ("pvs", 1),
                        ("pid", 128), ("s-surface", 1)):
        res = subprocess.run([sys.executable, "-c", SCRIPT, name, str(batch)], env=env,
                             capture_output=True, text=True, timeout=600)
        assert res.returncode == 0, f"{name} batch {batch}:\n{res.stderr[-2000:]}"
