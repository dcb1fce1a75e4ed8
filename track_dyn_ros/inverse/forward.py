"""The forward model of a fit: the coupled track model evaluated at exactly what was measured.

:class:`~track_dyn_ros.model.spec.ModelSpec` (the one model specification, re-exported here) says
which track model is fitted: rail and sleeper kinds, pad layout, number of sleepers and waves, and
the effects switched on. A :class:`DirectionForward` holds,
for one direction, a template :class:`~track_dyn_ros.model.track.TrackModel` built once from the
fixed properties (rail, sleeper geometry, spacing); a trial parameter set only replaces the supports
(:meth:`TrackModel.with_supports`), so the rail object and its free-rail waves (cached by
:func:`track_dyn_ros.model.track.rail_waves`) are reused: per evaluation only the pad and sleeper
impedances and the coupling are computed.

The model is evaluated at the measured excitation position relative to the sleepers, at the
measured response positions and on the fit lines of each set; decay rates come from the same
:func:`~track_dyn_ros.model.decay.decay_rate` as the measured ones, summed over the positions the
measurement kept in each band.
"""
from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, replace

import numpy as np

from track_dyn_ros.model.decay import decay_rate
from track_dyn_ros.model.measurement import Quantity, conversion_factor
from track_dyn_ros.model.parameters import TrackParameters
from track_dyn_ros.model.spec import ModelSpec
from track_dyn_ros.model.track import rail_waves
from track_dyn_ros.model.waveguide import DEFAULT_N_WAVES, FreeRailWaves

from track_dyn_ros.inverse.data import DB_PER_NEPER_AMPLITUDE, PreparedSet

__all__ = ["ModelSpec", "Prediction", "DirectionForward", "SubsetWavesRail"]


@dataclass(frozen=True, eq=False)
class SubsetWavesRail:
    """A rail whose free waves on a subset of a parent frequency grid are sliced from the parent's
    (cached) waves instead of being solved again; everything else is the parent rail's."""

    parent: object
    parent_frequencies_hz: np.ndarray
    n_waves: int | None

    @property
    def matrices(self):
        return self.parent.matrices

    @property
    def description(self) -> str:
        return self.parent.description

    def excitation_vector(self, direction, point=None):
        return self.parent.excitation_vector(direction, point)

    def pad_attachment(self, config="three"):
        return self.parent.pad_attachment(config)

    def waves(self, frequencies_hz, n_waves=DEFAULT_N_WAVES, **kwargs) -> FreeRailWaves:
        f = np.asarray(frequencies_hz, float)
        pf = self.parent_frequencies_hz
        idx = np.searchsorted(pf, f)
        if n_waves == self.n_waves and np.all(idx < pf.size) and np.allclose(pf[np.minimum(idx, pf.size - 1)], f,
                                                                            rtol=1e-12, atol=0):
            w = rail_waves(self.parent, pf, self.n_waves)
            return FreeRailWaves(w.frequencies_hz[idx], w.wavenumbers[idx], w.modes[idx], w.modal_norms[idx],
                                 w.parity, dict(w.meta, subset=True))
        return self.parent.waves(f, n_waves, **kwargs)


@dataclass(frozen=True)
class Prediction:
    """Model values for one prepared set: decay_level_db (nb,) 10 log10(decay / 1 dB/m) in its
    valid bands, mobility_level_db (nf,) 20 log10 |Y| on its fit lines, and the complex point
    mobility (nf,) m s^-1 N^-1 and transfer receptances (n_pos, nf) m/N for plots."""

    decay_level_db: np.ndarray
    mobility_level_db: np.ndarray
    point_mobility: np.ndarray
    receptance: np.ndarray


