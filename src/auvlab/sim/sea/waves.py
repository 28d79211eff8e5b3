"""JONSWAP waves by linear superposition and their Airy horizontal velocity (paper Eqs. (2)-(5)).

The sea is ``n_freq x n_dir`` plane-wave components (paper Eqs. (3)-(4))::

    eta(x, y, t) = sum_c a_c cos(phi_c),
    phi_c        = k_c x cos(theta_c) + k_c y sin(theta_c) - omega_c t + phi0_c,
    v(x, y, z, t) = sum_c a_c omega_c cosh(k_c (h - z)) / sinh(k_c h) cos(phi_c) (cos, sin)(theta_c)

in NED (x north, y east, z positive down from the mean surface; the paper writes the same
factor as cosh(k(z+h)) with z up). Choices, each a deviation from the demo code made on purpose:

* **Bin energy.** Frequency bins of width df tile [f_min, f_max]; a component's amplitude uses
  the spectrum integrated over its bin, a^2 = 2 D_j dtheta int_bin S(f) df, instead of
  2 S(f_i) D_j df dtheta (paper, Eq. (4)). The two agree to first order in df, but the JONSWAP
  peak is only sigma f_p = 0.007 Hz wide, so point sampling on a 0.025-Hz grid misstates m0
  by ~7%; bin energies make sum(a^2)/2 equal the spectrum's m0 on [f_min, f_max] exactly.
* **Jittered frequencies.** Each component draws its own frequency uniformly inside its bin;
  a shared grid would lock the phases and repeat the sea every 1/df ~ 36-40 s.
* **Directions** are bin centres theta0 - pi/2 + (j + 1/2) dtheta, so no component sits on the
  zero of D(theta) = (2/pi) cos^2(theta - theta0); the weights D_j dtheta are normalised to sum
  to one.
* **Water depth.** One reference depth ``h`` for the area (by default the terrain's mean
  depth, see :class:`auvlab.sim.world.World`) enters both the dispersion relation
  omega^2 = g k tanh(k h) and the depth factor, so every component is an exact linear wave over
  a flat bottom at depth h. The demo solves dispersion with 45 m but attenuates with the local
  depth, which mixes two different seas. The flow at depths below h (a local seabed deeper than
  the reference) is the flow at h, and above the surface (z < 0) it is the surface flow: z is
  clamped to [0, h].
* **Phases** are uniform on [0, 2 pi), drawn per episode from the passed generator (the paper's
  "Gaussian process" phrase is not reproducible; the demo draws uniform phases).
"""

from __future__ import annotations

import functools
from dataclasses import dataclass, replace

import numpy as np
from numpy.typing import NDArray
from pydantic import Field, model_validator

from auvlab.config import StrictModel
from auvlab.errors import ConfigError

__all__ = [
    "WaveConfig",
    "WaveField",
    "jonswap",
    "spreading",
    "solve_dispersion",
    "dispersion_residual",
    "spectrum_m0",
    "make_wave_field",
    "draw_wave_phases",
    "wave_fields",
    "wave_components",
]

Array = NDArray[np.float64]


class WaveConfig(StrictModel):
    """JONSWAP wave components (paper Eq. (2), Table I) and their discretisation."""

    enabled: bool = Field(True, description="False gives no waves (calm sea)")
    alpha: float = Field(0.01, gt=0.0, le=0.1, description="JONSWAP energy scale alpha [-]")
    peak_frequency: float = Field(0.1, ge=0.02, le=1.0, description="peak frequency f_p [Hz]")
    gamma: float = Field(3.3, ge=1.0, le=10.0, description="peak enhancement gamma [-]")
    sigma_a: float = Field(0.07, gt=0.0, le=0.5, description="peak width for f <= f_p [-]")
    sigma_b: float = Field(0.09, gt=0.0, le=0.5, description="peak width for f > f_p [-]")
    g: float = Field(9.81, ge=9.7, le=9.9, description="gravity [m/s^2]")
    n_freq: int = Field(10, ge=1, le=200, description="number of frequency bins")
    n_dir: int = Field(10, ge=1, le=72, description="number of direction bins over 180 deg")
    f_min: float = Field(0.05, ge=0.01, le=2.0, description="lowest frequency bin edge [Hz]")
    f_max: float = Field(0.30, ge=0.02, le=2.0, description="highest frequency bin edge [Hz]")
    mean_direction_deg: float = Field(
        0.0, ge=-360.0, le=360.0,
        description="mean propagation direction theta0, from north towards east [deg]",
    )
    jitter: bool = Field(True, description="draw each component's frequency inside its bin")
    reference_depth: float | None = Field(
        None, ge=2.0, le=1000.0,
        description="water depth h for dispersion and attenuation [m]; None = terrain mean depth",
    )
    seed: int | None = Field(
        None, ge=0, description="fixed seed for phases and jitter; None = the episode generator",
    )

    @model_validator(mode="after")
    def _band(self) -> WaveConfig:
        if self.f_max <= self.f_min:
            raise ValueError(f"f_max ({self.f_max}) must exceed f_min ({self.f_min})")
        return self


