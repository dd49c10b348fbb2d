"""Exact feasibility decision for conditions (44)-(51) and Lemma 3 by eliminating the auxiliaries.

The auxiliary parameters enter the conditions in a way that lets every one of
them be eliminated in closed form, leaving a question about one scalar
w = zeta T that rational arithmetic settles exactly.  This is the package's
verdict: it does not trust a solver, and each step below is machine-checked in
``proofs`` (audit row "reduction").

Let a = |beta T - 1| and b = beta T.  For a subset S of the conditions:

1. (50) and (51) contain no auxiliary: (50) fails iff k2 <= 1/2; (51) always holds.
2. If (47) is not in S, the others are met together by a small beta, small chi1,
   chi3, chi4 and a large chi2 (each is then a sum of positive terms) -- S is
   feasible (if it holds (49), c > 0 is needed: with c = 0, (49) reads
   -beta m - ... > 0, which no beta > 0 meets).
3. chi2 appears only in (45) (chi2 >= k1) and (47) (through -zeta T k1 chi2/2):
   with (45), chi2 = k1 is optimal and the chi2 terms of (47) vanish; without
   (45), chi2 -> 0+ gives (47) the extra term zeta T k1^2 / 2 (a supremum).
4. chi3 appears only in (48) (chi3 < T/(c y C)) and (49) (decreasing in 1/chi3):
   with both, letting chi3 -> T/(c y C) from below turns them into
   b < R49 w, R49 = c / (m + c^2 y^2 C / T); with (49) alone, chi3 -> oo gives
   R49 = c/m; (48) alone is met by a small chi3.  Lemma 3 reads b < w / omega.
   So b ranges over (0, R w) with R the smallest of the present bounds
   (:func:`ratio_bound`, the one definition of R), and the infimum of a over
   that range is max(0, 1 - R w).
5. chi1, chi4 appear only in (46) and (47).  With (46), chi4 = w (1 - k1 chi1)/a
   is optimal (it makes (46) tight, the largest chi4 it allows), and with
   x = k1 chi1 in (0, 1) the cost in (47) is A/x + C'/(1 - x), A = k1^2 w / 2,
   C' = a^2/(2 w), whose infimum is (sqrt(A) + sqrt(C'))^2 = (k1 w + a)^2/(2 w)
   (Cauchy-Schwarz), attained at the rational chi1 = chi4 = w/(k1 w + a).
   Without (46), chi1, chi4 -> oo remove the cost.
6. (44) bounds w <= 2 k3.  Multiplying (47) by 2w > 0, S is feasible iff some
   w in (0, W] has G(w) > 0 with
       G(w) = 2 k1 w + E(w) - F(w),
       E = k1^2 w^2 (without (45)) or 0,  F = (k1 w + a(w))^2 (with (46)) or 0,
   a(w) = max(0, 1 - R w).  G is a quadratic on each of the two pieces
   w < 1/R and w >= 1/R, so its maximum over an interval is found exactly from
   its endpoints and vertex (:func:`max_G`).

:func:`max_G` is written once for scalars and numpy arrays: Fractions give the
exact decision (:func:`decide`), float arrays the vectorised one of
:mod:`stabcheck.search.scan`.  Every number in :func:`decide`
is a Fraction; nothing is rounded.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass, field
from fractions import Fraction
from typing import Any

import numpy as np

from stabcheck.model.conditions import CONDITION_NAMES, ConditionSet, check_point
from stabcheck.model.params import Auxiliary, Gains, Plant

Interval = tuple[Fraction, Fraction | None]  # [lo, hi], hi None = unbounded


def _q(x: Fraction | None) -> str | None:
    return None if x is None else f"{x.numerator}/{x.denominator}"


@dataclass(frozen=True)
class Reduction:
    """The outcome of the exact elimination for one subset of conditions."""

    feasible: bool
    subset: tuple[str, ...]
    reason: str
    R: Fraction | None = None          # b = beta T ranges over (0, R w); None = unbounded
    W: Fraction | None = None          # w = zeta T ranges over (0, W]; None = unbounded
    best_w: Fraction | None = None     # where G is largest (exact)
    best_G: Fraction | None = None     # max of G = 2 w tau1 (exact); > 0 iff feasible
    steps: tuple[str, ...] = field(default=())

    def to_dict(self) -> dict[str, Any]:
        return {
            "method": "exact elimination of zeta, beta, chi1..chi4 (stabcheck.search.reduction)",
            "feasible": self.feasible,
            "subset": list(self.subset),
            "reason": self.reason,
            "R": _q(self.R), "W": _q(self.W), "best_w": _q(self.best_w), "best_G": _q(self.best_G),
            "best_G_float": None if self.best_G is None else float(self.best_G),
            "steps": list(self.steps),
        }


# --------------------------------------------------------------------------------------
# R: the one definition (step 4)
# --------------------------------------------------------------------------------------

def ratio_49(c: Any, m: Any, T: Any, C: Any, y: Any, with48: bool = True) -> Any:
    """Step 4: (48) and (49) together allow b < R49 w, R49 = c/(m + c^2 y^2 C/T) (chi3 -> T/(c y C));
    (49) alone allows R49 = c/m (chi3 -> oo).  Any arithmetic (Fractions, floats, arrays)."""
    return c / (m + c * c * y * y * C / T) if with48 else c / m


def ratio_bound(cset: ConditionSet, plant: Plant, subset: Iterable[str] | None = None
                ) -> tuple[Fraction | None, tuple[str, ...]]:
    """R of step 4 for a subset (default: all): b = beta T ranges over (0, R w).

    Returns (R, the labels of the bounds that attain it); R is None when no condition
    of the subset bounds beta.  The bounds: Lemma 3 gives 1/omega (varpi < 1 reads
    b < w/omega), (49) gives :func:`ratio_49`.
    """
    S = set(CONDITION_NAMES if subset is None else subset)
    bounds: list[tuple[str, Fraction]] = []
    if "lemma3" in S:
        bounds.append(("lemma3: beta T < zeta T / omega", 1 / cset.coefficients(plant)[2]))
    if "(49)" in S:
        C, y, _ = cset.coefficients(plant)
        label = "(48)+(49): chi3 -> T/(c y C)" if "(48)" in S else "(49) without (48): chi3 -> oo"
        bounds.append((label, ratio_49(plant.c, plant.m, plant.T, C, y, "(48)" in S)))
    if not bounds:
        return None, ()
    R = min(r for _, r in bounds)
    return R, tuple(label for label, r in bounds if r == R)


def k1_limit(cset: ConditionSet, plant: Plant) -> Fraction:
    """2R: with (45), (46), (47) and a finite R, no k1 >= 2R is feasible (the quadratic has no root)."""
    R, _ = ratio_bound(cset, plant)
    assert R is not None  # the full set holds Lemma 3
    return 2 * R


def damping_interval_lemma3_binds(cset: ConditionSet, plant: Plant) -> tuple[float, float] | None:
    """The dampings c at which Lemma 3's bound 1/omega is the smaller one in R (other plant values fixed).

    ratio_49(c) >= 1/omega  <=>  (y^2 C/T) c^2 - omega c + m <= 0 (multiply out ratio_49 >= 1/omega),
    an interval [c_lo, c_hi] between the roots, or None when the quadratic has no real root.
    C, y, omega do not depend on c in any mode.
    """
    C, y, omega = cset.coefficients(plant)
    a2 = float(y * y * C / plant.T)
    disc = float(omega) ** 2 - 4 * a2 * float(plant.m)
    if disc < 0:
        return None
    root = disc ** 0.5
    return (float(omega) - root) / (2 * a2), (float(omega) + root) / (2 * a2)


# --------------------------------------------------------------------------------------
# max G: written once, for arrays of Fractions (exact) or floats (vectorised)
# --------------------------------------------------------------------------------------

def _where(condition: Any, yes: Any, no: Any) -> Any:
    """np.where for arrays, a plain choice for scalars (Fractions stay Fractions)."""
    if isinstance(condition, (bool, np.bool_)):
        return yes if condition else no
    return np.where(condition, yes, no)


def _minimum(x: Any, y: Any) -> Any:
    return _where(x <= y, x, y)


def _maximum(x: Any, y: Any) -> Any:
    return _where(x >= y, x, y)


def _quadratic_max(alpha: Any, beta: Any, gamma: Any, lo: Any, hi: Any) -> tuple[Any, Any]:
    """(argmax, max) of alpha w^2 + beta w + gamma over [lo, hi] (lo <= hi), elementwise.

    The maximum of a quadratic on an interval is at an end or, when it is concave,
    at its vertex if that lies inside.
    """
    concave = alpha < 0
    vertex = -beta / (2 * _where(concave, alpha, -1))
    inside = concave & (vertex > lo) & (vertex < hi)
    best_w, best = lo, alpha * lo * lo + beta * lo + gamma
    for w in (hi, _where(inside, vertex, lo)):
        value = alpha * w * w + beta * w + gamma
        better = value > best
        best_w, best = _where(better, w, best_w), _where(better, value, best)
    return best_w, best


def max_G(k1: Any, R: Any | None, W: Any, with45: bool) -> tuple[Any, Any, Any]:
    """Step 6 with (46): (argmax w, max G, scale) of G(w) = 2 k1 w + E(w) - (k1 w + a(w))^2 over
    w in (0, W], elementwise.

    ``R`` None: no condition bounds beta (a = 0 is allowed at every w).  ``W`` must be
    finite; :func:`decide` passes an exact finite stand-in when (44) is absent (see there).
    ``scale`` is the size of the largest term of G at the maximiser (2 k1 w, (k1 w + a)^2),
    the yardstick of the rounding error when the arrays hold floats.
    """
    zero = k1 * 0
    # piece a = 0: w in [1/R, W] (every w in (0, W] without R)
    lo0 = zero if R is None else 1 / R
    alpha0 = zero if not with45 else -k1 * k1
    w0, G0 = _quadratic_max(alpha0, 2 * k1, zero, _minimum(lo0, W), W)
    if R is None:
        best_w, best = w0, G0
    else:
        # piece a = 1 - R w: w in (0, min(1/R, W)];  with (45): G = 2 k1 w - ((k1 - R) w + 1)^2,
        # without: G = 2 k1 w + k1^2 w^2 - ((k1 - R) w + 1)^2
        d = k1 - R
        alpha1 = -d * d if with45 else k1 * k1 - d * d
        w1, G1 = _quadratic_max(alpha1, 2 * k1 - 2 * d, zero - 1, zero, _minimum(1 / R, W))
        piece0 = lo0 <= W
        better = piece0 & (G0 >= G1)
        best_w, best = _where(better, w0, w1), _where(better, G0, G1)
    a = zero if R is None else _maximum(zero, 1 - R * best_w)
    scale = _maximum(2 * k1 * best_w, (k1 * best_w + a) ** 2) + 1
    return best_w, best, scale


def decide(cset: ConditionSet, plant: Plant, gains: Gains,
           subset: Iterable[str] | None = None) -> Reduction:
    """Decide exactly whether the conditions in ``subset`` (default: all) can hold together."""
    names = tuple(CONDITION_NAMES if subset is None else subset)
    unknown = set(names) - set(CONDITION_NAMES)
    if unknown:
        raise ValueError(f"unknown conditions {sorted(unknown)}")
    S = set(names)
    k1, k2, k3 = gains.k1, gains.k2, gains.k3
    steps: list[str] = []

    if "(50)" in S and k2 <= Fraction(1, 2):
        return Reduction(False, names, f"(50): tau4 = k2 - 1/2 = {k2 - Fraction(1, 2)} <= 0, "
                                       "independent of the auxiliary parameters", steps=tuple(steps))
    if "(49)" in S and plant.c == 0:
        return Reduction(False, names, "(49): with c = 0, tau3 = -beta m - ... < 0 for every beta > 0")
    if "(47)" not in S:
        return Reduction(True, names, "without (47) every condition is met by small beta, chi1, "
                                      "chi3, chi4 and large chi2")

    R, which = ratio_bound(cset, plant, names)
    if R is not None:
        steps.append(f"b = beta T < R w with R = {R} ({float(R):.6g}) from {'; '.join(which)}")
    else:
        steps.append("no condition bounds beta: a = |beta T - 1| can be 0")
    W = 2 * k3 if "(44)" in S else None
    steps.append(f"w = zeta T in (0, {W}]" if W is not None else "w = zeta T in (0, oo)")
    has45, has46 = "(45)" in S, "(46)" in S
    steps.append("chi2 = k1 (from (45))" if has45 else "chi2 -> 0+ (no (45))")
    steps.append("chi4 = w(1 - k1 chi1)/a, min over chi1 gives (k1 w + a)^2/(2w)" if has46
                 else "chi1, chi4 -> oo (no (46))")
    if not has46:
        return Reduction(True, names, "without (46), (47) tends to k1 (+ zeta T k1^2/2) > 0",
                         R, W, steps=tuple(steps))
    # Without (44) w is unbounded; an exact finite stand-in past both the kink 1/R and the
    # vertex 1/k1 gives the same maximum with (45) and a positive G without it (then G grows
    # without bound, so the sign -- the verdict -- is the same).
    W_eff = W if W is not None else (0 if R is None else 1 / R) + 1 / k1 + 1

    w, G, _ = max_G(k1, R, Fraction(W_eff), has45)
    feasible = G > 0
    reason = (f"max over w of G(w) = 2 w tau1 is {G} ({float(G):.6g}) at w = zeta T = {w} "
              f"({float(w):.6g}): {'> 0, feasible' if feasible else '<= 0, so (47) fails for every choice'}")
    if has45 and R is not None and not feasible and k1 >= 2 * R:
        reason += f"; here k1 = {k1} >= 2R = {2 * R}, and then G < 0 for every w"
    return Reduction(feasible, names, reason, R, W, w, G, tuple(steps))


def point_at(cset: ConditionSet, plant: Plant, gains: Gains, w: Fraction, b: Fraction,
             chi3: Fraction) -> Auxiliary:
    """The point the elimination builds from w = zeta T, b = beta T and chi3 (steps 3 and 5):

    chi2 = k1; chi1 = chi4 = w/(k1 w + a) with a = |b - 1| (the Cauchy-Schwarz minimiser, which
    makes (46) tight); at a = 0, chi1 = 1/k1 and chi4 = 1 (chi4 then enters nothing).
    """
    k1, T = gains.k1, plant.T
    a = abs(b - 1)
    chi1 = w / (k1 * w + a) if a > 0 else 1 / k1
    chi4 = chi1 if a > 0 else Fraction(1)
    return Auxiliary(zeta=w / T, beta=b / T, chi1=chi1, chi2=k1, chi3=chi3, chi4=chi4)


def witness(cset: ConditionSet, plant: Plant, gains: Gains) -> Auxiliary | None:
    """A rational point built from the elimination, for the full condition set (None if infeasible).

    With w the maximiser of G: zeta = w/T; beta T = 1 when R w > 1, else
    R w (1 - delta); chi2 = k1; chi1 = chi4 = w/(k1 w + a); chi3 in the middle of
    the interval that (48) and (49) allow.  delta shrinks until the exact check
    passes (the strict conditions hold on an open set, so some delta does).
    """
    red = decide(cset, plant, gains)
    if not red.feasible or red.best_w is None:
        return None
    w, T = red.best_w, plant.T
    C, y, _ = cset.coefficients(plant)
    for delta in (Fraction(1, 10 ** k) for k in (3, 6, 9, 12, 15, 20, 30)):
        R = red.R
        b = Fraction(1) if R is None or R * w > 1 else R * w * (1 - delta)
        zeta, beta = w / T, b / T
        if not plant.c * zeta > beta * plant.m:
            continue
        lo3 = beta * plant.c * y / (plant.c * zeta - beta * plant.m)
        hi3 = T / (plant.c * y * C)
        aux = point_at(cset, plant, gains, w, b, (lo3 + hi3) / 2)
        if check_point(cset, plant, gains, aux).ok:
            return aux
    return None
