"""Command line: ``python -m stabcheck [check|sweep|simulate|converge|validate|report] ...``.

``check`` is the default subcommand, so ``python -m stabcheck --gains paper``
checks the paper's gains.  Exit status: 0 feasible / success, 1 infeasible /
a check failed, 2 bad input or solver failure.

Each subcommand is a module of :mod:`stabcheck.cli` with a ``register``
function that adds its parser and a ``run`` function that returns the exit
status.  Options shared by several subcommands come from
:func:`stabcheck.cli.common.common_parser`.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from types import ModuleType

from stabcheck import __version__
from stabcheck.cli import check, converge, report, simulate, sweep, validate
from stabcheck.cli.common import EXIT_ERROR, CommandError, common_parser
from stabcheck.model.params import ParameterError

#: name -> module; the order is the order of --help.
COMMANDS: dict[str, ModuleType] = {"check": check, "sweep": sweep, "simulate": simulate,
                                   "converge": converge, "validate": validate, "report": report}
DEFAULT_COMMAND = "check"


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="python -m stabcheck",
        description="Check the stability conditions (44)-(51) and Lemma 3 of the vibrating-string "
                    "boundary control, simulate its closed loop and validate the bound (61).",
        epilog="Without a subcommand, 'check' runs: python -m stabcheck --gains paper",
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("--version", action="version", version=f"stabcheck {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for module in COMMANDS.values():
        module.register(sub, common_parser)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    parser = build_parser()
    if not argv or (argv[0] not in COMMANDS and argv[0] not in ("-h", "--help", "--version")):
        argv.insert(0, DEFAULT_COMMAND)
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:  # argparse: 0 for --help, 2 for bad usage
        return int(exc.code or 0)
    try:
        return int(COMMANDS[args.command].run(args))
    except (ParameterError, CommandError, ValueError) as exc:
        print(f"stabcheck: error: {exc}", file=sys.stderr)
        return EXIT_ERROR
    except KeyboardInterrupt:
        print("stabcheck: interrupted", file=sys.stderr)
        return EXIT_ERROR
