"""Exact feasibility decision for conditions (44)-(51) and Lemma 3 by eliminating the auxiliaries.

The auxiliary parameters enter the conditions in a way that lets every one of
them be eliminated in closed form, leaving a question about one scalar
w = zeta T that rational arithmetic settles exactly.  This is the package's
infeasibility certificate: it does not trust a solver, and each step below is
machine-checked in ``proofs`` (audit row "reduction").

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
   So b ranges over (0, R w) with R the smallest of the present bounds, and the
   infimum of a over that range is max(0, 1 - R w).
5. chi1, chi4 appear only in (46) and (47).  With (46), chi4 = w (1 - k1 chi1)/a
   is optimal (it makes (46) tight, the largest chi4 it allows), and with
   x = k1 chi1 in (0, 1) the cost in (47) is A/x + C'/(1 - x), A = k1^2 w / 2,
   C' = a^2/(2 w), whose infimum is (sqrt(A) + sqrt(C'))^2 = (k1 w + a)^2/(2 w)
   (Cauchy-Schwarz).  Without (46), chi1, chi4 -> oo remove the cost.
6. (44) bounds w <= 2 k3.  Multiplying (47) by 2w > 0, S is feasible iff some
   w in (0, W] has G(w) > 0 with
       G(w) = 2 k1 w + E(w) - F(w),
       E = k1^2 w^2 (without (45)) or 0,  F = (k1 w + a(w))^2 (with (46)) or 0,
   a(w) = max(0, 1 - R w).  G is a quadratic on each of the two pieces
   w < 1/R and w >= 1/R, so its maximum over an interval is found exactly from
   its endpoints and vertex.

Every number here is a Fraction; nothing is rounded.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass, field
from fractions import Fraction

from stabcheck.model.conditions import CONDITION_NAMES, ConditionSet, check_point
from stabcheck.model.params import Auxiliary, Gains, Plant

Interval = tuple[Fraction, Fraction | None]  # [lo, hi], hi None = unbounded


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

    def to_dict(self) -> dict:
        def q(x: Fraction | None) -> str | None:
            return None if x is None else f"{x.numerator}/{x.denominator}"

        return {
            "method": "exact elimination of zeta, beta, chi1..chi4 (stabcheck.search.reduction)",
            "feasible": self.feasible,
            "subset": list(self.subset),
            "reason": self.reason,
            "R": q(self.R), "W": q(self.W), "best_w": q(self.best_w), "best_G": q(self.best_G),
            "best_G_float": None if self.best_G is None else float(self.best_G),
            "steps": list(self.steps),
        }


def _quadratic_max(coeffs: tuple[Fraction, Fraction, Fraction], lo: Fraction, hi: Fraction
                   ) -> tuple[Fraction, Fraction]:
    """Exact max of alpha w^2 + beta w + gamma over [lo, hi]: (argmax, max)."""
    alpha, beta, gamma = coeffs
    candidates = [lo, hi]
    if alpha < 0:
        vertex = -beta / (2 * alpha)
        if lo < vertex < hi:
            candidates.append(vertex)
    values = [(alpha * w * w + beta * w + gamma, w) for w in candidates]
    value, where = max(values)
    return where, value


def decide(cset: ConditionSet, plant: Plant, gains: Gains,
           subset: Iterable[str] | None = None) -> Reduction:
    """Decide exactly whether the conditions in ``subset`` (default: all) can hold together."""
    names = tuple(CONDITION_NAMES if subset is None else subset)
    unknown = set(names) - set(CONDITION_NAMES)
    if unknown:
        raise ValueError(f"unknown conditions {sorted(unknown)}")
    S = set(names)
    k1, k2, k3 = gains.k1, gains.k2, gains.k3
    c, m, T = plant.c, plant.m, plant.T
    C, y, omega = cset.poincare(plant), cset.young42, cset.varpi_coefficient(plant)
    steps: list[str] = []

    if "(50)" in S and k2 <= Fraction(1, 2):
        return Reduction(False, names, f"(50): tau4 = k2 - 1/2 = {k2 - Fraction(1, 2)} <= 0, "
                                       "independent of the auxiliary parameters", steps=tuple(steps))
    if "(49)" in S and c == 0:
        return Reduction(False, names, "(49): with c = 0, tau3 = -beta m - ... < 0 for every beta > 0")
    if "(47)" not in S:
        return Reduction(True, names, "without (47) every condition is met by small beta, chi1, "
                                      "chi3, chi4 and large chi2")

    bounds: list[tuple[str, Fraction]] = []
    if "lemma3" in S:
        bounds.append(("lemma3: beta T < zeta T / omega", 1 / omega))
    if "(49)" in S:
        if "(48)" in S:
            bounds.append(("(48)+(49): chi3 -> T/(c y C)", c / (m + c * c * y * y * C / T)))
        else:
            bounds.append(("(49) without (48): chi3 -> oo", c / m))
    R = min((r for _, r in bounds), default=None)
    if R is not None:
        which = [label for label, r in bounds if r == R]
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

    def g_coeffs(piece: str) -> tuple[Fraction, Fraction, Fraction]:
        # G(w) = 2 k1 w + E - (k1 w + a)^2
        if piece == "a0":  # a = 0
            return (Fraction(0) if not has45 else -k1 * k1, 2 * k1, Fraction(0))
        assert R is not None  # a = 1 - R w
        if has45:
            return (-(k1 - R) ** 2, 2 * R, Fraction(-1))
        return (2 * k1 * R - R * R, 2 * R, Fraction(-1))

    best: tuple[Fraction, Fraction] | None = None  # (G, w)
    # piece a = 0: w >= 1/R (every w > 0 when R is None)
    lo = Fraction(0) if R is None else 1 / R
    if W is None or lo <= W:
        alpha, beta_, gamma = g_coeffs("a0")
        if W is not None:
            hi = W
        elif alpha == 0:  # G = 2 k1 w, unbounded: any w > lo shows feasibility
            hi = lo + 1
        else:
            hi = max(lo, -beta_ / (2 * alpha)) + 1
        w, G = _quadratic_max((alpha, beta_, gamma), lo, hi)
        best = (G, w)
    # piece a = 1 - R w: w in (0, min(1/R, W)]
    if R is not None:
        hi = 1 / R if W is None else min(1 / R, W)
        w, G = _quadratic_max(g_coeffs("a1"), Fraction(0), hi)
        best = (G, w) if best is None else max(best, (G, w))
    assert best is not None
    G, w = best
    feasible = G > 0
    reason = (f"max over w of G(w) = 2 w tau1 is {G} ({float(G):.6g}) at w = zeta T = {w} "
              f"({float(w):.6g}): {'> 0, feasible' if feasible else '<= 0, so (47) fails for every choice'}")
    if has45 and R is not None and not feasible and k1 >= 2 * R:
        reason += f"; here k1 = {k1} >= 2R = {2 * R}, and then G < 0 for every w"
    return Reduction(feasible, names, reason, R, W, w, G, tuple(steps))


def k1_limit(cset: ConditionSet, plant: Plant) -> Fraction:
    """2R: with (45), (46), (47) and a finite R, no k1 >= 2R is feasible (the quadratic has no root)."""
    C, y, omega = cset.poincare(plant), cset.young42, cset.varpi_coefficient(plant)
    R = min(1 / omega, plant.c / (plant.m + plant.c ** 2 * y * y * C / plant.T))
    return 2 * R


def witness(cset: ConditionSet, plant: Plant, gains: Gains) -> Auxiliary | None:
    """A rational point built from the elimination, for the full condition set (None if infeasible).

    With w the maximiser of G: zeta = w/T; beta T = 1 when R w > 1, else
    R w (1 - delta); chi2 = k1; chi1 = chi4 = w/(k1 w + a) (the Cauchy-Schwarz
    minimiser, rational); chi3 in the middle of the interval that (48) and (49)
    allow.  delta shrinks until the exact check passes.  This is the fallback
    when a solver's rounded point fails near a feasibility boundary.
    """
    red = decide(cset, plant, gains)
    if not red.feasible or red.best_w is None:
        return None
    w, T, k1 = red.best_w, plant.T, gains.k1
    C, y = cset.poincare(plant), cset.young42
    for delta in (Fraction(1, 10 ** k) for k in (3, 6, 9, 12, 15)):
        R = red.R
        b = Fraction(1) if R is None or R * w > 1 else R * w * (1 - delta)
        a = abs(b - 1)
        zeta, beta = w / T, b / T
        chi1 = w / (k1 * w + a) if a > 0 else (1 - delta) / k1
        chi4 = chi1 if a > 0 else Fraction(1)
        lo3 = beta * plant.c * y / (plant.c * zeta - beta * plant.m) if plant.c * zeta > beta * plant.m else None
        hi3 = T / (plant.c * y * C) if plant.c > 0 else None
        if lo3 is None:
            continue
        chi3 = (lo3 + hi3) / 2 if hi3 is not None else 2 * lo3
        aux = Auxiliary(zeta=zeta, beta=beta, chi1=chi1, chi2=k1, chi3=chi3, chi4=chi4)
        if check_point(cset, plant, gains, aux).ok:
            return aux
    return None
