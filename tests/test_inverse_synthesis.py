"""Synthetic hammer-test data for the inverse tests and the fit benchmark, and tests of it.

The data are what the coupled track model predicts for a track, turned into a measurement:

* exact receptances of the model at the 29 EN 15461 positions from mid-span, and the point
  receptance above a sleeper (:func:`exact_track_responses`);
* position-to-position variability of the transfer FRFs
  (:func:`track_dyn_ros.model.hammer_test.position_variability`): a real
  track is not perfectly periodic and no two accelerometer positions see the same local support,
  so each transfer FRF deviates from the model by a random gain that varies smoothly with
  frequency (independent Gaussian levels in dB at the one-third-octave centres, interpolated in
  log-frequency; the power gain has mean 1 so band energies are unbiased). Its level is chosen so
  that the decay rates scatter by about 1 dB (checked below);
* hammer-test noise on every FRF by :func:`track_dyn_ros.io.synthetic.simulate_hammer_test`
  (impact-to-impact force variation, accelerometer noise, H1 averaging, the resulting coherence).

The point FRFs get only the hammer-test noise.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pytest

from track_dyn_ros.io.synthetic import measurement_set_from_receptance, simulate_hammer_test
from track_dyn_ros.model.hammer_test import POSITION_VARIABILITY_DB as VARIABILITY_DB, position_variability
from track_dyn_ros.model.decay import EN15461_POSITIONS_IN_SPANS, decay_rate, third_octave_bands
from track_dyn_ros.model.measurement import MeasurementSet
from track_dyn_ros.model.parameters import TrackParameters, load_preset
from track_dyn_ros.model.track import TrackModel
from track_dyn_ros.model.waveguide import default_frequencies

#: The paper's analysis grid: 40 Hz - 8 kHz, 50 points per decade.
FREQUENCIES_HZ = default_frequencies()


@dataclass(frozen=True)
class ExactResponses:
    """Model receptances: positions_m (29,) distances from the mid-span excitation, mid_span
    (29, nf) m/N (the point FRF first), above_sleeper (nf,) m/N point receptance above a sleeper."""

    frequency_hz: np.ndarray
    positions_m: np.ndarray
    mid_span: np.ndarray
    above_sleeper: np.ndarray


def exact_track_responses(params: TrackParameters, direction: str, frequency_hz: np.ndarray = FREQUENCIES_HZ, *,
                          n_sleepers: int | None = None, rail: str = "fe") -> ExactResponses:
    model = TrackModel.from_parameters(params, direction, n_sleepers=n_sleepers, rail=rail)
    xm, xs = model.mid_span_x(), model.above_sleeper_x()
    positions = np.asarray(EN15461_POSITIONS_IN_SPANS) * params.sleeper_spacing
    alpha = model.receptance(frequency_hz, excitation_x=np.array([xm, xs]),
                             response_x=np.concatenate([xm + positions, [xs]]))
    return ExactResponses(np.asarray(frequency_hz, float), positions, alpha[:, :-1, 0].T, alpha[:, -1, 1])


def synthetic_measurement_sets(params: TrackParameters, direction: str, *, rng: int | np.random.Generator,
                               exact: ExactResponses | None = None, variability_db: float = VARIABILITY_DB,
                               acceleration_noise: float = 2e-4, n_averages: int = 5, above_sleeper: bool = True,
                               n_sleepers: int | None = None, frequency_hz: np.ndarray = FREQUENCIES_HZ,
                               quantity: str = "accelerance") -> list[MeasurementSet]:
    """A mid-span EN 15461 set (point + 28 transfers) and, optionally, a point FRF above a sleeper,
    as accelerance with coherence (see the module docstring). ``acceleration_noise = 0`` and
    ``variability_db = 0`` give the exact model values (coherence 1)."""
    rng = np.random.default_rng(rng)
    exact = exact or exact_track_responses(params, direction, frequency_hz, n_sleepers=n_sleepers)
    f = exact.frequency_hz
    gains = position_variability(f, exact.positions_m.size, variability_db, rng) if variability_db > 0 else 1.0
    spacing = params.sleeper_spacing
    measured, coherence = simulate_hammer_test(exact.mid_span * gains, f, n_averages=n_averages,
                                               acceleration_noise=acceleration_noise, rng=rng)
    sets = [measurement_set_from_receptance(measured, f, exact.positions_m, site_id="synthetic",
                                            track_id=params.name, direction=direction, sleeper_spacing_m=spacing,
                                            excitation_offset_m=spacing / 2, quantity=quantity,
                                            coherence=coherence, n_averages=n_averages)]
    if above_sleeper:
        point, point_coherence = simulate_hammer_test(exact.above_sleeper[None, :], f, n_averages=n_averages,
                                                      acceleration_noise=acceleration_noise, rng=rng)
        sets.append(measurement_set_from_receptance(point, f, [0.0], site_id="synthetic", track_id=params.name,
                                                    direction=direction, sleeper_spacing_m=spacing,
                                                    excitation_offset_m=0.0, quantity=quantity,
                                                    coherence=point_coherence, n_averages=n_averages))
    return sets


# ------------------------------------------------------------------------------------------ tests
def test_noise_free_synthesis_is_the_model():
    params = load_preset("track_b")
    f = np.geomspace(100, 2000, 27)
    exact = exact_track_responses(params, "vertical", f, n_sleepers=41)
    sets = synthetic_measurement_sets(params, "vertical", rng=0, exact=exact, variability_db=0.0,
                                      acceleration_noise=0.0)
    positions, values = sets[0].responses_matrix("receptance")
    assert np.allclose(positions, exact.positions_m)
    assert np.allclose(values, exact.mid_span, rtol=1e-12, atol=0)
    assert np.allclose(sets[1].point.as_quantity("receptance").values, exact.above_sleeper, rtol=1e-12)
    assert sets[1].excitation_offset_m == 0.0 and sets[0].excitation_offset_m == params.sleeper_spacing / 2


def test_variability_gains_have_unit_mean_power_and_the_requested_spread():
    rng = np.random.default_rng(1)
    f = np.geomspace(50, 5000, 101)
    gains = np.stack([position_variability(f, 3, 3.0, rng) for _ in range(4000)])   # (draws, 3, nf)
    assert np.all(gains[:, 0] == 1.0)
    power = gains[:, 1:] ** 2
    assert np.allclose(power.mean(axis=0), 1.0, atol=0.06)
    levels = 10 * np.log10(power)
    assert np.allclose(levels.std(axis=0), 3.0, rtol=0.06)
    # smooth in frequency: neighbouring lines (1/50 decade apart) are strongly correlated
    c = np.corrcoef(levels[:, 0, 40], levels[:, 0, 41])[0, 1]
    assert c > 0.8


def test_variability_gives_about_one_db_scatter_in_the_decay_rate():
    """The synthetic data's 10 log10(decay rate) scatters by about 1 dB rms around the model's
    (Track A vertical, 41 sleepers for speed; over 12 draws)."""
    params = load_preset("track_a")
    exact = exact_track_responses(params, "vertical", n_sleepers=41)
    reference = decay_rate(exact.frequency_hz, exact.mid_span, exact.positions_m, direction="vertical",
                           source="model").decay_level_db()
    errors = []
    for seed in range(12):
        mset = synthetic_measurement_sets(params, "vertical", rng=seed, exact=exact, above_sleeper=False)[0]
        positions, values = mset.responses_matrix()
        measured = decay_rate(mset.frequency_hz, values, positions, direction="vertical", source="measured")
        errors.append(measured.decay_level_db() - reference)
    rms = float(np.sqrt(np.mean(np.square(errors))))
    assert 0.6 < rms < 1.6
