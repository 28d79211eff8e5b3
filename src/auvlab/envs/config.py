"""Options of the auvlab environments: one validated model, built from flat keyword arguments.

Every environment class (Gymnasium, PettingZoo, VectorEnv) takes the same flat keyword options
(``gymnasium.make("auvlab/DataCollection-v0", sea="ves", controller="pid", n_auvs=3)``);
:func:`build_options` validates them into :class:`EnvOptions` and raises
:class:`~auvlab.errors.ConfigError` naming the offending field (``n_auvs``, ``sea``,
``controller``, ``weights.energy``, ...).
"""

from __future__ import annotations

import math
from typing import Any, Literal

from pydantic import Field

from auvlab.config import StrictModel, validate
from auvlab.control.registry import CONTROLLERS
from auvlab.errors import ConfigError
from auvlab.sim.sea.states import PRESETS
from auvlab.sim.vehicle.params import VehicleConfig
from auvlab.sim.world import SensorsConfig
from auvlab.tasks.observation import ObservationScales

__all__ = ["ActionScales", "StationKeeping", "Limits", "EnvOptions", "build_options"]


class ActionScales(StrictModel):
    """Paper Eq. (6): how an action ``a ∈ [-1, 1]³`` maps to ``[θ_ref, ψ̇_ref, n_ref]``.

    ``θ_ref = a₀ · pitch_max`` (positive nose up, i.e. climbing), ``ψ̇_ref = a₁ · yaw_rate_max``
    (positive turning to starboard), ``n_ref = (a₂ + 1) / 2 · rpm_max`` (a₂ = −1 stops the
    propeller, +1 is full ahead).
    """

    pitch_max_rad: float = Field(
        math.radians(30.0), gt=0.0, lt=math.pi / 2,
        description="θ_ref at a₀ = ±1 [rad] (the S-surface's 30° pitch-reference limit)",
    )
    yaw_rate_max_rps: float = Field(
        0.26, gt=0.0, le=1.0, description="ψ̇_ref at a₁ = ±1 [rad/s] (paper Table I: 15°/s)"
    )
    rpm_max: float = Field(1525.0, gt=0.0, le=3000.0, description="n_ref at a₂ = +1 [rpm]")


class StationKeeping(StrictModel):
    """How a hovering AUV holds station (the policy's action is ignored meanwhile).

    The REMUS 100 cannot hover in place (one propeller, no thrusters) and turns on a circle of
    about 20 m radius, so station keeping is a position hold by guidance: inside ``radius_m`` of
    the hold point the propeller stops and the vehicle drifts (in waves it oscillates with the
    orbital velocity about its place); beyond it, it heads back (heading mode) at
    ``rpm_max · clip(d / radius_m − 1, 0, 1)``, ``d`` the horizontal distance to the hold point;
    the depth reference is the hold depth throughout (depth mode). The hold point is where the
    service started.
    """

    radius_m: float = Field(10.0, gt=0.0, le=50.0, description="drift freely inside this [m]")
    rpm_max: float = Field(
        800.0, ge=0.0, le=3000.0, description="return rpm at twice the radius [rpm]"
    )


class Limits(StrictModel):
    """When an episode terminates (Gymnasium ``terminated``; truncation is the time limit)."""

    seabed: bool = Field(True, description="terminate when an AUV touches the seabed")
    seabed_contact_m: float = Field(
        0.5, ge=0.0, le=10.0, description="altitude counted as seabed contact [m]"
    )
    collision: bool = Field(True, description="terminate on an AUV-AUV (or obstacle) collision")
    outside_m: float | None = Field(
        None, ge=0.0,
        description="terminate when an AUV is this far outside the area [m]; None: never (the "
        "border reward term still applies)",
    )
    surface: bool = Field(
        False, description="terminate when an AUV broaches (depth < 0); the depth band term "
        "still applies"
    )


class EnvOptions(StrictModel):
    """Everything an environment is built from besides the task constants."""

    n_auvs: int = Field(2, ge=1, le=16, description="number of AUVs")
    sea: Literal["calm", "es", "ves"] = Field("es", description="sea preset")
    controller: str = Field("s-surface", description="low-level controller (registry name)")
    controller_gains: dict[str, Any] = Field(
        default_factory=dict, description="controller config overrides (validated)"
    )
    flow_every: int = Field(
        1, ge=1, le=10,
        description="evaluate the wave field at each vehicle every this many sub-steps, "
        "linearly interpolated in time between knots on the path predicted from its velocity "
        "(1: every sub-step, exact; 4 is faster and approximate: README, Performance). The "
        "Ideal mode always evaluates every sub-step",
    )
    usbl: bool = Field(False, description="observe USBL-estimated positions (from a USV)")
    noise: bool = Field(True, description="sensor noise on (False: the noiseless variant)")
    weights: dict[str, float] = Field(default_factory=dict, description="λ overrides")
    episode_s: float | None = Field(None, gt=0.0, description="episode length [s]; None: task's")
    task: dict[str, Any] = Field(default_factory=dict, description="task-config overrides")
    action: ActionScales = Field(default_factory=ActionScales)
    station: StationKeeping = Field(default_factory=StationKeeping)
    limits: Limits = Field(default_factory=Limits)
    vehicle: VehicleConfig = Field(default_factory=VehicleConfig)
    sensors: SensorsConfig = Field(default_factory=SensorsConfig)
    scales: ObservationScales = Field(default_factory=ObservationScales)


def build_options(**kwargs: Any) -> EnvOptions:
    """Validate flat environment options.

    Raises:
        ConfigError: an unknown option, ``n_auvs < 1``, an unknown sea preset or controller, or
            any invalid nested value; the message names the field.
    """
    sea = kwargs.get("sea", "es")
    if sea not in PRESETS:
        raise ConfigError("sea", f"unknown sea preset {sea!r}; choose one of {sorted(PRESETS)}")
    ctrl = kwargs.get("controller", "s-surface")
    if ctrl not in CONTROLLERS:
        raise ConfigError(
            "controller", f"unknown controller {ctrl!r}; registered: {', '.join(CONTROLLERS)}"
        )
    n = kwargs.get("n_auvs", 2)
    if isinstance(n, bool) or not isinstance(n, int) or n < 1:
        raise ConfigError("n_auvs", f"must be an integer >= 1, got {n!r}")
    return validate(EnvOptions, kwargs)
