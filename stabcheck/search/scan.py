"""Vectorised exact decision over many designs, and the one bisection of a feasibility boundary.

:func:`decide_batch` runs the elimination of :mod:`stabcheck.search.reduction`
(its :func:`~stabcheck.search.reduction.max_G` and
:func:`~stabcheck.search.reduction.ratio_49`, the same code) on float arrays, one
element per design, and settles in exact rational arithmetic every design whose
float verdict is not beyond doubt:

* the float inputs are the correctly rounded values of the exact ones (each
  design is the base design with some fields set to ``Fraction(repr(x))``, whose
  float is ``x`` exactly), and the mode's C, y, omega are computed exactly per
  distinct (s, m, T) and then rounded;
* max G is a piecewise quadratic of these inputs evaluated in a few dozen float
  operations, continuous in them (the two pieces meet at w = 1/R), so its float
  value is within about 100 eps x ``scale`` of the exact value, ``scale`` the
  largest term of G at the maximiser (eps = 2.2e-16);
* a design is decided in floats only when |max G| > ``FLOAT_MARGIN`` x ``scale``
  (FLOAT_MARGIN = 1e-9, some 10^5 times that error), when kappa2 is more than
  1e-12 away from 1/2 ((50)) and c is not below 1e-300 ((49) with c = 0);
  every other design goes through :func:`stabcheck.search.reduction.decide` in
  Fractions.

So every verdict is the exact elimination's; the floats only decide where their
rounding cannot change the sign.  :func:`bisect` locates a verdict change between
two values of one parameter, for many boundaries at once, with a decision of this
kind at every step.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass
from fractions import Fraction
from typing import Any

import numpy as np
from numpy.typing import NDArray

from stabcheck.model.conditions import ConditionSet
from stabcheck.model.params import GAIN_FIELDS, PLANT_FIELDS, Gains, ParameterError, Plant, to_fraction
from stabcheck.search.reduction import decide, max_G, ratio_49

#: |max G| above FLOAT_MARGIN x scale is decided in floats (see the module docstring).
FLOAT_MARGIN = 1e-9

SWEEPABLE = PLANT_FIELDS + GAIN_FIELDS

_DECISION_FIELDS = ("s", "c", "m", "T", "k1", "k2", "k3")


def design_with(plant: Plant, gains: Gains, changes: Mapping[str, float]) -> tuple[Plant, Gains]:
    """The base design with some fields set to the exact rationals of the given floats."""
    p_changes = {k: to_fraction(k, float(v)) for k, v in changes.items() if k in PLANT_FIELDS}
    g_changes = {k: to_fraction(k, float(v)) for k, v in changes.items() if k in GAIN_FIELDS}
    unknown = set(changes) - set(p_changes) - set(g_changes)
    if unknown:
        raise ParameterError(f"--param: {sorted(unknown)[0]!r} cannot be swept; choose one of "
                             f"{', '.join(SWEEPABLE)}")
    return (plant.replace(**p_changes) if p_changes else plant,
            gains.replace(**g_changes) if g_changes else gains)


@dataclass(frozen=True)
class BatchDecision:
    """The exact elimination's verdict for each design of a batch (arrays of one shape)."""

    feasible: NDArray[np.bool_]
    max_G: NDArray[np.float64]        # max over w of G = 2 w tau1 (float value; its sign is the verdict)
    exact: NDArray[np.bool_]          # decided in Fractions (the float value was within its error band)

    @property
    def count(self) -> int:
        return int(self.feasible.size)


def decide_batch(cset: ConditionSet, plant: Plant, gains: Gains,
                 changes: Mapping[str, Any]) -> BatchDecision:
    """Exact verdicts of the full condition set for the base design with ``changes`` applied.

    ``changes`` maps field names to arrays (broadcast together); element i of the result
    is the verdict for the design whose changed fields are ``Fraction(repr(x_i))``.
    """
    for name in changes:
        if name not in SWEEPABLE:
            raise ParameterError(f"--param: {name!r} cannot be swept; choose one of {', '.join(SWEEPABLE)}")
    arrays = np.broadcast_arrays(*[np.asarray(v, dtype=float) for v in changes.values()]) if changes else []
    shape = arrays[0].shape if arrays else ()
    columns = dict(zip(changes, (a.ravel() for a in arrays), strict=True))
    n = int(np.prod(shape)) if shape else 1
    base = {**plant.as_floats(), **gains.as_floats()}
    f = {k: columns[k] if k in columns else np.full(n, base[k]) for k in _DECISION_FIELDS}
    for name, col in columns.items():
        if not np.all(np.isfinite(col)):
            raise ParameterError(f"{name}: every swept value must be finite")
    # the mode's coefficients, exactly, once per distinct (s, m, T)
    C = np.empty(n)
    omega = np.empty(n)
    y = float(cset.young42)
    triples = np.stack([f["s"], f["m"], f["T"]], axis=1)
    distinct, inverse = np.unique(triples, axis=0, return_inverse=True)
    inverse = inverse.reshape(-1)
    for u, (s_, m_, T_) in enumerate(distinct):
        changed = {k: v for k, v in (("s", s_), ("m", m_), ("T", T_)) if k in columns}
        p_u, _ = design_with(plant, gains, changed)
        Cq, _, wq = cset.coefficients(p_u)
        C[inverse == u], omega[inverse == u] = float(Cq), float(wq)
    c, m, T, k1, k2, k3 = f["c"], f["m"], f["T"], f["k1"], f["k2"], f["k3"]
    for name, values in (("m", m), ("T", T), ("k1", k1), ("k2", k2), ("k3", k3), ("s", f["s"])):
        if np.any(values <= 0):
            raise ParameterError(f"{name}: every swept value must be > 0")
    if np.any(c < 0):
        raise ParameterError("c: every swept value must be >= 0")
    with np.errstate(divide="ignore", invalid="ignore"):
        R = np.minimum(1 / omega, ratio_49(c, m, T, C, y))
        _, G, scale = max_G(k1, R, 2 * k3, with45=True)
    G = np.where(k2 <= 0.5, -np.inf, np.where(c > 0, G, -np.inf))
    feasible = G > 0
    doubtful = ((np.abs(G) <= FLOAT_MARGIN * scale) | (np.abs(k2 - 0.5) <= 1e-12)
                | ((c < 1e-300) & (c != 0)) | ~np.isfinite(scale))
    exact = np.zeros(n, dtype=bool)
    for i in np.flatnonzero(doubtful):
        p_i, g_i = design_with(plant, gains, {k: col[i] for k, col in columns.items()})
        red = decide(cset, p_i, g_i)
        feasible[i] = red.feasible
        G[i] = float(red.best_G) if red.best_G is not None else (1.0 if red.feasible else -np.inf)
        exact[i] = True
    return BatchDecision(feasible.reshape(shape), G.reshape(shape), exact.reshape(shape))


