"""The discrepancy workflow: find where model and measurement disagree, name the missing effect.

1. Fit the baseline model (a simple track model: Timoshenko beam rail, rigid mass sleepers, one
   pad spring) to the measurements.
2. Compare its residuals with the measurement noise (the random error the coherence and the number
   of averages imply, per band and per line): if they are consistent, stop.
3. For every catalogued effect (:mod:`effects`) not yet in the model and acting in a measured
   direction, refit the model with it, starting from the current estimate.
4. Rank the candidates by the Bayesian information criterion on the noise-whitened residuals,
   BIC = chi^2 + k ln n (k: fitted parameters, n: residuals), i.e. by how much they reduce the
   misfit, penalised for the parameters they add. Accept the best if it lowers the BIC by more
   than ``threshold`` (10: "very strong" evidence) and repeat from 2.
"""
from __future__ import annotations

import json
import math
import time
from dataclasses import asdict, dataclass, field
from typing import Callable, Sequence

import numpy as np

from track_dyn_ros.inverse.labels import ResidualLabel
from track_dyn_ros.model.effects import EFFECTS
from track_dyn_ros.model.spec import ModelSpec

#: The baseline of the workflow: the simplest model in the paper's family.
BASELINE = ModelSpec.baseline()


@dataclass(frozen=True)
class CandidateFit:
    """What the workflow needs of one fit: the model specification, the fitted values (track and
    effect parameters), the raw residuals (dB, model - measurement) with their noise standard
    deviation and labels, and the number of fitted parameters."""

    config: ModelSpec
    values: dict[str, float]
    residual_db: np.ndarray
    noise_db: np.ndarray
    labels: tuple[ResidualLabel, ...]
    n_parameters: int

    def __post_init__(self) -> None:
        object.__setattr__(self, "labels", tuple(ResidualLabel.parse(lab) for lab in self.labels))

    @property
    def chi2(self) -> float:
        return float(np.sum((self.residual_db / self.noise_db) ** 2))

    @property
    def n_residuals(self) -> int:
        return int(self.residual_db.size)

    @property
    def bic(self) -> float:
        return self.chi2 + self.n_parameters * math.log(max(self.n_residuals, 2))

    @property
    def misfit_db(self) -> float:
        """RMS of the 10 log10 decay-rate and 20 log10 mobility residuals, dB."""
        return float(np.sqrt(np.mean(self.residual_db ** 2)))

    def band_misfit_db(self, band_hz: tuple[float, float], directions: Sequence[str]) -> float:
        """RMS residual within an effect's band and directions (nan if none there)."""
        sel = [i for i, lab in enumerate(self.labels)
               if lab.direction in directions and band_hz[0] <= lab.frequency_hz <= band_hz[1]]
        return float(np.sqrt(np.mean(self.residual_db[sel] ** 2))) if sel else float("nan")

    def consistent_with_noise(self, sigmas: float = 3.0) -> bool:
        """chi^2 per residual within ``sigmas`` standard deviations of its expectation under noise
        only (mean n - k, variance 2 (n - k))."""
        dof = max(self.n_residuals - self.n_parameters, 1)
        return self.chi2 <= dof + sigmas * math.sqrt(2 * dof)


Fitter = Callable[..., CandidateFit]


@dataclass(frozen=True)
class CandidateScore:
    effect: str
    misfit_db: float
    band_misfit_before_db: float
    band_misfit_after_db: float
    delta_bic: float
    values: dict[str, float]


@dataclass
class DiscrepancyIteration:
    before: CandidateFit
    candidates: list[CandidateScore]
    chosen: str | None
    reason: str


@dataclass
class DiscrepancyReport:
    """The workflow's result: the iterations (candidates with scores, the effect chosen and why),
    the final model and fit, and the misfit before (baseline) and after (final)."""

    baseline: CandidateFit
    final: CandidateFit
    iterations: list[DiscrepancyIteration] = field(default_factory=list)
    elapsed_s: float = 0.0

    @property
    def effects_named(self) -> tuple[str, ...]:
        return tuple(it.chosen for it in self.iterations if it.chosen)

    @property
    def misfit_before_db(self) -> float:
        return self.baseline.misfit_db

    @property
    def misfit_after_db(self) -> float:
        return self.final.misfit_db

    def to_dict(self) -> dict:
        def fit(s: CandidateFit) -> dict:
            return {"model": s.config.describe(), "effects": list(s.config.effects),
                    "values": s.values, "misfit_db": s.misfit_db, "chi2": s.chi2,
                    "n_residuals": s.n_residuals, "n_parameters": s.n_parameters, "bic": s.bic}
        return {
            "effects_named": list(self.effects_named),
            "misfit_before_db": self.misfit_before_db, "misfit_after_db": self.misfit_after_db,
            "baseline": fit(self.baseline), "final": fit(self.final),
            "iterations": [{"candidates": [asdict(c) for c in it.candidates], "chosen": it.chosen,
                            "reason": it.reason, "misfit_before_db": it.before.misfit_db}
                           for it in self.iterations],
            "elapsed_s": self.elapsed_s,
        }

    def to_json(self) -> str:
        return json.dumps(self.to_dict(), indent=2, default=float)

    def to_text(self) -> str:
        lines = [f"baseline: {self.baseline.config.describe()}, misfit {self.misfit_before_db:.2f} dB "
                 f"(chi2 {self.baseline.chi2:.0f} on {self.baseline.n_residuals} residuals)"]
        for k, it in enumerate(self.iterations, 1):
            lines.append(f"iteration {k}: misfit {it.before.misfit_db:.2f} dB")
            for c in sorted(it.candidates, key=lambda c: c.delta_bic):
                lines.append(f"  {c.effect:28s} misfit {c.misfit_db:6.2f} dB  in its band "
                             f"{c.band_misfit_before_db:5.2f} -> {c.band_misfit_after_db:5.2f} dB  "
                             f"dBIC {c.delta_bic:9.1f}")
            lines.append(f"  -> {it.chosen or 'none'}: {it.reason}")
        lines.append(f"final: {self.final.config.describe()}, misfit {self.misfit_after_db:.2f} dB")
        if self.effects_named:
            lines.append("effects named: " + ", ".join(self.effects_named))
            for name in self.effects_named:
                lines.append(f"  {name}: {EFFECTS[name].description}")
        else:
            lines.append("no missing effect named: the baseline explains the data")
        return "\n".join(lines)


