"""Acceptance of the discrepancy workflow on data the project's model did not make (issue 12 item 6):
a fixed subset of the rolland FDM cases (tests/data/), each diagnosed from the closest variant
(beam rail, mass sleepers, viscous pad) with seeded hammer-test noise and position variability.
The full set is the benchmark bench/bench_independent.py (its table is in bench/RESULTS.md).

Scored as the issue asks: a detectable case (D >= 10) must be named as the right fault, located
within one sleeper, with no other fault named (model-physics effects such as the viscous pad or
the pad's extent are allowed: they are the simulator's physics, and the report labels them so);
a uniform track must have no fault named; the defect-attributable gap must shrink by >= 50 %;
pad and ballast stiffness within 10 % of the truth at the force.
"""
import os
from concurrent.futures import ProcessPoolExecutor

import pytest

from helpers.independent_eval import (
    DETECTABLE,
    attributable_gap_shrink,
    available_cases,
    score_case,
)

pytestmark = pytest.mark.slow

#: The CI subset: both uniform tracks and one case of each fault kind the catalogue locates.
SUBSET = ("A_uniform", "B_uniform", "A_pad_missing_1", "B_pad_soft_m1", "A_hang_1", "B_hang_p2")


def _single_thread():
    import track_dyn_ros.model.coupling as coupling
    coupling.THREADS = 1


@pytest.fixture(scope="module")
def scores():
    missing = [c for c in SUBSET if c not in available_cases()]
    assert not missing, f"CI subset cases not committed: {missing}"
    with ProcessPoolExecutor(min(2, os.cpu_count() or 1), initializer=_single_thread) as pool:
        results = dict(zip(SUBSET, pool.map(score_case, SUBSET)))
    for s in results.values():
        print(f"{s.name}: D {s.detectability:.0f}, named {s.named}, locations {s.locations}, gap "
              f"{s.gap_before_db:.2f} -> {s.gap_case_db:.2f} dB (twin {s.gap_twin_db:.2f}), "
              + ", ".join(f"{k} {100 * s.relative_error(k):+.1f} %" for k in s.estimates)
              + f"; {s.conclusion} ({s.elapsed_s:.0f} s)")
    return results


@pytest.mark.parametrize("name", SUBSET)
def test_the_case_is_diagnosed_right(scores, name):
    s = scores[name]
    if s.kind == "uniform":
        assert not s.faults_named, (s.named, s.conclusion)
        return
    assert s.detectability >= DETECTABLE, "the CI subset holds detectable cases only"
    assert s.right_kind, s.named
    assert s.located, s.locations
    assert attributable_gap_shrink(s) >= 0.5, (s.gap_before_db, s.gap_case_db, s.gap_twin_db)


@pytest.mark.parametrize("name", SUBSET)
def test_pad_and_ballast_stiffness_within_ten_percent(scores, name):
    s = scores[name]
    for p in ("pad_stiffness_vertical", "ballast_stiffness_vertical"):
        assert abs(s.relative_error(p)) <= 0.10, (p, s.estimates[p], s.truth[p])


def test_the_default_model_states_its_model_form_discrepancy():
    """The default model (2.5D FE rail, flexible sleepers) is further from the simulator's physics
    (rigid sleepers, spread viscous pads): its fit must say that its residuals exceed the noise
    and that the intervals carry a model-form term - never "all free parameters identifiable"."""
    from helpers.independent_eval import base_parameters, load_case
    from track_dyn_ros.inverse.fit import fit_track
    from track_dyn_ros.io.independent import independent_measurement_sets

    case = load_case("A_uniform")
    mset = independent_measurement_sets(case, seed=11)["midspan"]
    estimate = fit_track([mset], base_parameters(case))
    assert "intervals include a model-form term" in estimate.status, estimate.status
    assert "all free parameters identifiable" not in estimate.status
