"""Fitting a model configuration with effects (the fits of the discrepancy workflow).

The measured data are reduced once (:func:`inverse.data.prepare_measurement_set`: valid bands,
decay levels, mobility lines and their random errors from coherence and averages); each model
configuration gets a :class:`~inverse.forward.DirectionForward` whose model spec applies the
configuration's effects. The residuals are whitened by a *fixed* noise model - the random error
of the measurement (coherence and averages), the decay-rate error of the position-to-position
scatter estimated from the set itself (:func:`inverse.data.position_scatter_db`) and a small
floor - so that fits of different configurations are compared on the same scale (the
information criterion of the workflow needs that). An extra error estimated from a fit's
residuals, as the estimation does, would be inflated by the very discrepancy being looked for.
"""
from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import Mapping, Sequence

import numpy as np
from scipy.optimize import least_squares

from track_dyn_ros.inverse.data import PreparedSet, prepare_measurement_set
from track_dyn_ros.inverse.discrepancy import FitSummary
from track_dyn_ros.inverse.effects import EFFECTS, ModelConfig
from track_dyn_ros.inverse.forward import DirectionForward, ModelSpec
from track_dyn_ros.inverse.parameters import DEFAULT_BOUNDS, default_free_parameters
from track_dyn_ros.model.measurement import MeasurementSet
from track_dyn_ros.model.parameters import TrackParameters
from track_dyn_ros.model.track import TrackModel


@dataclass(frozen=True, kw_only=True)
class EffectSpec(ModelSpec):
    """A ModelSpec whose built models carry the effects of ``config`` with values ``extra``."""

    config: ModelConfig = field(default_factory=ModelConfig)
    extra: tuple[tuple[str, float], ...] = ()

    def build(self, template: TrackModel, params: TrackParameters) -> TrackModel:
        model = super().build(template, params)
        values = dict(self.extra)
        for name in self.config.effects:
            effect = EFFECTS[name]
            if effect.modify is not None:
                model = effect.modify(model, params, values)
        return model


def spec_for(config: ModelConfig, extra: Mapping[str, float] | None = None) -> EffectSpec:
    values = {p.name: p.start for p in config.extra_parameters()}
    values.update(extra or {})
    return EffectSpec(rail=config.rail, sleeper=config.sleeper, mesh=config.mesh,
                      pad_config=config.pad_config, n_sleepers=config.n_sleepers,
                      effects=config.effects, config=config, extra=tuple(sorted(values.items())))


