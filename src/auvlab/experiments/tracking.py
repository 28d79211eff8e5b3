"""Reference-tracking experiment (paper Figs. 4-5): controllers x sea states on one reference.

:func:`run_tracking` makes every controller track the same depth and heading references
(:mod:`auvlab.control.reference`, shipped ``fig4.npz``) under each sea state (the same realised sea
per sea state for every controller), writes ``DIR/tracking.json`` keyed controller -> sea ->
channel -> metric (:mod:`auvlab.control.metrics`) and one PNG per sea state (reference vs actual,
one panel per channel, legend labelled with each controller's gains), and states whether, under ES
and VES, the depth-RMSE ranking matches the paper's claim (S-surface <= PID < PVS).
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from auvlab.control.base import pack_reference
from auvlab.control.closed_loop import draw_adcp_noise, run_closed_loop
from auvlab.control.metrics import channel_metrics
from auvlab.control.reference import load_reference
from auvlab.control.registry import make_controller
from auvlab.errors import ConfigError
from auvlab.sim.sea.states import build_sea, sea_preset
from auvlab.sim.vehicle.params import Remus100Params, VehicleConfig
from auvlab.sim.vehicle.remus100 import VehicleState

__all__ = ["run_tracking", "track_one", "depth_ranking"]

_PAPER_ORDER = ("s-surface", "pid", "pvs")


def track_one(name: str, sea_name: str, reference: Mapping[str, np.ndarray], seed: int = 0,
              config: Any = None, water_depth: float = 40.0, adcp_noise: float = 0.05,
              vehicle: VehicleConfig | None = None) -> dict[str, Any]:
    """One controller tracking ``reference`` in one sea state.

    Args:
        name: registered controller name (law controllers; not ``"ideal"``).
        sea_name: sea preset (``calm``, ``es``, ``ves``).
        reference: dict from :func:`~auvlab.control.reference.load_reference` (may be truncated).
        seed: seeds the sea realisation and the ADCP noise (same for every controller).
        config: the controller's config (None: registered defaults).
        water_depth: reference water depth for the waves [m].
        adcp_noise: ADCP white-noise standard deviation [m/s].
        vehicle: vehicle config (default :class:`VehicleConfig`).

    Returns:
        Dict with ``label``, ``metrics`` (channel -> metric -> value) and the time series.
    """
    ctrl = make_controller(name, config)
    if getattr(ctrl, "kinematic", False):
        raise ConfigError("controllers", "the Ideal mode has no dynamics to track with")
    params = Remus100Params.from_config(vehicle)
    dt = float(params.config.dt)
    t = np.asarray(reference["t"], dtype=np.float64)
    if len(t) < 2 or not math.isclose(float(t[1] - t[0]), dt, rel_tol=1e-9):
        raise ConfigError("reference.t", f"reference must be sampled at the vehicle dt = {dt} s")
    n = len(t)
    ref = pack_reference(n, reference["n_ref"], z=reference["z_ref"], psi=reference["psi_ref"],
                         psi_dot_ff=reference["psi_dot_ref"], z_dot_ff=reference["z_dot_ref"])[None]
    rng = np.random.default_rng(seed)
    sea = build_sea(sea_preset(sea_name), depth=water_depth, rng=rng)
    noise = draw_adcp_noise(np.random.default_rng(seed + 1), 1, n, adcp_noise)
    eta = np.zeros((1, 6))
    eta[0, 2] = reference["z_ref"][0]
    eta[0, 5] = reference["psi_ref"][0]
    nu = np.zeros((1, 6))
    nu[0, 0] = 2.0
    ua = np.array([[0.0, 0.0, float(reference["n_ref"][0])]])
    state = VehicleState(eta, nu, ua)
    _, log = run_closed_loop(ctrl, params, sea, state, ref, 0.0, n, noise=noise, log=True)
    assert log is not None
    z = log.eta[0, :, 2]
    psi = np.unwrap(log.eta[0, :, 5])
    d_max = float(ctrl.config.actuators.delta_max)
    metrics = {
        "depth": channel_metrics(t, reference["z_ref"], z, log.u_command[0, :, 1], d_max,
                                 band=0.1, min_step=1.0, settle_abs=0.2),
        "yaw": channel_metrics(t, np.degrees(reference["psi_ref"]), np.degrees(psi),
                               log.u_command[0, :, 0], d_max, angle=True, band=1.0,
                               min_step=10.0, settle_abs=2.0),
    }
    speed = np.linalg.norm(log.v_water[0, :, :2], axis=1)
    return {"label": ctrl.label(), "metrics": metrics, "t": t, "z": z, "psi": psi,
            "theta": log.eta[0, :, 4], "water_speed_max": float(np.max(speed))}


def depth_ranking(results: Mapping[str, Mapping[str, Any]], sea: str) -> dict[str, Any]:
    """Depth-RMSE ranking under ``sea`` and whether it matches S-surface <= PID < PVS."""
    rmse = {c: results[c][sea]["depth"]["rmse"] for c in results if sea in results[c]}
    order = sorted(rmse, key=lambda c: rmse[c])
    out: dict[str, Any] = {"ranking": order, "depth_rmse": rmse}
    if all(c in rmse for c in _PAPER_ORDER):
        s, p, v = (rmse[c] for c in _PAPER_ORDER)
        out["matches_paper"] = bool(s <= p < v)
    else:
        out["matches_paper"] = None
    return out


def run_tracking(controllers: Sequence[str] = ("s-surface", "pid", "pvs"),
                 seas: Sequence[str] = ("calm", "es", "ves"), out_dir: str | Path = "tracking",
                 duration: float = 400.0, seed: int = 0,
                 configs: Mapping[str, Any] | None = None, reference_path: str | Path | None = None,
                 adcp_noise: float = 0.05, plots: bool = True) -> dict[str, Any]:
    """Run the tracking experiment and write ``tracking.json`` and ``tracking_<sea>.png``.

    Args:
        controllers: registered controller names.
        seas: sea presets.
        out_dir: output folder (created).
        duration: seconds of the reference to track (<= its length, 400 s shipped).
        seed: sea realisation and ADCP-noise seed.
        configs: optional controller name -> config model.
        reference_path: reference ``.npz`` (default: the shipped ``fig4.npz``).
        adcp_noise: ADCP noise standard deviation [m/s].
        plots: write the PNGs.

    Returns:
        The JSON document as a dict.

    Raises:
        ConfigError: unknown controller or sea, or a duration beyond the reference.
    """
    ref = load_reference(reference_path)
    n = int(round(duration / float(ref["t"][1] - ref["t"][0])))
    if not 2 <= n <= len(ref["t"]):
        raise ConfigError("duration", f"must be within the reference's {ref['t'][-1]:.0f} s")
    ref = {k: v[:n] for k, v in ref.items()}
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    configs = dict(configs or {})
    results: dict[str, dict[str, Any]] = {}
    labels: dict[str, str] = {}
    series: dict[str, dict[str, Any]] = {}
    water: dict[str, float] = {}
    for sea in seas:
        sea_preset(sea)  # validates the name
        for name in controllers:
            r = track_one(name, sea, ref, seed, configs.get(name), adcp_noise=adcp_noise)
            results.setdefault(name, {})[sea] = r["metrics"]
            labels[name] = r["label"]
            series.setdefault(sea, {})[name] = r
            water[sea] = r["water_speed_max"]
    doc: dict[str, Any] = {
        "metrics": _json_safe(results),
        "labels": labels,
        "settings": {"duration": duration, "seed": seed, "adcp_noise": adcp_noise,
                     "water_speed_max": water, "units": {"depth": "m", "yaw": "deg"}},
        "paper_claim": "depth RMSE: S-surface <= PID < PVS under ES and VES",
        "ranking": {s: depth_ranking(results, s) for s in seas if s in ("es", "ves")},
    }
    (out / "tracking.json").write_text(json.dumps(doc, indent=2))
    if plots:
        for sea, by_ctrl in series.items():
            _plot(out / f"tracking_{sea}.png", sea, ref, by_ctrl)
    return doc


def _json_safe(x: Any) -> Any:
    if isinstance(x, dict):
        return {k: _json_safe(v) for k, v in x.items()}
    if isinstance(x, float) and not math.isfinite(x):
        return None
    return x


def _plot(path: Path, sea: str, ref: Mapping[str, np.ndarray],
          by_ctrl: Mapping[str, Mapping[str, Any]]) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    t = ref["t"]
    fig, axes = plt.subplots(2, 1, figsize=(10, 6.5), sharex=True)
    axes[0].plot(t, np.degrees(ref["psi_ref"]), "k--", lw=1.2, label="reference")
    axes[1].plot(t, ref["z_ref"], "k--", lw=1.2, label="reference")
    for name, r in by_ctrl.items():
        m = r["metrics"]
        lab = f"{r['label']}  (RMSE {m['yaw']['rmse']:.1f} deg / {m['depth']['rmse']:.2f} m)"
        axes[0].plot(t, np.degrees(r["psi"]), lw=1.0, label=lab)
        axes[1].plot(t, r["z"], lw=1.0, label=name)
    axes[0].set_ylabel("yaw psi [deg]")
    axes[1].set_ylabel("depth z [m]")
    axes[1].invert_yaxis()
    axes[1].set_xlabel("time [s]")
    axes[0].set_title(f"Reference tracking, sea state: {sea}")
    axes[0].legend(fontsize=7, loc="best")
    axes[1].legend(fontsize=7, loc="best")
    for ax in axes:
        ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
