"""Falsification: a global search over initial conditions and disturbances for the smallest margin.

The search space is the flat case vector of :mod:`stabcheck.validation.cases`
(:data:`~stabcheck.validation.cases.VECTOR_BOUNDS`, mapped by
:meth:`~stabcheck.validation.cases.Case.from_vector`), so a case found here is a case the
draw and the hypothesis strategies can reach and vice versa.  The objective is the
smallest *relative* margin over the checks that apply (the Lyapunov checks need a valid
auxiliary point; |u| <= uM is left out, since tanh makes it hold by construction),
evaluated without refinement; the worst case found is then validated again with
refinement, and a replay command that reproduces it exactly is returned.

:func:`minimise` is the optimiser on its own, over any objective on a box, in normalised
coordinates u in [0, 1]^d; every evaluation counts against the budget (a simulation, for
the real objective).  Candidates are evaluated in batches where the method proposes
several at once (CMA-ES a generation, random sampling a batch), and the real objective
simulates a batch as one ensemble.  Methods: ``dual-annealing`` (scipy's, with its
gradient-based local search, whose finite-difference evaluations count against the budget
too; the default), ``cma`` (CMA-ES with restarts and doubling populations) and ``random``
(uniform sampling: the baseline).  On the planted problems of
:mod:`stabcheck.validation.planted` (known violation regions of measure 2e-3 to 1e-11) the
default finds a violation in every one with fewer evaluations than random sampling (which
finds none in the smallest); CMA-ES is faster on two and fails on the 24-dimensional one.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, replace
from typing import Any

import cma
import numpy as np
from numpy.typing import NDArray
from scipy.optimize import dual_annealing

from stabcheck.model.params import Design
from stabcheck.validation.cases import DEFAULT_MARGIN, DEFAULT_VELOCITY_SCALE, VECTOR_BOUNDS, VECTOR_NAMES, Case
from stabcheck.validation.checks import CHECK_NAMES, LYAPUNOV_CHECKS, SEARCH_EXCLUDED
from stabcheck.validation.point import PointChoice
from stabcheck.validation.result import ValidationResult
from stabcheck.validation.runner import validate_case, validate_trajectory
from stabcheck.validation.simulation import DEFAULT_BATCH, RunSettings, simulate_cases

__all__ = ["OPTIMISERS", "DEFAULT_OPTIMISER", "Evaluation", "SearchResult", "minimise", "falsify",
           "format_vector", "case_margins"]

OPTIMISERS = ("dual-annealing", "cma", "random")
DEFAULT_OPTIMISER = "dual-annealing"
#: initial step of CMA-ES in normalised coordinates (the box is [0, 1]^d)
CMA_SIGMA0 = 0.3
#: a stand-in for a non-finite objective value (a non-finite margin is the worst possible)
NONFINITE = 1e6

Batch = Callable[[list[tuple[float, ...]]], list[tuple[float, str]]]


def format_vector(vector: Any) -> str:
    """The vector as comma-separated ``repr`` floats (exact round trip)."""
    return ",".join(repr(float(x)) for x in vector)


@dataclass(frozen=True)
class Evaluation:
    """One evaluated point: its vector, the objective (smallest relative margin) and the check that has it."""

    vector: tuple[float, ...]
    margin: float
    check: str


class _Budget(Exception):
    pass


def minimise(batch: Batch, bounds: Sequence[tuple[float, float]], budget: int, *, optimiser: str = DEFAULT_OPTIMISER,
             seed: int = 0, stop_below: float | None = None, batch_size: int = DEFAULT_BATCH) -> list[Evaluation]:
    """Minimise ``batch`` (vectors -> (value, label)) over the box ``bounds`` with at most ``budget`` evaluations.

    ``stop_below``: stop at the first value below it (the first violation, for a margin).
    Returns every evaluation in order.
    """
    if budget < 1:
        raise ValueError(f"a search needs a positive number of evaluations, got {budget}")
    if optimiser not in OPTIMISERS:
        raise ValueError(f"optimiser must be one of {', '.join(OPTIMISERS)}, got {optimiser!r}")
    box = np.array(bounds, dtype=np.float64)
    lo, width = box[:, 0], box[:, 1] - box[:, 0]
    evaluations: list[Evaluation] = []

    def evaluate(us: list[NDArray[np.float64]]) -> list[float]:
        room = budget - len(evaluations)
        if room <= 0:
            raise _Budget
        vecs = [tuple(float(a) for a in lo + width * np.clip(np.asarray(u, dtype=np.float64), 0.0, 1.0))
                for u in us[:room]]
        values = []
        for vec, (value, label) in zip(vecs, batch(vecs), strict=True):
            evaluations.append(Evaluation(vec, value, label))
            values.append(value if math.isfinite(value) else (-NONFINITE if value < 0 else NONFINITE))
            if stop_below is not None and value < stop_below:
                raise _Budget
        if len(vecs) < len(us):
            raise _Budget
        return values

    rng = np.random.default_rng(seed)
    d = box.shape[0]
    try:
        if optimiser == "random":
            while True:
                evaluate([np.asarray(rng.random(d)) for _ in range(min(batch_size, budget - len(evaluations)))])
        elif optimiser == "dual-annealing":
            dual_annealing(lambda u: evaluate([u])[0], bounds=[(0.0, 1.0)] * d, maxfun=budget, seed=seed,
                           x0=rng.random(d))
        else:
            # restarts with doubling population (IPOP) from new random points, until the budget is spent
            base = 4 + int(3 * math.log(d))
            restart = 0
            while len(evaluations) < budget:
                es = cma.CMAEvolutionStrategy(np.asarray(rng.random(d)).tolist(), CMA_SIGMA0,
                                              {"bounds": [0.0, 1.0], "seed": seed * 1000 + restart + 1,
                                               "popsize": base * 2 ** min(restart, 3), "verbose": -9,
                                               "tolfun": 1e-9, "tolx": 1e-6})
                while not es.stop():
                    xs = es.ask()
                    es.tell(xs, evaluate(list(xs)))
                restart += 1
    except _Budget:
        pass
    return evaluations


@dataclass(frozen=True)
class SearchResult:
    """The worst case a search found, its refined validation and the command that replays it."""

    optimiser: str
    seed: int
    budget: int
    evaluations: tuple[Evaluation, ...]
    worst: Evaluation
    validation: ValidationResult
    replay_command: str
    notes: tuple[str, ...] = field(default=())
    targets: tuple[str, ...] | None = None

    def worst_case(self) -> dict[str, Any]:
        """``worst_case`` of the ``--json`` output."""
        worst_check = self.validation.check(self.worst.check) if self.worst.check else None
        return {
            "optimiser": self.optimiser, "seed": self.seed, "budget": self.budget,
            "evaluations": len(self.evaluations),
            "margin": self.worst.margin if math.isfinite(self.worst.margin) else None,
            "check": self.worst.check,
            "verdict": None if worst_check is None else worst_check.verdict,
            "absolute_margin": None if worst_check is None or not math.isfinite(worst_check.margin)
            else worst_check.margin,
            "worst_time": None if worst_check is None else worst_check.worst_time,
            "vector": list(self.worst.vector),
            "parameters": dict(zip(VECTOR_NAMES, self.worst.vector, strict=True)),
            "case": self.validation.case,
            "replay": self.replay_command,
            "history": [e.margin if math.isfinite(e.margin) else None for e in self.evaluations],
            "targets": None if self.targets is None else list(self.targets),
            "notes": list(self.notes),
        }

    def result(self) -> ValidationResult:
        """The worst case's refined validation, carrying ``worst_case`` and the replay command."""
        return replace(self.validation, worst_case=self.worst_case(), replay=self.replay_command)

    def to_dict(self) -> dict[str, Any]:
        """What ``validate --search --json`` prints: the worst case's validation with ``worst_case``."""
        return self.result().to_dict()


