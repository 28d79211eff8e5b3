"""Acoustic link between an AUV and a sensor node: the data rate that sets the hovering time.

The passive-sonar budget (Urick; Stojanovic 2007, "On the relationship between capacity and
distance in an underwater acoustic communication channel"), with the constants of the authors'
demo code (``data_collection/env.py``, ``calcRate``) and its exponent bug fixed:

    SL  = 10 log10 P + 170.77                [dB re 1 µPa @ 1 m], P [W]
    TL  = 10 k log10 d + α(f) d / 1000         [dB], d [m], k = 1.5 (practical spreading)
    NL  = 10 log10(B (N_t + N_s + N_w + N_th)) [dB re 1 µPa], B [Hz]
    SNR = SL − TL − NL                         [dB]
    R   = B log2(1 + 10^(SNR / 10))            [bit/s]

Thorp absorption (f in kHz, α in dB/km):
``α = 0.11 f²/(1+f²) + 44 f²/(4100+f²) + 2.75e-4 f² + 0.003``.

Wenz noise power spectral densities (f in kHz, dB re 1 µPa²/Hz; Stojanovic 2007 Eqs. 7-8):

* turbulence ``10 log N_t = 17 − 30 log f``
* shipping ``10 log N_s = 40 + 20 (s − 0.5) + 26 log f − 60 log(f + 0.03)``, s ∈ [0, 1]
* wind ``10 log N_w = 50 + 7.5 √w + 20 log f − 40 log(f + 0.4)``, w in m/s
* thermal ``10 log N_th = −15 + 20 log f``

The demo code sets s = 0.5 and w = 0 (those terms vanish), uses the band edges f ± B/2 in some of
the log f terms and keeps the larger rate; it also writes ``10**(SL−TL−NL)`` for the SNR, which
makes the rate about 10× too high (0.29 Mbit/s at 18 m instead of 0.029 Mbit/s). Here every term
is evaluated at the carrier frequency (the band is 5 % of the carrier, which changes the rate by
< 1 %) and the SNR is converted from dB correctly.
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np
from numpy.typing import ArrayLike, NDArray
from pydantic import Field

from auvlab.config import StrictModel

__all__ = [
    "AcousticLinkParams",
    "thorp_absorption",
    "source_level",
    "transmission_loss",
    "wenz_noise_psd",
    "noise_level",
    "snr_db",
    "link_rate",
]


class AcousticLinkParams(StrictModel):
    """Acoustic modem between an AUV and a sensor node (defaults: the demo code's constants)."""

    frequency_khz: float = Field(20.0, gt=0.0, description="carrier frequency f [kHz]")
    bandwidth_hz: float = Field(1000.0, gt=0.0, description="bandwidth B [Hz] (1 kHz)")
    source_power_w: float = Field(0.09, gt=0.0, description="acoustic source power P [W]")
    source_level_offset_db: float = Field(
        170.77, description="SL = 10 log10 P + this [dB re 1 µPa @ 1 m] (Urick; demo code)"
    )
    spreading_factor: float = Field(
        1.5, gt=0.0, le=2.0, description="k in TL = 10 k log10 d (1 cylindrical, 2 spherical)"
    )
    shipping_activity: float = Field(
        0.5, ge=0.0, le=1.0, description="Wenz shipping factor s (0.5: moderate; demo code)"
    )
    wind_speed_mps: float = Field(0.0, ge=0.0, description="Wenz wind speed w [m/s] (demo: 0)")
    min_distance_m: float = Field(
        1.0, gt=0.0, description="distances below this are clipped (TL is singular at d = 0) [m]"
    )


def thorp_absorption(f_khz: ArrayLike) -> NDArray[np.float64]:
    """Thorp absorption coefficient α(f) [dB/km] for f in kHz (Stojanovic 2007 Eq. 3)."""
    f2 = np.square(np.asarray(f_khz, dtype=np.float64))
    return 0.11 * f2 / (1.0 + f2) + 44.0 * f2 / (4100.0 + f2) + 2.75e-4 * f2 + 0.003


def source_level(power_w: ArrayLike, offset_db: float = 170.77) -> NDArray[np.float64]:
    """Source level SL = 10 log10 P + 170.77 [dB re 1 µPa @ 1 m] for acoustic power P [W]."""
    return 10.0 * np.log10(np.asarray(power_w, dtype=np.float64)) + offset_db


def transmission_loss(
    distance_m: ArrayLike, f_khz: float, spreading_factor: float = 1.5
) -> NDArray[np.float64]:
    """TL(d, f) = 10 k log10 d + α(f) d / 1000 [dB]; d [m], any shape."""
    d = np.asarray(distance_m, dtype=np.float64)
    return 10.0 * spreading_factor * np.log10(d) + thorp_absorption(f_khz) * d / 1000.0


def wenz_noise_psd(
    f_khz: ArrayLike, shipping: float = 0.5, wind_mps: float = 0.0
) -> NDArray[np.float64]:
    """Total ambient-noise PSD N(f) = N_t + N_s + N_w + N_th, linear [µPa²/Hz]."""
    f = np.asarray(f_khz, dtype=np.float64)
    lf = np.log10(f)
    db_t = 17.0 - 30.0 * lf
    db_s = 40.0 + 20.0 * (shipping - 0.5) + 26.0 * lf - 60.0 * np.log10(f + 0.03)
    db_w = 50.0 + 7.5 * np.sqrt(wind_mps) + 20.0 * lf - 40.0 * np.log10(f + 0.4)
    db_th = -15.0 + 20.0 * lf
    return sum(10.0 ** (db / 10.0) for db in (db_t, db_s, db_w, db_th))


def noise_level(params: AcousticLinkParams) -> float:
    """In-band noise level NL = 10 log10(B N(f)) [dB re 1 µPa] at the carrier frequency."""
    return _noise_level(
        params.frequency_khz, params.bandwidth_hz, params.shipping_activity, params.wind_speed_mps
    )


@lru_cache(maxsize=64)
def _noise_level(f_khz: float, bandwidth_hz: float, shipping: float, wind: float) -> float:
    return float(10.0 * np.log10(bandwidth_hz * wenz_noise_psd(f_khz, shipping, wind)))


def snr_db(params: AcousticLinkParams, distance_m: ArrayLike) -> NDArray[np.float64]:
    """SNR(d) = SL − TL(d) − NL [dB]; distance [m], any shape (clipped below ``min_distance_m``)."""
    d = np.maximum(np.asarray(distance_m, dtype=np.float64), params.min_distance_m)
    sl = source_level(params.source_power_w, params.source_level_offset_db)
    return sl - transmission_loss(d, params.frequency_khz, params.spreading_factor) - noise_level(
        params
    )


def link_rate(params: AcousticLinkParams, distance_m: ArrayLike) -> NDArray[np.float64]:
    """Shannon rate R = B log2(1 + 10^(SNR/10)) [bit/s] at distance [m], any shape.

    With the defaults: ≈ 3.04e4 bit/s at 10 m and ≈ 2.9e4 bit/s at 18 m.
    """
    return params.bandwidth_hz * np.log2(1.0 + 10.0 ** (snr_db(params, distance_m) / 10.0))
