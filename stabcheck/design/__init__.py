"""Gain co-design: certified gains whose simulated closed loop works, or the evidence that none in the box does.

* :mod:`~stabcheck.design.space`: the free gains, log-scaled within bounds;
* :mod:`~stabcheck.design.problem`: requirements, simulation plan, objective (frozen dataclasses);
* :mod:`~stabcheck.design.evaluate`: one candidate judged (exact certificate with a margin, then the
  ensemble in the continuous loop, checked against its dt/2 refinement);
* :mod:`~stabcheck.design.optimise`: CMA-ES with the certificate as a hard constraint, :class:`DesignResult`;
* :mod:`~stabcheck.design.analysis`: exact statements at the initial state that no gain changes;
* :mod:`~stabcheck.design.output`: the gains file and the side-by-side comparison.
"""

from .analysis import InitialStateBound, initial_state_bound
from .evaluate import DesignProblem, Evaluation, evaluate_batch
from .optimise import DesignResult, optimise
from .output import design_toml, side_by_side
from .problem import OBJECTIVE_TERMS, Objective, Requirements, SimulationPlan, parse_objective
from .space import FREE_GAINS, SearchSpace, parse_bounds, parse_free

__all__ = ["InitialStateBound", "initial_state_bound", "DesignProblem", "Evaluation", "evaluate_batch",
           "DesignResult", "optimise", "design_toml", "side_by_side", "OBJECTIVE_TERMS", "Objective",
           "Requirements", "SimulationPlan", "parse_objective", "FREE_GAINS", "SearchSpace", "parse_bounds",
           "parse_free"]
