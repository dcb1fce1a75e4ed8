"""Coverage of the fit's 95 % intervals on the independent data (issue 12 item 2), the fixed subset
CI affords: the uniform rolland FDM cases that existed when the test was written (A_uniform,
A_uniform_pad250, B_uniform) with the first noise seed of the harness, both runs each fitted as its
own set by ``fit_track`` with the closest variant (COVERAGE_SPEC: beam rail with viscous rail
damping, mass sleepers, one viscous pad spring over 0.15 m) - 6 fits, 24 intervals. The full pooled
score (every uniform case x 3 seeds) is bench/bench_coverage.py's (bench/RESULTS.md).

The criterion is issue 12's, scaled to the intervals scored: >= 220/240 pooled and >= 80 % per
parameter. The data are not the project's model: their residuals are 20-70x the measurement noise,
so every status must name the model-form term and the block jackknife.
"""
from __future__ import annotations

import pytest

from helpers.independent_eval import SEEDS, case_path, coverage_fits, coverage_table

SUBSET = ("A_uniform", "A_uniform_pad250", "B_uniform")


@pytest.fixture(scope="module")
def scores():
    missing = [str(case_path(n)) for n in SUBSET if not case_path(n).exists()]
    if missing:
        raise FileNotFoundError(f"independent coverage data missing (tools/rolland/make_fdm_cases.py): {missing}")
    return [s for name in SUBSET for s in coverage_fits(name, SEEDS[0])]


@pytest.mark.slow
def test_intervals_cover_the_truth_at_the_pooled_rate(scores):
    table = coverage_table(scores)
    assert table.pooled[1] == 24
    assert table.passes(), (table.per_parameter, [(s.case, s.run, s.parameter, s.value, s.low, s.high, s.truth)
                                                  for s in scores if not s.covered])


@pytest.mark.slow
def test_status_names_the_model_form_term_and_the_jackknife(scores):
    for s in scores:
        assert "x the measurement noise: intervals include a model-form term" in s.status, s.status
        assert "jackknife" in s.status, s.status


@pytest.mark.slow
@pytest.mark.xfail(strict=True, reason="A_uniform mid-span: pad loss factor +21 % with a +-12 % interval; every "
                                       "octave of the data asks for the same loss factor (the block estimates agree), "
                                       "so no internal-consistency interval widens it (docs/inverse.md)")
def test_every_interval_of_the_subset_covers(scores):
    assert all(s.covered for s in scores), [(s.case, s.run, s.parameter) for s in scores if not s.covered]
