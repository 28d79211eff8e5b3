"""The one controller interface, the packed reference, and the helpers every law shares.

A controller turns the batched vehicle state and a reference into actuator commands
``[rudder rad, stern plane rad, propeller rpm]`` (paper Sec. III-B, Eq. (6) for the reference).
Each controller has two faces:

* a Python object satisfying :class:`Controller` (config, state dataclass, ``reset``,
  ``__call__`` over a batch), used by experiments, tests and the LLM loop;
* an ``@njit`` per-vehicle law ``law(cp, cs, eta, nu, ua, ref, vw_meas, dt, uc_out)`` over packed
  gains ``cp`` (1-D float64) and one row ``cs`` of the controller state (mutated in place), which
  :mod:`auvlab.control.closed_loop` calls inside its fused sub-step kernel. The Python object calls
  the same law, so there is one definition of every control law.

Reference layout (``ref``, 1-D float64 of :data:`N_REF` per vehicle, built by
:func:`pack_reference`)::

    ref[REF_THETA]    theta_ref   pitch reference [rad] (paper Eq. (6)); positive nose up
    ref[REF_PSI_DOT]  psi_dot_ref yaw-rate reference [rad/s] (paper Eq. (6)); in heading mode the
                                  heading reference's rate, used as feed-forward
    ref[REF_N]        n_ref       propeller revolution reference [rpm] (paper Eq. (6))
    ref[REF_Z]        z_ref       depth reference [m], positive down (depth mode only)
    ref[REF_PSI]      psi_ref     heading reference [rad] (heading mode only)
    ref[REF_DEPTH_MODE]    1.0: track z_ref (outer depth loop), 0.0: track theta_ref
    ref[REF_HEADING_MODE]  1.0: track psi_ref, 0.0: track psi_dot_ref
    ref[REF_Z_DOT]    z_dot_ref   depth mode: the depth reference's rate [m/s], feed-forward

Controller state row (``cs``): ``cs[0]`` is 1.0 once the law has initialised its integrators and
reference models from the vehicle (``reset`` zeroes the row, so the next call starts afresh).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, ClassVar, Literal, Protocol, runtime_checkable

import numpy as np
from numba import njit
from pydantic import Field

from auvlab.config import StrictModel
from auvlab.errors import ConfigError
from auvlab.sim.polytrig import fma

__all__ = [
    "N_REF",
    "REF_THETA",
    "REF_PSI_DOT",
    "REF_N",
    "REF_Z",
    "REF_PSI",
    "REF_DEPTH_MODE",
    "REF_HEADING_MODE",
    "REF_Z_DOT",
    "Controller",
    "ControllerState",
    "LawController",
    "ActuatorLimits",
    "NominalModel",
    "PropellerConfig",
    "pack_reference",
    "validate_inputs",
    "wrap_angle",
    "clip",
    "depth_rate",
    "depth_rate_trig",
    "euler_rates",
    "euler_rates_trig",
    "water_in_body",
    "water_in_body_trig",
    "exp_stale",
    "same_float",
    "rate_limit",
    "integrate_heading",
    "propeller_command",
]

N_REF = 8
(REF_THETA, REF_PSI_DOT, REF_N, REF_Z, REF_PSI, REF_DEPTH_MODE, REF_HEADING_MODE,
 REF_Z_DOT) = range(N_REF)


# --------------------------------------------------------------------------------------------
# Shared configuration pieces
# --------------------------------------------------------------------------------------------
class ActuatorLimits(StrictModel):
    """Actuator limits of the REMUS 100 (paper Table I; PVS ``remus100.py``)."""

    delta_max: float = Field(
        math.radians(15.0), gt=0.0, le=math.radians(30.0),
        description="fin (rudder and stern-plane) limit [rad]; 15 deg (paper, PVS)",
    )
    n_max: float = Field(1525.0, gt=0.0, le=3000.0, description="propeller limit [rpm] (paper)")


class PropellerConfig(StrictModel):
    """Propeller command shaping: the rpm reference passes through a rate limit.

    Fossen advises against instantaneous rpm steps (PVS issue 17); the vehicle's own first-order
    propeller lag (T_n = 1 s) comes on top of this.
    """

    rpm_rate_max: float = Field(
        300.0, gt=0.0, le=1.0e5, description="rpm slew-rate limit [rpm/s] (0 to 1525 rpm in ~5 s)"
    )


class NominalModel(StrictModel):
    """The controller's nominal REMUS 100 model, used for feed-forward and the Delta-u term.

    Values follow Fossen (2021) Sec. 8.4.2 as coded in PVS ``remus100.py`` (prolate spheroid,
    L = 1.6 m, D = 0.19 m, rho = 1026 kg/m^3, Lamb's k-factors); they are the controller's own
    copy, not the simulator's, so a mismatch between model and plant is possible and intended.
    """

    rho: float = Field(1026.0, gt=900.0, le=1100.0, description="water density [kg/m^3]")
    fin_area: float = Field(
        0.0133, gt=0.0, le=0.1, description="area of one fin pair, 2 x 0.00665 [m^2] (PVS)"
    )
    cl_rudder: float = Field(0.5, gt=0.0, le=3.0, description="rudder lift coefficient (PVS)")
    cl_stern: float = Field(0.7, gt=0.0, le=3.0, description="stern-plane lift coefficient (PVS)")
    x_fin: float = Field(
        0.8, gt=0.0, le=2.0, description="fin lever arm behind the CO, L/2 [m] (PVS)"
    )
    bg_moment: float = Field(
        6.09, ge=0.0, le=100.0,
        description="metacentric restoring moment W z_g = 304.4 N x 0.02 m [N m] (PVS)",
    )
    yaw_damping: float = Field(
        6.9, ge=0.0, le=100.0,
        description=(
            "steady-turn yaw damping N(r) = (a + b U) r + c r|r|: a [N m s]; identified from "
            "steady turns of auvlab's REMUS 100 model (900-1525 rpm, 3-15 deg rudder), which "
            "include the sway-yaw coupling PVS's linear M_66/T_yaw = 7.45 misses"
        ),
    )
    yaw_damping_per_speed: float = Field(
        3.5, ge=0.0, le=100.0, description="b of the steady-turn yaw damping [N s^2]"
    )
    yaw_quadratic_damping: float = Field(
        133.0, ge=0.0, le=1000.0, description="c of the steady-turn yaw damping [N m s^2]"
    )
    current_frame: Literal["full", "pvs"] = Field(
        "full",
        description=(
            "how the ADCP current is resolved in body axes, as the plant does: 'full' "
            "nu_c = R(Theta)^T v_w; 'pvs' horizontal current rotated by yaw only"
        ),
    )
    u_min: float = Field(
        0.3, gt=0.0, le=2.0,
        description="speed floor of the feed-forward's fin effectiveness [m/s] (avoids 1/U^2)",
    )


# --------------------------------------------------------------------------------------------
# Interface
# --------------------------------------------------------------------------------------------
@dataclass(slots=True)
class ControllerState:
    """Per-vehicle controller state (integrators, filters, reference models).

    Attributes:
        data: (B, n_state) float64; row b is vehicle b's state, mutated in place by the law.
            Column 0 is the "initialised" flag (see module docstring).
    """

    data: np.ndarray

    @classmethod
    def zeros(cls, batch: int, n_state: int) -> ControllerState:
        """An uninitialised state for ``batch`` vehicles."""
        return cls(np.zeros((batch, n_state), dtype=np.float64))


@runtime_checkable
class Controller(Protocol):
    """What every low-level controller provides (STYLE rule 11).

    Attributes:
        name: registry key (``"s-surface"``, ``"pid"``, ``"pvs"``, ``"ideal"``).
        config: the validated, bounded gains (a :class:`~auvlab.config.StrictModel`).
        law: the ``@njit`` per-vehicle law ``law(cp, cs, eta, nu, ua, ref, vw_meas, dt, uc_out)``.
        n_state: number of state columns per vehicle.
        state: the current :class:`ControllerState`.
    """

    name: ClassVar[str]
    n_state: ClassVar[int]
    law: ClassVar[Any]
    config: Any
    state: ControllerState

    def packed(self) -> np.ndarray:
        """The gains packed for ``law`` (1-D float64)."""
        ...

    def reset(self, batch: int | None = None, mask: np.ndarray | None = None) -> None:
        """Forget integrators and reference models (all vehicles, or those in ``mask``)."""
        ...

    def __call__(
        self,
        eta: np.ndarray,
        nu: np.ndarray,
        u_actual: np.ndarray,
        ref: np.ndarray,
        vw_meas: np.ndarray | None = None,
        dt: float = 0.05,
    ) -> np.ndarray:
        """Actuator commands (B, 3) ``[rudder rad, stern rad, rpm]`` for one control step."""
        ...


class LawController:
    """Shared mechanics of the controllers that are an ``@njit`` law over packed gains.

    Subclasses set ``name``, ``n_state``, ``law`` (a numba dispatcher), ``config_type`` and
    implement :meth:`packed`. The batch call runs the same law the fused kernel runs.
    """

    name: ClassVar[str]
    n_state: ClassVar[int]
    law: ClassVar[Any]
    #: the law over lanes of vehicles, where one exists (the env kernels use it; bit for bit)
    lanes: ClassVar[Any] = None
    config_type: ClassVar[type[StrictModel]]

    def __init__(self, config: StrictModel | None = None, batch: int = 1, **gains: Any) -> None:
        from auvlab.config import validate

        if config is None:
            config = validate(self.config_type, gains, prefix=self.name)
        elif gains:
            data = {**config.model_dump(), **gains}
            config = validate(self.config_type, data, prefix=self.name)
        elif not isinstance(config, self.config_type):
            raise ConfigError(self.name, f"expected a {self.config_type.__name__}")
        self.config = config
        self._cp = self.packed()
        self.state = ControllerState.zeros(batch, self.n_state)

    def packed(self) -> np.ndarray:  # pragma: no cover - abstract
        """The gains packed for ``law`` (1-D float64)."""
        raise NotImplementedError

    def reset(self, batch: int | None = None, mask: np.ndarray | None = None) -> None:
        """Forget integrators and reference models.

        Args:
            batch: new batch size (all vehicles reset); None keeps the current one.
            mask: (B,) bool; reset only these vehicles.
        """
        if batch is not None:
            self.state = ControllerState.zeros(batch, self.n_state)
        elif mask is None:
            self.state.data[:] = 0.0
        else:
            self.state.data[np.asarray(mask, dtype=bool)] = 0.0

    def __call__(
        self,
        eta: np.ndarray,
        nu: np.ndarray,
        u_actual: np.ndarray,
        ref: np.ndarray,
        vw_meas: np.ndarray | None = None,
        dt: float = 0.05,
    ) -> np.ndarray:
        """Actuator commands for one control step of every vehicle.

        Args:
            eta: (B, 6) pose [m, m, m, rad, rad, rad] (NED, z down).
            nu: (B, 6) body velocity [m/s, rad/s] over ground.
            u_actual: (B, 3) actual [rudder rad, stern rad, rpm].
            ref: (B, N_REF) reference from :func:`pack_reference`.
            vw_meas: (B, 3) ADCP-measured NED water velocity [m/s]; None = still water.
            dt: control step [s].

        Returns:
            (B, 3) commanded ``[rudder rad, stern plane rad, propeller rpm]``.
        """
        eta, nu, ua, ref, vw = validate_inputs(eta, nu, u_actual, ref, vw_meas)
        b = eta.shape[0]
        if self.state.data.shape[0] != b:
            self.reset(batch=b)
        if not (dt > 0.0 and math.isfinite(dt)):
            raise ConfigError("dt", "control step must be a positive finite number of seconds")
        out = np.empty((b, 3), dtype=np.float64)
        _batch_law(self.law, self._cp, self.state.data, eta, nu, ua, ref, vw, dt, out)
        return out


# Not cached: numba's on-disk index for kernels keyed on a dispatcher-typed argument (the law)
# raised "ReferenceError: underlying object has vanished" on save after the laws' code changed
# (seen twice while developing). Compiling per process costs seconds and is always correct.
@njit
def _batch_law(law, cp, cs, eta, nu, ua, ref, vw, dt, out):  # type: ignore[no-untyped-def]
    for b in range(eta.shape[0]):
        law(cp, cs[b], eta[b], nu[b], ua[b], ref[b], vw[b], dt, out[b])


def pack_reference(
    batch: int,
    n: float | np.ndarray,
    theta: float | np.ndarray | None = None,
    psi_dot: float | np.ndarray | None = None,
    z: float | np.ndarray | None = None,
    psi: float | np.ndarray | None = None,
    psi_dot_ff: float | np.ndarray | None = None,
    z_dot_ff: float | np.ndarray | None = None,
) -> np.ndarray:
    """Build the (B, N_REF) reference array, rejecting NaN and out-of-range values.

    Give either ``theta`` (paper Eq. (6)) or ``z`` (depth mode), and either ``psi_dot``
    (paper Eq. (6)) or ``psi`` (heading mode, with optional rate feed-forward ``psi_dot_ff``).

    Args:
        batch: number of vehicles B.
        n: propeller reference [rpm], scalar or (B,).
        theta: pitch reference [rad], |theta| < pi/2.
        psi_dot: yaw-rate reference [rad/s].
        z: depth reference [m], positive down.
        psi: heading reference [rad] (any real; wrapped by the laws).
        psi_dot_ff: heading-mode rate feed-forward [rad/s].
        z_dot_ff: depth-mode depth-rate feed-forward [m/s].

    Returns:
        (B, N_REF) float64.

    Raises:
        ConfigError: a reference is NaN/inf, both or neither of a pair is given, or |theta| >= pi/2.
    """
    if (theta is None) == (z is None):
        raise ConfigError("reference", "give exactly one of theta (pitch) or z (depth)")
    if (psi_dot is None) == (psi is None):
        raise ConfigError("reference", "give exactly one of psi_dot (yaw rate) or psi (heading)")
    ref = np.zeros((batch, N_REF), dtype=np.float64)
    ref[:, REF_N] = _finite("reference.n", n, batch)
    if theta is not None:
        th = _finite("reference.theta", theta, batch)
        if np.any(np.abs(th) >= 0.5 * math.pi):
            raise ConfigError("reference.theta", "pitch reference must satisfy |theta| < pi/2 rad")
        ref[:, REF_THETA] = th
    else:
        ref[:, REF_Z] = _finite("reference.z", z, batch)
        ref[:, REF_DEPTH_MODE] = 1.0
        if z_dot_ff is not None:
            ref[:, REF_Z_DOT] = _finite("reference.z_dot_ff", z_dot_ff, batch)
    if psi_dot is not None:
        ref[:, REF_PSI_DOT] = _finite("reference.psi_dot", psi_dot, batch)
    else:
        ref[:, REF_PSI] = _finite("reference.psi", psi, batch)
        ref[:, REF_HEADING_MODE] = 1.0
        if psi_dot_ff is not None:
            ref[:, REF_PSI_DOT] = _finite("reference.psi_dot_ff", psi_dot_ff, batch)
    return ref


def _finite(field: str, value: float | np.ndarray, batch: int) -> np.ndarray:
    arr = np.broadcast_to(np.asarray(value, dtype=np.float64), (batch,))
    if not np.all(np.isfinite(arr)):
        raise ConfigError(field, "reference must be finite (got NaN or inf)")
    return arr


def validate_inputs(
    eta: np.ndarray, nu: np.ndarray, u_actual: np.ndarray, ref: np.ndarray,
    vw_meas: np.ndarray | None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Check shapes and finiteness of a controller call; return contiguous float64 arrays.

    Raises:
        ConfigError: wrong shapes, or a NaN/inf reference or measured water velocity.
    """
    eta = np.ascontiguousarray(eta, dtype=np.float64)
    nu = np.ascontiguousarray(nu, dtype=np.float64)
    ua = np.ascontiguousarray(u_actual, dtype=np.float64)
    ref = np.ascontiguousarray(ref, dtype=np.float64)
    b = eta.shape[0]
    for name, arr, cols in (("eta", eta, 6), ("nu", nu, 6), ("u_actual", ua, 3),
                            ("reference", ref, N_REF)):
        if arr.ndim != 2 or arr.shape != (b, cols):
            raise ConfigError(name, f"expected shape ({b}, {cols}), got {arr.shape}")
    if not np.all(np.isfinite(ref)):
        raise ConfigError("reference", "reference must be finite (got NaN or inf)")
    if vw_meas is None:
        vw = np.zeros((b, 3), dtype=np.float64)
    else:
        vw = np.ascontiguousarray(vw_meas, dtype=np.float64)
        if vw.shape != (b, 3):
            raise ConfigError("vw_meas", f"expected shape ({b}, 3), got {vw.shape}")
        if not np.all(np.isfinite(vw)):
            raise ConfigError("vw_meas", "measured water velocity must be finite")
    return eta, nu, ua, ref, vw


# --------------------------------------------------------------------------------------------
# Small njit helpers shared by the laws
# --------------------------------------------------------------------------------------------
_TWO_PI = 2.0 * math.pi


@njit(cache=True, inline="always")
def wrap_angle(a: float, lanes: bool = False) -> float:
    """Smallest signed angle, Fossen (2021) ``ssa``: maps a [rad] to [-pi, pi).

    Equal bit for bit to ``(a + pi) % (2 pi) - pi``, only cheaper. Python's (and numba's) float
    ``x % 2pi`` is ``fmod(x, 2pi)`` (exact) shifted by 2pi when its sign differs from 2pi's: for
    0 <= x < 2pi that is x itself, for -2pi < x < 0 it is x + 2pi. Those two cases, every angle
    difference the laws form, are computed directly; numba's ``%`` is an out-of-line fmod call
    that cost ~9 ns of a ~10 ns wrap, several wraps a control step. Anything else (|a| > 3pi, the
    boundaries, NaN, inf) takes the general ``%``; with ``lanes`` (a constant: in a loop LLVM
    vectorises, where the fmod call would run for every lane) :func:`mod_two_pi`, the same bits
    for |a| below ~1e15.
    """
    x = a + math.pi
    if 0.0 <= x < _TWO_PI:
        return x - math.pi
    if -_TWO_PI < x < 0.0:
        return (x + _TWO_PI) - math.pi
    return (mod_two_pi(x) if lanes else x % _TWO_PI) - math.pi


@njit(cache=True, inline="always")
def mod_two_pi(x: float) -> float:
    """numba's float ``x % (2 pi)`` bit for bit for |x| < 2^50 (and NaN for inf and NaN),
    without the fmod call: vectorisable.

    fmod(x, y) = x - q y for the integer q = trunc(x / y) is exact (representable), and one FMA
    computes it with one rounding, so exactly; ``x / y`` rounded may make q one too large or
    too small, which the comparisons undo (adding or removing y is exact there too). Then
    Python's sign rule: a negative remainder gets y added, a zero one is +0.0.
    """
    q = np.trunc(x / _TWO_PI)
    r = fma(-q, _TWO_PI, x)
    if x >= 0.0:
        r = r + _TWO_PI if r < 0.0 else (r - _TWO_PI if r >= _TWO_PI else r)
    else:
        r = r - _TWO_PI if r > 0.0 else (r + _TWO_PI if r <= -_TWO_PI else r)
    if r == 0.0:
        return 0.0
    return r + _TWO_PI if r < 0.0 else r


@njit(cache=True, inline="always")
def clip(x: float, lo: float, hi: float) -> float:
    """``min(max(x, lo), hi)`` (NaN stays NaN)."""
    return min(max(x, lo), hi)


# The kinematic helpers come in two forms: one taking eta (and nu), which computes the sines and
# cosines of the attitude itself, and a ``*_trig`` form taking them precomputed. A law that needs
# several of them computes cos/sin(phi, theta, psi) once and calls the ``*_trig`` forms (a sin or
# cos is ~5 ns, and the S-surface law used to evaluate 13 of them per step); the eta forms call
# the same ``*_trig`` code, so both give the same bits.
@njit(cache=True, inline="always")
def depth_rate_trig(
    cphi: float, sphi: float, cth: float, sth: float, u: float, v: float, w: float
) -> float:
    """:func:`depth_rate` from cos/sin of roll and pitch and the body velocity (u, v, w)."""
    return -sth * u + cth * sphi * v + cth * cphi * w


@njit(cache=True, inline="always")
def depth_rate(eta: np.ndarray, nu: np.ndarray) -> float:
    """Depth rate z_dot = third row of J_1(Theta) nu_1 (Fossen 2021 Eq. 2.18) [m/s]."""
    phi = eta[3]
    theta = eta[4]
    return depth_rate_trig(math.cos(phi), math.sin(phi), math.cos(theta), math.sin(theta),
                           nu[0], nu[1], nu[2])


@njit(cache=True, inline="always")
def euler_rates_trig(
    cphi: float, sphi: float, cth: float, q: float, r: float
) -> tuple[float, float]:
    """:func:`euler_rates` from cos/sin of roll, cos of pitch and the body rates q, r."""
    theta_dot = q * cphi - r * sphi
    psi_dot = (q * sphi + r * cphi) / max(cth, 1e-3)
    return theta_dot, psi_dot


@njit(cache=True, inline="always")
def euler_rates(eta: np.ndarray, nu: np.ndarray) -> tuple[float, float]:
    """Pitch and yaw rates (theta_dot, psi_dot) [rad/s] from the body rates q, r.

    Rows 2 and 3 of T(Theta) (Fossen 2021 Eq. 2.29), which do not involve p; cos(theta) is
    floored at 1e-3 so psi_dot stays finite near +-90 deg pitch.
    """
    phi = eta[3]
    return euler_rates_trig(math.cos(phi), math.sin(phi), math.cos(eta[4]), nu[4], nu[5])


@njit(cache=True, inline="always")
def water_in_body_trig(
    cphi: float, sphi: float, cth: float, sth: float, cpsi: float, spsi: float,
    vn: float, ve: float, vd: float, full: bool,
) -> tuple[float, float, float]:
    """:func:`water_in_body` from cos/sin of the Euler angles and the NED water velocity.

    With ``full`` False only ``cpsi`` and ``spsi`` are read (the others may be anything).
    """
    if not full:
        return cpsi * vn + spsi * ve, -spsi * vn + cpsi * ve, 0.0
    # columns of R = R_z(psi) R_y(theta) R_x(phi); R^T v is the row-wise dot product
    u = cpsi * cth * vn + spsi * cth * ve - sth * vd
    v = ((cpsi * sth * sphi - spsi * cphi) * vn + (spsi * sth * sphi + cpsi * cphi) * ve
         + cth * sphi * vd)
    w = ((cpsi * sth * cphi + spsi * sphi) * vn + (spsi * sth * cphi - cpsi * sphi) * ve
         + cth * cphi * vd)
    return u, v, w


@njit(cache=True, inline="always")
def water_in_body(eta: np.ndarray, vw: np.ndarray, full: bool) -> tuple[float, float, float]:
    """Water velocity in body axes [m/s].

    Args:
        eta: (6,) pose [x, y, z, phi, theta, psi].
        vw: (3,) NED water velocity [m/s].
        full: True: nu_c = R(Theta)^T v_w (Fossen 2021 Eq. 2.18/10.7); False: PVS's convention,
            the horizontal current rotated by yaw only and no vertical component.
    """
    cpsi, spsi = math.cos(eta[5]), math.sin(eta[5])
    if not full:
        return water_in_body_trig(1.0, 0.0, 1.0, 0.0, cpsi, spsi, vw[0], vw[1], vw[2], False)
    return water_in_body_trig(math.cos(eta[3]), math.sin(eta[3]), math.cos(eta[4]),
                              math.sin(eta[4]), cpsi, spsi, vw[0], vw[1], vw[2], True)


@njit(cache=True, inline="always")
def exp_stale(x: float, x_prev: float, e_prev: float) -> bool:
    """Whether a memoised ``e_prev = exp(x_prev)`` is not ``exp(x)`` (so exp must be called).

    The laws' filter constants ``exp(-dt / T)`` depend only on the sub-step and a gain, which
    change rarely, yet an exp is ~5-20 ns of a control step. A law keeps the pair
    ``(x, exp(x))`` in its state row and calls ``math.exp`` only when this is True, so the value it
    uses is bit for bit ``math.exp(x)``. A zeroed row (after ``reset``) holds ``e_prev = 0``,
    never an exp of a finite-range argument, so it is recomputed.

    The law stores the new pair inside the ``if`` (not with the rest of its state at the end): a
    branch holding nothing but the exp is "speculated" by LLVM into an unconditional exp and a
    select, which would make the memo useless; a store cannot be speculated.
    """
    return not (x == x_prev and e_prev > 0.0)


@njit(cache=True, inline="always")
def same_float(a: float, b: float) -> bool:
    """Whether ``a`` and ``b`` are the same float64 bit for bit (NaN is never the same; -0.0 is
    not 0.0): the key test of a memo whose value is a pure function of the key, such as
    :func:`~auvlab.sim.polytrig.sincos_poly` (a memo keyed on ``==`` alone could return sin(0.0)
    for -0.0). Store the new pair inside the miss branch, as for :func:`exp_stale`."""
    return a == b and math.copysign(1.0, a) == math.copysign(1.0, b)


@njit(cache=True, inline="always")
def rate_limit(x: float, target: float, rate: float, dt: float) -> float:
    """Move x towards target by at most rate*dt."""
    step = rate * dt
    d = target - x
    if d > step:
        return x + step
    if d < -step:
        return x - step
    return target


@njit(cache=True, inline="always")
def integrate_heading(
    psi_d: float, psi: float, rate: float, e_max: float, dt: float, lanes: bool = False
) -> tuple[float, float]:
    """One step of a heading reference integrated from a rate, kept near the vehicle.

    The error ``e = clip(ssa(psi_d - psi), +-e_max)`` bounds the reference to ``e_max`` of the
    heading (anti-windup: a turn the vehicle cannot follow does not wind up), then the reference
    advances by ``dt * rate``.

    Args:
        psi_d: heading reference before the step [rad]. psi: vehicle heading [rad].
        rate: reference rate [rad/s]. e_max: bound on |psi_d - psi| [rad]. dt: step [s].
        lanes: see :func:`wrap_angle`.

    Returns:
        ``(e, psi_d_next)``: the bounded error [rad] and the next reference, wrapped [rad].
    """
    e = clip(wrap_angle(psi_d - psi, lanes), -e_max, e_max)
    return e, wrap_angle(psi + e + dt * rate, lanes)


@njit(cache=True, inline="always")
def propeller_command(n_prev: float, n_ref: float, n_max: float, rate: float, dt: float) -> float:
    """Propeller command [rpm]: ``n_ref`` clipped to [0, n_max], then slew-limited from ``n_prev``.

    Every law ends with this (:class:`PropellerConfig`); the result is the law's new rpm state.
    """
    return rate_limit(n_prev, clip(n_ref, 0.0, n_max), rate, dt)
