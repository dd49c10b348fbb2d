"""Certified verdicts along one or two parameters, and feasibility boundaries by bisection.

Every sample's verdict is the exact elimination's, computed for the whole sweep
at once by :func:`stabcheck.search.scan.decide_batch` (floats where their
rounding cannot matter, Fractions near the boundary).  A 1-D sweep also runs
:func:`stabcheck.search.certify.certified_verdict` on each sample -- the routine
``check`` uses -- for an exactly checked point and the solver's max-min margin;
a 2-D map asks the solver for the margin only (``margins=False`` skips it).
A failure at one sample (a solver error, say) is recorded with that sample and
the sweep goes on; it never changes a verdict.  Between two samples with
different verdicts the boundary is bisected with exact decisions
(:func:`stabcheck.search.scan.bisect`) to an absolute tolerance of 1e-6.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from stabcheck.model.conditions import ConditionSet
from stabcheck.model.params import Gains, ParameterError, Plant
from stabcheck.search.certify import CertificationError, certified_verdict, resolve_mode
from stabcheck.search.programs import SolverError, feasibility_program
from stabcheck.search.scan import SWEEPABLE, boundaries_along, decide_batch, design_with

BOUNDARY_TOLERANCE = 1e-6
CERTIFICATION = ("every verdict: the exact elimination (floats only where their rounding error cannot "
                 "change the sign, Fractions otherwise); feasible samples of a 1-D sweep also carry an "
                 "exactly checked rational point")


@dataclass(frozen=True)
class SampleVerdict:
    """One certified sample."""

    value: float
    feasible: bool
    solver_min_slack: float | None
    exact_min_slack: float | None  # at the exactly checked point, when feasible
    error: str | None = None       # what failed at this sample (the verdict stands)


@dataclass(frozen=True)
class SampleFailure:
    """A failure at one sample: where, and what (never the verdict)."""

    index: tuple[int, ...]
    values: tuple[float, ...]
    error: str

    def to_dict(self) -> dict[str, Any]:
        return {"index": list(self.index), "values": list(self.values), "error": self.error}


def parse_range(text: str) -> NDArray[np.float64]:
    """``START:STOP:COUNT`` -> COUNT evenly spaced values (inclusive)."""
    parts = text.split(":")
    if len(parts) != 3:
        raise ParameterError(f"--range expects START:STOP:COUNT, got {text!r}")
    try:
        start, stop = float(parts[0]), float(parts[1])
        count = int(parts[2])
    except ValueError:
        raise ParameterError(f"--range expects START:STOP:COUNT with numbers, got {text!r}") from None
    if not (np.isfinite(start) and np.isfinite(stop)):
        raise ParameterError(f"--range: START and STOP must be finite, got {text!r}")
    if count < 2 or count > 100000:
        raise ParameterError(f"--range: COUNT must be between 2 and 100000, got {count}")
    if stop <= start:
        raise ParameterError(f"--range: STOP must exceed START, got {text!r}")
    return np.linspace(start, stop, count)


def _none_if_nan(x: float) -> float | None:
    return None if x is None or not np.isfinite(x) else float(x)


@dataclass(frozen=True)
class Sweep1D:
    condition_set: ConditionSet
    param: str
    values: NDArray[np.float64]
    samples: list[SampleVerdict]
    boundary: list[float]
    exact_decisions: int = 0

    @property
    def mode(self) -> str:
        return self.condition_set.name

    @property
    def verdicts(self) -> list[str]:
        return ["feasible" if s.feasible else "infeasible" for s in self.samples]

    @property
    def failures(self) -> list[SampleFailure]:
        return [SampleFailure((i,), (s.value,), s.error) for i, s in enumerate(self.samples) if s.error]

    def to_dict(self) -> dict[str, Any]:
        return {"mode": self.mode, "param": self.param, "values": [float(v) for v in self.values],
                "verdicts": self.verdicts, "boundary": self.boundary,
                "solver_min_slack": [s.solver_min_slack for s in self.samples],
                "exact_min_slack": [s.exact_min_slack for s in self.samples],
                "boundary_tolerance": BOUNDARY_TOLERANCE,
                "failures": [f.to_dict() for f in self.failures],
                "exact_decisions": self.exact_decisions,
                "certification": CERTIFICATION}


@dataclass(frozen=True)
class Sweep2D:
    condition_set: ConditionSet
    params: tuple[str, str]
    values: tuple[NDArray[np.float64], NDArray[np.float64]]
    feasible: NDArray[np.bool_]          # shape (len(values[1]), len(values[0]))
    solver_min_slack: NDArray[np.float64]  # same shape; NaN where not computed or failed
    boundary: list[tuple[float, float]]  # (first-param boundary, second-param value)
    failures: list[SampleFailure] = field(default_factory=list)
    exact_decisions: int = 0

    @property
    def mode(self) -> str:
        return self.condition_set.name

    def to_dict(self) -> dict[str, Any]:
        return {"mode": self.mode, "param": list(self.params),
                "values": [[float(v) for v in self.values[0]], [float(v) for v in self.values[1]]],
                "verdicts": [["feasible" if f else "infeasible" for f in row] for row in self.feasible],
                "boundary": [list(b) for b in self.boundary],
                "solver_min_slack": [[_none_if_nan(x) for x in row] for row in self.solver_min_slack],
                "boundary_tolerance": BOUNDARY_TOLERANCE,
                "failures": [f.to_dict() for f in self.failures],
                "exact_decisions": self.exact_decisions,
                "certification": CERTIFICATION,
                "layout": "verdicts[i][j]: second param values[1][i], first param values[0][j]; "
                          "boundary: [first-param boundary, second-param value] pairs"}


Progress = Callable[[int, int], None]


def _check_param(name: str) -> None:
    if name not in SWEEPABLE:
        raise ParameterError(f"--param: {name!r} cannot be swept; choose one of {', '.join(SWEEPABLE)}")


def sweep_1d(plant: Plant, gains: Gains, param: str, values: Sequence[float] | NDArray[np.float64],
             mode: str | ConditionSet = "paper", progress: Progress | None = None,
             margins: bool = True) -> Sweep1D:
    """Certified verdict at each value of ``param`` and every boundary between them."""
    _check_param(param)
    cset = resolve_mode(mode)
    xs = np.asarray(values, dtype=float)
    batch = decide_batch(cset, plant, gains, {param: xs})
    samples: list[SampleVerdict] = []
    for i, value in enumerate(xs):
        feasible = bool(batch.feasible[i])
        solver_t: float | None = None
        exact: float | None = None
        error: str | None = None
        if margins:
            try:
                p, g = design_with(plant, gains, {param: float(value)})
                v = certified_verdict(cset, p, g)
                solver_t, error = v.solver.min_slack, v.solver.error
                exact = float(v.point.min_slack) if v.feasible else None
                if v.feasible != feasible:  # both are the exact elimination: cannot happen
                    error, feasible = "the batch and the single decision disagree (kept the single one)", v.feasible
            except (SolverError, CertificationError, ParameterError, ArithmeticError) as exc:
                error = f"{type(exc).__name__}: {exc}"  # one sample's failure must not lose the sweep
        samples.append(SampleVerdict(float(value), feasible, solver_t, exact, error))
        if progress:
            progress(i + 1, len(xs))
    flags = np.array([s.feasible for s in samples])
    boundary = [b for _, _, b in boundaries_along(cset, plant, gains, param, xs, flags, tol=BOUNDARY_TOLERANCE)]
    return Sweep1D(cset, param, xs, samples, boundary, int(batch.exact.sum()))


def sweep_2d(plant: Plant, gains: Gains, params: tuple[str, str],
             values: tuple[Sequence[float] | NDArray[np.float64], Sequence[float] | NDArray[np.float64]],
             mode: str | ConditionSet = "paper", progress: Progress | None = None,
             margins: bool = True) -> Sweep2D:
    """Certified verdict on a grid of two parameters; boundaries along the first one."""
    if params[0] == params[1]:
        raise ParameterError("the two --param names must differ")
    for name in params:
        _check_param(name)
    cset = resolve_mode(mode)
    xs, ys = np.asarray(values[0], float), np.asarray(values[1], float)
    X, Y = np.meshgrid(xs, ys)
    batch = decide_batch(cset, plant, gains, {params[0]: X, params[1]: Y})
    slack = np.full(X.shape, np.nan)
    failures: list[SampleFailure] = []
    total = X.size
    if margins:
        program = feasibility_program()
        for done, (i, j) in enumerate(np.ndindex(X.shape), 1):
            try:
                p, g = design_with(plant, gains, {params[0]: X[i, j], params[1]: Y[i, j]})
                slack[i, j] = program.solve(cset, p, g).min_slack
            except (SolverError, ParameterError, ArithmeticError) as exc:
                failures.append(SampleFailure((i, j), (float(X[i, j]), float(Y[i, j])), str(exc)))
            if progress:
                progress(done, total)
    elif progress:
        progress(total, total)
    edges = boundaries_along(cset, plant, gains, params[0], xs, batch.feasible, {params[1]: ys},
                             tol=BOUNDARY_TOLERANCE)
    boundary = [(b, float(ys[row])) for row, _, b in edges]
    return Sweep2D(cset, params, (xs, ys), batch.feasible, slack, boundary, failures, int(batch.exact.sum()))


__all__ = ["parse_range", "sweep_1d", "sweep_2d", "Sweep1D", "Sweep2D", "SampleVerdict", "SampleFailure",
           "SWEEPABLE", "BOUNDARY_TOLERANCE"]
