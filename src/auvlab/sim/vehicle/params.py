"""REMUS 100 configuration and physical constants.

Two objects, kept apart on purpose (STYLE.md: static system vs dynamic state):

* :class:`VehicleConfig` - the user-facing, bounded choices (sub-step, integrator, actuator rate
  limits, how the current is resolved, the free-surface model). It is a pydantic
  :class:`~auvlab.config.StrictModel`, loadable from TOML.
* :class:`Remus100Params` - the frozen physical constants of the vehicle and the quantities
  derived from them, each with its source, plus the :meth:`Remus100Params.pack` method that lays
  them out as one float64 array for the numba kernels (layout: :data:`PACKED_FIELDS`,
  :func:`packed_index`).

Sources of the numbers: T. I. Fossen (2021), *Handbook of Marine Craft Hydrodynamics and Motion
Control*, 2nd ed., Wiley, Sec. 8.4.2 ("Fossen (2021)"); Fossen's Python Vehicle Simulator,
``vehicles/remus100.py`` and ``lib/gnc.py``, MIT, commit c717e07 ("PVS"); B. Allen, W. S. Vorus and
T. Prestero (2000), "Propulsion system performance enhancements on REMUS AUVs", OCEANS 2000
("Allen et al. (2000)").
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields
from typing import Literal

import numpy as np
from numpy.typing import NDArray
from pydantic import Field

from auvlab.config import StrictModel
from auvlab.errors import ConfigError
from auvlab.sim.gnc import Hmtrx

__all__ = [
    "VehicleConfig",
    "Remus100Params",
    "PACKED_FIELDS",
    "PACKED_INDEX",
    "packed_index",
    "hoerner_cd2d",
]

DEG = math.pi / 180.0


class VehicleConfig(StrictModel):
    """How the REMUS 100 is simulated (all fields bounded; defaults are auvlab's recommendation).

    Use :meth:`pvs_exact` for the configuration that reproduces PVS ``remus100.dynamics`` step for
    step (the fidelity contract): every auvlab extra off.
    """

    dt: float = Field(0.05, gt=0.0, le=0.1, description="sub-step [s]; 0.05 s is the paper's "
                      "20 Hz control step, 0.01-0.02 s is Fossen's advised 50-100 Hz; above the "
                      "fin time constant (0.1 s) forward Euler overshoots")
    integrator: Literal["euler", "rk4"] = Field(
        "euler", description="'euler': PVS's order (forward Euler on nu and the actuators, then "
        "eta with the new nu); 'rk4': classical Runge-Kutta on the full state")
    current_frame: Literal["pvs", "full"] = Field(
        "full", description="'pvs': the horizontal water velocity rotated by yaw only, vertical "
        "ignored, as PVS; 'full': nu_c = R(Theta)^T v_water including the vertical component")
    surface: bool = Field(True, description="free-surface model: buoyancy, hydrodynamic loads and "
                          "the water velocity scale with the submerged hull fraction at z < r")
    saturate_command: bool = Field(True, description="clip the command to the actuator limits "
                                   "before the actuator dynamics (PVS clips only the actual value)")
    fin_rate_max: float | None = Field(None, gt=0.0, le=20.0, description="fin slew-rate limit "
                                       "[rad/s]; None: only the first-order time constant")
    rpm_rate_max: float | None = Field(500.0, gt=0.0, le=1.0e5, description="propeller rpm rate "
                                       "limit [rpm/s]; 500: 0 -> 1525 rpm in about 3 s (Fossen: "
                                       "an rpm step is unphysical, PVS issue 17)")

    @classmethod
    def pvs_exact(cls, dt: float = 0.05, integrator: Literal["euler", "rk4"] = "euler"
                  ) -> VehicleConfig:
        """The configuration equal to PVS ``remus100.dynamics``: no extras, PVS's current."""
        return cls(dt=dt, integrator=integrator, current_frame="pvs", surface=False,
                   saturate_command=False, fin_rate_max=None, rpm_rate_max=None)


# Hoerner's 2-D cross-flow drag curve [B/2T, C_D], digitised by Fossen (PVS lib/gnc.py Hoerner()).
_HOERNER_X = (0.0109, 0.1766, 0.3530, 0.4519, 0.4728, 0.4929, 0.4933, 0.5585, 0.6464, 0.8336,
              0.9880, 1.3081, 1.6392, 1.8600, 2.3129, 2.6000, 3.0088, 3.4508, 3.7379, 4.0031)
_HOERNER_Y = (1.9661, 1.9657, 1.8976, 1.7872, 1.5837, 1.2786, 1.2108, 1.0836, 0.9986, 0.8796,
              0.8284, 0.7599, 0.6914, 0.6571, 0.6307, 0.5962, 0.5868, 0.5859, 0.5599, 0.5593)


def hoerner_cd2d(beam: float, draft: float) -> float:
    """2-D cross-flow drag coefficient from Hoerner's curve (Fossen 2021, Sec. 6.7; PVS).

    Args:
        beam: section width [m].
        draft: section draft [m].

    Returns:
        ``C_D`` interpolated linearly at ``beam / (2 draft)``.
    """
    return float(np.interp(beam / (2.0 * draft), _HOERNER_X, _HOERNER_Y))


@dataclass(frozen=True, slots=True, eq=False)
class Remus100Params:
    """Physical constants of the REMUS 100 and the model quantities derived from them.

    The primary fields are facts with their source; everything below ``# derived`` is computed
    in ``__post_init__`` exactly as PVS does (Fossen 2021, Sec. 8.4.2), so that the mass matrix
    and its inverse agree with PVS bit for bit. The centre of gravity lies on the body z-axis
    below the centre of origin (``r_bg = [0, 0, z_g]``, ``r_bb = [0, 0, z_b]``); the numba kernel
    exploits the resulting sparsity of ``M`` and ``M^-1`` (blocks {u, q}, {v, p}, {w}, {r}).

    Attributes:
        config: the simulation choices (:class:`VehicleConfig`).
        L: hull length [m] (PVS; paper).
        diam: hull diameter [m] (PVS; paper).
        rho: water density [kg/m^3] (PVS; paper).
        g: gravity [m/s^2] (PVS).
        z_g: CG below the CO [m] (PVS).
        z_b: CB below the CO [m] (PVS).
        Cd_hull: axial drag coefficient on the frontal area (Allen et al. 2000, via PVS).
        r44: roll added inertia ratio ``A44 / Ix`` (PVS).
        S_fin: area of one fin [m^2] (PVS).
        CL_delta_r: rudder lift coefficient [1/rad] (PVS).
        CL_delta_s: stern-plane lift coefficient [1/rad] (PVS).
        T_surge, T_sway, T_heave, T_yaw: linear damping time constants [s] (PVS).
        zeta_roll, zeta_pitch: relative damping ratios (PVS).
        damp_decay: the linear surge/sway damping fades as ``exp(-damp_decay U_r)`` [s/m] (PVS).
        oswald_e: Oswald efficiency of the hull lift model (Beard and McLain 2012, via PVS).
        n_strips: cross-flow strips along the hull (PVS integrates at ``n_strips + 1`` points).
        delta_max: fin limit [rad] (15 deg, paper and PVS).
        n_max: propeller limit [rpm] (1525, paper and PVS).
        T_delta: fin time constant [s] (PVS).
        T_n: propeller time constant [s] (PVS).
        D_prop: propeller diameter [m] (5.5 in, Allen et al. 2000).
        t_prop: thrust deduction number (PVS).
        wake_factor: advance speed ``Va = wake_factor U``, i.e. ``1 - w`` (Allen et al. 2000).
        Ja_max: advance number at 2.5 m/s and 1525 rpm (PVS).
        KT_0, KQ_0, KT_max, KQ_max: Wageningen B3-0.718 thrust/torque coefficients at ``Ja = 0``
            and ``Ja_max`` (MSS ``wageningen``, via PVS).
        torque_scale: propeller roll moment scale "to match experimental results" (PVS: 1/10).
    """

    config: VehicleConfig = field(default_factory=VehicleConfig)
    L: float = 1.6
    diam: float = 0.19
    rho: float = 1026.0
    g: float = 9.81
    z_g: float = 0.02
    z_b: float = 0.0
    Cd_hull: float = 0.42
    r44: float = 0.3
    S_fin: float = 0.00665
    CL_delta_r: float = 0.5
    CL_delta_s: float = 0.7
    T_surge: float = 20.0
    T_sway: float = 20.0
    T_heave: float = 20.0
    T_yaw: float = 1.0
    zeta_roll: float = 0.3
    zeta_pitch: float = 0.8
    damp_decay: float = 3.0
    oswald_e: float = 0.7
    n_strips: int = 20
    delta_max: float = 15.0 * DEG
    n_max: float = 1525.0
    T_delta: float = 0.1
    T_n: float = 1.0
    D_prop: float = 0.14
    t_prop: float = 0.1
    wake_factor: float = 0.944
    Ja_max: float = 0.6632
    KT_0: float = 0.4566
    KQ_0: float = 0.0700
    KT_max: float = 0.1798
    KQ_max: float = 0.0312
    torque_scale: float = 0.1
    # derived ---------------------------------------------------------------------------------
    S: float = field(init=False)
    CD_0: float = field(init=False)
    m: float = field(init=False)
    W: float = field(init=False)
    B: float = field(init=False)
    M_RB: NDArray[np.float64] = field(init=False, repr=False)
    M_A: NDArray[np.float64] = field(init=False, repr=False)
    M: NDArray[np.float64] = field(init=False, repr=False)
    M_inv: NDArray[np.float64] = field(init=False, repr=False)
    D_lin: NDArray[np.float64] = field(init=False, repr=False)
    w_roll: float = field(init=False)
    w_pitch: float = field(init=False)
    CL_alpha: float = field(init=False)
    Cd_2D: float = field(init=False)
    _packed: NDArray[np.float64] = field(init=False, repr=False)

    def __post_init__(self) -> None:
        if not isinstance(self.config, VehicleConfig):
            raise ConfigError("vehicle.config", "must be a VehicleConfig")
        if self.z_g - self.z_b <= 0.0:
            raise ConfigError("vehicle.z_g", "the CG must lie below the CB (z_g > z_b)")
        put = object.__setattr__
        a, b = self.L / 2.0, self.diam / 2.0
        S = 0.7 * self.L * self.diam  # 70 % of the L x diam rectangle (PVS)
        m = 4.0 / 3.0 * math.pi * self.rho * a * b**2  # mass of the prolate spheroid
        Ix = (2.0 / 5.0) * m * b**2
        Iy = (1.0 / 5.0) * m * (a**2 + b**2)
        H = Hmtrx(np.array([[0.0, 0.0, self.z_g]]))[0]
        M_RB = H.T @ np.diag([m, m, m, Ix, Iy, Iy]) @ H  # Fossen (2021) Eq. 3.44, CG -> CO
        # Lamb's k-factors of a prolate spheroid (Fossen 2021, Sec. 8.4.2)
        e = math.sqrt(1.0 - (b / a) ** 2)
        lg = math.log((1.0 + e) / (1.0 - e))
        alpha_0 = (2.0 * (1.0 - e**2) / e**3) * (0.5 * lg - e)
        beta_0 = 1.0 / e**2 - (1.0 - e**2) / (2.0 * e**3) * lg
        k1 = alpha_0 / (2.0 - alpha_0)
        k2 = beta_0 / (2.0 - beta_0)
        k_prime = e**4 * (beta_0 - alpha_0) / (
            (2.0 - e**2) * (2.0 * e**2 - (2.0 - e**2) * (beta_0 - alpha_0)))
        M_A = np.diag([m * k1, m * k2, m * k2, self.r44 * Ix, k_prime * Iy, k_prime * Iy])
        M = M_RB + M_A
        W = m * self.g
        w_roll = math.sqrt(W * (self.z_g - self.z_b) / M[3, 3])
        w_pitch = math.sqrt(W * (self.z_g - self.z_b) / M[4, 4])
        D_lin = np.array([M[0, 0] / self.T_surge, M[1, 1] / self.T_sway, M[2, 2] / self.T_heave,
                          M[3, 3] * 2.0 * self.zeta_roll * w_roll,
                          M[4, 4] * 2.0 * self.zeta_pitch * w_pitch, M[5, 5] / self.T_yaw])
        AR = self.diam**2 / S  # hull "wing" aspect ratio, span = diam (PVS forceLiftDrag)
        for name, val in (("S", S), ("CD_0", self.Cd_hull * math.pi * b**2 / S), ("m", m),
                          ("W", W), ("B", W), ("M_RB", M_RB), ("M_A", M_A), ("M", M),
                          ("M_inv", np.linalg.inv(M)), ("D_lin", D_lin), ("w_roll", w_roll),
                          ("w_pitch", w_pitch),
                          ("CL_alpha", math.pi * AR / (1.0 + math.sqrt(1.0 + (AR / 2.0) ** 2))),
                          ("Cd_2D", hoerner_cd2d(self.diam, self.diam))):
            if isinstance(val, np.ndarray):
                val.setflags(write=False)
            put(self, name, val)
        put(self, "_packed", self._pack())  # once: every closed-loop call passes it to numba

    @classmethod
    def from_config(cls, config: VehicleConfig | None = None, **overrides: float) -> Remus100Params:
        """Parameters for ``config`` (default: :class:`VehicleConfig`), constants overridable.

        Raises:
            ConfigError: an override names no constant of the model.
        """
        names = {f.name for f in fields(cls) if f.init and f.name != "config"}
        for k in overrides:
            if k not in names:
                raise ConfigError(f"vehicle.{k}", f"unknown constant; known: {sorted(names)}")
        return cls(config=config or VehicleConfig(), **overrides)  # type: ignore[arg-type]

    @property
    def aspect_ratio(self) -> float:
        """Aspect ratio of the hull lift model, ``diam^2 / S``."""
        return self.diam**2 / self.S

    def pack(self) -> NDArray[np.float64]:
        """The constants the kernels need, one read-only float64 array (:data:`PACKED_FIELDS`)."""
        return self._packed

    def _pack(self) -> NDArray[np.float64]:
        c = self.config
        inf = math.inf
        dx = self.L / self.n_strips
        half_rho = 0.5 * self.rho
        kt = self.rho * self.D_prop**4
        kq = self.rho * self.D_prop**5
        Mi = self.M_inv
        M_RB = 0.5 * (self.M_RB + self.M_RB.T)  # as m2c symmetrises it
        # strip positions accumulated as PVS crossFlowDrag does (x += dx), for the closed form
        xs = np.empty(self.n_strips + 1)
        x = -self.L / 2.0
        for i in range(self.n_strips + 1):
            xs[i] = x
            x += dx
        vals = {
            "m": M_RB[0, 0], "m_zg": M_RB[0, 4], "I_x_o": M_RB[3, 3],
            "I_y_o": M_RB[4, 4], "I_z_o": M_RB[5, 5],
            "A_11": self.M_A[0, 0], "A_22": self.M_A[1, 1], "A_33": self.M_A[2, 2],
            "A_44": self.M_A[3, 3], "A_55": self.M_A[4, 4], "A_66": self.M_A[5, 5],
            "Minv_00": Mi[0, 0], "Minv_04": Mi[0, 4], "Minv_40": Mi[4, 0], "Minv_44": Mi[4, 4],
            "Minv_11": Mi[1, 1], "Minv_13": Mi[1, 3], "Minv_31": Mi[3, 1], "Minv_33": Mi[3, 3],
            "Minv_22": Mi[2, 2], "Minv_55": Mi[5, 5],
            "D_surge": self.D_lin[0], "D_sway": self.D_lin[1], "D_heave": self.D_lin[2],
            "D_roll": self.D_lin[3], "D_pitch": self.D_lin[4], "D_yaw": self.D_lin[5],
            "damp_decay": self.damp_decay,
            "K_ld": half_rho * self.S, "CD_0": self.CD_0, "CL_alpha": self.CL_alpha,
            "K_induced": 1.0 / (math.pi * self.oswald_e * self.aspect_ratio),
            "K_cf": half_rho * self.diam * self.Cd_2D * dx, "x_cf0": -self.L / 2.0, "dx_cf": dx,
            "n_cf": float(self.n_strips + 1), "x_cfN": xs[-1], "cf_s1": float(np.sum(xs)),
            "cf_s2": float(np.sum(xs**2)), "cf_s3": float(np.sum(xs**3)),
            "W": self.W, "B": self.B, "z_g": self.z_g, "z_b": self.z_b,
            "K_r": half_rho * 2.0 * self.S_fin * self.CL_delta_r,
            "K_s": half_rho * 2.0 * self.S_fin * self.CL_delta_s,
            "x_r": -self.L / 2.0, "x_s": -self.L / 2.0,
            "K_T0": kt * self.KT_0,
            "K_T1": kt * (self.KT_max - self.KT_0) / self.Ja_max / self.D_prop,
            "K_Q0": kq * self.KQ_0,
            "K_Q1": kq * (self.KQ_max - self.KQ_0) / self.Ja_max / self.D_prop,
            "wake_factor": self.wake_factor, "t_prop": self.t_prop,
            "torque_scale": self.torque_scale,
            "delta_max_r": self.delta_max, "delta_max_s": self.delta_max, "n_max": self.n_max,
            "T_delta": self.T_delta, "T_n": self.T_n,
            "fin_rate_max": inf if c.fin_rate_max is None else c.fin_rate_max,
            "rpm_rate_max": inf if c.rpm_rate_max is None else c.rpm_rate_max,
            "saturate_command": float(c.saturate_command),
            "current_full": float(c.current_frame == "full"), "surface": float(c.surface),
            "hull_radius": self.diam / 2.0,
        }
        out = np.array([vals[k] for k in PACKED_FIELDS], dtype=np.float64)
        out.setflags(write=False)
        return out


#: Order of the constants in :meth:`Remus100Params.pack` (the kernels index it by name).
PACKED_FIELDS: tuple[str, ...] = (
    "m", "m_zg", "I_x_o", "I_y_o", "I_z_o",
    "A_11", "A_22", "A_33", "A_44", "A_55", "A_66",
    "Minv_00", "Minv_04", "Minv_40", "Minv_44", "Minv_11", "Minv_13", "Minv_31", "Minv_33",
    "Minv_22", "Minv_55",
    "D_surge", "D_sway", "D_heave", "D_roll", "D_pitch", "D_yaw", "damp_decay",
    "K_ld", "CD_0", "CL_alpha", "K_induced",
    "K_cf", "x_cf0", "dx_cf", "n_cf", "x_cfN", "cf_s1", "cf_s2", "cf_s3",
    "W", "B", "z_g", "z_b",
    "K_r", "K_s", "x_r", "x_s",
    "K_T0", "K_T1", "K_Q0", "K_Q1", "wake_factor", "t_prop", "torque_scale",
    "delta_max_r", "delta_max_s", "n_max", "T_delta", "T_n", "fin_rate_max", "rpm_rate_max",
    "saturate_command", "current_full", "surface", "hull_radius",
)

#: Name -> position in the packed array.
PACKED_INDEX: dict[str, int] = {name: i for i, name in enumerate(PACKED_FIELDS)}


def packed_index(name: str) -> int:
    """Position of constant ``name`` in :meth:`Remus100Params.pack`'s array.

    Raises:
        ConfigError: ``name`` is not in :data:`PACKED_FIELDS`.
    """
    try:
        return PACKED_INDEX[name]
    except KeyError:
        raise ConfigError("packed_index", f"unknown constant {name!r}; known: "
                          f"{', '.join(PACKED_FIELDS)}") from None
