"""Benchmark of the checker: parameterised (DPP) re-solves against rebuilding the problem.

Run:  python benchmarks/bench_checker.py

Prints, all measured in this run:
  * one feasibility solve for the paper's gains, re-solved (problem built once) vs rebuilt;
  * a 100-point sweep of k1 with the problem built once vs rebuilt at every point;
  * the full certified check of the paper's gains (warm), and the CLI cold start.
"""

from __future__ import annotations

import statistics
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from stabcheck.model.conditions import PAPER
from stabcheck.model.params import PAPER_GAINS, PAPER_PLANT, Design
from stabcheck.search.certify import certify
from stabcheck.search.programs import FeasibilityProgram, feasibility_program


def timed(fn, repeat: int = 5) -> float:
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def main() -> None:
    program = feasibility_program()
    program.solve(PAPER, PAPER_PLANT, PAPER_GAINS)  # compile once
    resolve = timed(lambda: program.solve(PAPER, PAPER_PLANT, PAPER_GAINS), repeat=20)
    rebuild = timed(lambda: FeasibilityProgram().solve(PAPER, PAPER_PLANT, PAPER_GAINS), repeat=5)
    print(f"single solve, paper gains:  re-solve {resolve * 1e3:8.2f} ms   rebuild {rebuild * 1e3:8.2f} ms"
          f"   ratio rebuild/re-solve {rebuild / resolve:6.1f}x")

    values = np.linspace(0.1, 10, 100)

    def sweep_resolve() -> None:
        for k1 in values:
            program.solve(PAPER, PAPER_PLANT, PAPER_GAINS.replace(k1=float(k1)))

    def sweep_rebuild() -> None:
        for k1 in values:
            FeasibilityProgram().solve(PAPER, PAPER_PLANT, PAPER_GAINS.replace(k1=float(k1)))

    t_resolve = timed(sweep_resolve, repeat=3)
    t_rebuild = timed(sweep_rebuild, repeat=1)
    print(f"100-point k1 sweep:         re-solve {t_resolve:8.3f} s    rebuild {t_rebuild:8.3f} s"
          f"    ratio rebuild/re-solve {t_rebuild / t_resolve:6.1f}x")

    design = Design(PAPER_PLANT, PAPER_GAINS)
    t_check = timed(lambda: certify(design, "paper"), repeat=3)
    print(f"certified check, paper gains (warm, with IIS and remedy): {t_check:.3f} s")

    t0 = time.perf_counter()
    subprocess.run([sys.executable, "-m", "stabcheck", "--gains", "paper", "--json"],
                   stdout=subprocess.DEVNULL, check=False, cwd=Path(__file__).resolve().parents[1])
    cold = time.perf_counter() - t0
    print(f"python -m stabcheck --gains paper, cold process: {cold:.2f} s "
          f"(ratio to the warm check {cold / t_check:.1f}x)")
    print(f"re-solve under 10 ms: {'yes' if resolve < 0.010 else 'NO'};  cold CLI under 3 s: "
          f"{'yes' if cold < 3 else 'NO'}")


if __name__ == "__main__":
    main()
