"""Benchmark of the checker: map throughput and re-solve time, each against the older path in the same run.

Run:  python benchmarks/bench_checker.py

Prints, all measured in this run (medians; the machine's load affects both sides alike):
  * the feasibility re-solve: Clarabel on the compiled data (the default) vs cvxpy's
    ``problem.solve`` with the parameters kept (the previous path), and vs rebuilding the problem;
  * map throughput: the vectorised exact decision of a 60 x 40 (k1, T) map vs one certified
    sample at a time (exact elimination + solver + exact point, the previous sweep's path),
    and vs the exact elimination alone in Fractions;
  * the certified check of the paper's gains (infeasible: subset and remedy) and the certified
    decay-rate optimum in sharpened mode, warm;
  * cold processes: ``--help`` and ``python -m stabcheck --gains paper``.
"""

from __future__ import annotations

import statistics
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from stabcheck.model.conditions import PAPER, SHARPENED  # noqa: E402
from stabcheck.model.params import PAPER_GAINS, PAPER_PLANT, Design  # noqa: E402
from stabcheck.search.certify import certified_verdict, certify  # noqa: E402
from stabcheck.search.programs import FeasibilityProgram, feasibility_program  # noqa: E402
from stabcheck.search.reduction import decide  # noqa: E402
from stabcheck.search.scan import decide_batch, design_with  # noqa: E402


def timed(fn: Callable[[], object], repeat: int = 5) -> float:
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def cold(*argv: str) -> float:
    t0 = time.perf_counter()
    subprocess.run([sys.executable, "-m", "stabcheck", *argv], stdout=subprocess.DEVNULL,
                   stderr=subprocess.DEVNULL, check=False, cwd=ROOT)
    return time.perf_counter() - t0


def main() -> None:
    program = feasibility_program()
    program.solve(SHARPENED, PAPER_PLANT, PAPER_GAINS)                    # compile once
    program.solve(SHARPENED, PAPER_PLANT, PAPER_GAINS, via_cvxpy=True)    # and the cvxpy path
    direct = timed(lambda: program.solve(SHARPENED, PAPER_PLANT, PAPER_GAINS), repeat=40)
    via_cvxpy = timed(lambda: program.solve(SHARPENED, PAPER_PLANT, PAPER_GAINS, via_cvxpy=True), repeat=20)
    rebuild = timed(lambda: FeasibilityProgram().solve(SHARPENED, PAPER_PLANT, PAPER_GAINS, via_cvxpy=True),
                    repeat=3)
    print(f"feasibility re-solve: direct Clarabel {direct * 1e3:7.2f} ms | cvxpy problem.solve "
          f"{via_cvxpy * 1e3:7.2f} ms (ratio {via_cvxpy / direct:5.1f}x) | rebuild {rebuild * 1e3:7.1f} ms "
          f"(ratio {rebuild / direct:5.0f}x)")

    xs, ys = np.linspace(0.2, 15, 60), np.linspace(1, 20, 40)
    X, Y = np.meshgrid(xs, ys)
    decide_batch(SHARPENED, PAPER_PLANT, PAPER_GAINS, {"k1": X[:2], "T": Y[:2]})
    t_map = timed(lambda: decide_batch(SHARPENED, PAPER_PLANT, PAPER_GAINS, {"k1": X, "T": Y}), repeat=5)
    rate_map = X.size / t_map
    rng = np.random.default_rng(0)
    picks = rng.choice(X.size, size=60, replace=False)

    def one_at_a_time(exact_only: bool) -> None:
        for i in picks:
            p, g = design_with(PAPER_PLANT, PAPER_GAINS, {"k1": X.flat[i], "T": Y.flat[i]})
            if exact_only:
                decide(SHARPENED, p, g)
            else:
                certified_verdict(SHARPENED, p, g, margin=True)

    rate_sample = len(picks) / timed(lambda: one_at_a_time(False), repeat=2)
    rate_exact = len(picks) / timed(lambda: one_at_a_time(True), repeat=3)
    print(f"60 x 40 (k1, T) map: vectorised exact decision {rate_map:9.0f} verdicts/s ({t_map * 1e3:.1f} ms) | "
          f"one certified sample at a time {rate_sample:6.0f}/s (ratio {rate_map / rate_sample:6.0f}x) | "
          f"exact elimination alone {rate_exact:6.0f}/s (ratio {rate_map / rate_exact:5.0f}x)")
    print(f"map throughput of at least 5000 certified verdicts/s: {'yes' if rate_map >= 5000 else 'NO'}")

    design = Design(PAPER_PLANT, PAPER_GAINS)
    t_check = timed(lambda: certify(design, PAPER), repeat=3)
    t_decay = timed(lambda: certify(design, SHARPENED, "decay-rate", with_iis=False, with_remedy=False), repeat=3)
    print(f"certified check, paper gains (infeasible, subset and remedy), warm: {t_check:.3f} s; "
          f"certified decay-rate optimum, sharpened, warm: {t_decay:.3f} s")

    t_help = cold("--help")
    t_cold = cold("--gains", "paper", "--json")
    print(f"cold process: --help {t_help:.2f} s | python -m stabcheck --gains paper {t_cold:.2f} s "
          f"(ratio to the warm check {t_cold / t_check:.1f}x)")


if __name__ == "__main__":
    main()
