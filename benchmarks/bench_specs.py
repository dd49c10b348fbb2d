"""Benchmark of the generic spec decision against the hand-coded paths, for this paper's sets.

Run:  python benchmarks/bench_specs.py [--designs N]

Prints, all measured in this run, with the load average of the machine (medians over designs of
the best of three runs, feasible and infeasible designs apart; every worker is started before
timing):
  * per mode, over the paper's gains and N seeded random designs (k1, k3, c varied), three
    arrangements of the same SMT decision (encoding + z3 + cvc5 where infeasible), run in turn on
    each design:
      - serial:   cvc5 after z3, one worker, one case after another, a new solver per job (the
                  arrangement before the concurrent one: ``parallel=False`` with a cold worker);
      - generic:  cvc5 beside z3 from z3's first unsat case, the cases on two prepared workers
                  (what ``smt.decide`` does for a spec without an elimination);
      - hinted:   the exact elimination first, then cvc5 from the start where it says infeasible
                  (what ``--spec`` does for this paper's family; the elimination's time included);
    against the hand-coded exact elimination (stabcheck.search.reduction.decide) and the
    hand-coded certified convex check (stabcheck.search.certify.certify without subset and
    remedy); the share of designs each arrangement settles within 0.1 s, its ratio to serial,
    and whether every verdict agrees with the elimination;
  * the cvc5 encoding: the paper's infeasible set with monomial factors divided out (z3's form)
    against kept (cvc5's form), at a 2 s limit.
"""

from __future__ import annotations

import argparse
import os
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

BUDGET = 0.1   # seconds per design: issue 17's target
REPEAT = 3     # best of 3 per design and arrangement (the machine may be shared: the best is the cost)


def timed(fn, repeat: int = 1, within: float = 0.0) -> tuple[float, object]:
    """The best of ``repeat`` runs (fewer once ``within`` seconds are spent: a slow design runs once)."""
    best, out, spent = float("inf"), None, 0.0
    for i in range(repeat):
        if i and spent > within:
            break
        t0 = time.perf_counter()
        out = fn()
        took = time.perf_counter() - t0
        best, spent = min(best, took), spent + took
    return best, out


def designs(n: int, seed: int = 2020) -> list[dict[str, Fraction]]:
    rng = random.Random(seed)
    out = [{}]
    for _ in range(n):
        out.append({"k1": Fraction(rng.randint(1, 80), 10), "k3": Fraction(rng.randint(1, 80), 10),
                    "c": Fraction(rng.randint(1, 30), 10)})
    return out


