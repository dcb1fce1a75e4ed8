"""The estimation machinery on problems with known answers (no track model): the Levenberg-Marquardt
solver, the extra-noise (variance component) estimate, the sandwich covariance with
autocorrelated residuals and its interval coverage, the identifiability flags, and the
delete-a-block jackknife for smooth (model-form) errors."""
from __future__ import annotations

import numpy as np
import pytest
from scipy import stats

from track_dyn_ros.inverse.optimize import Problem, levenberg_marquardt
from track_dyn_ros.inverse.parameters import ParameterSpace, default_free_parameters
from track_dyn_ros.inverse.uncertainty import (
    Groups,
    assess,
    block_jackknife,
    frequency_blocks,
    lag1_correlation,
    noise_excess,
    update_extra_noise,
)


class _Counting:
    """Exponential-decay model y = a exp(-b t) + c, residuals model - data, FD Jacobian."""

    def __init__(self, t, y, sigma):
        self.t, self.y, self.sigma = t, y, sigma
        self.calls = 0

    def model(self, x):
        a, b, c = x
        return a * np.exp(-b * self.t) + c

    def raw(self, x):
        self.calls += 1
        return self.model(x) - self.y

    def raw_jacobian(self, x, h=1e-7):
        r0 = self.raw(x)
        cols = []
        for j in range(x.size):
            xj = x.copy()
            xj[j] += h
            cols.append((self.raw(xj) - r0) / h)
        return np.column_stack(cols)


def test_levenberg_marquardt_matches_scipy_and_saves_evaluations():
    from scipy.optimize import least_squares

    rng = np.random.default_rng(3)
    t = np.linspace(0, 4, 60)
    truth = np.array([2.0, 1.3, 0.5])
    m = _Counting(t, truth[0] * np.exp(-truth[1] * t) + truth[2] + 0.02 * rng.standard_normal(t.size), 0.02)
    w = np.full(t.size, 1 / 0.02)
    problem = Problem(raw=m.raw, raw_jacobian=m.raw_jacobian, weights=lambda: w, lower=np.full(3, -10.0),
                      upper=np.full(3, 10.0), evaluations=lambda: m.calls)
    res = levenberg_marquardt(problem, np.array([1.0, 0.5, 0.0]), max_evaluations=200, xtol=1e-10,
                              se_tolerance=1e-3, cost_tolerance=1e-12)
    ref = least_squares(lambda x: w * (m.model(x) - m.y), np.array([1.0, 0.5, 0.0]), xtol=1e-14, ftol=1e-14)
    assert res.converged
    assert np.allclose(res.x, ref.x, atol=1e-5)
    # the default stopping rule (steps worth < 0.01 of the cost, or < 0.05 standard errors) stops
    # earlier, within a small fraction of the standard errors
    se = np.sqrt(np.diag(np.linalg.inv((w[:, None] * m.raw_jacobian(ref.x)).T @ (w[:, None] * m.raw_jacobian(ref.x)))))
    quick = levenberg_marquardt(problem, np.array([1.0, 0.5, 0.0]), max_evaluations=200)
    assert quick.converged and np.all(np.abs(quick.x - ref.x) < 0.2 * se)
    # Broyden updates: far fewer evaluations than a finite-difference Jacobian at every step
    m.calls = 0
    plain = levenberg_marquardt(problem, np.array([1.0, 0.5, 0.0]), max_evaluations=400, xtol=1e-10,
                                se_tolerance=1e-3, cost_tolerance=1e-12, broyden=False)
    assert np.allclose(plain.x, ref.x, atol=1e-5)
    assert res.evaluations < plain.evaluations


def test_levenberg_marquardt_respects_bounds():
    t = np.linspace(0, 4, 40)
    m = _Counting(t, 2.0 * np.exp(-1.3 * t) + 0.5, 1.0)
    problem = Problem(raw=m.raw, raw_jacobian=m.raw_jacobian, weights=lambda: np.ones(t.size),
                      lower=np.array([0.0, 0.0, 0.6]), upper=np.array([5.0, 5.0, 2.0]), evaluations=lambda: m.calls)
    res = levenberg_marquardt(problem, np.array([1.0, 1.0, 1.0]), max_evaluations=300)
    assert res.x[2] == pytest.approx(0.6, abs=1e-4)          # the truth 0.5 is outside: it sits on the bound
    assert np.all(res.x >= problem.lower) and np.all(res.x <= problem.upper)


