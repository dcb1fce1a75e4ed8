"""Test hook, not a product option: the track_condition_monitor node with a stub estimator
injected through ``main(estimator_factory=...)``. The stub sleeps STUB_ESTIMATOR_SECONDS
(default 1 s) per set, standing in for the real fit's duration in CI, and then says honestly that
it made no estimate (no numbers). Run: python tests/helpers/stub_estimator_node.py --ros-args ...
"""
from __future__ import annotations

import os
import sys
import time

from track_dyn_ros.node import main

SECONDS = float(os.environ.get("STUB_ESTIMATOR_SECONDS", "1.0"))


def stub_factory(settings):
    if settings.estimator == "none":
        return None

    def estimator(measurement_set, decay_rate, *, settings):
        time.sleep(SECONDS)
        return {"status": f"no estimate available: test stub estimator ({SECONDS:g} s, no fit)",
                "estimate_available": False}
    return estimator


if __name__ == "__main__":
    sys.exit(main(estimator_factory=stub_factory))
