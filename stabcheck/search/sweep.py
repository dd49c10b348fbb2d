"""Certified verdicts along one or two parameters, and feasibility boundaries by bisection.

Each sample gets a certified verdict: the feasibility program (built once,
re-solved with new parameter values) proposes a point, which is rounded and
checked exactly; otherwise the exact elimination of :mod:`stabcheck.search.reduction`
certifies infeasibility.  The two must agree or :class:`CertificationError` is
raised.  Between two samples with different verdicts the boundary is located
by bisection on the exact elimination (a certified decision at every step) to
an absolute tolerance of 1e-6.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from fractions import Fraction
from typing import Any

import numpy as np

from stabcheck.model.conditions import ConditionSet, condition_set
from stabcheck.model.params import GAIN_FIELDS, PLANT_FIELDS, Gains, ParameterError, Plant, to_fraction
from stabcheck.search.certify import DENOMINATORS, CertificationError, check_point
from stabcheck.search.programs import feasibility_program, rationalise
from stabcheck.search.reduction import decide, witness

SWEEPABLE = PLANT_FIELDS + GAIN_FIELDS


@dataclass(frozen=True)
class SampleVerdict:
    """One certified sample."""

    value: float
    feasible: bool
    solver_min_slack: float
    exact_min_slack: float | None  # at the verified point, when feasible


def parse_range(text: str) -> np.ndarray:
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


def _with(plant: Plant, gains: Gains, name: str, value: float) -> tuple[Plant, Gains]:
    exact = to_fraction(name, float(value))
    if name in PLANT_FIELDS:
        return plant.replace(**{name: exact}), gains
    if name in GAIN_FIELDS:
        return plant, gains.replace(**{name: exact})
    raise ParameterError(f"--param: {name!r} cannot be swept; choose one of {', '.join(SWEEPABLE)}")


def certified_sample(cset: ConditionSet, plant: Plant, gains: Gains) -> tuple[bool, float, float | None]:
    """(feasible, solver t*, exact min slack at the verified point or None), certified."""
    reduction = decide(cset, plant, gains)
    solution = feasibility_program().solve(cset, plant, gains)
    verified = None
    if solution.min_slack > 0:
        for denominator in DENOMINATORS:
            aux = rationalise(solution.point, denominator)
            if aux is not None:
                check = check_point(cset, plant, gains, aux)
                if check.ok:
                    verified = check
                    break
    if verified is None and reduction.feasible:  # near a boundary: build the point from the elimination
        aux = witness(cset, plant, gains)
        verified = None if aux is None else check_point(cset, plant, gains, aux)
    if (verified is not None) != reduction.feasible:
        raise CertificationError(
            f"solver point {'verified' if verified else 'not verified'} (t* = {solution.min_slack:.3g}) "
            f"but the exact elimination says {'feasible' if reduction.feasible else 'infeasible'}")
    return reduction.feasible, solution.min_slack, (None if verified is None else float(verified.min_slack))


def bisect_boundary(cset: ConditionSet, plant: Plant, gains: Gains, name: str, lo: float, hi: float,
                    tol: float = 1e-6) -> float:
    """The verdict changes between lo and hi: locate the change to ``tol`` with exact decisions."""
    def feasible(x: float) -> bool:
        p, g = _with(plant, gains, name, x)
        return decide(cset, p, g).feasible

    f_lo = feasible(lo)
    if feasible(hi) == f_lo:
        raise ValueError("no verdict change between the two ends")
    while hi - lo > tol:
        mid = 0.5 * (lo + hi)
        if feasible(mid) == f_lo:
            lo = mid
        else:
            hi = mid
    return 0.5 * (lo + hi)


@dataclass(frozen=True)
class Sweep1D:
    mode: str
    param: str
    values: np.ndarray
    samples: list[SampleVerdict]
    boundary: list[float]

    @property
    def verdicts(self) -> list[str]:
        return ["feasible" if s.feasible else "infeasible" for s in self.samples]

    def to_dict(self) -> dict[str, Any]:
        return {"mode": self.mode, "param": self.param, "values": [float(v) for v in self.values],
                "verdicts": self.verdicts, "boundary": self.boundary,
                "solver_min_slack": [s.solver_min_slack for s in self.samples],
                "exact_min_slack": [s.exact_min_slack for s in self.samples],
                "boundary_tolerance": 1e-6,
                "certification": "feasible: rational point checked exactly; infeasible: exact elimination"}


@dataclass(frozen=True)
class Sweep2D:
    mode: str
    params: tuple[str, str]
    values: tuple[np.ndarray, np.ndarray]
    feasible: np.ndarray          # shape (len(values[1]), len(values[0]))
    solver_min_slack: np.ndarray  # same shape
    boundary: list[tuple[float, float]]  # (first-param boundary, second-param value)

    def to_dict(self) -> dict[str, Any]:
        return {"mode": self.mode, "param": list(self.params),
                "values": [[float(v) for v in self.values[0]], [float(v) for v in self.values[1]]],
                "verdicts": [["feasible" if f else "infeasible" for f in row] for row in self.feasible],
                "boundary": [list(b) for b in self.boundary],
                "solver_min_slack": self.solver_min_slack.tolist(),
                "boundary_tolerance": 1e-6,
                "layout": "verdicts[i][j]: second param values[1][i], first param values[0][j]; "
                          "boundary: [first-param boundary, second-param value] pairs"}


Progress = Callable[[int, int], None]


def sweep_1d(plant: Plant, gains: Gains, param: str, values: Sequence[float] | np.ndarray, mode: str = "paper",
             progress: Progress | None = None) -> Sweep1D:
    """Certified verdict at each value of ``param`` and every boundary between them."""
    cset = condition_set(mode)
    samples: list[SampleVerdict] = []
    for i, value in enumerate(values):
        p, g = _with(plant, gains, param, float(value))
        feasible, t_star, exact = certified_sample(cset, p, g)
        samples.append(SampleVerdict(float(value), feasible, t_star, exact))
        if progress:
            progress(i + 1, len(values))
    boundary = [bisect_boundary(cset, plant, gains, param, samples[i - 1].value, samples[i].value)
                for i in range(1, len(samples)) if samples[i].feasible != samples[i - 1].feasible]
    return Sweep1D(mode, param, np.asarray(values, dtype=float), samples, boundary)


def sweep_2d(plant: Plant, gains: Gains, params: tuple[str, str],
             values: tuple[Sequence[float] | np.ndarray, Sequence[float] | np.ndarray], mode: str = "paper",
             progress: Progress | None = None) -> Sweep2D:
    """Certified verdict on a grid of two parameters; boundaries along the first one."""
    if params[0] == params[1]:
        raise ParameterError("the two --param names must differ")
    cset = condition_set(mode)
    xs, ys = np.asarray(values[0], float), np.asarray(values[1], float)
    feasible = np.zeros((len(ys), len(xs)), dtype=bool)
    slack = np.zeros((len(ys), len(xs)))
    boundary: list[tuple[float, float]] = []
    total, done = len(xs) * len(ys), 0
    for i, yv in enumerate(ys):
        p_row, g_row = _with(plant, gains, params[1], float(yv))
        for j, xv in enumerate(xs):
            p, g = _with(p_row, g_row, params[0], float(xv))
            feasible[i, j], slack[i, j], _ = certified_sample(cset, p, g)
            done += 1
            if progress:
                progress(done, total)
        for j in range(1, len(xs)):
            if feasible[i, j] != feasible[i, j - 1]:
                boundary.append((bisect_boundary(cset, p_row, g_row, params[0], float(xs[j - 1]),
                                                 float(xs[j])), float(yv)))
    return Sweep2D(mode, params, (xs, ys), feasible, slack, boundary)


__all__ = ["parse_range", "sweep_1d", "sweep_2d", "certified_sample", "bisect_boundary",
           "Sweep1D", "Sweep2D", "SWEEPABLE", "Fraction"]
