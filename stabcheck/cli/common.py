"""What every subcommand shares: exit codes, the user-facing error, the common options, JSON output.

Exit status: 0 feasible / success, 1 infeasible / a check is violated, 2 bad
input or an error, 3 undecided (no verdict either way: a validation margin
inside its error estimate, an SMT timeout or disagreement), 130 interrupted.
"""

from __future__ import annotations

import argparse
import json
import sys
from typing import Any

from stabcheck.model.conditions import MODES
from stabcheck.model.params import ParameterError, parse_assignment

EXIT_OK = 0
EXIT_FAIL = 1
EXIT_ERROR = 2
#: no verdict either way (validate: a margin inside its error estimate; check --spec: a timeout or
#: a disagreement of the decision procedures)
EXIT_UNDECIDED = 3
#: Ctrl-C (the shell's convention: 128 + SIGINT)
EXIT_INTERRUPTED = 130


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
    out.add_argument("--debug", action="store_true",
                     help="on an unexpected error, print the Python traceback (for a bug report)")
    return common


def overrides_from(args: argparse.Namespace) -> dict[str, str]:
    """Parse the repeated ``--set NAME=VALUE`` options; setting one name twice is an error."""
    result: dict[str, str] = {}
    for text in args.overrides:
        name, value = parse_assignment(text)
        if name in result:
            raise ParameterError(f"--set {name} is given twice ({result[name]!r} and {value!r}); give it once")
        result[name] = value
    return result


def format_number(x: Any, digits: int = 6) -> str:
    """``x`` to ``digits`` significant digits for a table: "-" for None, inf and nan as Python writes them."""
    return "-" if x is None else f"{float(x):.{digits}g}"


def print_json(obj: Any) -> None:
    json.dump(obj, sys.stdout, indent=2, allow_nan=False)
    sys.stdout.write("\n")
