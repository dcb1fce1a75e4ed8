"""Fixtures shared by the test modules; helpers that modules import live in tests/helpers/.

Markers (registered in setup.cfg, unknown ones are errors): ``slow`` - a minute or more each, so
``pytest -m "not slow"`` is the core run of a few minutes; ``ros`` - needs the ROS 2 runtime (a
node in its own process over DDS), so ``pytest -m "not ros"`` runs without DDS traffic. CI runs
every test.
"""
from __future__ import annotations

import os
from pathlib import Path

import pytest

#: The repository root: the shipped bags and scripts are named relative to it.
ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="session", autouse=True)
def repository_root_as_cwd():
    """Tests and the commands they start name shipped files relative to the repository root
    (``bags/...``): run them from there whatever directory pytest was started in."""
    previous = Path.cwd()
    os.chdir(ROOT)
    yield ROOT
    os.chdir(previous)


@pytest.fixture(scope="session")
def sample_bag() -> Path:
    """The shipped Track A vertical sample bag (rosbag2 directory, 3 measurement sets)."""
    return ROOT / "bags" / "track_a_vertical"


@pytest.fixture(scope="session")
def demo_bag() -> Path:
    """The shipped demo bag with a hidden effect (a hanging sleeper) for the discrepancy workflow."""
    return ROOT / "bags" / "demo_hidden_effect"
