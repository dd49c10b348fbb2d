"""Command line: ``python -m stabcheck [check|sweep|simulate|converge|validate|report] ...``.

``check`` is the default subcommand, so ``python -m stabcheck --gains paper``
checks the paper's gains.  Exit status: 0 feasible / success, 1 infeasible /
a check failed, 2 bad input or solver failure.

Each subcommand lives in ``stabcheck.commands.<name>`` with a ``register``
function that adds its parser and a ``run`` function that returns the exit
status.  Options shared by several subcommands come from :func:`common_parser`.
"""

from __future__ import annotations

import argparse
import importlib
import json
import sys
from typing import Any
from collections.abc import Sequence

from . import __version__
from .conditions import MODES
from .params import ParameterError

#: name -> module; the order is the order of --help.
COMMANDS = ("check", "sweep", "simulate", "converge", "validate", "report")
DEFAULT_COMMAND = "check"

EXIT_OK = 0
EXIT_FAIL = 1
EXIT_ERROR = 2


class CommandError(Exception):
    """A user-facing error: printed as ``stabcheck: error: ...`` with exit status 2."""


def common_parser(with_mode: bool = True) -> argparse.ArgumentParser:
    """Options shared by the subcommands: --gains, --set, --mode, --json, --quiet."""
    common = argparse.ArgumentParser(add_help=False)
    group = common.add_argument_group("parameters")
    group.add_argument("--gains", default="paper", metavar="paper|FILE.toml",
                       help="preset name or a TOML file with [plant], [gains] (and optionally "
                            "[auxiliary]) tables (default: paper)")
    group.add_argument("--set", dest="overrides", action="append", default=[], metavar="NAME=VALUE",
                       help="override one parameter by name (s c m T M D kappa k1 k2 k3 k4 uM B "
                            "omega_x, or zeta beta chi1..chi4 for a given point); repeatable")
    if with_mode:
        group.add_argument("--mode", choices=MODES, default="paper",
                           help="condition set: as printed (paper), sound for every s (corrected), "
                                "or the audit's tighter valid set (sharpened); default: paper")
    out = common.add_argument_group("output")
    out.add_argument("--json", action="store_true", help="print one JSON object instead of tables")
    out.add_argument("--quiet", action="store_true", help="no progress display")
    return common


def overrides_from(args: argparse.Namespace) -> dict[str, str]:
    """Parse the repeated ``--set NAME=VALUE`` options (later ones win)."""
    from .params import parse_assignment

    result: dict[str, str] = {}
    for text in args.overrides:
        name, value = parse_assignment(text)
        result[name] = value
    return result


def print_json(obj: Any) -> None:
    json.dump(obj, sys.stdout, indent=2, allow_nan=False)
    sys.stdout.write("\n")


def build_parser() -> tuple[argparse.ArgumentParser, dict[str, Any]]:
    parser = argparse.ArgumentParser(
        prog="python -m stabcheck",
        description="Check the stability conditions (44)-(51) and Lemma 3 of the vibrating-string "
                    "boundary control, simulate its closed loop and validate the bound (61).",
        epilog="Without a subcommand, 'check' runs: python -m stabcheck --gains paper",
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("--version", action="version", version=f"stabcheck {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    modules: dict[str, Any] = {}
    for name in COMMANDS:
        try:
            module = importlib.import_module(f"stabcheck.commands.{name}")
        except ModuleNotFoundError as exc:
            if exc.name == f"stabcheck.commands.{name}":
                continue  # subcommand not installed in this version
            raise
        module.register(sub, common_parser)
        modules[name] = module
    return parser, modules


def main(argv: Sequence[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    parser, modules = build_parser()
    if not argv or (argv[0] not in modules and argv[0] not in ("-h", "--help", "--version")):
        argv.insert(0, DEFAULT_COMMAND)
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:  # argparse: 0 for --help, 2 for bad usage
        return int(exc.code or 0)
    try:
        return int(modules[args.command].run(args))
    except (ParameterError, CommandError, ValueError) as exc:
        print(f"stabcheck: error: {exc}", file=sys.stderr)
        return EXIT_ERROR
    except KeyboardInterrupt:
        print("stabcheck: interrupted", file=sys.stderr)
        return EXIT_ERROR
