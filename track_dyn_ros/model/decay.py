"""Track decay rate after EN 15461, one implementation for measurements and the model.

In each one-third-octave band b,

    Delta_b = 10 log10(e) / sum_n ( E_n,b / E_0,b ) dx_n        [dB/m]

where E_n,b is the band-energy average of |FRF(x_n)|^2 at distance x_n from the excitation (x_0 = 0
is the point FRF), and dx_n is the length of track position n stands for. 10 log10(e) = 4.3429...
is the standard's 4.343. The sum approximates int_0^inf |A(x)|^2/|A(0)|^2 dx, which is 1/(2 beta)
for a single wave |A(x)|^2 = exp(-2 beta x), so that Delta = 20 log10(e) beta = 8.686 beta dB/m.

Choices (see docs/measurement.md):

* dx_n, from the positions actually present: dx_0 = x_1 / 2 (from the excitation to half-way to
  the next position); dx_n = (x_{n+1} - x_{n-1}) / 2 inside; the last position used stands for
  half-way back to its predecessor plus half of that previous interval beyond it, i.e.
  dx_N = x_N - x_{N-1}. If only the point FRF passes the level floor, dx_0 = x_1 / 2.
* Band energy: between the frequency points |FRF|^2 is interpolated linearly in ln f (band edges
  included), integrated exactly over f across the band and divided by the bandwidth. On a fine
  linear grid this is the mean of the lines in the band; on a coarse log grid (50 points/decade,
  about 5 points per band) it still integrates the whole band. (Interpolating levels in dB instead
  would be exact for power laws but biases noisy measured spectra low: geometric < arithmetic mean.)
* Level floor (default -15 dB): a position whose band energy is more than 15 dB below the point
  FRF's in that band is excluded, and so is every position farther away (the decay curve is cut at
  the first position that reaches the floor, so noise or reflections beyond it cannot re-enter).
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

import numpy as np

from track_dyn_ros.model.measurement import Direction, MeasurementSet, parse_direction
from track_dyn_ros.model.reprs import short_repr

__all__ = [
    "EN15461_POSITIONS_IN_SPANS",
    "DB_PER_NEPER_POWER",
    "DEFAULT_BAND_RANGE_HZ",
    "DecayRate",
    "third_octave_bands",
    "band_energy_average",
    "position_weights",
    "en15461_positions_m",
    "decay_rate",
    "measured_decay_rate",
]

# Measurement positions of EN 15461, in sleeper spans from the excitation (mid-span).
EN15461_POSITIONS_IN_SPANS: tuple[float, ...] = (
    0.0, 0.25, 0.5, 0.75, 1.0, 1.25, 1.5, 1.75, 2.0, 2.25, 2.5, 3.0, 3.5, 4.0, 5.0, 6.0, 7.0, 8.0,
    10.0, 12.0, 16.0, 20.0, 24.0, 30.0, 36.0, 42.0, 48.0, 54.0, 66.0,
)

# 10 log10(e): the "4.343" of EN 15461 (dB per neper of a power ratio).
DB_PER_NEPER_POWER: float = 10.0 / np.log(10.0)

DEFAULT_BAND_RANGE_HZ: tuple[float, float] = (50.0, 5000.0)

# Preferred (nominal) mantissas of base-10 one-third-octave centre frequencies (IEC 61260-1).
_NOMINAL_MANTISSAS = (1.0, 1.25, 1.6, 2.0, 2.5, 3.15, 4.0, 5.0, 6.3, 8.0)
_SOURCES = ("measured", "model")


def _readonly(array: np.ndarray) -> np.ndarray:
    array = np.array(array, copy=True)
    array.setflags(write=False)
    return array


@dataclass(frozen=True, eq=False)
class DecayRate:
    """Track decay rate per one-third-octave band.

    direction: of excitation and response. band_centres_hz: (nb,) nominal band centres, Hz.
    decay_db_per_m: (nb,) decay rate, dB/m. source: "measured" or "model". positions_used: (nb,)
    number of positions (the point FRF included) that passed the level floor in each band.
    Optional diagnostics: band_lower_hz / band_upper_hz (nb,) exact band edges, Hz; positions_m
    (n_pos,) distances from the excitation, m; relative_levels_db (n_pos, nb) band level of each
    position relative to the point FRF, dB; level_floor_db the floor used (None = none).
    """

    direction: Direction
    band_centres_hz: np.ndarray
    decay_db_per_m: np.ndarray
    source: str
    positions_used: np.ndarray
    band_lower_hz: np.ndarray | None = None
    band_upper_hz: np.ndarray | None = None
    positions_m: np.ndarray | None = None
    relative_levels_db: np.ndarray | None = None
    level_floor_db: float | None = None

    def __repr__(self) -> str:
        c = np.asarray(self.band_centres_hz, float)
        bands = f"{c.size} bands {c[0]:g}-{c[-1]:g} Hz" if c.size else "no bands"
        return short_repr(self, self.direction.value, self.source, bands)

    def __post_init__(self) -> None:
        object.__setattr__(self, "direction", parse_direction(self.direction))
        if self.source not in _SOURCES:
            raise ValueError(f"source: must be one of {_SOURCES} (got {self.source!r})")
        centres = _readonly(np.asarray(self.band_centres_hz, dtype=float))
        nb = centres.shape[0] if centres.ndim == 1 else -1
        if nb < 0:
            raise ValueError("band_centres_hz: must be a 1-D array")
        object.__setattr__(self, "band_centres_hz", centres)
        for name, dtype in (("decay_db_per_m", float), ("positions_used", int),
                            ("band_lower_hz", float), ("band_upper_hz", float)):
            value = getattr(self, name)
            if value is None:
                continue
            value = _readonly(np.asarray(value, dtype=dtype))
            if value.shape != (nb,):
                raise ValueError(f"{name}: shape {value.shape} does not match {nb} bands")
            object.__setattr__(self, name, value)
        if self.positions_m is not None:
            object.__setattr__(self, "positions_m", _readonly(np.asarray(self.positions_m, dtype=float)))
        if self.relative_levels_db is not None:
            levels = _readonly(np.asarray(self.relative_levels_db, dtype=float))
            n_pos = None if self.positions_m is None else self.positions_m.shape[0]
            if levels.ndim != 2 or levels.shape[1] != nb or (n_pos is not None and levels.shape[0] != n_pos):
                raise ValueError(f"relative_levels_db: shape {levels.shape} is not (n_positions, {nb})")
            object.__setattr__(self, "relative_levels_db", levels)

    def decay_level_db(self) -> np.ndarray:
        """10 log10(decay rate / (1 dB/m)): the form relevant to rolling noise, (nb,)."""
        return 10.0 * np.log10(self.decay_db_per_m)


def third_octave_bands(f_min_hz: float, f_max_hz: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Base-10 one-third-octave bands whose nominal centre lies in [f_min_hz, f_max_hz].

    Returns (centres, lower_edges, upper_edges), Hz: nominal centres (50, 63, 80, 100, 125, ...)
    for labelling, and exact edges 10^((n -+ 1/2)/10) around the exact centres 10^(n/10).
    """
    if not (np.isfinite(f_min_hz) and np.isfinite(f_max_hz) and 0.0 < f_min_hz <= f_max_hz):
        raise ValueError(f"need 0 < f_min_hz <= f_max_hz (got {f_min_hz}, {f_max_hz})")
    n = np.arange(int(np.floor(10.0 * np.log10(f_min_hz))) - 1, int(np.ceil(10.0 * np.log10(f_max_hz))) + 2)
    nominal = np.array([_NOMINAL_MANTISSAS[k % 10] for k in n]) * 10.0 ** (n // 10).astype(float)
    keep = (nominal >= f_min_hz * (1 - 1e-9)) & (nominal <= f_max_hz * (1 + 1e-9))
    n, nominal = n[keep], nominal[keep]
    return nominal, 10.0 ** ((n - 0.5) / 10.0), 10.0 ** ((n + 0.5) / 10.0)


def _expm1_minus_t_over_t(t: np.ndarray) -> np.ndarray:
    """(e^t - 1 - t) / t for t >= 0, accurate for small t, 0 at t = 0."""
    t = np.asarray(t, dtype=float)
    small = t < 1e-4
    safe = np.where(small, 1.0, t)
    return np.where(small, t / 2.0 + t**2 / 6.0 + t**3 / 24.0, (np.expm1(safe) - safe) / safe)


def _segment_integral(f_start: np.ndarray, g_start: np.ndarray, g_end: np.ndarray, t: np.ndarray) -> np.ndarray:
    """int g df from f_start to f_start e^t where g is linear in ln f from g_start to g_end:
    f_start [g_end (e^t - 1) - (g_end - g_start)(e^t - 1 - t)/t] (exact)."""
    return f_start * (g_end * np.expm1(t) - (g_end - g_start) * _expm1_minus_t_over_t(t))


def band_energy_average(frequency_hz: np.ndarray, power: np.ndarray, lower_hz: np.ndarray,
                        upper_hz: np.ndarray) -> np.ndarray:
    """Band averages (1/B) int_{lower}^{upper} P(f) df of a power spectrum P >= 0 (e.g. |FRF|^2).

    Between samples P is interpolated linearly in ln f (the band edges included) and the
    interpolant is integrated exactly over f. On a fine linear grid this is the mean of the lines in
    the band (no bias from noise, unlike interpolating levels in dB); on a coarse log grid it still
    integrates the whole band. ``power`` (..., nf); ``frequency_hz`` (nf,) strictly increasing,
    > 0; edges (nb,) within the frequency range. Returns (..., nb).
    """
    f = np.asarray(frequency_hz, dtype=float)
    g = np.asarray(power, dtype=float)
    lower = np.atleast_1d(np.asarray(lower_hz, dtype=float))
    upper = np.atleast_1d(np.asarray(upper_hz, dtype=float))
    if f.ndim != 1 or f.size < 2 or g.shape[-1] != f.size:
        raise ValueError(f"need frequency_hz (nf >= 2,) and power (..., nf); got {f.shape} and {g.shape}")
    if np.any(g < 0.0) or not np.all(np.isfinite(g)):
        raise ValueError("power: must be finite and >= 0")
    if np.any(lower < f[0] * (1 - 1e-9)) or np.any(upper > f[-1] * (1 + 1e-9)) or np.any(upper <= lower):
        raise ValueError(f"band edges must satisfy {f[0]} <= lower < upper <= {f[-1]} Hz (the data range)")
    u = np.log(f)
    h = np.diff(u)
    # Sum the pieces inside each band (no difference of running totals: a steep spectrum would
    # lose its high bands to cancellation).
    segments = _segment_integral(f[:-1], g[..., :-1], g[..., 1:], h)                 # (..., nf-1)
    lower = np.clip(lower, f[0], f[-1])
    upper = np.clip(upper, f[0], f[-1])
    k_lo = np.clip(np.searchsorted(f, lower, side="right") - 1, 0, f.size - 2)      # segment of lower
    k_hi = np.clip(np.searchsorted(f, upper, side="left") - 1, 0, f.size - 2)       # segment of upper
    ln_lower, ln_upper = np.log(lower), np.log(upper)
    t_lo = np.clip(ln_lower - u[k_lo], 0.0, h[k_lo])
    t_hi = np.clip(ln_upper - u[k_hi], 0.0, h[k_hi])
    g_lower = g[..., k_lo] + (g[..., k_lo + 1] - g[..., k_lo]) * (t_lo / h[k_lo])
    g_upper = g[..., k_hi] + (g[..., k_hi + 1] - g[..., k_hi]) * (t_hi / h[k_hi])
    one_segment = _segment_integral(lower, g_lower, g_upper, ln_upper - ln_lower)
    head = _segment_integral(lower, g_lower, g[..., k_lo + 1], h[k_lo] - t_lo)
    tail = _segment_integral(f[k_hi], g[..., k_hi], g_upper, t_hi)
    j = np.arange(f.size - 1)[:, None]
    inside = ((j > k_lo) & (j < k_hi)).astype(float)                                # (nf-1, nb)
    integral = np.where(k_lo == k_hi, one_segment, head + tail + segments @ inside)
    return integral / (upper - lower)


def position_weights(positions_m: np.ndarray, last_used: np.ndarray | int) -> np.ndarray:
    """Lengths dx_n (m) each position stands for, when positions 0..last_used are used.

    ``positions_m`` (n_pos,) with x_0 = 0, strictly increasing; ``last_used`` int or (nb,) ints.
    dx_0 = x_1/2; dx_n = (x_{n+1} - x_{n-1})/2 for 0 < n < last; dx_last = x_last - x_{last-1}
    (half-way back plus half the previous interval beyond); 0 beyond. Returns (n_pos,) or
    (n_pos, nb).
    """
    x = np.asarray(positions_m, dtype=float)
    interior = np.empty_like(x)
    interior[0] = x[1] / 2.0
    interior[1:-1] = (x[2:] - x[:-2]) / 2.0
    end = np.empty_like(x)
    end[0] = x[1] / 2.0
    end[1:] = np.diff(x)
    interior[-1] = end[-1]
    last = np.asarray(last_used)
    index = np.arange(x.size).reshape((-1,) + (1,) * last.ndim)
    interior = interior.reshape(index.shape)
    end = end.reshape(index.shape)
    return np.where(index < last, interior, np.where(index == last, end, 0.0))


def en15461_positions_m(sleeper_spacing_m: float) -> np.ndarray:
    """The 29 EN 15461 distances from the excitation, m, for a sleeper spacing in m."""
    if not (np.isfinite(sleeper_spacing_m) and sleeper_spacing_m > 0):
        raise ValueError(f"sleeper_spacing_m: must be > 0 (got {sleeper_spacing_m})")
    return np.asarray(EN15461_POSITIONS_IN_SPANS) * float(sleeper_spacing_m)


def _check_bands(bands: Sequence[np.ndarray], f: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    try:
        centres, lower, upper = (np.atleast_1d(np.asarray(b, dtype=float)) for b in bands)
    except (TypeError, ValueError):
        raise ValueError("bands: must be (centres, lower_edges, upper_edges) as from third_octave_bands") from None
    if not (centres.ndim == 1 and centres.shape == lower.shape == upper.shape and centres.size > 0):
        raise ValueError("bands: centres, lower and upper edges must be 1-D arrays of the same length")
    if not (np.all(np.isfinite(lower)) and np.all(lower > 0) and np.all(upper > lower)
            and np.all((centres >= lower) & (centres <= upper))):
        raise ValueError("bands: need 0 < lower <= centre <= upper for every band")
    outside = (lower < f[0] * (1 - 1e-9)) | (upper > f[-1] * (1 + 1e-9))
    if outside.any():
        i = int(np.flatnonzero(outside)[0])
        raise ValueError(f"bands: band {centres[i]:g} Hz ({lower[i]:.4g}-{upper[i]:.4g} Hz) is not covered "
                         f"by the data ({f[0]:g}-{f[-1]:g} Hz)")
    return centres, lower, upper


def decay_rate(frequency_hz: np.ndarray, responses: np.ndarray, positions_m: np.ndarray, *,
               direction: Direction | str, source: str,
               bands: Sequence[np.ndarray] | None = None,
               level_floor_db: float | None = -15.0) -> DecayRate:
    """EN 15461 track decay rate from FRFs along the track (the one implementation used for both
    measured and modelled FRFs).

    frequency_hz: (nf,) Hz, strictly increasing, > 0. responses: (n_pos, nf) complex FRFs, all in
    one quantity (receptance, mobility or accelerance; only ratios between positions at the same
    frequency enter). positions_m: (n_pos,) distances from the excitation, m, strictly increasing,
    the first 0 (the point FRF); any subset of the EN 15461 positions (or any other) is fine.
    bands: (centres, lower, upper) in Hz, default the one-third-octave bands 50 Hz - 5 kHz that
    the data cover entirely. level_floor_db: positions below this band level relative to the
    point FRF, and all farther ones, are excluded (None: keep all).
    """
    f = np.asarray(frequency_hz, dtype=float)
    if f.ndim != 1 or f.size < 2 or not np.all(np.isfinite(f)) or f[0] <= 0 or np.any(np.diff(f) <= 0):
        raise ValueError("frequency_hz: must be a 1-D array of >= 2 finite, strictly increasing frequencies > 0")
    r = np.asarray(responses)
    x = np.asarray(positions_m, dtype=float)
    if x.ndim != 1 or x.size < 2:
        raise ValueError("positions_m: need a 1-D array of at least 2 positions (the point FRF and a transfer)")
    if not np.all(np.isfinite(x)) or abs(x[0]) > 1e-9 or np.any(np.diff(x) <= 0):
        raise ValueError("positions_m: must start at 0 (the point FRF) and increase strictly")
    if r.shape != (x.size, f.size):
        raise ValueError(f"responses: shape {r.shape} is not (n_positions, n_frequencies) = {(x.size, f.size)}")
    if not np.all(np.isfinite(r)):
        raise ValueError("responses: contain NaN or infinite values")
    direction = parse_direction(direction)
    if source not in _SOURCES:
        raise ValueError(f"source: must be one of {_SOURCES} (got {source!r})")
    if level_floor_db is not None and not (np.isfinite(level_floor_db) and level_floor_db < 0):
        raise ValueError(f"level_floor_db: must be a negative number of dB or None (got {level_floor_db})")

    if bands is None:
        centres, lower, upper = third_octave_bands(*DEFAULT_BAND_RANGE_HZ)
        covered = (lower >= f[0] * (1 - 1e-9)) & (upper <= f[-1] * (1 + 1e-9))
        if not covered.any():
            raise ValueError(f"frequency_hz: the data ({f[0]:g}-{f[-1]:g} Hz) cover no one-third-octave band "
                             f"between {DEFAULT_BAND_RANGE_HZ[0]:g} and {DEFAULT_BAND_RANGE_HZ[1]:g} Hz")
        centres, lower, upper = centres[covered], lower[covered], upper[covered]
    else:
        centres, lower, upper = _check_bands(bands, f)

    energy = band_energy_average(f, np.abs(r) ** 2, lower, upper)          # (n_pos, nb)
    if np.any(energy[0] <= 0.0):
        i = int(np.flatnonzero(energy[0] <= 0.0)[0])
        raise ValueError(f"responses: the point FRF has no energy in the {centres[i]:g} Hz band")
    ratio = energy / energy[0]
    with np.errstate(divide="ignore"):
        levels_db = 10.0 * np.log10(ratio)
    if level_floor_db is None:
        used = np.ones(ratio.shape, dtype=bool)
    else:
        used = np.logical_and.accumulate(levels_db >= level_floor_db, axis=0)
    n_used = used.sum(axis=0)                                              # >= 1: row 0 is 0 dB
    weights = position_weights(x, n_used - 1)                              # (n_pos, nb), 0 if unused
    decay = DB_PER_NEPER_POWER / np.sum(ratio * weights, axis=0)
    return DecayRate(direction=direction, band_centres_hz=centres, decay_db_per_m=decay, source=source,
                     positions_used=n_used, band_lower_hz=lower, band_upper_hz=upper, positions_m=x,
                     relative_levels_db=levels_db, level_floor_db=level_floor_db)


def measured_decay_rate(mset: MeasurementSet, *, bands: Sequence[np.ndarray] | None = None,
                        level_floor_db: float | None = -15.0) -> DecayRate:
    """Decay rate of a validated :class:`MeasurementSet` (raises MeasurementError if invalid).

    Coherence is not used to weight or drop frequencies; the FRFs are taken as given.
    """
    positions, values = mset.responses_matrix()
    return decay_rate(mset.frequency_hz, values, positions, direction=mset.direction, source="measured",
                      bands=bands, level_floor_db=level_floor_db)