def median_ms(values: list[float]) -> str:
    return f"{statistics.median(values) * 1e3:8.1f}" if values else f"{'-':>8}"


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--designs", type=int, default=12)
    args = parser.parse_args()
    spec = load_spec(builtin_spec("paper"))
    base = {**PAPER_PLANT.as_fractions(), **PAPER_GAINS.as_fractions()}
    serial_pool = smt.Cvc5Pool.of([smt.Cvc5Worker(prepare=False)])
    pool = smt.Cvc5Pool(smt.CVC5_WORKERS)
    warm = spec.mode("paper").instantiate(base)
    smt.decide(warm, worker=serial_pool, parallel=False)      # start the workers (not timed)
    smt.decide(warm, worker=pool, expect_infeasible=True)

    def serial(instance, cset, plant, gains):
        return smt.decide(instance, worker=serial_pool, parallel=False)

    def generic(instance, cset, plant, gains):
        return smt.decide(instance, worker=pool)

    def hinted(instance, cset, plant, gains):
        feasible = reduction.decide(cset, plant, gains).feasible
        return smt.decide(instance, worker=pool, expect_infeasible=not feasible)

    arrangements = {"serial": serial, "generic": generic, "hinted": hinted}
    load = os.getloadavg()
    print(f"load average {load[0]:.2f} {load[1]:.2f} {load[2]:.2f} on {os.cpu_count()} cores; "
          f"{smt.CVC5_WORKERS} cvc5 workers; times in ms (medians)")
    print(f"{'mode':<10} {'kind':<10} {'n':>3} {'elim.':>8} {'certify':>8} "
          + " ".join(f"{name:>8}" for name in arrangements)
          + f" {'generic/serial':>14} {'hinted/serial':>13} "
          + " ".join(f"{name + '<=0.1s':>14}" for name in arrangements) + f" {'agree':>6}")
    for mode in ("paper", "corrected", "sharpened"):
        cset = condition_set(mode)
        rows: dict[bool, list[dict[str, float]]] = {True: [], False: []}
        agree, total = 0, 0
        for index, change in enumerate(designs(args.designs)):
            plant = PAPER_PLANT.replace(**{k: v for k, v in change.items() if k == "c"})
            gains = PAPER_GAINS.replace(**{k: v for k, v in change.items() if k != "c"})
            instance = spec.mode(mode).instantiate({**base, **change})
            te, red = timed(lambda plant=plant, gains=gains, cset=cset: reduction.decide(cset, plant, gains),
                            repeat=5)
            tc, _ = timed(lambda plant=plant, gains=gains, mode=mode: certify(Design(plant, gains), mode,
                                                                         with_iis=False, with_remedy=False))
            row = {"elim.": te, "certify": tc}
            names = list(arrangements)
            names = names[index % 3:] + names[:index % 3]   # each arrangement goes first in turn
            verdicts = set()
            for name in names:
                fn = arrangements[name]
                t, decision = timed(lambda fn=fn, instance=instance, cset=cset, plant=plant, gains=gains:
                                    fn(instance, cset, plant, gains), repeat=REPEAT, within=1.0)
                row[name] = t
                verdicts.add(decision.verdict)
            total += 1
            agree += verdicts == {"feasible" if red.feasible else "infeasible"}
            rows[red.feasible].append(row)
        for feasible in (True, False):
            got = rows[feasible]
            if not got:
                continue

            def col(key: str, got=got) -> list[float]:
                return [r[key] for r in got]

            ratio = {name: statistics.median(col(name)) / statistics.median(col("serial"))
                     for name in ("generic", "hinted")}
            print(f"{mode:<10} {'feasible' if feasible else 'infeasible':<10} {len(got):>3} "
                  f"{median_ms(col('elim.'))} {median_ms(col('certify'))} "
                  + " ".join(median_ms(col(name)) for name in arrangements)
                  + f" {ratio['generic']:>13.2f}x {ratio['hinted']:>12.2f}x "
                  + " ".join(f"{sum(t <= BUDGET for t in col(name)):>10}/{len(got):<3}" for name in arrangements)
                  + (f" {agree:>3}/{total}" if not feasible or not rows[False] else ""))
    serial_pool.close()
    pool.close()
    instance = spec.mode("paper").instantiate(base)
    names = instance.cset.unknown_names
    worker = smt.Cvc5Worker()
    for label, divide in (("monomials divided (z3's form)", True), ("monomials kept (cvc5's form)", False)):
        statuses, total_s = [], 0.0
        for case in smt.encode(instance, divide_monomials=divide).cases:
            t, (status, _) = timed(lambda case=case: worker.solve(names, case.constraints, 2.0))
            statuses.append(status)
            total_s += t
        print(f"cvc5 on the paper set, {label:<31}: {', '.join(statuses):<16} in {total_s:6.2f} s")
    worker.close()
    statuses, total_s = [], 0.0
    for case in smt.encode(instance, divide_monomials=True).cases:
        t, (status, _, _) = timed(lambda case=case: smt.z3_check(names, case.constraints, 2.0), repeat=3)
        statuses.append(status)
        total_s += t
    print(f"z3   on the paper set, monomials divided (z3's form)  : {', '.join(statuses):<16} in {total_s:6.3f} s")


if __name__ == "__main__":
    main()
