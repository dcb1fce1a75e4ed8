"""A held-out check of a named fault on the independent data (issue 12 item 3, measured, not yet a
rule of the workflow): fit the closest variant with `pad_extent`, without and with the fault, to ONE
measurement set of a case, predict the OTHER set, and compare the whitened chi^2 of that prediction.
A fault of the track should predict the set it was not fitted to better; an absorber of model-form
error need not.

    .venv/bin/python bench/bench_heldout.py C09_B:irregular_spacing B_hang_p2:hanging_sleeper ... [--seed 11]
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))

from helpers.independent_eval import CLOSEST, base_parameters, load_case  # noqa: E402
from track_dyn_ros.inverse.effect_fit import EffectFitter  # noqa: E402
from track_dyn_ros.io.independent import independent_measurement_sets  # noqa: E402

#: The two runs of every case, each held out in turn.
RUNS = ("midspan", "sleeper")


def held_out_chi2(name: str, fault: str, seed: int) -> list[tuple[str, str, float, float, dict]]:
    """Per (fitted run, predicted run): chi^2 of the prediction without and with ``fault``, and the
    fault's fitted values."""
    case = load_case(name)
    sets = independent_measurement_sets(case, seed=seed)
    base = base_parameters(case)
    without = CLOSEST.with_effect("pad_extent")
    with_fault = without.with_effect(fault)
    rows = []
    for fitted, predicted in (RUNS, RUNS[::-1]):
        source, target = EffectFitter([sets[fitted]], base), EffectFitter([sets[predicted]], base)
        chi2, values = [], {}
        for spec in (without, with_fault):
            fit = source(spec, None)
            r = (target.predict(spec, fit.values) - target.measured) / target.sigma
            chi2.append(float(np.sum(r ** 2)))
            values = {k: v for k, v in fit.values.items() if k in {p.name for p in spec.extra_parameters()}}
        rows.append((fitted, predicted, chi2[0], chi2[1], values))
    return rows


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("pairs", nargs="+", help="CASE:FAULT, e.g. C09_B:irregular_spacing")
    parser.add_argument("--seed", type=int, default=11)
    args = parser.parse_args(argv)
    print("| case | fault | fitted → predicted | χ² without → with | fault values (fitted) |")
    print("|---|---|---|---|---|")
    for pair in args.pairs:
        name, _, fault = pair.partition(":")
        if not fault:
            parser.error(f"{pair!r}: give CASE:FAULT")
        for fitted, predicted, before, after, values in held_out_chi2(name, fault, args.seed):
            shown = ", ".join(f"{k} {v:.3g}" for k, v in values.items())
            print(f"| {name} | {fault} | {fitted} → {predicted} | {before:.0f} → {after:.0f} | {shown} |", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