def jonswap(
    f: Array,
    alpha: float = 0.01,
    f_p: float = 0.1,
    gamma: float = 3.3,
    sigma_a: float = 0.07,
    sigma_b: float = 0.09,
    g: float = 9.81,
) -> Array:
    """JONSWAP spectral density S(f), paper Eq. (2).

    Args:
        f: frequencies [Hz], any shape, > 0.
        alpha, f_p, gamma, sigma_a, sigma_b, g: Table I parameters.

    Returns:
        S(f) [m^2/Hz], same shape as ``f``.
    """
    f = np.asarray(f, dtype=np.float64)
    sigma = np.where(f <= f_p, sigma_a, sigma_b)
    peak = np.exp(-((f - f_p) ** 2) / (2.0 * sigma**2 * f_p**2))
    return (alpha * g**2 / ((2.0 * np.pi) ** 4 * f**5)) * np.exp(-1.25 * (f_p / f) ** 4) * (
        gamma**peak
    )


def spreading(theta: Array, theta0: float = 0.0) -> Array:
    """Directional spreading D(theta) = (2/pi) cos^2(theta - theta0) on |theta - theta0| <= pi/2.

    Integrates to one over theta.

    Args:
        theta: directions [rad], any shape.
        theta0: mean direction [rad].

    Returns:
        D(theta) [1/rad], same shape.
    """
    d = np.angle(np.exp(1j * (np.asarray(theta, dtype=np.float64) - theta0)))
    return np.where(np.abs(d) <= np.pi / 2, (2.0 / np.pi) * np.cos(d) ** 2, 0.0)


def solve_dispersion(omega: Array, h: float, g: float = 9.81) -> Array:
    """Wavenumber k from the finite-depth dispersion relation omega^2 = g k tanh(k h).

    Vectorised Newton iteration from Eckart's approximation k0 = (omega^2/g)/sqrt(tanh(omega^2 h/g))
    (within ~5% everywhere), which converges monotonically; iterates until the residual is below
    1e-13 omega^2 (at most 50 steps).

    Args:
        omega: angular frequencies [rad/s], any shape, > 0.
        h: water depth [m], > 0.
        g: gravity [m/s^2].

    Returns:
        k [rad/m], same shape as ``omega``.
    """
    w = np.asarray(omega, dtype=np.float64)
    return solve_dispersion_rows(w.reshape(1, -1), h, g).reshape(w.shape)


def solve_dispersion_rows(omega: Array, h: float, g: float = 9.81) -> Array:
    """:func:`solve_dispersion` of each row of ``omega`` (R, n) on its own: a row iterates until
    its own residuals converge, so every row's k is what ``solve_dispersion(omega[r])`` gives,
    bit for bit (the seas of the environments reset in one step are solved together).
    """
    w2 = np.asarray(omega, dtype=np.float64) ** 2
    k = (w2 / g) / np.sqrt(np.tanh(w2 * h / g))
    tol = 1e-13 * w2
    live = np.arange(w2.shape[0])  # rows still iterating
    # runs at every episode reset: g k is formed once per iteration and th**2 written th * th
    # (what numpy's power does for 2), so each Newton step is the same bits with fewer ufuncs
    for _ in range(50):
        every = live.size == w2.shape[0]
        kl = k if every else k[live]
        th = np.tanh(kl * h)
        gk = g * kl
        res = gk * th - (w2 if every else w2[live])
        go = ~np.logical_and.reduce(np.abs(res) <= (tol if every else tol[live]), axis=1)
        if not go.any():
            break
        if not go.all():
            kl, th, gk, res, live = kl[go], th[go], gk[go], res[go], live[go]
        k[live] = kl - res / (g * th + gk * h * (1.0 - th * th))
    return k