def bisect(feasible_at: Callable[[NDArray[np.float64], NDArray[np.intp]], NDArray[np.bool_]],
           lo: NDArray[np.float64], hi: NDArray[np.float64], tol: float, relative: bool = False
           ) -> NDArray[np.float64]:
    """Locate, for each boundary i, where the verdict changes between lo[i] and hi[i].

    ``feasible_at(x, which)`` returns the verdicts at the values x of the boundaries
    ``which`` (an index array).  Each bracket is halved until hi - lo <= tol (times
    max(1, |lo|) when ``relative``), all boundaries advancing together so that each
    step is one batch decision.  Returns the midpoints of the final brackets.
    """
    lo, hi = np.array(lo, dtype=float), np.array(hi, dtype=float)
    if lo.size == 0:
        return lo
    everyone = np.arange(lo.size)
    f_lo = feasible_at(lo, everyone)
    if np.any(feasible_at(hi, everyone) == f_lo):
        raise ValueError("no verdict change between the two ends of some bracket")
    while True:
        width = tol * np.maximum(1.0, np.abs(lo)) if relative else np.full(lo.shape, tol)
        which = np.flatnonzero((hi - lo) > width)
        if which.size == 0:
            return 0.5 * (lo + hi)
        mid = 0.5 * (lo[which] + hi[which])
        same = feasible_at(mid, which) == f_lo[which]
        lo[which] = np.where(same, mid, lo[which])
        hi[which] = np.where(same, hi[which], mid)


def boundaries_along(cset: ConditionSet, plant: Plant, gains: Gains, name: str,
                     values: NDArray[np.float64], verdicts: NDArray[np.bool_],
                     fixed: Mapping[str, NDArray[np.float64]] | None = None,
                     tol: float = 1e-6, relative: bool = False) -> list[tuple[int, int, float]]:
    """Every verdict change along ``name``: (row, column, boundary value), bisected to ``tol``.

    ``verdicts`` has shape (rows, len(values)); row r holds the other parameters of
    ``fixed`` at their r-th value (one row when ``fixed`` is empty).
    """
    verdicts = np.atleast_2d(verdicts)
    fixed = dict(fixed or {})
    rows, cols = np.nonzero(verdicts[:, 1:] != verdicts[:, :-1])
    if rows.size == 0:
        return []
    lo, hi = values[cols].astype(float), values[cols + 1].astype(float)

    def feasible_at(x: NDArray[np.float64], which: NDArray[np.intp]) -> NDArray[np.bool_]:
        changes = {name: x, **{k: np.asarray(v, dtype=float)[rows[which]] for k, v in fixed.items()}}
        return decide_batch(cset, plant, gains, changes).feasible

    edges = bisect(feasible_at, lo, hi, tol, relative)
    return [(int(r), int(c), float(e)) for r, c, e in zip(rows, cols, edges, strict=True)]


def feasible_intervals_along(cset: ConditionSet, plant: Plant, gains: Gains, name: str,
                             lo: float, hi: float, samples: int = 400, tol: float = 1e-6
                             ) -> list[tuple[float, float]]:
    """Intervals of ``name`` in [lo, hi] (others fixed) where the exact elimination says feasible.

    A log-spaced scan locates the verdict changes; each is bisected to ``tol`` relative
    to the value (absolute below 1).
    """
    xs = np.geomspace(lo, hi, samples)
    flags = decide_batch(cset, plant, gains, {name: xs}).feasible
    edges = [e for _, _, e in boundaries_along(cset, plant, gains, name, xs, flags, tol=tol, relative=True)]
    intervals: list[tuple[float, float]] = []
    start: float | None = float(xs[0]) if flags[0] else None
    for edge in edges:
        if start is None:
            start = edge
        else:
            intervals.append((start, edge))
            start = None
    if start is not None:
        intervals.append((start, float(xs[-1])))
    return intervals


__all__ = ["FLOAT_MARGIN", "SWEEPABLE", "BatchDecision", "decide_batch", "bisect", "boundaries_along",
           "feasible_intervals_along", "design_with", "Fraction"]
