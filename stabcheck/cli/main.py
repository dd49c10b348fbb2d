"""Command line: ``python -m stabcheck [check|sweep|simulate|converge|validate|campaign|design|report] ...``.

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
import traceback
from collections.abc import Sequence
from types import ModuleType
from typing import NoReturn

from stabcheck import __version__
from stabcheck.cli import campaign, check, converge, design, report, simulate, sweep, validate
from stabcheck.cli.common import EXIT_ERROR, EXIT_INTERRUPTED, CommandError, common_parser
from stabcheck.model.params import ParameterError

#: name -> module; the order is the order of --help.
COMMANDS: dict[str, ModuleType] = {"check": check, "sweep": sweep, "simulate": simulate,
                                   "converge": converge, "validate": validate, "campaign": campaign,
                                   "design": design,
                                   "report": report}
DEFAULT_COMMAND = "check"


class _Parser(argparse.ArgumentParser):
    """argparse with its errors as one line (the usage stays in --help)."""

    def error(self, message: str) -> NoReturn:
        print(f"stabcheck: error: {message} (see {self.prog} --help)", file=sys.stderr)
        raise SystemExit(EXIT_ERROR)


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(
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
    """Run one command; the one error boundary of the command line.

    Exit status: the command's (0 feasible/ok, 1 infeasible/a check failed); 2 for bad input, a
    named error, or any unexpected exception (one line on stderr; ``--debug`` adds the traceback);
    130 on Ctrl-C.  A traceback never reaches the user unasked.
    """
    argv = list(sys.argv[1:] if argv is None else argv)
    debug = "--debug" in argv
    parser = build_parser()
    if argv and not argv[0].startswith("-") and argv[0] not in COMMANDS:
        print(f"stabcheck: error: unknown command {argv[0]!r}; commands: {', '.join(COMMANDS)} "
              "(see python -m stabcheck --help)", file=sys.stderr)
        return EXIT_ERROR
    if not argv or (argv[0] not in COMMANDS and argv[0] not in ("-h", "--help", "--version")):
        argv.insert(0, DEFAULT_COMMAND)
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:  # argparse: 0 for --help, 2 for bad usage
        return int(exc.code or 0) if not isinstance(exc.code, str) else EXIT_ERROR
    try:
        return int(COMMANDS[args.command].run(args))
    except (ParameterError, CommandError, ValueError) as exc:
        print(f"stabcheck: error: {_one_line(exc)}", file=sys.stderr)
        if debug:
            traceback.print_exc()
        return EXIT_ERROR
    except KeyboardInterrupt:
        print("stabcheck: interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED
    except Exception as exc:  # the boundary: an unexpected failure is reported, never a traceback
        print(f"stabcheck: error: unexpected {type(exc).__name__}: {_one_line(exc)}"
              + ("" if debug else " (rerun with --debug for the traceback)"), file=sys.stderr)
        if debug:
            traceback.print_exc()
        return EXIT_ERROR


def _one_line(exc: BaseException) -> str:
    text = " ".join(str(exc).split())
    return text if len(text) <= 600 else text[:597] + "..."