def dispersion_residual(k: Array, omega: Array, h: float, g: float = 9.81) -> Array:
    """|g k tanh(k h) - omega^2| [rad^2/s^2], the check on :func:`solve_dispersion`."""
    return np.abs(g * k * np.tanh(k * h) - np.asarray(omega) ** 2)


def spectrum_m0(cfg: WaveConfig, f_lo: float = 1e-3, f_hi: float = 10.0) -> float:
    """Zeroth moment m0 = int S(f) df of the continuous spectrum over [f_lo, f_hi] [m^2].

    The default band holds all but ~1e-6 of the energy; Hs = 4 sqrt(m0).
    """
    from scipy.integrate import quad

    def s(f: float) -> float:
        return float(jonswap(np.array(f), cfg.alpha, cfg.peak_frequency, cfg.gamma,
                             cfg.sigma_a, cfg.sigma_b, cfg.g))

    fp = cfg.peak_frequency
    pts = [p for p in (0.5 * fp, 0.9 * fp, fp, 1.1 * fp, 2.0 * fp) if f_lo < p < f_hi]
    val, _ = quad(s, f_lo, f_hi, points=pts, limit=400, epsabs=1e-12, epsrel=1e-10)
    return float(val)


@functools.cache
def _gauss_legendre(n: int) -> tuple[Array, Array]:
    """n-point Gauss-Legendre nodes and weights on [-1, 1] (read-only; ~2 ms to compute, and a
    sea is built at every episode reset)."""
    x, w = np.polynomial.legendre.leggauss(n)
    x.setflags(write=False)
    w.setflags(write=False)
    return x, w


def _bin_energy(cfg: WaveConfig, edges: Array) -> Array:
    """int S df over each bin [edges[i], edges[i+1]] by 64-point Gauss-Legendre [m^2]."""
    x, w = _gauss_legendre(64)
    lo, hi = edges[:-1, None], edges[1:, None]
    f = 0.5 * (hi - lo) * x[None, :] + 0.5 * (hi + lo)
    s = jonswap(f, cfg.alpha, cfg.peak_frequency, cfg.gamma, cfg.sigma_a, cfg.sigma_b, cfg.g)
    return (0.5 * (hi - lo)[:, 0]) * (s @ w)


@functools.lru_cache(maxsize=32)
def _bins(cfg: WaveConfig) -> tuple[Array, Array, Array]:
    """The parts of a sea that do not depend on the draw, computed once per configuration
    (the bin energies' quadrature was ~30% of drawing a wave field, at every episode reset).

    Returns:
        Read-only ``edges`` (n_freq + 1,) [Hz], direction-bin centres ``theta`` (n_dir,) [rad]
        and the amplitudes before any scale, sqrt(2 E_i w_j) (n_freq, n_dir) [m].
    """
    edges = np.linspace(cfg.f_min, cfg.f_max, cfg.n_freq + 1)
    energy = _bin_energy(cfg, edges)  # (nf,) m^2
    theta0 = np.deg2rad(cfg.mean_direction_deg)
    dth = np.pi / cfg.n_dir
    theta = theta0 - np.pi / 2 + (np.arange(cfg.n_dir) + 0.5) * dth
    wdir = spreading(theta, theta0) * dth
    wdir = wdir / wdir.sum()
    amp_unit = np.sqrt(2.0 * energy[:, None] * wdir[None, :])
    for a in (edges, theta, amp_unit):
        a.setflags(write=False)
    return edges, theta, amp_unit


