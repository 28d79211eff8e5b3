"""Electrical power of an AUV: the EC metric of Table II and the energy reward term.

Two models, chosen by :attr:`EnergyParams.model`:

``"drag_fit"`` (default; paper ref. [44] as coded in the authors' demo, ``posit_change``)
    ``P(V) = ½ · C · S · V³ / η(V) + P_hotel`` with ``C = 0.7``, ``S = 60``,
    ``η(V) = −0.081 V³ + 0.215 V² − 0.01 V + 0.541`` and ``P_hotel = 15 W``; V [m/s] is the speed
    through the water (the demo used the ground speed, so a current pushing the AUV raised its
    "energy"; the caller passes ``‖ν_r[0:3]‖`` here). While hovering (holding station at a node)
    the power is a constant 105 W. Values: 46.6 / 111.2 / 244.2 / 396.5 W at 1 / 1.5 / 2 /
    2.3 m/s. The cubic fit of η drops to 0.26 at 3 m/s and crosses zero near 3.3 m/s, outside
    the REMUS 100 envelope; η is floored at ``efficiency_floor`` so that a vehicle swept along by
    a very extreme sea still gets a finite, large power.

``"propeller"`` (an option; inputs from the vehicle model)
    Shaft power from the propeller torque Q [N m] and rate n [rpm]:
    ``P_shaft = |Q · 2π n / 60|``; or, equivalently for the thrust side, thrust T [N] times
    advance speed V_a [m/s] divided by the open-water efficiency η_0:
    ``P_shaft = |T · V_a| / η_0`` (Carlton, "Marine Propellers and Propulsion", Ch. 6:
    η_0 = T V_a / (2π n Q)). Electrical power ``P = P_shaft / η_motor + P_hotel``. Hovering
    uses the same formula (the vehicle model supplies the torque it needs to hold station).
"""

from __future__ import annotations

from typing import Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray
from pydantic import Field

from auvlab.config import StrictModel
from auvlab.errors import ConfigError

__all__ = [
    "EnergyParams",
    "propulsive_efficiency",
    "drag_fit_power",
    "shaft_power_from_torque",
    "shaft_power_from_thrust",
    "electrical_power",
]


class EnergyParams(StrictModel):
    """Power model of one AUV (defaults: the demo code's constants, FACTS.md)."""

    model: Literal["drag_fit", "propeller"] = Field(
        "drag_fit", description="drag_fit: P(V) fit of ref. [44]; propeller: torque × rate"
    )
    drag_coefficient: float = Field(0.7, gt=0.0, description="C in ½ C S V³ (demo code)")
    drag_area: float = Field(60.0, gt=0.0, description="S in ½ C S V³ (demo code, lumped)")
    efficiency_coeffs: tuple[float, float, float, float] = Field(
        (-0.081, 0.215, -0.01, 0.541),
        description="η(V) = c3 V³ + c2 V² + c1 V + c0, given as (c3, c2, c1, c0) (demo code)",
    )
    efficiency_floor: float = Field(
        0.25, gt=0.0, le=1.0, description="lower bound on η(V) beyond the fit's range [-]"
    )
    hotel_power_w: float = Field(15.0, ge=0.0, description="sensors and electronics [W]")
    hover_power_w: float = Field(
        105.0, ge=0.0, description="drag_fit model: power while holding station (demo: 90 + 15) [W]"
    )
    motor_efficiency: float = Field(
        0.8, gt=0.0, le=1.0, description="propeller model: electrical -> shaft efficiency [-]"
    )


def propulsive_efficiency(params: EnergyParams, speed_mps: ArrayLike) -> NDArray[np.float64]:
    """η(V) of the drag-fit model, floored at ``params.efficiency_floor``; any shape [-]."""
    v = np.asarray(speed_mps, dtype=np.float64)
    c3, c2, c1, c0 = params.efficiency_coeffs
    return np.maximum(((c3 * v + c2) * v + c1) * v + c0, params.efficiency_floor)


def drag_fit_power(
    params: EnergyParams, speed_mps: ArrayLike, hovering: ArrayLike | None = None
) -> NDArray[np.float64]:
    """Electrical power of the drag-fit model [W].

    Args:
        params: energy model constants.
        speed_mps: speed through the water V ≥ 0 [m/s], any shape.
        hovering: optional bool mask of the same (or broadcastable) shape; where true the power
            is ``params.hover_power_w``.

    Returns:
        ``½ C S V³ / η(V) + P_hotel`` [W], the broadcast shape of the inputs.
    """
    v = np.abs(np.asarray(speed_mps, dtype=np.float64))
    drag = 0.5 * params.drag_coefficient * params.drag_area * v**3
    power = drag / propulsive_efficiency(params, v) + params.hotel_power_w
    if hovering is None:
        return power
    return np.where(np.asarray(hovering, dtype=bool), params.hover_power_w, power)


def shaft_power_from_torque(torque_nm: ArrayLike, n_rpm: ArrayLike) -> NDArray[np.float64]:
    """Propeller shaft power ``|Q · 2π n / 60|`` [W]; torque [N m], rate [rpm], any shape."""
    q = np.asarray(torque_nm, dtype=np.float64)
    n = np.asarray(n_rpm, dtype=np.float64)
    return np.abs(q * (2.0 * np.pi / 60.0) * n)


def shaft_power_from_thrust(
    thrust_n: ArrayLike, advance_speed_mps: ArrayLike, open_water_efficiency: ArrayLike
) -> NDArray[np.float64]:
    """Propeller shaft power ``|T · V_a| / η_0`` [W]; T [N], V_a [m/s], η_0 in (0, 1]."""
    t = np.asarray(thrust_n, dtype=np.float64)
    va = np.asarray(advance_speed_mps, dtype=np.float64)
    return np.abs(t * va) / np.asarray(open_water_efficiency, dtype=np.float64)


def electrical_power(
    params: EnergyParams,
    *,
    speed_mps: ArrayLike | None = None,
    hovering: ArrayLike | None = None,
    torque_nm: ArrayLike | None = None,
    n_rpm: ArrayLike | None = None,
) -> NDArray[np.float64]:
    """Electrical power of the configured model [W], any (broadcast) shape.

    Args:
        params: energy model; ``params.model`` selects which inputs are needed.
        speed_mps: drag_fit: speed through the water [m/s].
        hovering: drag_fit: bool mask, true while holding station at a node.
        torque_nm: propeller: propeller torque Q [N m].
        n_rpm: propeller: propeller rate n [rpm].

    Raises:
        ConfigError: a required input of the selected model is missing (names the model field).
    """
    if params.model == "drag_fit":
        if speed_mps is None:
            raise ConfigError("energy.model", "drag_fit needs speed_mps")
        return drag_fit_power(params, speed_mps, hovering)
    if torque_nm is None or n_rpm is None:
        raise ConfigError("energy.model", "propeller needs torque_nm and n_rpm")
    return shaft_power_from_torque(torque_nm, n_rpm) / params.motor_efficiency + (
        params.hotel_power_w
    )
