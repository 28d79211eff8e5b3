"""REMUS 100 six-degree-of-freedom model, batch first, with a numpy and a numba backend.

The vehicle: a cylinder-shaped AUV 1.6 m long and 0.19 m in diameter, 31.9 kg, steered by a tail
rudder and stern planes (+-15 deg) and driven by a propeller (<= 1525 rpm; the model reaches
2.55 m/s at 1525 rpm in still water; PVS quotes 2.5 m/s, the paper 2.3 m/s). Inputs
``u = [delta_r rad, delta_s rad, n rpm]``.

Equations (Fossen 2021, Sec. 8.4.2, the model of PVS ``remus100.py``, MIT, commit c717e07)::

    nu_r = nu - nu_c                                      (relative velocity, Eq. 10.1)
    M nu_r_dot + C(nu_r) nu_r + D(nu_r) nu_r + g(eta) = tau + tau_liftdrag + tau_crossflow
    nu_dot = nu_c_dot + nu_r_dot,     eta_dot = J(eta) nu  (Eq. 2.40)

with ``M = M_RB + M_A`` (prolate-spheroid rigid body moved from CG to CO with ``H(r_bg)``, Lamb's
k-factors for added mass), ``C = C_RB + C_A`` from :func:`~auvlab.sim.gnc.m2c` with PVS's eight
destabilising ``C_A`` entries set to zero, linear damping whose surge/sway terms fade as
``exp(-3 U_r)``, cross-flow drag by strip theory, hull lift/drag of a low-aspect-ratio wing,
rudder/stern-plane lift and drag, restoring forces and a propeller with linear ``K_T(J_a)``,
``K_Q(J_a)`` (Wageningen B3-0.718, Allen et al. 2000).

**Water velocity.** ``v_water`` is a (B, 3) NED velocity per vehicle and sub-step, supplied by the
caller (the sea module); it enters only through ``nu_r``. ``current_frame="full"`` (the default)
resolves it in the body frame with the full rotation, ``nu_c = R(Theta)^T v_water``, including a
vertical component, and uses ``nu_c_dot = nu_c x omega`` (a NED-constant flow seen from a frame
rotating with ``omega``). It is the default because the sea supplies 3-D water velocities that
vary along the path and the AUV pitches and rolls in waves, where PVS's yaw-only rotation
projects the flow wrongly. ``current_frame="pvs"`` reproduces PVS: the horizontal part is rotated
by yaw only (``u_c = V cos(beta - psi)``, ``v_c = V sin(beta - psi)``), the vertical part is
ignored, ``nu_c_dot = [r v_c, -r u_c, 0, 0, 0, 0]``. Both neglect the time and space derivative of
the flow itself (PVS assumes a constant current); the two agree at zero roll and pitch.

**Free surface** (``surface=True``, default; off in PVS-exact mode). PVS has no surface: a
broaching vehicle keeps its full buoyancy in air. auvlab scales buoyancy, every hydrodynamic load
(fins, propeller, hull lift/drag, cross-flow, linear damping) and the water velocity by the
submerged fraction ``f`` of the hull's circular section at the CO depth
(:func:`~auvlab.sim.vehicle.kernels.surface_fraction`); above the water only gravity and rigid-body
inertia act, so a broaching vehicle falls back. Added mass is kept (a stated simplification).

**Integration.** ``integrator="euler"`` is PVS's ``mainLoop`` order: forward Euler on ``nu`` and
the actuators (``dynamics``), then ``eta += dt J(eta) nu_next`` (``attitudeEuler``).
``"rk4"`` is classical Runge-Kutta on the full state. Euler angles are not wrapped.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from auvlab.errors import ConfigError
from auvlab.sim import gnc
from auvlab.sim.vehicle import kernels
from auvlab.sim.vehicle.actuators import actuator_rates, saturate
from auvlab.sim.vehicle.params import Remus100Params, VehicleConfig

__all__ = [
    "VehicleState",
    "Remus100Params",
    "VehicleConfig",
    "quaternion",
    "surface_fraction",
    "rates_numpy",
    "step",
    "step_numpy",
    "step_numba",
    "as_batch",
    "check_n_sub",
    "integrator_code",
    "BACKENDS",
    "SERIAL_BELOW",
]

FloatArray = NDArray[np.float64]

#: Batches smaller than this run on one thread in the numba backend (threads only cost there).
SERIAL_BELOW = 64

# PVS zeroes these C_A entries: "CA-terms in roll, pitch and yaw can destabilize the model if
# quadratic rotational damping is missing" (Munk moment in yaw, pitch quadratic terms).
_CA_ZEROED = ((4, 0), (0, 4), (4, 2), (2, 4), (5, 0), (0, 5), (5, 1), (1, 5))


@dataclass(frozen=True, slots=True)
class VehicleState:
    """State of a batch of REMUS 100 vehicles (a frozen value; steps return a new one).

    Attributes:
        eta: (B, 6) NED position ``[N, E, D]`` [m] (D positive down) and Euler angles
            ``[phi, theta, psi]`` [rad].
        nu: (B, 6) body velocities ``[u, v, w]`` [m/s] and ``[p, q, r]`` [rad/s].
        u_actual: (B, 3) actual actuators ``[rudder rad, stern plane rad, propeller rpm]``.
    """

    eta: FloatArray
    nu: FloatArray
    u_actual: FloatArray

    @classmethod
    def create(cls, eta: ArrayLike, nu: ArrayLike | None = None,
               u_actual: ArrayLike | None = None) -> VehicleState:
        """Build a state from array-likes (1-D inputs become a batch of one).

        Raises:
            ConfigError: a shape is not (B, 6) / (B, 6) / (B, 3) with a common B.
        """
        e = np.atleast_2d(np.asarray(eta, dtype=np.float64)).copy()
        B = e.shape[0]
        n = np.zeros((B, 6)) if nu is None else np.atleast_2d(np.asarray(nu, np.float64)).copy()
        a = (np.zeros((B, 3)) if u_actual is None
             else np.atleast_2d(np.asarray(u_actual, np.float64)).copy())
        for name, arr, k in (("eta", e, 6), ("nu", n, 6), ("u_actual", a, 3)):
            if arr.ndim != 2 or arr.shape != (B, k):
                raise ConfigError(f"state.{name}", f"shape {arr.shape}, expected ({B}, {k})")
        return cls(e, n, a)

    @classmethod
    def zeros(cls, batch: int, depth: float = 0.0) -> VehicleState:
        """``batch`` vehicles at rest at ``depth`` [m], level, heading north, actuators zero."""
        eta = np.zeros((batch, 6))
        eta[:, 2] = depth
        return cls(eta, np.zeros((batch, 6)), np.zeros((batch, 3)))

    @property
    def batch(self) -> int:
        """Number of vehicles B."""
        return int(self.eta.shape[0])

    @property
    def quaternion(self) -> FloatArray:
        """(B, 4) unit quaternion ``[eta, eps1, eps2, eps3]`` of the attitude (scalar >= 0)."""
        return quaternion(self.eta)


def quaternion(eta: ArrayLike) -> FloatArray:
    """Unit quaternion of the attitude in ``eta`` (see :func:`auvlab.sim.gnc.euler_to_quaternion`).

    Args:
        eta: (B, 6) generalized position [m, rad].

    Returns:
        (B, 4) unit quaternions, scalar first.
    """
    return gnc.euler_to_quaternion(eta)


def surface_fraction(params: Remus100Params, z: ArrayLike) -> FloatArray:
    """Submerged fraction of the hull cross-section at CO depth ``z``.

    Args:
        params: constants (``diam``) and config (``surface``).
        z: (B,) depth of the CO [m], positive down.

    Returns:
        (B,) fraction in [0, 1]; 1 everywhere when the surface model is off.
    """
    z = np.asarray(z, dtype=np.float64)
    if not params.config.surface:
        return np.ones_like(z)
    r = params.diam / 2.0
    c = np.clip(-z / r, -1.0, 1.0)
    return (np.arccos(c) - c * np.sqrt(1.0 - c * c)) / np.pi


def _water_in_body(params: Remus100Params, eta: FloatArray, nu: FloatArray,
                   v_water: FloatArray, f: FloatArray) -> tuple[FloatArray, FloatArray]:
    """(B, 6) ``nu_c`` and its derivative ``nu_c_dot`` in the body frame."""
    B = eta.shape[0]
    nu_c = np.zeros((B, 6))
    dnu_c = np.zeros((B, 6))
    if params.config.current_frame == "full":
        R = gnc.Rzyx(eta[:, 3], eta[:, 4], eta[:, 5])
        nu_c[:, 0:3] = f[:, None] * np.einsum("bji,bj->bi", R, v_water)
        dnu_c[:, 0:3] = np.cross(nu_c[:, 0:3], nu[:, 3:6])  # -omega x nu_c
    else:
        psi = eta[:, 5]
        c, s = np.cos(psi), np.sin(psi)
        nu_c[:, 0] = f * (c * v_water[:, 0] + s * v_water[:, 1])
        nu_c[:, 1] = f * (-s * v_water[:, 0] + c * v_water[:, 1])
        dnu_c[:, 0] = nu[:, 5] * nu_c[:, 1]
        dnu_c[:, 1] = -nu[:, 5] * nu_c[:, 0]
    return nu_c, dnu_c


def _propeller(params: Remus100Params, n: FloatArray, U: FloatArray
               ) -> tuple[FloatArray, FloatArray]:
    """Thrust [N] and roll moment [N m] (Allen et al. 2000; PVS), linear in ``Ja`` ahead only."""
    D = params.D_prop
    n_rps = n / 60.0
    an = np.abs(n_rps)
    va = params.wake_factor * U
    ahead = n_rps > 0.0
    kt = params.KT_0 * an * n_rps + np.where(
        ahead, (params.KT_max - params.KT_0) / params.Ja_max * (va / D) * an, 0.0)
    kq = params.KQ_0 * an * n_rps + np.where(
        ahead, (params.KQ_max - params.KQ_0) / params.Ja_max * (va / D) * an, 0.0)
    return params.rho * D**4 * kt, params.rho * D**5 * kq


def _lift_drag(params: Remus100Params, nu_r: FloatArray, U_r: FloatArray) -> FloatArray:
    """Hull lift and drag as a wing of span ``diam`` (Beard and McLain 2012; PVS), (B, 6)."""
    alpha = np.arctan2(nu_r[:, 2], nu_r[:, 0])
    AR = params.aspect_ratio
    CL = params.CL_alpha * alpha
    CD = params.CD_0 + CL**2 / (np.pi * params.oswald_e * AR)
    q = 0.5 * params.rho * U_r**2 * params.S
    F_drag, F_lift = q * CD, q * CL
    tau = np.zeros((nu_r.shape[0], 6))
    tau[:, 0] = np.cos(alpha) * (-F_drag) - np.sin(alpha) * (-F_lift)
    tau[:, 2] = np.sin(alpha) * (-F_drag) + np.cos(alpha) * (-F_lift)
    return tau


def _cross_flow(params: Remus100Params, nu_r: FloatArray) -> FloatArray:
    """Cross-flow drag by strip theory (Fossen 2021, Eq. 6.114; PVS crossFlowDrag), (B, 6)."""
    n = params.n_strips
    dx = params.L / n
    x = -params.L / 2.0 + dx * np.arange(n + 1)
    s = nu_r[:, 1:2] + x[None, :] * nu_r[:, 5:6]
    ucf = np.abs(s) * s
    k = 0.5 * params.rho * params.diam * params.Cd_2D * dx
    tau = np.zeros((nu_r.shape[0], 6))
    tau[:, 1] = -k * ucf.sum(axis=1)
    tau[:, 5] = -k * (ucf * x[None, :]).sum(axis=1)
    return tau


def _restoring(params: Remus100Params, eta: FloatArray, f: FloatArray) -> FloatArray:
    """Restoring forces ``g(eta)`` with buoyancy ``f B`` (Fossen 2021, Eq. 4.6), (B, 6)."""
    W = params.W
    Bf = f * params.B
    sth, cth = np.sin(eta[:, 4]), np.cos(eta[:, 4])
    sphi, cphi = np.sin(eta[:, 3]), np.cos(eta[:, 3])
    mz = params.z_g * W - params.z_b * Bf
    g = np.zeros((eta.shape[0], 6))
    g[:, 0] = (W - Bf) * sth
    g[:, 1] = -(W - Bf) * cth * sphi
    g[:, 2] = -(W - Bf) * cth * cphi
    g[:, 3] = mz * cth * sphi
    g[:, 4] = mz * sth
    return g


def rates_numpy(params: Remus100Params, eta: FloatArray, nu: FloatArray, u_actual: FloatArray,
                u_control: FloatArray, v_water: FloatArray
                ) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Right-hand side of the model in matrix form (the readable reference of the kernels).

    Args:
        params: constants and config.
        eta: (B, 6) [m, rad]. nu: (B, 6) [m/s, rad/s]. u_actual: (B, 3) [rad, rad, rpm].
        u_control: (B, 3) commands. v_water: (B, 3) water velocity in NED [m/s].

    Returns:
        ``(nu_dot (B, 6) [m/s^2, rad/s^2], u_dot (B, 3) [rad/s, rad/s, rpm/s],
        u_sat (B, 3))``, ``u_sat`` being the saturated actual actuators the forces used.
    """
    f = surface_fraction(params, eta[:, 2])
    nu_c, dnu_c = _water_in_body(params, eta, nu, v_water, f)
    nu_r = nu - nu_c
    U = np.sqrt(np.sum(nu[:, 0:3] ** 2, axis=1))
    U_r = np.sqrt(np.sum(nu_r[:, 0:3] ** 2, axis=1))
    u_sat = saturate(params, u_actual)
    delta_r, delta_s, n = u_sat[:, 0], u_sat[:, 1], u_sat[:, 2]

    X_prop, K_prop = _propeller(params, n, U)

    C = gnc.m2c(params.M_RB, nu_r)
    CA = gnc.m2c(params.M_A, nu_r)
    for i, j in _CA_ZEROED:
        CA[:, i, j] = 0.0
    C = C + CA
    D = np.zeros((eta.shape[0], 6, 6))
    idx = np.arange(6)
    D[:, idx, idx] = params.D_lin
    fade = np.exp(-params.damp_decay * U_r)
    D[:, 0, 0] *= fade
    D[:, 1, 1] *= fade

    U_rh2 = nu_r[:, 0] ** 2 + nu_r[:, 1] ** 2
    U_rv2 = nu_r[:, 0] ** 2 + nu_r[:, 2] ** 2
    half_rho = 0.5 * params.rho
    A_fin = 2.0 * params.S_fin
    X_r = -half_rho * U_rh2 * A_fin * params.CL_delta_r * delta_r**2
    X_s = -half_rho * U_rv2 * A_fin * params.CL_delta_s * delta_s**2
    Y_r = -half_rho * U_rh2 * A_fin * params.CL_delta_r * delta_r
    Z_s = -half_rho * U_rv2 * A_fin * params.CL_delta_s * delta_s
    x_fin = -params.L / 2.0
    tau = np.stack([(1.0 - params.t_prop) * X_prop + X_r + X_s, Y_r, Z_s,
                    params.torque_scale * K_prop, -x_fin * Z_s, x_fin * Y_r], axis=1)

    hydro = (tau + _lift_drag(params, nu_r, U_r) + _cross_flow(params, nu_r)
             - np.einsum("bij,bj->bi", D, nu_r))
    tau_sum = (f[:, None] * hydro - np.einsum("bij,bj->bi", C, nu_r)
               - _restoring(params, eta, f))
    nu_dot = dnu_c + tau_sum @ params.M_inv.T
    return nu_dot, actuator_rates(params, u_sat, u_control), u_sat


