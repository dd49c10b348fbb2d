"""Falsification: a global search over initial conditions and disturbances for the smallest margin.

The search space is the flat case vector of :mod:`stabcheck.validation.cases`
(:data:`~stabcheck.validation.cases.VECTOR_BOUNDS`, mapped by
:meth:`~stabcheck.validation.cases.Case.from_vector`), so a case found here is a case
hypothesis could draw and vice versa.  The objective is the smallest *relative*
margin over the checks of :func:`stabcheck.validation.validate.validate_trajectory` that
apply (the Lyapunov checks need a valid auxiliary point; |u| <= uM is left out,
since tanh makes it hold by construction), evaluated without refinement; the
worst case found is then validated again with refinement, and a replay command
that reproduces it exactly is returned.

Optimisers: scipy's ``dual_annealing`` (default, without its gradient-based local
search, so that the budget counts simulations), CMA-ES from the optional ``cma``
package, or plain uniform random sampling (a baseline).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from stabcheck.model.params import Design
from stabcheck.validation.cases import (
    DEFAULT_MARGIN,
    DEFAULT_VELOCITY_SCALE,
    VECTOR_BOUNDS,
    VECTOR_NAMES,
    Case,
)
from stabcheck.validation.validate import (
    EVENT_CHECKS,
    LYAPUNOV_CHECKS,
    PointChoice,
    RunSettings,
    ValidationResult,
    simulate_case,
    validate_case,
    validate_trajectory,
)

__all__ = ["OPTIMISERS", "Evaluation", "SearchResult", "case_margin", "falsify", "format_vector"]

OPTIMISERS = ("dual-annealing", "cma", "random")


def format_vector(vector: Any) -> str:
    """The vector as comma-separated ``repr`` floats (exact round trip)."""
    return ",".join(repr(float(x)) for x in vector)


@dataclass(frozen=True)
class Evaluation:
    """One evaluated case: its vector, the smallest relative margin and the check that has it."""

    vector: tuple[float, ...]
    margin: float
    check: str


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

    def to_dict(self) -> dict[str, Any]:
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
            "parameters": dict(zip(VECTOR_NAMES, self.worst.vector, strict=False)),
            "case": self.validation.case,
            "replay": self.replay_command,
            "history": [e.margin if math.isfinite(e.margin) else None for e in self.evaluations],
            "targets": None if self.targets is None else list(self.targets),
            "notes": list(self.notes),
        }


def case_margin(design: Design, choice: PointChoice, case: Case, settings: RunSettings,
                targets: tuple[str, ...] | None = None) -> tuple[float, str, ValidationResult]:
    """The search objective of one case: (smallest relative margin, its check, the unrefined result)."""
    traj = simulate_case(design, case, settings)
    result = replace(validate_trajectory(traj, design, choice), case=case.to_dict())
    margin, name = result.search_margin(targets)
    return margin, name, result


def falsify(design: Design, choice: PointChoice, settings: RunSettings, budget: int, *,
            optimiser: str = "dual-annealing", seed: int = 0, margin: float = DEFAULT_MARGIN,
            velocity_scale: float = DEFAULT_VELOCITY_SCALE, replay_prefix: str = "",
            targets: tuple[str, ...] | None = None,
            progress: Callable[[int, int], None] | None = None) -> SearchResult:
    """Minimise the smallest relative margin over the case vector with ``budget`` simulations.

    ``replay_prefix`` is the command line that reproduces the design and settings; the
    replay command appends ``--replay VECTOR`` to it.  ``targets`` restricts the objective
    to the named checks (e.g. ``("(54)",)``).
    """
    if targets:

        unknown = [t for t in targets if t not in LYAPUNOV_CHECKS + EVENT_CHECKS]
        if unknown:
            raise ValueError(f"--target: unknown checks {', '.join(unknown)}; known: "
                             f"{', '.join(EVENT_CHECKS + LYAPUNOV_CHECKS)}")
        if not choice.valid and all(t in LYAPUNOV_CHECKS for t in targets):
            raise ValueError("--target names only Lyapunov checks, but there are no valid constants: "
                             f"{choice.reason}")
    if budget < 1:
        raise ValueError(f"--search needs a positive number of evaluations, got {budget}")
    if optimiser not in OPTIMISERS:
        raise ValueError(f"optimiser must be one of {', '.join(OPTIMISERS)}, got {optimiser!r}")
    bounds = np.array(VECTOR_BOUNDS, dtype=np.float64)
    lo, hi = bounds[:, 0], bounds[:, 1]
    evaluations: list[Evaluation] = []

    class _Budget(Exception):
        pass

    def objective(x: Any) -> float:
        if len(evaluations) >= budget:
            raise _Budget
        vec = tuple(float(a) for a in np.clip(np.asarray(x, dtype=np.float64), lo, hi))
        case = Case.from_vector(vec, margin=margin, velocity_scale=velocity_scale)
        value, name, _ = case_margin(design, choice, case, settings, targets)
        evaluations.append(Evaluation(vec, value, name))
        if progress is not None:
            progress(len(evaluations), budget)
        # a finite stand-in for -inf (a non-finite margin is the worst possible)
        return value if math.isfinite(value) else (-1e6 if value < 0 else 1e6)

    notes: list[str] = []
    rng = np.random.default_rng(seed)
    try:
        if optimiser == "random":
            for _ in range(budget):
                objective(lo + (hi - lo) * rng.random(lo.size))
        elif optimiser == "dual-annealing":
            from scipy.optimize import dual_annealing

            x0 = lo + (hi - lo) * rng.random(lo.size)
            dual_annealing(objective, bounds=list(zip(lo, hi, strict=False)), maxfun=budget, seed=seed,
                           no_local_search=True, x0=x0)
        else:
            try:
                import cma
            except ImportError:
                raise ValueError("the 'cma' optimiser needs the cma package (pip install cma)") from None
            x0 = 0.5 * (lo + hi)
            es = cma.CMAEvolutionStrategy(list(x0), 0.3 * float(np.min(hi - lo)),
                                          {"bounds": [list(lo), list(hi)], "seed": seed + 1,
                                           "maxfevals": budget, "verbose": -9,
                                           "CMA_stds": list((hi - lo) / float(np.min(hi - lo)))})
            while not es.stop():
                xs = es.ask()
                es.tell(xs, [objective(x) for x in xs])
    except _Budget:
        pass
    if not evaluations:
        raise ValueError("the search evaluated no case")
    if len(evaluations) < budget:
        notes.append(f"the optimiser stopped after {len(evaluations)} of {budget} evaluations")
    worst = min(evaluations, key=lambda e: e.margin)
    case = Case.from_vector(worst.vector, margin=margin, velocity_scale=velocity_scale)
    validation = validate_case(design, choice, case, settings, refine=True)
    replay = f"{replay_prefix} --replay {format_vector(worst.vector)}".strip()
    return SearchResult(optimiser, seed, budget, tuple(evaluations), worst, validation, replay, tuple(notes),
                        targets)
