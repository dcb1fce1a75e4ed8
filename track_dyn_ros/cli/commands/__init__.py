"""Sub-commands of ``track-dyn``; one module per command, each with ``register(subparsers)``.

:data:`COMMANDS` lists them by name with the one-line help that ``track-dyn --help`` shows; a
command's module is imported only when that command runs (or its own ``--help`` is asked for), so
the listing imports none of the stack (numpy, scipy, matplotlib, ROS). A new command: its module
here and one line in :data:`COMMANDS` (tests/test_cli.py checks that the two agree).

The arguments several commands share are defined once here (a module in this package would be
taken for a command)."""
from __future__ import annotations

import argparse
import importlib
import sys
from pathlib import Path
from types import ModuleType

#: name -> one-line help of every sub-command (the module ``track_dyn_ros.cli.commands.<name>``).
COMMANDS: dict[str, str] = {
    "bag": "bag maintenance: reindex a bag left by a crash",
    "diagnose": "name the physical effect the model is missing (discrepancy workflow)",
    "fit": "estimate pad and ballast parameters from a bag of hammer tests",
    "import": "measurement files (UFF 58/58b, CSV: FRFs or raw impacts) to a bag of measurement sets",
    "play": "publish a bag's measurement sets for a running node",
    "replay": "process a recorded bag offline (validation, decay rates, estimates)",
    "reproduce": "write the model curves of the paper's figures as PNG files",
}


def load(name: str) -> ModuleType:
    """The module of the command ``name`` (imported on first use)."""
    if name not in COMMANDS:
        raise KeyError(f"no track-dyn command {name!r}; commands: {', '.join(sorted(COMMANDS))}")
    return importlib.import_module(f"{__name__}.{name}")


def add_command_parser(subparsers: argparse._SubParsersAction, name: str, description: str
                       ) -> argparse.ArgumentParser:
    """The sub-parser of the command ``name``, with its help from :data:`COMMANDS`."""
    return subparsers.add_parser(name, help=COMMANDS[name], description=description)


def add_bag_argument(parser: argparse.ArgumentParser) -> None:
    """The input bag, positional."""
    parser.add_argument("bag", type=Path, help="input bag: a .mcap file or a rosbag2 bag directory")


def add_topic_filter(parser: argparse.ArgumentParser) -> None:
    """--topic: read only one topic of the bag."""
    parser.add_argument("--topic", default=None,
                        help="only this topic (default: every topic of type track_dyn_msgs/msg/MeasurementSet)")


def add_direction_argument(parser: argparse.ArgumentParser, help: str) -> None:
    """--direction vertical|lateral|both (default both)."""
    parser.add_argument("--direction", choices=("vertical", "lateral", "both"), default="both", help=help)


def add_track_preset_argument(parser: argparse.ArgumentParser | argparse._MutuallyExclusiveGroup,
                              help: str) -> None:
    """--track-preset NAME (default track_a), and its old spelling --preset, deprecated."""
    parser.add_argument("--track-preset", dest="track_preset", default="track_a", help=help)
    parser.add_argument("--preset", dest="track_preset", action=DeprecatedAlias, new="--track-preset",
                        help="deprecated spelling of --track-preset")


class DeprecatedAlias(argparse.Action):
    """An old spelling of an option: stores like the new one and says on stderr that it is deprecated."""

    def __init__(self, option_strings, dest, *, new: str, **kwargs) -> None:
        super().__init__(option_strings, dest, **kwargs)
        self.new = new

    def __call__(self, parser, namespace, values, option_string=None) -> None:
        print(f"{parser.prog}: warning: {option_string} is deprecated, use {self.new}", file=sys.stderr)
        setattr(namespace, self.dest, values)
