"""``python -m proofs``: the audit table, ``--json``, ``--errata FILE`` or ``--audit-doc FILE``.

Exit status: 0 when every check ran and every row about the checker's own objects
(``checker ...``: the constants and conditions of ``stabcheck.model.conditions``) is
verified, whatever the findings about the paper; 1 when one of those rows is an
error or undecided (the checker uses something the derivation does not support);
2 if a check crashed; 130 when interrupted (Ctrl-C), with a one-line message and no
traceback.
"""

from __future__ import annotations

import argparse
import json
import sys
import textwrap
from collections.abc import Sequence

from stabcheck.files import OutputError, atomic_write_text, check_output_file

from . import audit, errata

EXIT_OK, EXIT_CHECKER, EXIT_CRASH = 0, 1, 2
#: an output path that cannot be written (refused before the audit runs)
EXIT_USAGE = 2
#: the conventional exit status of a program ended by SIGINT (128 + 2)
EXIT_INTERRUPTED = 130


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m proofs", description="Machine-checked audit of the proof of Section III.",
        epilog="examples:\n"
               "  python -m proofs                           every step's status, one line each\n"
               "  python -m proofs --json                    the steps with their findings, as JSON\n"
               "  python -m proofs --errata docs/errata.md --audit-doc docs/proof-audit.md\n"
               "                                             regenerate the errata and the audit's method page\n"
               "exit status: 0 every step as expected, 1 a step the checker relies on fails, 2 error, "
               "130 interrupted",
        formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--json", action="store_true", help="print the steps as a JSON list")
    parser.add_argument("--errata", metavar="FILE", help="write the errata (markdown) to FILE")
    parser.add_argument("--audit-doc", metavar="FILE",
                        help="write the method page with the rule and every row's findings (markdown) to FILE")
    args = parser.parse_args(argv)
    try:
        for option, value in (("--errata", args.errata), ("--audit-doc", args.audit_doc)):
            if value is not None:
                check_output_file(value, option, ".md")
    except OutputError as exc:
        print(f"proofs: error: {exc}", file=sys.stderr)
        return EXIT_USAGE
    try:
        return _run(args)
    except KeyboardInterrupt:
        print("proofs: interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED


def _run(args: argparse.Namespace) -> int:
    try:
        steps = audit.run_audit()
    except Exception as exc:  # a check that crashes is a failure of the audit, not a finding
        print(f"proofs: a check failed to run: {exc!r}", file=sys.stderr)
        return EXIT_CRASH
    failures = audit.checker_failures(steps)
    status = EXIT_CHECKER if failures else EXIT_OK
    for row in failures:
        print(f"proofs: {row.step}: {row.status.value}: {row.reason}", file=sys.stderr)
    if args.errata:
        atomic_write_text(args.errata, errata.render(steps))
    if args.audit_doc:
        atomic_write_text(args.audit_doc, errata.render_audit_doc(steps))
    if args.json:
        json.dump([s.to_dict() for s in steps], sys.stdout, indent=2)
        sys.stdout.write("\n")
        return status
    if args.errata or args.audit_doc:
        print("wrote " + ", ".join(f for f in (args.errata, args.audit_doc) if f))
        return status
    width = max(len(s.step) for s in steps)
    for s in steps:
        reason = textwrap.shorten(s.reason, 100, placeholder="...")
        print(f"{s.step:<{width}}  {s.status.value:<8}  {reason}")
    counts = audit.summary(steps)
    print("\n" + ", ".join(f"{n} {k}" for k, n in counts.items()))
    return status


if __name__ == "__main__":
    sys.exit(main())
