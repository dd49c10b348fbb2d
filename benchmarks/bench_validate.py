"""Speed of validation: hypothesis-drawn cases of 20 s, one by one against the ensemble path.

Run ``python benchmarks/bench_validate.py [COUNT]`` (default 200 cases, the ``ci``
profile's draw).  Both paths simulate with the compiled step of :mod:`sim` and
validate every trajectory with :func:`stabcheck.validation.validate.validate_trajectory`; the
speed is printed as a ratio against the one-by-one path measured in the same run.
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from stabcheck.model.params import PRESETS, Design
from stabcheck.validation.cases import draw_cases
from stabcheck.validation.validate import (
    RunSettings,
    choose_point,
    simulate_case,
    validate_many,
    validate_trajectory,
)


def main(count: int = 200) -> None:
    plant, gains = PRESETS["paper"]
    design = Design(plant, gains)
    choice = choose_point(design, "sharpened")
    settings = RunSettings(t_end=20.0)
    cases = draw_cases(count, "ci")
    # compile (cached on disk) and warm up both paths outside the timing
    validate_many(design, choice, cases[:2], settings, batch=2)
    validate_trajectory(simulate_case(design, cases[0], settings), design, choice)

    start = time.perf_counter()
    one = [validate_trajectory(simulate_case(design, c, settings), design, choice) for c in cases]
    t_one = time.perf_counter() - start
    results = {}
    for batch in (16, 50):
        start = time.perf_counter()
        ens = validate_many(design, choice, cases, settings, batch=batch)
        results[batch] = time.perf_counter() - start
    same = all([c.verdict for c in a.checks] == [c.verdict for c in b.checks] for a, b in zip(one, ens, strict=False))
    print(f"{count} cases of 20 s (dt = 1e-4, dz = 0.05, stored every 10 levels), sharpened mode, paper gains")
    print(f"one by one (simulate + validate):   {t_one:7.2f} s   ratio 1.00 (baseline)")
    for batch, t in results.items():
        print(f"ensemble, batches of {batch:3d}:         {t:7.2f} s   ratio {t_one / t:4.2f}x")
    print(f"verdicts identical on both paths: {same}")
    print(f"requirement: under 120 s for 200 cases -> best {min([t_one, *results.values()]):.1f} s "
          f"({'met' if min([t_one, *results.values()]) * 200 / count < 120 else 'NOT met'})")


if __name__ == "__main__":
    main(int(sys.argv[1]) if len(sys.argv) > 1 else 200)
