"""``python -m stabcheck report --out docs/``: regenerate the feasibility report."""

from __future__ import annotations

import argparse
import json
import shlex
import sys
import time
from pathlib import Path
from typing import Any

from stabcheck.cli.common import EXIT_OK, print_json
from stabcheck.files import check_output_dir
from stabcheck.report.render import ReportSettings, write_report

EXAMPLES = """\
examples:
  python -m stabcheck report --out docs/            the full report (docs/feasibility-report.md)
  python -m stabcheck report --out quick-report --quick   every section, short horizons, few samples
  python -m stabcheck report --out quick-report --quick --json   ... and print every number it shows as JSON
"""


def register(sub: Any, common_parser: Any) -> None:
    parser = sub.add_parser(
        "report", help="regenerate docs/feasibility-report.md and its figures from the code",
        description="Compute every section of the feasibility report (verdicts, boundaries, proof "
                    "audit, simulation, validation) and write it with its figures.",
        epilog=EXAMPLES, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--out", default="docs", help="output folder (default: docs)")
    parser.add_argument("--quick", action="store_true",
                        help="short horizons and few samples; every section is still produced")
    parser.add_argument("--quiet", action="store_true", help="no progress display")
    parser.add_argument("--json", action="store_true",
                        help="also print the report's numbers (figures/report-numbers.json) on stdout")


def run(args: argparse.Namespace) -> int:
    check_output_dir(args.out, "--out")
    start = time.monotonic()
    command = "python -m stabcheck report --out " + shlex.quote(str(args.out)) + (" --quick" if args.quick else "")

    def progress(message: str) -> None:
        if not args.quiet:
            print(f"[{time.monotonic() - start:6.1f} s] {message}", file=sys.stderr, flush=True)

    path = write_report(ReportSettings(Path(args.out), quick=args.quick, command=command), progress)
    progress(f"wrote {path}")
    if args.json:
        print_json(json.loads((path.parent / "figures" / "report-numbers.json").read_text(encoding="utf-8")))
    return EXIT_OK
