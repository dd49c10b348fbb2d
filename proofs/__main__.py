"""``python -m proofs``: the audit table, ``--json``, or ``--errata FILE``.

Exit status 0 when every check ran (whatever the findings), 2 if a check crashed,
130 when interrupted (Ctrl-C), with a one-line message and no traceback.
"""

from __future__ import annotations

import argparse
import json
import sys
import textwrap
from collections.abc import Sequence
from pathlib import Path

from . import audit, errata

#: the conventional exit status of a program ended by SIGINT (128 + 2)
EXIT_INTERRUPTED = 130


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m proofs",
                                     description="Machine-checked audit of the proof of Section III.")
    parser.add_argument("--json", action="store_true", help="print the steps as a JSON list")
    parser.add_argument("--errata", metavar="FILE", help="write the errata (markdown) to FILE")
    args = parser.parse_args(argv)
    try:
        steps = audit.run_audit()
    except KeyboardInterrupt:
        print("proofs: interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED
    except Exception as exc:  # a check that crashes is a failure of the audit, not a finding
        print(f"proofs: a check failed to run: {exc!r}", file=sys.stderr)
        return 2
    if args.errata:
        Path(args.errata).write_text(errata.render(steps))
    if args.json:
        json.dump([s.to_dict() for s in steps], sys.stdout, indent=2)
        sys.stdout.write("\n")
        return 0
    if args.errata:
        print(f"wrote {args.errata}")
        return 0
    width = max(len(s.step) for s in steps)
    for s in steps:
        reason = textwrap.shorten(s.reason, 100, placeholder="...")
        print(f"{s.step:<{width}}  {s.status.value:<8}  {reason}")
    counts = audit.summary()
    print("\n" + ", ".join(f"{n} {k}" for k, n in counts.items()))
    return 0


if __name__ == "__main__":
    sys.exit(main())