def _converged(fitter: Fitter, fit: CandidateFit) -> CandidateFit:
    """The accepted configuration refitted from its own values and from the default start, the
    best kept. Otherwise the next iteration's candidates are credited with what is only a better
    fit of this configuration: more iterations (the evaluation budget can end first), or another
    basin - a baseline that compensated a missing effect with extreme values leaves the fit with
    the effect in the wrong basin, and a candidate refitted from elsewhere would find the right
    one with its own parameter at its null value."""
    best = fit
    for start in (fit.values, None):
        again = fitter(fit.config, start)
        if again.bic < best.bic:
            best = again
    return best


def diagnose(fitter: Fitter, *, directions: Sequence[str], baseline: ModelSpec = BASELINE,
             catalogue: Sequence[str] | None = None, max_iterations: int = 3,
             threshold: float = 10.0, screening_evaluations: int = 30,
             progress: Callable[[str], None] | None = None) -> DiscrepancyReport:
    """Run the workflow with ``fitter(config, start_values, max_evaluations=None) -> CandidateFit``
    on data measured in ``directions``. ``catalogue`` limits the effects tried (default: all
    registered). Candidates are first screened with short fits (``screening_evaluations`` model
    evaluations each); the best one is then fitted to convergence before it is judged."""
    t0 = time.perf_counter()
    say = progress or (lambda message: None)
    names = list(EFFECTS) if catalogue is None else list(catalogue)
    say(f"fitting the baseline ({baseline.describe()})")
    current = fitter(baseline, None)
    report = DiscrepancyReport(baseline=current, final=current)
    for _ in range(max_iterations):
        if current.consistent_with_noise():
            report.iterations.append(DiscrepancyIteration(current, [], None,
                                                          "residuals consistent with the measurement noise"))
            break
        tried = [n for n in names if n not in current.config.effects
                 and EFFECTS[n].applies(current.config)
                 and any(d in EFFECTS[n].directions for d in directions)]
        if not tried:
            report.iterations.append(DiscrepancyIteration(current, [], None, "no untried effect left"))
            break
        scores, fits = [], {}
        for n in tried:
            say(f"screening {n}")
            trial = fitter(current.config.with_effect(n), current.values,
                           max_evaluations=screening_evaluations)
            if trial.bic > current.bic:
                # a worse fit than without the effect (which it contains) is a local minimum:
                # restart it from the effect's own default start
                retry = fitter(current.config.with_effect(n), None,
                               max_evaluations=screening_evaluations)
                trial = retry if retry.bic < trial.bic else trial
            fits[n] = trial
            effect = EFFECTS[n]
            scores.append(CandidateScore(
                effect=n, misfit_db=trial.misfit_db,
                band_misfit_before_db=current.band_misfit_db(effect.band_hz, effect.directions),
                band_misfit_after_db=trial.band_misfit_db(effect.band_hz, effect.directions),
                delta_bic=trial.bic - current.bic, values=trial.values))
        best = min(scores, key=lambda c: c.delta_bic)
        if best.delta_bic < -threshold:
            say(f"fitting {best.effect} to convergence")
            full = fitter(current.config.with_effect(best.effect), fits[best.effect].values)
            if full.bic < fits[best.effect].bic:
                fits[best.effect] = full
                i = scores.index(best)
                best = CandidateScore(effect=best.effect, misfit_db=full.misfit_db,
                                      band_misfit_before_db=best.band_misfit_before_db,
                                      band_misfit_after_db=full.band_misfit_db(
                                          EFFECTS[best.effect].band_hz, EFFECTS[best.effect].directions),
                                      delta_bic=full.bic - current.bic, values=full.values)
                scores[i] = best
        if best.delta_bic < -threshold:
            say(f"refitting with {best.effect} from its estimate and from the default start")
            accepted = _converged(fitter, fits[best.effect])
            reason = (f"lowers the BIC by {-best.delta_bic:.1f} (misfit {current.misfit_db:.2f} -> "
                      f"{accepted.misfit_db:.2f} dB)")
            report.iterations.append(DiscrepancyIteration(current, scores, best.effect, reason))
            current = accepted
            report.final = current
        else:
            report.iterations.append(DiscrepancyIteration(
                current, scores, None, f"no effect lowers the BIC by more than {threshold:g} "
                                       f"(best {best.effect}: {best.delta_bic:+.1f})"))
            break
    report.elapsed_s = time.perf_counter() - t0
    return report
