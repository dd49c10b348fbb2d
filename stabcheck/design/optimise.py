"""The outer search: CMA-ES over the log-scaled box, the exact certificate as a hard constraint.

:func:`optimise` runs CMA-ES (the ``cma`` package) in the unit cube of the
:class:`~stabcheck.design.space.SearchSpace`, started at the base gains (clipped into the
box) with step 0.3 of the box's log-width.  Each generation's candidates are evaluated
together (:func:`stabcheck.design.evaluate.evaluate_batch`: one vectorised exact decision,
then one ensemble simulation per certified candidate); the fitness is the objective for a
working design and a penalty above every objective otherwise, so the certificate is a hard
constraint.  The base design itself is evaluated first, as the reference.

The :class:`DesignResult` keeps every evaluation: the best working design (by the
objective), the best candidate of all (lowest fitness, the evidence when nothing works),
the requirement that binds, how often each requirement was met, the trade-off between the
objective and the certificate margin, and the exact statements about the initial state
that no gain in the box can change (:mod:`stabcheck.design.analysis`).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from fractions import Fraction
from typing import Any

import cma
import numpy as np

from .analysis import InitialStateBound, initial_state_bound
from .evaluate import (
    ConvergenceEvidence,
    DesignProblem,
    Evaluation,
    Evaluator,
    RunEvidence,
    ensemble_cases,
    evaluate_batch,
    free_string_evidence,
    refinement_of,
    with_simulation,
)

__all__ = ["DesignResult", "optimise", "DEFAULT_BUDGET", "INITIAL_STEP"]

#: default number of candidate evaluations (CMA-ES's own population size per generation)
DEFAULT_BUDGET = 120
#: CMA-ES's initial step, as a fraction of each gain's log-width
INITIAL_STEP = 0.3

ProgressCallback = Callable[[int, int], None]


@dataclass(frozen=True)
class DesignResult:
    """The search's outcome; ``found`` when some candidate met every requirement."""

    problem: DesignProblem
    baseline: Evaluation
    history: tuple[Evaluation, ...]
    generations: int
    stop: str
    initial_state: tuple[InitialStateBound, ...] = ()
    seconds: float = 0.0
    popsize: int = 0
    budget: int = 0
    seed: int = 0
    notes: tuple[str, ...] = field(default=())
    free_string: tuple[RunEvidence, ...] = ()
    nearest_miss_refinement: ConvergenceEvidence | None = None
    proved_binding: str | None = None      # a requirement proved unmeetable over the box (no search run)

    @property
    def found(self) -> bool:
        return self.best is not None

    @property
    def best(self) -> Evaluation | None:
        """The working design with the smallest objective (None when none works)."""
        working = [e for e in self.history if e.working]
        return min(working, key=lambda e: e.fitness) if working else None

    @property
    def best_found(self) -> Evaluation:
        """The candidate with the smallest fitness (the best working one, else the nearest miss)."""
        return min(self.history, key=lambda e: e.fitness)

    @property
    def binding(self) -> str | None:
        """The requirement that the nearest miss fails worst (None when a design works)."""
        if self.found:
            return None
        return self.proved_binding or self.best_found.binding

    def stage_counts(self) -> dict[str, int]:
        out: dict[str, int] = {}
        for e in self.history:
            out[e.stage] = out.get(e.stage, 0) + 1
        return out

    def requirement_rates(self) -> dict[str, dict[str, int]]:
        """For each simulated requirement: how many of the simulated candidates met it."""
        simulated = [e for e in self.history if e.checks]
        names = [c.name for c in simulated[0].checks] if simulated else []
        return {n: {"met": sum(next(c for c in e.checks if c.name == n).met for e in simulated),
                    "simulated": len(simulated)} for n in names}

    def tradeoff(self) -> list[dict[str, Any]]:
        """Objective against certificate margin over the simulated candidates; ``front`` marks the
        working candidates (all simulated ones when none works) that no other such candidate beats
        in both (a larger margin and a smaller objective)."""
        pts = [e for e in self.history if e.objective is not None and e.certificate_margin is not None]
        pool = [e for e in pts if e.working] or pts

        def beaten(e: Evaluation) -> bool:
            assert e.objective is not None and e.certificate_margin is not None
            return any(o.objective is not None and o.certificate_margin is not None
                       and o.objective <= e.objective and o.certificate_margin >= e.certificate_margin
                       and (o.objective < e.objective or o.certificate_margin > e.certificate_margin)
                       for o in pool)

        rows = [{"gains": dict(e.values), "certificate_margin": e.certificate_margin, "objective": e.objective,
                 "working": e.working, "front": e in pool and not beaten(e)} for e in pts]
        return sorted(rows, key=lambda r: r["certificate_margin"])

    def proved_unmeetable(self) -> list[str]:
        """The exact statements of :mod:`stabcheck.design.analysis` that hold."""
        out = []
        for b in self.initial_state:
            out += b.sentences()
        return out

    def to_dict(self) -> dict[str, Any]:
        best = self.best
        return {
            "found": self.found,
            "verdict": ("a design meets every requirement" if self.found else
                        f"no design in the box meets every requirement; binding: {self.binding}"),
            "problem": self.problem.to_dict(),
            "search": {"method": "CMA-ES (cma package) in the log-scaled unit cube, certificate as a hard "
                                 "constraint (penalty outside)",
                       "budget": self.budget, "popsize": self.popsize, "evaluations": len(self.history),
                       "generations": self.generations, "seed": self.seed, "stop": self.stop,
                       "initial_step": INITIAL_STEP, "seconds": self.seconds, "stages": self.stage_counts()},
            "best": None if best is None else best.to_dict(),
            "best_found": self.best_found.to_dict(),
            "binding": self.binding,
            "proved_unmeetable_requirement": self.proved_binding,
            "baseline": self.baseline.to_dict(),
            "requirement_rates": self.requirement_rates(),
            "tradeoff": self.tradeoff(),
            "initial_state": [b.to_dict() for b in self.initial_state],
            "proved": self.proved_unmeetable(),
            "notes": list(self.notes),
            "free_string": [r.to_dict() for r in self.free_string],
            "nearest_miss_refinement": (None if self.nearest_miss_refinement is None
                                        else self.nearest_miss_refinement.to_dict()),
        }