def model_decay_level_db(prepared: PreparedSet, responses: np.ndarray) -> np.ndarray:
    """10 log10(decay) in the set's valid bands from FRFs (n_pos, nf) in the set's quantity,
    summing in each band the positions the measurement used there (decay_rate with no floor on
    that many positions)."""
    out = np.empty(prepared.n_bands)
    if prepared.n_bands == 0:
        return out
    distances = prepared.distances_m
    order = np.argsort(distances, kind="stable")
    d, r = distances[order], responses[order]
    for n in np.unique(prepared.positions_used):
        sel = prepared.positions_used == n
        rate = decay_rate(prepared.frequency_hz, r[:n], d[:n], direction=prepared.direction, source="model",
                          bands=(prepared.band_centres_hz[sel], prepared.band_lower_hz[sel],
                                 prepared.band_upper_hz[sel]), level_floor_db=None)
        out[sel] = rate.decay_level_db()
    return out


class DirectionForward:
    """Forward model of one direction for its prepared sets.

    ``base``: the track parameters (fixed properties); ``spec``: the model; ``sets``: the prepared
    sets of this direction; ``frequency_subset_of``: optionally a parent grid (Hz) whose waves are
    already cached, of which the sets' lines are a subset (the waves are then sliced, not solved).
    """

    def __init__(self, base: TrackParameters, direction: str, spec: ModelSpec, sets: Sequence[PreparedSet], *,
                 frequency_subset_of: np.ndarray | None = None) -> None:
        if any(s.direction != direction for s in sets):
            raise ValueError("DirectionForward: all sets must be of its direction")
        self.direction = direction
        self.spec = spec
        self.sets = list(sets)
        template = spec.template(base, direction)
        if frequency_subset_of is not None:
            template = replace(template, rail=SubsetWavesRail(template.rail, np.asarray(frequency_subset_of, float),
                                                              template.n_waves), _cache={})
        self.template = template
        self.centre_x = template.above_sleeper_x()
        self.n_evaluations = 0
        # sets sharing a frequency grid and rail point are solved together
        groups: dict[tuple, list[int]] = {}
        for i, s in enumerate(self.sets):
            groups.setdefault((s.frequency_hz.tobytes(), s.rail_point), []).append(i)
        self._groups = []
        for members in groups.values():
            exc = np.unique(np.round([self.centre_x + self.sets[i].excitation_offset_m for i in members], 9))
            resp = np.unique(np.round(np.concatenate(
                [self.centre_x + self.sets[i].excitation_offset_m + self.sets[i].response_offsets_m
                 for i in members]), 9))
            self._groups.append((members, exc, resp))

    def frequencies(self) -> list[np.ndarray]:
        return [self.sets[m[0]].frequency_hz for m, _, _ in self._groups]

    def predict(self, params: TrackParameters, values: Mapping[str, float] | None = None) -> list[Prediction]:
        """Model values for every set (in the order of ``sets``) with the pads and ballast of
        ``params`` and the effects' parameter ``values`` (default: the spec's)."""
        model = self.spec.build(self.template, params, values)
        self.n_evaluations += 1
        out: list[Prediction | None] = [None] * len(self.sets)
        for members, exc, resp in self._groups:
            first = self.sets[members[0]]
            f = first.frequency_hz
            point = first.rail_point
            alpha = model.receptance(f, excitation_x=exc, response_x=resp, excitation_point=point,
                                     response_point=point)                       # (nf, R, E)
            for i in members:
                s = self.sets[i]
                xe = self.centre_x + s.excitation_offset_m
                e = int(np.argmin(np.abs(exc - xe)))
                rows = [int(np.argmin(np.abs(resp - (xe + o)))) for o in s.response_offsets_m]
                receptance = alpha[:, rows, e].T                                  # (n_pos, nf)
                mobility = 2j * np.pi * f * receptance[0]
                frf = receptance * conversion_factor(f, Quantity.RECEPTANCE, s.quantity)
                out[i] = Prediction(decay_level_db=model_decay_level_db(s, frf),
                                    mobility_level_db=DB_PER_NEPER_AMPLITUDE * np.log(np.abs(mobility)),
                                    point_mobility=mobility, receptance=receptance)
        return out  # type: ignore[return-value]