def as_batch(x: ArrayLike, B: int, k: int, name: str) -> FloatArray:
    """``x`` as a contiguous (B, k) float64 array; a (k,) row is broadcast to every vehicle.

    Raises:
        ConfigError: naming ``name`` when the shape is neither (B, k) nor (k,).
    """
    a = np.asarray(x, dtype=np.float64)
    if a.ndim == 1:
        a = a[None, :]
    if a.shape == (1, k) and B != 1:
        a = np.broadcast_to(a, (B, k))
    if a.shape != (B, k):
        raise ConfigError(name, f"shape {np.shape(x)}, expected ({B}, {k}) or ({k},)")
    return np.ascontiguousarray(a)


def _euler_numpy(params: Remus100Params, eta: FloatArray, nu: FloatArray, ua: FloatArray,
                 uc: FloatArray, vw: FloatArray, dt: float
                 ) -> tuple[FloatArray, FloatArray, FloatArray]:
    nu_dot, u_dot, u_sat = rates_numpy(params, eta, nu, ua, uc, vw)
    nu1 = nu + dt * nu_dot
    return eta + dt * gnc.eta_dot(eta, nu1), nu1, u_sat + dt * u_dot


def _rk4_numpy(params: Remus100Params, eta: FloatArray, nu: FloatArray, ua: FloatArray,
               uc: FloatArray, vw: FloatArray, dt: float
               ) -> tuple[FloatArray, FloatArray, FloatArray]:
    def f(e: FloatArray, n: FloatArray, a: FloatArray) -> tuple[FloatArray, ...]:
        nd, ad, _ = rates_numpy(params, e, n, a, uc, vw)
        return gnc.eta_dot(e, n), nd, ad

    a0 = saturate(params, ua)
    k1 = f(eta, nu, a0)
    h = 0.5 * dt
    k2 = f(eta + h * k1[0], nu + h * k1[1], a0 + h * k1[2])
    k3 = f(eta + h * k2[0], nu + h * k2[1], a0 + h * k2[2])
    k4 = f(eta + dt * k3[0], nu + dt * k3[1], a0 + dt * k3[2])
    s = dt / 6.0
    x0 = (eta, nu, a0)
    e1, n1, a1 = (x + s * (p1 + 2.0 * p2 + 2.0 * p3 + p4)
                  for x, p1, p2, p3, p4 in zip(x0, k1, k2, k3, k4, strict=True))
    return e1, n1, a1