def _initial_state_bounds(problem: DesignProblem) -> tuple[InitialStateBound, ...]:
    if not problem.plan.include_paper_case:
        return ()
    space = problem.space
    low = {n: Fraction(repr(lo)) for n, (lo, _) in zip(space.names, space.bounds, strict=True)}
    s = problem.plant.s
    bound = initial_state_bound(problem.plant, problem.base, Fraction(1, 10) * s, Fraction(1, 10),
                                k1_low=low.get("k1"), k2_low=low.get("k2"))
    return () if bound is None else (bound,)


def optimise(problem: DesignProblem, *, budget: int = DEFAULT_BUDGET, seed: int = 0, popsize: int | None = None,
             evaluator: Evaluator | None = None, progress: ProgressCallback | None = None,
             start: dict[str, float] | None = None) -> DesignResult:
    """CMA-ES over ``problem.space`` (see the module docstring); at most ``budget`` evaluations.

    ``evaluator`` replaces :func:`~stabcheck.design.evaluate.evaluate_batch` (a planted problem
    in the tests); ``start`` the starting gains (default the base gains, clipped into the box).
    """
    if int(budget) != budget or budget < 2:
        raise ValueError(f"--budget {budget!r}: at least 2 evaluations")
    if int(seed) != seed or seed < 0:
        raise ValueError(f"--seed {seed!r}: an integer >= 0")
    space = problem.space
    real = evaluator is None
    cases = ensemble_cases(problem.plant, problem.plan) if real else []
    if evaluator is None:

        def evaluate(cands: Sequence[Mapping[str, float]]) -> list[Evaluation]:
            return evaluate_batch(problem, cands, cases)
        run_batch: Evaluator = evaluate
    else:
        run_batch = evaluator
    t0 = time.monotonic()
    initial = _initial_state_bounds(problem)
    base_values = {n: float(getattr(problem.base, n)) for n in space.names} if start is None else dict(start)
    x0 = space.unit(base_values)
    baseline_values = space.values(x0)
    baseline = run_batch([baseline_values])[0]
    cache: dict[tuple[float, ...], Evaluation] = {tuple(baseline_values[n] for n in space.names): baseline}
    history: list[Evaluation] = [baseline]
    if problem.requirements.bound61_at_start and any(b.bound61_vacuous_in_box for b in initial):
        # proved before searching (stabcheck.design.analysis): R(0) >= B for every design in the box
        return DesignResult(problem, baseline, tuple(history), 0, "proved unmeetable: bound61_at_start", initial,
                            time.monotonic() - t0, 0, int(budget), int(seed),
                            ("the search was not run: R(0) of (61) at the paper's initial state is at least "
                             "B for every design in the box (exact)",), proved_binding="bound61_at_start")
    opts: dict[str, Any] = {"bounds": [0.0, 1.0], "seed": int(seed) + 1, "verbose": -9,
                            "maxfevals": max(1, int(budget) - 1), "tolx": 1e-7, "tolfun": 1e-10}
    if popsize is not None:
        opts["popsize"] = int(popsize)
    es = cma.CMAEvolutionStrategy(list(np.clip(x0, 0.02, 0.98)), INITIAL_STEP, opts)
    generations = 0
    used = 1
    if progress is not None:
        progress(used, budget)
    asked = 0
    while not es.stop() and used < budget and asked < 5 * budget:
        X = es.ask()
        room = budget - used
        partial = room < len(X)
        if partial:
            X = X[:room]
        asked += len(X)
        cands = [space.values(x) for x in X]
        keys = [tuple(c[n] for n in space.names) for c in cands]
        unique = list({k: c for k, c in zip(keys, cands, strict=True) if k not in cache}.values())
        for c, e in zip(unique, run_batch(unique), strict=True):
            cache[tuple(c[n] for n in space.names)] = e
            history.append(e)
        used += len(unique)
        generations += 1
        if partial:   # the last, partial generation is evaluated, not told (CMA needs a full one)
            break
        es.tell(X, [cache[k].fitness for k in keys])
        if progress is not None:
            progress(min(used, budget), budget)
    stop = ", ".join(f"{k}" for k in es.stop()) or ("budget" if used >= budget else "")
    if progress is not None:
        progress(budget, budget)
    notes = []
    if not math.isfinite(min(e.fitness for e in history)):
        notes.append("a candidate's fitness is not finite")
    free: tuple[RunEvidence, ...] = ()
    refinement = None
    if real:
        baseline = with_simulation(problem, baseline, cases)
        free = free_string_evidence(problem, cases)
        working = [e for e in history if e.working]
        if not working:
            refinement = refinement_of(problem, min(history, key=lambda e: e.fitness), cases)
    return DesignResult(problem, baseline, tuple(history), generations, stop or "budget",
                        initial, time.monotonic() - t0, es.popsize, int(budget), int(seed),
                        tuple(notes), free, refinement)
