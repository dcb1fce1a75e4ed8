"""The ``track-dyn`` command. Each sub-command is a module in :mod:`track_dyn_ros.cli.commands`
defining ``register(subparsers)``, listed by name in
:data:`track_dyn_ros.cli.commands.COMMANDS`; only the module of the command that runs is
imported, so ``track-dyn --help`` (and a light command) does not pay for the whole stack."""
from __future__ import annotations

import argparse
import sys
from collections.abc import Iterable, Sequence

from track_dyn_ros import __version__
from track_dyn_ros.cli.commands import COMMANDS, load


def build_parser(commands: Iterable[str] | None = None) -> argparse.ArgumentParser:
    """The parser of ``track-dyn``. The ``commands`` named (default: all) are registered in full,
    importing their modules; the others are only listed (name and help)."""
    parser = argparse.ArgumentParser(
        prog="track-dyn",
        description="Railway track dynamics from hammer-test measurements: model, replay, fit, diagnose.",
    )
    parser.add_argument("--version", action="version", version=f"track-dyn {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    full = set(COMMANDS) if commands is None else set(commands)
    for name in sorted(COMMANDS):
        if name in full:
            load(name).register(sub)
        else:
            sub.add_parser(name, help=COMMANDS[name], add_help=False)
    return parser


def _command_of(argv: Sequence[str]) -> str | None:
    """The sub-command named on the command line (the top level has only flags), if any."""
    first = next((a for a in argv if not a.startswith("-")), None)
    return first if first in COMMANDS else None


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    command = _command_of(argv)
    parser = build_parser([command] if command else [])
    args = parser.parse_args(argv)
    if not getattr(args, "func", None):
        parser.print_help()
        return 2
    return int(args.func(args) or 0)


if __name__ == "__main__":
    sys.exit(main())