@dataclass(frozen=True, slots=True)
class WaveField:
    """A realised sea: ``n`` plane-wave components over a flat bottom at depth ``h``.

    All arrays have shape (n,). Build with :func:`make_wave_field`.

    Attributes:
        freq: component frequencies f [Hz].
        omega: angular frequencies 2 pi f [rad/s].
        k: wavenumbers from omega^2 = g k tanh(k h) [rad/m].
        theta: propagation directions, from north towards east [rad].
        amp: elevation amplitudes a [m] (already multiplied by any velocity scale).
        phase: phases phi0 [rad].
        h: reference water depth [m].
        g: gravity [m/s^2].
    """

    freq: Array
    omega: Array
    k: Array
    theta: Array
    amp: Array
    phase: Array
    h: float
    g: float = 9.81

    @property
    def n(self) -> int:
        """Number of components."""
        return int(self.k.shape[0])

    def scaled(self, factor: float) -> WaveField:
        """The same sea with every amplitude (so elevation and velocity) times ``factor``."""
        return replace(self, amp=self.amp * factor)

    def m0(self) -> float:
        """Variance of the elevation, sum a^2/2 [m^2]."""
        return float(0.5 * np.sum(self.amp**2))

    def significant_height(self) -> float:
        """Hs = 4 sqrt(m0) of the components [m]."""
        return 4.0 * np.sqrt(self.m0())

    def _phase(self, x: Array, y: Array, t: float) -> Array:
        kx = self.k * np.cos(self.theta)
        ky = self.k * np.sin(self.theta)
        return kx * x[:, None] + ky * y[:, None] - self.omega * t + self.phase

    def depth_factor(self, z: Array) -> Array:
        """cosh(k (h - z)) / sinh(k h) per point and component (paper Eq. (5)).

        Written as (e^{-kz} + e^{-2kh} e^{kz}) / (1 - e^{-2kh}), which is the same quantity
        without overflow. z is clamped to [0, h].

        Args:
            z: (B,) depths, positive down [m].

        Returns:
            (B, n) factors [1/1]; equal to coth(kh) at the surface and 1/sinh(kh) at z = h.
        """
        zc = np.clip(np.asarray(z, dtype=np.float64), 0.0, self.h)[:, None]
        q = np.exp(-2.0 * self.k * self.h)
        e = np.exp(-self.k * zc)
        return (e + q / e) / (1.0 - q)

    def elevation(self, xy: Array, t: float) -> Array:
        """Surface elevation eta (paper Eq. (3)), positive up.

        Args:
            xy: (B, 2) north, east positions [m].
            t: time [s].

        Returns:
            (B,) elevation [m].
        """
        xy = np.asarray(xy, dtype=np.float64)
        return np.cos(self._phase(xy[:, 0], xy[:, 1], t)) @ self.amp

    def velocity(self, pos: Array, t: float) -> Array:
        """Airy horizontal water velocity of the waves (paper Eq. (5)).

        Args:
            pos: (B, 3) NED positions [m].
            t: time [s].

        Returns:
            (B, 3) NED velocity [m/s]; the down component is 0 (no vertical flow, as the paper).
        """
        pos = np.asarray(pos, dtype=np.float64)
        c = np.cos(self._phase(pos[:, 0], pos[:, 1], t)) * self.depth_factor(pos[:, 2])
        aw = self.amp * self.omega
        out = np.zeros((pos.shape[0], 3))
        out[:, 0] = c @ (aw * np.cos(self.theta))
        out[:, 1] = c @ (aw * np.sin(self.theta))
        return out

    def velocity_rms(self, z: float) -> float:
        """Root-mean-square horizontal wave speed at depth z over time and space [m/s].

        sqrt(sum (a omega F(z))^2 / 2): exact for the components, independent of the phases.
        """
        f = self.depth_factor(np.array([z]))[0]
        return float(np.sqrt(0.5 * np.sum((self.amp * self.omega * f) ** 2)))

    def hold_error_bound(self, dt: float, speed: float = 0.0) -> float:
        """Bound on the velocity error of holding the field for ``dt`` seconds [m/s].

        A kernel that evaluates the flow once and reuses it for ``dt`` while the vehicle moves at
        ``speed`` (m/s, any direction) errs by at most sum a omega F(0) (omega + k speed) dt,
        since |d/dt cos phi| <= omega + k |dx/dt| and F(z) <= F(0).
        """
        f0 = 1.0 / np.tanh(self.k * self.h)
        return float(np.sum(self.amp * self.omega * f0 * (self.omega + self.k * speed)) * dt)


