"""Band-aware frequency grids: the model's band averages independent of the caller's grid (issue 11).

A band energy (1/B) int |FRF|^2 df integrated on the paper's 50-per-decade grid (about 5 lines per
one-third-octave band) misses sharp peaks: up to 1.2 dB in a band next to a lightly damped
resonance. The model therefore evaluates band values on its own grid: ``intervals`` equal steps in
ln f across each band, the band edges included, integrated by the rule of
:func:`track_dyn_ros.model.decay.band_energy_average`. Measured (bench/bench_band_grid.py, docs/
measurement.md "Band values independent of the grid"): against 256 intervals per band the largest
error over the 50 Hz - 5 kHz bands is 0.016 dB (decay rate) / 0.008 dB (band mobility) at 32
intervals, 0.15 / 0.14 dB at 16, 0.7 / 1.3 dB on the paper's grid; Gauss-Legendre nodes per band
converge slower on these peaky spectra (0.3 dB with 16 nodes), so equal steps are used.
"""
from __future__ import annotations

import numpy as np

__all__ = ["DEFAULT_BAND_INTERVALS", "band_grid"]

#: Equal ln-f steps per one-third-octave band of the model's band-aware grid (0.05 dB, see above).
DEFAULT_BAND_INTERVALS = 32


def band_grid(lower_hz: np.ndarray, upper_hz: np.ndarray, intervals: int = DEFAULT_BAND_INTERVALS) -> np.ndarray:
    """Frequencies (Hz, increasing, unique) with ``intervals`` equal steps in ln f across each band
    [lower, upper] (edges included; shared edges of adjacent bands appear once)."""
    lower = np.atleast_1d(np.asarray(lower_hz, float))
    upper = np.atleast_1d(np.asarray(upper_hz, float))
    if not (isinstance(intervals, (int, np.integer)) and not isinstance(intervals, bool) and intervals >= 1):
        raise ValueError(f"band_intervals: must be an integer >= 1 (got {intervals!r})")
    if lower.shape != upper.shape or lower.ndim != 1 or not np.all((lower > 0) & (upper > lower)):
        raise ValueError("bands: need 1-D lower and upper edges with 0 < lower < upper")
    t = np.linspace(0.0, 1.0, intervals + 1)
    f = np.exp(np.log(lower)[:, None] + np.log(upper / lower)[:, None] * t[None, :]).ravel()
    f = np.sort(f)
    keep = np.r_[True, np.diff(f) > 1e-9 * f[1:]]
    return f[keep]
