"""Compare the offline advisors on the same small real tuning run (see README, Module 3).

    python examples/compare_advisors.py --out runs/advisors              # heuristic and optuna
    python examples/compare_advisors.py --out runs/advisors optuna       # one of them

Each advisor runs :func:`auvlab.experiments.tune.small_real_run` (Fig. 3's under-regulated yaw
start, data collection under ES, 6,000 training steps per iteration) in ``OUT/<advisor>``; a run
already finished there is read back, not redone. Prints, per controlled iteration, ζ1, yaw
nRMSE, SSN and DT, and writes the same as ``OUT/comparison.json``.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import torch

from auvlab.experiments.tune import small_real_run


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("advisors", nargs="*", default=["heuristic", "optuna"])
    ap.add_argument("--out", type=Path, default=Path("runs/advisors"))
    args = ap.parse_args()
    torch.set_num_threads(1)
    table = {}
    for name in args.advisors:
        res = small_real_run(name, args.out / name, resume=True)
        table[name] = [{"iteration": r["iteration"],
                        "zeta1": r["params"]["zeta"]["yaw.zeta1"],
                        "yaw_nrmse": r["metrics"]["yaw.nrmse"],
                        "ssn": r["metrics"]["ssn"], "dt": r["metrics"]["dt"],
                        "stop": r.get("stop")}
                       for r in res.records if r["stage"] == "controlled"]
        for row in table[name]:
            print(name, json.dumps(row))
    (args.out / "comparison.json").write_text(json.dumps(table, indent=2))


if __name__ == "__main__":
    main()