def make_wave_field(
    cfg: WaveConfig,
    depth: float,
    rng: np.random.Generator | None = None,
    scale: float = 1.0,
) -> WaveField:
    """Draw one sea from the configuration (a new one per episode).

    Args:
        cfg: spectrum and discretisation.
        depth: reference water depth h [m] (used when ``cfg.reference_depth`` is None).
        rng: generator for phases and frequency jitter; ignored when ``cfg.seed`` is set.
        scale: multiplies every amplitude (VES = 2 x ES).

    Returns:
        The realised :class:`WaveField` with n_freq * n_dir components (frequency-major).

    Raises:
        ConfigError: no generator and no ``cfg.seed``, or a non-positive depth.
    """
    return wave_fields(wave_components(cfg, depth, [draw_wave_phases(cfg, rng)], scale),
                       cfg.g)[0]


def draw_wave_phases(cfg: WaveConfig, rng: np.random.Generator | None) -> tuple[Array, Array]:
    """The random part of a sea: (phases [rad], jitter in [0, 1) of each frequency in its bin),
    each (n_freq, n_dir), drawn in that order from ``rng`` (from ``cfg.seed`` when set).

    Raises:
        ConfigError: no generator and no ``cfg.seed``.
    """
    if cfg.seed is not None:
        rng = np.random.default_rng(cfg.seed)
    if rng is None:
        raise ConfigError("sea.waves.seed", "pass a np.random.Generator or set a fixed seed")
    nf, nd = cfg.n_freq, cfg.n_dir
    phase = rng.uniform(0.0, 2.0 * np.pi, size=(nf, nd))
    u = rng.uniform(0.0, 1.0, size=(nf, nd)) if cfg.jitter else np.full((nf, nd), 0.5)
    return phase, u


def wave_fields(components: tuple[float, Array, Array, Array, Array, Array, Array],
                g: float) -> list[WaveField]:
    """One :class:`WaveField` per row of :func:`wave_components`' result (views of its rows;
    the direction and amplitude arrays are shared)."""
    h, freq, omega, k, theta, amp, phase = components
    return [WaveField(freq=freq[r], omega=omega[r], k=k[r], theta=theta, amp=amp,
                      phase=phase[r], h=h, g=g) for r in range(freq.shape[0])]


def wave_components(cfg: WaveConfig, depth: float, draws: list[tuple[Array, Array]],
                    scale: float = 1.0) -> tuple[float, Array, Array, Array, Array, Array, Array]:
    """The components of the seas of several :func:`draw_wave_phases` results, computed
    together: the same bits as one at a time (element by element, and the dispersion solved
    row by row, :func:`solve_dispersion_rows`).

    Returns:
        ``(h, freq, omega, k, theta, amp, phase)``: the depth [m]; (R, n) frequencies [Hz],
        angular frequencies [rad/s], wavenumbers [rad/m]; (n,) directions [rad] and amplitudes
        [m], the same for every sea; (R, n) phases [rad]. n = n_freq * n_dir, frequency-major.

    Raises:
        ConfigError: a non-positive depth.
    """
    h = float(cfg.reference_depth if cfg.reference_depth is not None else depth)
    if not h > 0.0:
        raise ConfigError("sea.waves.reference_depth", f"water depth must be > 0 m, got {h}")
    nf, nd, R = cfg.n_freq, cfg.n_dir, len(draws)
    edges, theta, amp_unit = _bins(cfg)
    phase = np.stack([d[0] for d in draws]).reshape(R, nf * nd)
    u = np.stack([d[1] for d in draws])
    freq = (edges[:-1, None] + u * (edges[1] - edges[0])).reshape(R, nf * nd)
    omega = 2.0 * np.pi * freq
    k = solve_dispersion_rows(omega, h, cfg.g)
    th = np.ascontiguousarray(np.broadcast_to(theta[None, :], (nf, nd))).ravel()
    return h, freq, omega, k, th, (amp_unit * scale).ravel(), phase