def case_margins(design: Design, choice: PointChoice, cases: list[Case], settings: RunSettings,
                 targets: tuple[str, ...] | None = None) -> list[tuple[float, str, ValidationResult]]:
    """The search objective of each case: (smallest relative margin, its check, the unrefined result).

    The cases are simulated as one ensemble.
    """
    out = []
    for case, run in zip(cases, simulate_cases(design, cases, settings), strict=True):
        result = validate_trajectory(run, design, choice, case)
        margin, name = result.search_margin(targets, SEARCH_EXCLUDED)
        out.append((margin, name, result))
    return out


def falsify(design: Design, choice: PointChoice, settings: RunSettings, budget: int, *,
            optimiser: str = DEFAULT_OPTIMISER, seed: int = 0, margin: float = DEFAULT_MARGIN,
            velocity_scale: float = DEFAULT_VELOCITY_SCALE, replay_prefix: str = "",
            targets: tuple[str, ...] | None = None, convergence: bool = True,
            progress: Callable[[int, int], None] | None = None) -> SearchResult:
    """Minimise the smallest relative margin over the case vector with ``budget`` simulations.

    ``replay_prefix`` is the command line that reproduces the design and settings; the
    replay command appends ``--replay VECTOR`` to it.  ``targets`` restricts the objective
    to the named checks (e.g. ``("(54)",)``).
    """
    if targets:
        unknown = [t for t in targets if t not in CHECK_NAMES]
        if unknown:
            raise ValueError(f"--target: unknown checks {', '.join(unknown)}; known: {', '.join(CHECK_NAMES)}")
        if not choice.valid and all(t in LYAPUNOV_CHECKS for t in targets):
            raise ValueError("--target names only Lyapunov checks, but there are no valid constants: "
                             f"{choice.reason}")
    done = 0

    def batch(vectors: list[tuple[float, ...]]) -> list[tuple[float, str]]:
        nonlocal done
        cases = [Case.from_vector(v, margin=margin, velocity_scale=velocity_scale) for v in vectors]
        values = [(m, name) for m, name, _ in case_margins(design, choice, cases, settings, targets)]
        done += len(values)
        if progress is not None:
            progress(done, budget)
        return values

    evaluations = minimise(batch, VECTOR_BOUNDS, budget, optimiser=optimiser, seed=seed)
    if not evaluations:
        raise ValueError("the search evaluated no case")
    notes = []
    if len(evaluations) < budget:
        notes.append(f"the optimiser stopped after {len(evaluations)} of {budget} evaluations")
    worst = min(evaluations, key=lambda e: e.margin)
    case = Case.from_vector(worst.vector, margin=margin, velocity_scale=velocity_scale)
    validation = validate_case(design, choice, case, settings, refine=True, convergence=convergence)
    replay = f"{replay_prefix} --replay {format_vector(worst.vector)}".strip()
    return SearchResult(optimiser, seed, budget, tuple(evaluations), worst, validation, replay, tuple(notes),
                        targets)