def _linear_groups(n_a, n_b):
    index = np.concatenate([np.zeros(n_a, int), np.ones(n_b, int)])
    return Groups(keys=("a", "b"), index=index, runs=index.copy(), user_weight=np.ones(2))


def test_extra_noise_estimate_recovers_the_unexplained_variance():
    """r_i ~ N(0, v_i + tau^2) after fitting a straight line: tau comes back, and a group fully
    explained by its random error gets the minimum."""
    rng = np.random.default_rng(0)
    n = 400
    x = np.linspace(-1, 1, n)
    jac_raw = np.column_stack([np.ones(n), x])
    v = rng.uniform(0.01, 0.3, n)
    groups = _linear_groups(n // 2, n // 2)
    tau_true = np.array([0.7, 0.0])
    estimates = []
    for _ in range(50):
        noise = rng.standard_normal(n) * np.sqrt(v + tau_true[groups.index] ** 2)
        coef = np.linalg.lstsq(jac_raw, noise, rcond=None)[0]
        r = noise - jac_raw @ coef                                   # residuals after the fit
        tau = np.array([1.0, 1.0])
        for _ in range(5):                                           # iterate as the fit does
            w = 1 / np.sqrt(v + tau[groups.index] ** 2)
            tau = update_extra_noise(r, v, w[:, None] * jac_raw, groups, tau, minimum=1e-3)
        estimates.append(tau)
    estimates = np.array(estimates)
    assert np.mean(estimates[:, 0]) == pytest.approx(0.7, rel=0.05)
    assert np.median(estimates[:, 1]) < 0.1                          # mostly at (or near) the minimum


def _ar1_noise(rng, n, rho, size):
    e = np.empty((size, n))
    e[:, 0] = rng.standard_normal(size)
    for i in range(1, n):
        e[:, i] = rho * e[:, i - 1] + np.sqrt(1 - rho ** 2) * rng.standard_normal(size)
    return e


@pytest.mark.parametrize("rho", [0.0, 0.5])
def test_intervals_cover_at_the_nominal_rate_with_autocorrelated_residuals(rho):
    """A smooth two-parameter model fitted to AR(1) noise: the 95 % intervals from assess() cover the
    truth in about 95 % of draws; ignoring the autocorrelation would not."""
    rng = np.random.default_rng(11)
    n, draws = 40, 1200
    t = np.linspace(0, 1, n)
    jac = np.column_stack([np.ones(n), t])                           # whitened Jacobian (sigma = 1)
    groups = Groups(keys=("g",), index=np.zeros(n, int), runs=np.zeros(n, int), user_weight=np.ones(1))
    noise = _ar1_noise(rng, n, rho, draws)
    hits = hits_naive = 0
    for e0 in noise:
        coef = np.linalg.lstsq(jac, e0, rcond=None)[0]               # truth is 0
        e = e0 - jac @ coef
        unc = assess(coef, e, jac, groups, ("a", "b"), x_lower=np.full(2, -1e9), x_upper=np.full(2, 1e9))
        lo, hi = unc.interval_log[:, 0], unc.interval_log[:, 1]
        hits += np.all((lo <= 0) & (0 <= hi))
        se_naive = np.sqrt(np.diag(np.linalg.inv(jac.T @ jac)) * (e @ e) / (n - 2))
        hits_naive += np.all(np.abs(coef) <= stats.t.ppf(0.975, n - 2) * se_naive)
    # joint coverage of two 95 % intervals on correlated estimates: about 0.91-0.95
    assert 0.87 <= hits / draws <= 0.97
    if rho > 0:
        assert hits_naive / draws < 0.8


def test_lag1_correlation_of_white_and_correlated_residuals():
    rng = np.random.default_rng(5)
    groups = Groups(keys=("g",), index=np.zeros(2000, int), runs=np.zeros(2000, int), user_weight=np.ones(1))
    assert lag1_correlation(rng.standard_normal(2000), groups)[0] < 0.06
    assert lag1_correlation(_ar1_noise(rng, 2000, 0.6, 1)[0], groups)[0] == pytest.approx(0.6, abs=0.06)


def test_identifiability_flags():
    rng = np.random.default_rng(2)
    n = 50
    t = np.linspace(0, 1, n)
    groups = Groups(keys=("g",), index=np.zeros(n, int), runs=np.zeros(n, int), user_weight=np.ones(1))
    e = rng.standard_normal(n)
    bounds = dict(x_lower=np.full(3, -5.0), x_upper=np.full(3, 5.0))
    # a: well determined; b: no sensitivity at all; c: weakly determined
    jac = np.column_stack([10 * np.ones(n), np.zeros(n), 0.05 * t])
    unc = assess(np.zeros(3), e, jac, groups, ("a", "b", "c"), **bounds)
    assert list(unc.identifiable) == [True, False, False]
    assert "sensitivity" in unc.reasons[1] or "constrain" in unc.reasons[1]
    assert "relative standard error" in unc.reasons[2]
    # two parameters acting only through their sum: correlation -1, both flagged
    jac = np.column_stack([np.ones(n) * 5, np.ones(n) * 5 * (1 + 1e-9), 5 * t])
    unc = assess(np.zeros(3), e, jac, groups, ("a", "b", "c"), **bounds)
    assert not unc.identifiable[0] and not unc.identifiable[1] and unc.identifiable[2]
    # an estimate on a bound is flagged
    jac = np.column_stack([10 * np.ones(n), 10 * t, 10 * t ** 2])
    unc = assess(np.array([5.0, 0.0, 0.0]), e, jac, groups, ("a", "b", "c"), **bounds)
    assert not unc.identifiable[0] and "bound" in unc.reasons[0]


def test_parameter_space_log_coordinates_and_defaults():
    assert default_free_parameters(["vertical"]) == ("pad_stiffness_vertical", "pad_loss_factor_vertical",
                                                     "ballast_stiffness_vertical", "ballast_damping_vertical")
    assert len(default_free_parameters(["vertical", "lateral"])) == 8
    space = ParameterSpace.build(["ballast_stiffness_vertical", "pad_stiffness_vertical"],
                                 {"pad_stiffness_vertical": 4e8, "ballast_stiffness_vertical": 1e8})
    assert space.names == ("pad_stiffness_vertical", "ballast_stiffness_vertical")   # canonical order
    assert np.allclose(space.values(np.log([2.0, 0.5])), [8e8, 5e7])
    assert np.allclose(space.to_x({"pad_stiffness_vertical": 4e8, "ballast_stiffness_vertical": 1e8}), 0)
    with pytest.raises(ValueError, match="strictly inside"):
        ParameterSpace.build(["pad_loss_factor_vertical"], {"pad_loss_factor_vertical": 1.9})
    with pytest.raises(ValueError, match="unknown"):
        ParameterSpace.build(["rail_density"], {"rail_density": 7850.0})


# ------------------------------------------------------------------ block jackknife (model-form error)
F_LINES = np.geomspace(40.0, 6000.0, 110)          # 50 lines per decade, as the fit's mobility lines


def test_frequency_blocks_are_octaves_in_shifted_partitions():
    blocks = frequency_blocks(F_LINES)
    assert blocks.shape == (4, F_LINES.size)
    octaves = np.log2(F_LINES[-1] / F_LINES[0])                        # 7.2
    for row in blocks:
        assert np.all(np.diff(row) >= 0)                               # contiguous in frequency
        widths = [np.log2(F_LINES[row == b].max() / F_LINES[row == b].min()) for b in np.unique(row)]
        assert 6 <= len(widths) <= 8 and sum(widths) <= octaves
        assert max(widths) < 1.5                                       # an end sliver joins its neighbour
    assert len({tuple(r) for r in blocks}) == 4                        # the cuts differ
    # order of the residuals does not matter (decay bands and lines are interleaved in a fit)
    order = np.random.default_rng(0).permutation(F_LINES.size)
    np.testing.assert_array_equal(frequency_blocks(F_LINES[order])[:, np.argsort(order)], blocks)
    with pytest.raises(ValueError, match="frequency_hz"):
        frequency_blocks(np.array([100.0]))
    with pytest.raises(ValueError, match="frequency_hz"):
        frequency_blocks(np.array([0.0, 100.0]))
    with pytest.raises(ValueError, match="width_octaves"):
        frequency_blocks(F_LINES, width_octaves=0.0)


def test_block_robust_covariance_of_independent_errors_is_the_least_squares_one():
    """White errors: the average block-robust covariance equals sigma^2 (J^T J)^-1 (to 10 %): the
    bias reduction (I - H_bb)^(-1/2) works (the plain delete-a-block jackknife gives 1.5-2.1x)."""
    rng = np.random.default_rng(4)
    u = np.log2(F_LINES / 40.0)
    jac = np.column_stack([np.ones_like(u), u - u.mean(), np.exp(-0.5 * ((u - 3.5) / 0.6) ** 2)])
    blocks = frequency_blocks(F_LINES)
    ref = np.linalg.inv(jac.T @ jac)
    draws = [block_jackknife(jac, e - jac @ np.linalg.lstsq(jac, e, rcond=None)[0], blocks)[0]
             for e in rng.standard_normal((400, F_LINES.size))]
    np.testing.assert_allclose(np.diag(np.mean(draws, axis=0)) / np.diag(ref), 1.0, atol=0.1)


def _localised_error_coverage(seed: int, draws: int = 400):
    """A resonance-like parameter (its sensitivity within about an octave, at 450 Hz) fitted with an
    offset and a slope to a smooth error (correlation length 0.1 octave, 5 lines) that is large
    within about an octave of a random centre near the resonance and small elsewhere - a model
    that gets a resonance's shape wrong errs most where its parameters are sensitive: coverage of
    that parameter's 95 % interval without and with the block-robust covariance, and the widths."""
    rng = np.random.default_rng(seed)
    u = np.log2(F_LINES / 40.0)
    n = u.size
    jac0 = np.column_stack([np.ones_like(u), (u - u.mean()) / u.std(), np.exp(-0.5 * ((u - 3.5) / 0.6) ** 2)])
    chol = np.linalg.cholesky(np.exp(-0.5 * ((u[:, None] - u[None, :]) / 0.1) ** 2) + 1e-8 * np.eye(n))
    groups = Groups(keys=("g",), index=np.zeros(n, int), runs=np.zeros(n, int), user_weight=np.ones(1))
    blocks = frequency_blocks(F_LINES)
    hits = np.zeros(2)
    widths = np.zeros((draws, 2))
    for k in range(draws):
        envelope = 0.1 + np.exp(-0.5 * ((u - 3.5 - rng.uniform(-1.0, 1.0)) / 0.5) ** 2)
        r = envelope * (chol @ rng.standard_normal(n)) + 0.02 * rng.standard_normal(n)   # truth: x = 0
        x = np.linalg.lstsq(jac0, r, rcond=None)[0]
        res = r - jac0 @ x
        scale = np.sqrt(res @ res / (n - 3))             # the extra error tau of the fit
        for j, b in enumerate((None, blocks)):
            unc = assess(x, res / scale, jac0 / scale, groups, ("a", "b", "c"), x_lower=np.full(3, -1e9),
                         x_upper=np.full(3, 1e9), blocks=b)
            lo, hi = unc.interval_log[2]
            hits[j] += lo <= 0.0 <= hi
            widths[k, j] = hi - lo
    return hits / draws, widths


@pytest.mark.parametrize("seed", [7, 8])
def test_block_robust_covariance_restores_coverage_under_a_localised_error(seed):
    coverage, widths = _localised_error_coverage(seed)
    # uniform tau + AR(1): over-confident (0.91, 0.925 for these seeds; 400 draws: +-0.013)
    assert coverage[0] < 0.935
    assert coverage[1] >= 0.935 and coverage[1] - coverage[0] >= 0.02   # block-robust: about nominal
    assert np.all(widths[:, 1] >= widths[:, 0] - 1e-12)   # never narrower
    assert np.median(widths[:, 1] / widths[:, 0]) < 1.5   # and not absurdly wide


def test_noise_excess_test():
    rng = np.random.default_rng(1)
    var = np.full(500, 0.04)
    assert not noise_excess(0.2 * rng.standard_normal(500), var, 4).exceeded
    big = noise_excess(1.0 * rng.standard_normal(500), var, 4)
    assert big.exceeded and big.ratio == pytest.approx(5.0, rel=0.1)
    assert not noise_excess(np.ones(5), np.zeros(5), 1).known
