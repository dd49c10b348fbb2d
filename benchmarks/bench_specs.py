"""Benchmark of the generic spec decision against the hand-coded paths, for this paper's sets.

Run:  python benchmarks/bench_specs.py [--designs N]

Prints, all measured in this run (medians over designs; the cvc5 worker is started once, before):
  * per mode, over the paper's gains and N seeded random designs (k1, k3, c varied): the SMT
    decision (encoding + z3 + cvc5 where infeasible), the hand-coded exact elimination
    (stabcheck.search.reduction.decide) and the hand-coded certified convex check
    (stabcheck.search.certify.certify without subset and remedy), with the ratios and the share
    of designs the SMT decision settles within 0.1 s;
  * the cvc5 encoding: the paper's infeasible set with monomial factors divided out (z3's form)
    against kept (cvc5's form), at a 2 s limit.
"""

from __future__ import annotations

import argparse
import random
import statistics
import sys
import time
from fractions import Fraction
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from stabcheck.model.conditions import condition_set
from stabcheck.model.params import PAPER_GAINS, PAPER_PLANT, Design
from stabcheck.model.spec import builtin_spec, load_spec
from stabcheck.search import reduction, smt
from stabcheck.search.certify import certify


def timed(fn, repeat: int = 1) -> tuple[float, object]:
    best, out = float("inf"), None
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = fn()
        best = min(best, time.perf_counter() - t0)
    return best, out


def designs(n: int, seed: int = 2020) -> list[dict[str, Fraction]]:
    rng = random.Random(seed)
    out = [{}]
    for _ in range(n):
        out.append({"k1": Fraction(rng.randint(1, 80), 10), "k3": Fraction(rng.randint(1, 80), 10),
                    "c": Fraction(rng.randint(1, 30), 10)})
    return out


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--designs", type=int, default=12)
    args = parser.parse_args()
    spec = load_spec(builtin_spec("paper"))
    base = {**PAPER_PLANT.as_fractions(), **PAPER_GAINS.as_fractions()}
    smt.decide(spec.mode("paper").instantiate(base))        # start the cvc5 worker (not timed)
    print(f"{'mode':<10} {'designs':>7} {'infeas.':>7} {'SMT [ms]':>9} {'elim. [ms]':>10} {'certify [ms]':>12}"
          f" {'SMT/elim.':>10} {'SMT/certify':>11} {'SMT <= 0.1 s':>12} {'agree':>6}")
    for mode in ("paper", "corrected", "sharpened"):
        cset = condition_set(mode)
        t_smt, t_elim, t_cert, infeasible, agree = [], [], [], 0, 0
        for change in designs(args.designs):
            plant = PAPER_PLANT.replace(**{k: v for k, v in change.items() if k == "c"})
            gains = PAPER_GAINS.replace(**{k: v for k, v in change.items() if k != "c"})
            instance = spec.mode(mode).instantiate({**base, **change})
            ts, decision = timed(lambda instance=instance: smt.decide(instance))
            te, red = timed(lambda plant=plant, gains=gains, cset=cset: reduction.decide(cset, plant, gains),
                            repeat=5)
            tc, result = timed(lambda plant=plant, gains=gains, mode=mode: certify(Design(plant, gains), mode,
                                                                         with_iis=False, with_remedy=False))
            t_smt.append(ts)
            t_elim.append(te)
            t_cert.append(tc)
            infeasible += decision.verdict == "infeasible"
            agree += (decision.verdict == "feasible") == red.feasible == result.feasible \
                and decision.verdict != "undecided"
        n = len(t_smt)
        m_smt, m_elim, m_cert = (statistics.median(t) for t in (t_smt, t_elim, t_cert))
        fast = sum(t <= 0.1 for t in t_smt)
        print(f"{mode:<10} {n:>7} {infeasible:>7} {m_smt * 1e3:>9.1f} {m_elim * 1e3:>10.3f} {m_cert * 1e3:>12.1f}"
              f" {m_smt / m_elim:>9.0f}x {m_smt / m_cert:>10.2f}x {fast:>9}/{n:<2} {agree:>3}/{n:<2}")
    instance = spec.mode("paper").instantiate(base)
    names = instance.cset.unknown_names
    worker = smt.Cvc5Worker()
    for label, divide in (("monomials divided (z3's form)", True), ("monomials kept (cvc5's form)", False)):
        statuses, total = [], 0.0
        for case in smt.encode(instance, divide_monomials=divide).cases:
            t, (status, _) = timed(lambda case=case: worker.solve(names, case.constraints, 2.0))
            statuses.append(status)
            total += t
        print(f"cvc5 on the paper set, {label:<31}: {', '.join(statuses):<16} in {total:6.2f} s")
    worker.close()
    statuses, total = [], 0.0
    for case in smt.encode(instance, divide_monomials=True).cases:
        t, (status, _, _) = timed(lambda case=case: smt.z3_check(names, case.constraints, 2.0), repeat=3)
        statuses.append(status)
        total += t
    print(f"z3   on the paper set, monomials divided (z3's form)  : {', '.join(statuses):<16} in {total:6.3f} s")


if __name__ == "__main__":
    main()