_NUMPY_METHODS = {"euler": _euler_numpy, "rk4": _rk4_numpy}
_KERNEL_METHODS = {"euler": kernels.EULER, "rk4": kernels.RK4}


def check_n_sub(n_sub: object) -> int:
    """``n_sub`` as an int, or a ConfigError naming it (not a whole number >= 1, or a bool)."""
    if isinstance(n_sub, bool) or not isinstance(n_sub, int | float | np.integer) \
            or not n_sub >= 1 or int(n_sub) != n_sub:
        raise ConfigError("n_sub", f"must be an integer >= 1, got {n_sub!r}")
    return int(n_sub)


def integrator_code(params: Remus100Params) -> int:
    """The kernels' ``method`` argument for ``params.config.integrator`` (0 Euler, 1 RK4)."""
    return _KERNEL_METHODS[params.config.integrator]


def step_numpy(params: Remus100Params, eta: FloatArray, nu: FloatArray, ua: FloatArray,
               uc: FloatArray, vw: FloatArray, dt: float, n_sub: int
               ) -> tuple[FloatArray, FloatArray, FloatArray]:
    """``n_sub`` sub-steps of the numpy backend on (B, k) arrays (inputs untouched)."""
    fn = _NUMPY_METHODS[params.config.integrator]
    for _ in range(n_sub):
        eta, nu, ua = fn(params, eta, nu, ua, uc, vw, dt)
    return eta, nu, ua


