"""Sub-commands of ``track-dyn``; one module per command, each with ``register(subparsers)``.

The arguments several commands share are defined once here (a module in this package would be
taken for a command)."""
from __future__ import annotations

import argparse
from pathlib import Path


def add_bag_argument(parser: argparse.ArgumentParser) -> None:
    """The input bag, positional."""
    parser.add_argument("bag", type=Path, help="input bag: a .mcap file or a rosbag2 bag directory")


def add_topic_filter(parser: argparse.ArgumentParser) -> None:
    """--topic: read only one topic of the bag."""
    parser.add_argument("--topic", default=None,
                        help="only this topic (default: every topic of type track_dyn_msgs/msg/MeasurementSet)")