@dataclass
class EffectFitter:
    """Fits configurations to one track's measurement sets: ``fitter(config, start) -> FitSummary``.

    base: the track's fixed properties and the default start; free: the track parameters fitted
    (default: those of the measured directions); points_per_decade: fit lines; noise_floor_db:
    added in quadrature to each residual's random error; max_evaluations: per fit."""

    measurements: Sequence[MeasurementSet]
    base: TrackParameters
    free: tuple[str, ...] | None = None
    points_per_decade: float = 15.0
    noise_floor_db: float = 0.25
    max_evaluations: int = 100
    _forwards: dict = field(default_factory=dict, repr=False)

    def __post_init__(self) -> None:
        self.directions = tuple(sorted({m.direction.value for m in self.measurements}))
        self.base = self.base.replace(sleeper_spacing=float(self.measurements[0].sleeper_spacing_m))
        self.free = tuple(self.free or default_free_parameters(self.directions))
        self.sets: dict[str, list[PreparedSet]] = {d: [] for d in self.directions}
        for i, m in enumerate(self.measurements):
            self.sets[m.direction.value].append(
                prepare_measurement_set(m, label=f"[{i}]", points_per_decade=self.points_per_decade))
        measured, sigma, labels = [], [], []
        for d in self.directions:
            for s in self.sets[d]:
                if s.n_bands:
                    measured.append(s.decay_level_db)
                    sigma.append(np.sqrt(np.diag(s.decay_covariance_db2) + self.noise_floor_db ** 2))
                    labels += [f"{d}/decay/{c:g}" for c in s.band_centres_hz]
                mask = s.mobility_mask
                measured.append(s.mobility_level_db[mask])
                sigma.append(np.sqrt(s.mobility_variance_db2[mask] + self.noise_floor_db ** 2))
                labels += [f"{d}/mobility/{f:.4g}" for f in s.frequency_hz[mask]]
        self.measured = np.concatenate(measured)
        self.sigma = np.concatenate(sigma)
        self.labels = tuple(labels)

    # ------------------------------------------------------------------ evaluation
    def _forward(self, config: ModelConfig, d: str) -> DirectionForward:
        key = (replace(config, effects=()), config.effects, d)
        if key not in self._forwards:
            self._forwards[key] = DirectionForward(self.base, d, spec_for(config), self.sets[d])
        return self._forwards[key]

    def predict(self, config: ModelConfig, values: Mapping[str, float]) -> np.ndarray:
        params = self.base.replace(**{n: values[n] for n in self.free})
        extra = {p.name: values[p.name] for p in config.extra_parameters()}
        parts = []
        for d in self.directions:
            fw = self._forward(config, d)
            fw.spec = spec_for(config, extra)
            for s, p in zip(fw.sets, fw.predict(params)):
                if s.n_bands:
                    parts.append(p.decay_level_db)
                parts.append(p.mobility_level_db[s.mobility_mask])
        return np.concatenate(parts)

    # ------------------------------------------------------------------ fitting
    def _grid_start(self, config: ModelConfig, start: Mapping[str, float]) -> dict[str, float]:
        """Start values of the effects' extra parameters: the best point of a coarse grid over
        their bounds (track parameters held at ``start``), since responses such as a moved
        pinned-pinned resonance are far from linear in them."""
        extras = config.extra_parameters()
        axes = [np.linspace(p.lower, p.upper, 5 if len(extras) == 1 else 3) for p in extras]
        base = {n: start.get(n, getattr(self.base, n)) for n in self.free}
        best, best_cost = {}, np.inf
        for point in np.stack(np.meshgrid(*axes, indexing="ij"), -1).reshape(-1, len(extras)):
            trial = dict(base, **{p.name: float(v) for p, v in zip(extras, point)})
            r = (self.predict(config, trial) - self.measured) / self.sigma
            cost = float(np.sum(np.where(np.isfinite(r), r, 1e3) ** 2))
            if cost < best_cost:
                best, best_cost = {p.name: float(v) for p, v in zip(extras, point)}, cost
        return best

    def __call__(self, config: ModelConfig, start: Mapping[str, float] | None = None, *,
                 max_evaluations: int | None = None) -> FitSummary:
        extras = config.extra_parameters()
        start = dict(start or {})
        if extras:
            start.update(self._grid_start(config, start))
        names = list(self.free) + [p.name for p in extras]
        x0, lo, hi, log = [], [], [], []
        for n in self.free:
            low, high = DEFAULT_BOUNDS[n]
            v = float(np.clip(start.get(n, getattr(self.base, n)), low * 1.001, high / 1.001))
            x0.append(np.log(v)); lo.append(np.log(low)); hi.append(np.log(high)); log.append(True)
        for p in extras:
            v = float(np.clip(start.get(p.name, p.start), p.lower, p.upper))
            if p.log:
                x0.append(np.log(v)); lo.append(np.log(p.lower)); hi.append(np.log(p.upper))
            else:
                x0.append(v); lo.append(p.lower); hi.append(p.upper)
            log.append(p.log)
        log = np.array(log)

        def values_of(x):
            v = np.where(log, np.exp(x), x)
            return dict(zip(names, v.tolist()))

        def residuals(x):
            r = (self.predict(config, values_of(x)) - self.measured) / self.sigma
            return np.where(np.isfinite(r), r, 1e3)

        x0 = np.clip(np.array(x0), np.array(lo) + 1e-9, np.array(hi) - 1e-9)
        sol = least_squares(residuals, x0, bounds=(lo, hi), method="trf", diff_step=1e-3,
                            max_nfev=max_evaluations or self.max_evaluations, x_scale=1.0)
        values = values_of(sol.x)
        raw = sol.fun * self.sigma
        return FitSummary(config=config, values=values, residual_db=raw, noise_db=self.sigma,
                          labels=self.labels, n_parameters=len(names))
