"""Speed of validation and of the falsifier, each against a baseline measured in the same run.

Run ``python benchmarks/bench_validate.py [COUNT] [BUDGET]`` (default 200 drawn cases of 20 s, and a
falsification budget of 1000 evaluations per planted problem).

1. Drawn cases (seed 0), simulated and validated one by one (the baseline) and through the ensemble path
   (:func:`stabcheck.validation.runner.validate_many`, one :func:`sim.simulate_ensemble` call per batch);
   the simulation and the checks are timed apart, so the ratio of the simulations shows what batching
   them buys, and the verdicts of both paths are compared.
2. Planted problems (:mod:`stabcheck.validation.planted`, known violation regions of small measure): the
   evaluations the default optimiser needs to find a violation, against random sampling (the baseline).
"""

from __future__ import annotations

import statistics
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from stabcheck.model.params import PRESETS, Design
from stabcheck.validation.draw import draw_cases
from stabcheck.validation.falsify import DEFAULT_OPTIMISER
from stabcheck.validation.planted import PLANTED, evaluations_to_violation
from stabcheck.validation.point import choose_point
from stabcheck.validation.runner import validate_trajectory
from stabcheck.validation.simulation import RunSettings, simulate_case, simulate_cases

SEEDS = range(8)


def ensembles(count: int) -> None:
    plant, gains = PRESETS["paper"]
    design = Design(plant, gains)
    choice = choose_point(design, "sharpened")
    settings = RunSettings(t_end=20.0)
    cases = draw_cases(count, 0)
    # compile (cached on disk) and warm up both paths outside the timing
    simulate_cases(design, cases[:2], settings)
    validate_trajectory(simulate_case(design, cases[0], settings), design, choice, cases[0])

    start = time.perf_counter()
    runs = [simulate_case(design, c, settings) for c in cases]
    sim_one = time.perf_counter() - start
    start = time.perf_counter()
    one = [validate_trajectory(r, design, choice, c) for r, c in zip(runs, cases, strict=True)]
    checks_one = time.perf_counter() - start
    stops = [r.stop_time for r in runs]
    del runs
    print(f"{count} drawn cases (seed 0) of 20 s (dt = 1e-4, dz = 0.05, stored every 10 levels), sharpened "
          "mode, paper gains")
    print(f"one by one:  simulate {sim_one:7.2f} s  + checks {checks_one:6.2f} s = {sim_one + checks_one:7.2f} s"
          "   ratio 1.00 (baseline)")
    for batch in (16, 32, 64):
        # the ensemble kernel advances every run of a block until the block's last run stops
        lanes = sum(max(stops[k:k + batch]) * len(stops[k:k + batch]) for k in range(0, count, batch))
        print(f"  batches of {batch}: the runs need {sum(stops):.0f} s of simulated time, the blocks advance "
              f"{lanes:.0f} s (utilisation {sum(stops) / lanes:.2f})")
        start = time.perf_counter()
        runs = []
        for k in range(0, count, batch):
            runs += simulate_cases(design, cases[k:k + batch], settings)
        sim_ens = time.perf_counter() - start
        start = time.perf_counter()
        ens = [validate_trajectory(r, design, choice, c) for r, c in zip(runs, cases, strict=True)]
        checks_ens = time.perf_counter() - start
        del runs
        same = all([c.verdict for c in a.checks] == [c.verdict for c in b.checks] for a, b in zip(one, ens,
                                                                                                  strict=True))
        total = sim_ens + checks_ens
        print(f"ensembles of {batch:3d}: simulate {sim_ens:7.2f} s  + checks {checks_ens:6.2f} s = {total:7.2f} s"
              f"   ratio {(sim_one + checks_one) / total:4.2f}x (simulations {sim_one / sim_ens:4.2f}x); "
              f"verdicts identical: {same}")


def falsifier(budget: int) -> None:
    print(f"\nplanted problems: evaluations to the first violation (budget {budget}, seeds 0-{len(SEEDS) - 1}; "
          "'-' = not found)")
    for problem in PLANTED:
        found = {}
        for optimiser in (DEFAULT_OPTIMISER, "cma", "random"):
            start = time.perf_counter()
            found[optimiser] = [evaluations_to_violation(problem, optimiser, budget, s) for s in SEEDS]
            elapsed = time.perf_counter() - start
            hits = [n for n in found[optimiser] if n is not None]
            median = statistics.median(n if n is not None else budget + 1 for n in found[optimiser])
            print(f"  {problem.name} (measure {problem.measure:.2g}), {optimiser:>14}: found in {len(hits)}/"
                  f"{len(SEEDS)}, median {median:g} evaluations  "
                  f"[{', '.join('-' if n is None else str(n) for n in found[optimiser])}]  ({elapsed:.1f} s)")
        base = statistics.median(n if n is not None else budget + 1 for n in found["random"])
        best = statistics.median(n if n is not None else budget + 1 for n in found[DEFAULT_OPTIMISER])
        print(f"    random / {DEFAULT_OPTIMISER} median evaluations: {base / best:.2f}x"
              + (" (random's median is the budget + 1: at least this)" if base > budget else ""))


if __name__ == "__main__":
    ensembles(int(sys.argv[1]) if len(sys.argv) > 1 else 200)
    falsifier(int(sys.argv[2]) if len(sys.argv) > 2 else 1000)