def step_numba(params: Remus100Params, eta: FloatArray, nu: FloatArray, ua: FloatArray,
               uc: FloatArray, vw: FloatArray, dt: float, n_sub: int
               ) -> tuple[FloatArray, FloatArray, FloatArray]:
    """``n_sub`` fused sub-steps of the numba backend (threads for B >= :data:`SERIAL_BELOW`)."""
    p = params.pack()
    fn = kernels.step_batch if eta.shape[0] >= SERIAL_BELOW else kernels.step_batch_serial
    return fn(p, eta, nu, ua, uc, vw, dt, n_sub, integrator_code(params))


Backend = Callable[..., tuple[FloatArray, FloatArray, FloatArray]]

#: Backends of :func:`step`, by name.
BACKENDS: dict[str, Backend] = {"numba": step_numba, "numpy": step_numpy}


def step(params: Remus100Params, state: VehicleState, u_control: ArrayLike,
         v_water: ArrayLike | None = None, n_sub: int = 1, backend: str = "numba",
         dt: float | None = None) -> VehicleState:
    """Advance a batch of vehicles by ``n_sub`` sub-steps of ``dt`` (default ``params.config.dt``).

    The command and the water velocity are held over the ``n_sub`` sub-steps. For a water
    velocity that changes every sub-step, call with ``n_sub=1`` or fuse the sea into a kernel
    that calls :func:`auvlab.sim.vehicle.kernels.substep`.

    Args:
        params: constants and config (integrator, current frame, surface, rate limits).
        state: current state, batch B (not modified).
        u_control: (B, 3) or (3,) commands ``[rudder rad, stern rad, rpm]``.
        v_water: (B, 3) or (3,) water velocity in NED [m/s]; None is still water.
        n_sub: sub-steps to fuse, >= 1.
        backend: ``"numba"`` or ``"numpy"`` (:data:`BACKENDS`).
        dt: sub-step [s]; None uses ``params.config.dt``.

    Returns:
        The new state.

    Raises:
        ConfigError: unknown backend, bad shape, ``n_sub < 1`` or ``dt <= 0``.
    """
    try:
        fn = BACKENDS[backend]
    except KeyError:
        raise ConfigError("backend", f"unknown {backend!r}; known: {', '.join(BACKENDS)}") from None
    n_sub = check_n_sub(n_sub)
    h = params.config.dt if dt is None else float(dt)
    if not h > 0.0:
        raise ConfigError("dt", f"must be > 0, got {dt}")
    B = state.batch
    uc = as_batch(u_control, B, 3, "u_control")
    vw = np.zeros((B, 3)) if v_water is None else as_batch(v_water, B, 3, "v_water")
    eta, nu, ua = fn(params, np.ascontiguousarray(state.eta), np.ascontiguousarray(state.nu),
                     np.ascontiguousarray(state.u_actual), uc, vw, h, int(n_sub))
    return VehicleState(eta, nu, ua)
