"""The held-out check of a named fault (docs/discrepancy.md step 6, ``EffectFitter.held_out_chi2``)
on the independent data: the closest variant with `pad_extent`, without and with the fault, fitted
to both measurement sets of a case; then each fit refitted to one set (from its joint values) and the
other set predicted. A fault of the track should predict the set it was not fitted to better (lower
whitened chi^2); an absorber of model-form error need not.

    .venv/bin/python bench/bench_heldout.py C09_B:irregular_spacing B_hang_p2:hanging_sleeper ... [--seed 11]
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))

from helpers.independent_eval import CLOSEST, EXCITATIONS, fitter_for, load_case  # noqa: E402


def held_out_rows(name: str, fault: str, seed: int) -> list[tuple[str, str, float, float]]:
    """Per (fitted run, predicted run): chi^2 of the prediction without and with ``fault``."""
    fitter = fitter_for(load_case(name), seed)
    without_spec = CLOSEST.with_effect("pad_extent")
    without = fitter(without_spec, None)
    # from the default start, as the workflow searches a located fault (a start that compensated the
    # fault with extreme track values points the search to the wrong basin)
    with_fault = fitter(without_spec.with_effect(fault), None)
    rows = fitter.held_out_chi2(without, with_fault)
    runs = list(EXCITATIONS)
    # held_out_chi2's row k predicts set k from the others (two runs: fitted on the other one)
    return [(runs[1 - k], runs[k], before, after) for k, (before, after) in enumerate(rows)]


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("pairs", nargs="+", help="CASE:FAULT, e.g. C09_B:irregular_spacing")
    parser.add_argument("--seed", type=int, default=11)
    args = parser.parse_args(argv)
    print("| case | fault | fitted → predicted | χ² without → with |")
    print("|---|---|---|---|")
    for pair in args.pairs:
        name, _, fault = pair.partition(":")
        if not fault:
            parser.error(f"{pair!r}: give CASE:FAULT")
        for fitted, predicted, before, after in held_out_rows(name, fault, args.seed):
            print(f"| {name} | {fault} | {fitted} → {predicted} | {before:.0f} → {after:.0f} |", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
