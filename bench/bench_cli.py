#!/usr/bin/env python3
"""Benchmark of the entry points (issue #10, item 4): CPU time (user + system) of a fresh
``python -m track_dyn_ros ...`` process, median of N runs, against ``python -c "import numpy"``
and an empty interpreter; and which heavy modules each one imports.

    .venv/bin/python bench/bench_cli.py                      # this checkout
    .venv/bin/python bench/bench_cli.py --root /some/other/checkout

Run from the repository root (or give --root): ``python -m`` imports the package from the
current directory. Prints a Markdown table for bench/RESULTS.md.
"""
from __future__ import annotations

import argparse
import json
import os
import resource
import statistics
import subprocess
import sys
import time
from pathlib import Path

SAMPLE_BAG = str(Path(__file__).resolve().parents[1] / "bags" / "track_a_vertical")
HEAVY = ("numpy", "scipy.optimize", "scipy.stats", "matplotlib", "rclpy")

#: What is timed: label -> the interpreter's arguments.
CASES = {
    "python -c pass": ["-c", "pass"],
    "python -c 'import numpy'": ["-c", "import numpy"],
    "track-dyn --help": ["-m", "track_dyn_ros", "--help"],
    "track-dyn fit --help": ["-m", "track_dyn_ros", "fit", "--help"],
    "track-dyn replay SAMPLE --estimator none --quiet": ["-m", "track_dyn_ros", "replay", SAMPLE_BAG,
                                                         "--estimator", "none", "--quiet"],
}

_PROBE = ("import runpy, sys, json\n"
          "sys.argv = ['track-dyn'] + {args!r}\n"
          "try:\n    runpy.run_module('track_dyn_ros', run_name='__main__')\n"
          "except SystemExit:\n    pass\n"
          "print(json.dumps([m for m in {heavy!r} if m in sys.modules]), file=sys.stderr)\n")


def cpu_seconds(argv: list[str], cwd: Path) -> tuple[float, float]:
    """(CPU s, wall s) of one fresh process."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    subprocess.run([sys.executable, *argv], cwd=cwd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                   check=False)
    wall = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    return (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime), wall


def heavy_imports(argv: list[str], cwd: Path) -> list[str]:
    if argv[:1] != ["-m"]:
        code = argv[1] + f"\nimport sys, json; print(json.dumps([m for m in {HEAVY!r} if m in sys.modules]), file=sys.stderr)"
        proc = subprocess.run([sys.executable, "-c", code], cwd=cwd, capture_output=True, text=True)
    else:
        proc = subprocess.run([sys.executable, "-c", _PROBE.format(args=argv[2:], heavy=HEAVY)], cwd=cwd,
                              capture_output=True, text=True)
    return json.loads(proc.stderr.strip().splitlines()[-1])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--root", type=Path, default=Path.cwd(), help="checkout to run in (default: cwd)")
    parser.add_argument("--runs", type=int, default=5)
    args = parser.parse_args()
    load = os.getloadavg()[0]
    print(f"{time.strftime('%Y-%m-%d %H:%M', time.gmtime())} UTC, root {args.root}, load {load:.1f}, "
          f"median of {args.runs}")
    print("| command | CPU s (median) | wall s (median) | heavy modules imported |")
    print("|---|---|---|---|")
    for label, argv in CASES.items():
        runs = [cpu_seconds(argv, args.root) for _ in range(args.runs)]
        cpu = statistics.median(r[0] for r in runs)
        wall = statistics.median(r[1] for r in runs)
        print(f"| `{label}` | {cpu:.2f} | {wall:.2f} | {', '.join(heavy_imports(argv, args.root)) or '-'} |")


if __name__ == "__main__":
    main()
