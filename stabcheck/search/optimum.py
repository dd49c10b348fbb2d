"""Certified optima of the decay rate sigma (54) and of the ultimate-bound coefficient K (61).

The elimination of :mod:`stabcheck.search.reduction` goes further when the goal
is a rate instead of a yes/no answer.  Write r = beta/zeta (so varpi = omega r,
sigma1 = 1 - omega r, sigma2 = 1 + omega r), w = zeta T, b = beta T = r w, and
cap = min(2 tau4/M, 2 k4/M) = min(2 (k2 - 1/2)/M, 2 k4/M).  Then:

* chi2 = k1 and chi1 = chi4 = w/(k1 w + a), a = |b - 1|, are optimal for both
  objectives (they enter only (45)-(47), exactly as in the feasibility
  elimination), and give 2 tau1 = T1(w, r) = 2 k1 - (k1 w + |r w - 1|)^2 / w,
  concave in w (a quad-over-lin of a convex function);
* chi3 enters only 2 tau2/(zeta T) = 2 r (1 - k chi3), k = c y C/T, decreasing,
  and 2 tau3/(zeta m) = (2/m)(c - r m - r c y/chi3), increasing: their minimum
  is largest where they cross, the positive root of
  r m k chi3^2 + (c - 2 r m) chi3 - r c y = 0, with value h(r);
* the decay rate at r is sigma(r) = S(r)/(1 + omega r) with
  S(r) = min(cap, h(r), max_w T1(w, r)), w in (0, W], W = 2 k3 (44);
* K = 2 s (1 + omega r)/(w (1 - omega r) sigma3) = 2 s / J is smallest where
  J = (1 - omega r)/(1 + omega r) * P(r) is largest, with
  P(r) = max_w min(w c0, G_r(w)), c0 = min(cap, h(r)), G_r(w) = w T1(w, r);
  min(w c0, G_r) is concave in w, so its maximum is at a kink (w = 1/r, W),
  a vertex of a piece of G_r or a crossing of w c0 with G_r, all in closed form.

T1 <= 0 for every r <= k1/2 (so sigma3 > 0 needs r > k1/2) and Lemma 3 needs
r < 1/omega, so the search is one-dimensional over (k1/2, 1/omega).

Branch and bound over r gives both a certified point and an upper bound:

* over an interval [r1, r2] the tau2 term grows with r and the tau3 term falls,
  and G_r(w) <= 2 k1 w - (k1 w + dist(1, [r1 w, r2 w]))^2, so
  h <= hbar(r1, r2) (tau2 term at r2, tau3 term at r1),
  max_w T1 <= max_w T1(w, r2), and both objectives are bounded by the same
  expressions with these bars (and 1/(1 + omega r1), (1 - omega r1)/(1 + omega r1));
* intervals whose bound is below the best value found are discarded, the others
  halved, in floats, until every bound is within about 1e-12 of the best;
* the best r is rationalised (trying small denominators first), the point of the
  first bullet is built in Fractions, and :func:`stabcheck.model.conditions.check_point`
  and :class:`stabcheck.model.constants.LemmaConstants` give its exact sigma or K;
* the final partition's bounds are re-checked in exact rational arithmetic
  (every square root replaced by an exact comparison), so "sup sigma <= upper"
  (or "inf K >= lower") is itself certified.

The certified value is that of a rational point, a lower bound of sup sigma
(an upper bound of inf K); the exact bound on the other side fixes the gap,
typically 1e-12 relative.  The supremum is attained (a maximum) when the binding
terms are met with equality at a rational point, as at the paper's gains in
sharpened mode (b = 1, 2 tau1 = 2 tau4/M, see docs/checker.md); when it lies at
varpi -> 1 it is not attained and the point is within the gap of it.
"""

from __future__ import annotations

from dataclasses import dataclass
from fractions import Fraction
from typing import Any

import numpy as np
from numpy.typing import NDArray

from stabcheck.model.conditions import ConditionSet, PointCheck, check_point
from stabcheck.model.constants import LemmaConstants
from stabcheck.model.params import Gains, Plant
from stabcheck.search.reduction import _quadratic_max, point_at

#: Branch and bound stops when every interval's bound is within this of the best value.
BB_RELATIVE_TOLERANCE = 1e-12
#: Initial number of intervals over (k1/2, 1/omega).
BB_INITIAL_INTERVALS = 256
BB_MAX_ROUNDS = 120
#: More open intervals than this stop the branch and bound (a smooth optimum needs about
#: 4 sqrt(L^2/(J'' J gap)) intervals for a relative gap; 80 000 open ones reach about 4e-10).
BB_MAX_OPEN = 80_000
#: Partitions up to this size have their bound re-checked in exact arithmetic.
EXACT_CHECK_INTERVALS = 3000


@dataclass(frozen=True)
class _Numbers:
    """The plant and gain numbers of the reduced problem, in one arithmetic."""

    k1: Any
    W: Any
    cap: Any
    k: Any        # c y C / T
    c: Any
    m: Any
    cy: Any
    omega: Any
    s: Any
    T: Any

    @classmethod
    def of(cls, cset: ConditionSet, plant: Plant, gains: Gains, exact: bool) -> _Numbers:
        C, y, omega = cset.coefficients(plant)
        half = Fraction(1, 2)
        q = cls(k1=gains.k1, W=2 * gains.k3, cap=min(2 * (gains.k2 - half) / plant.M, 2 * gains.k4 / plant.M),
                k=plant.c * y * C / plant.T, c=plant.c, m=plant.m, cy=plant.c * y, omega=omega,
                s=plant.s, T=plant.T)
        return q if exact else q.as_floats()

    def as_floats(self) -> _Numbers:
        return _Numbers(**{k: float(v) for k, v in self.__dict__.items()})


# --------------------------------------------------------------------------------------
# floats, vectorised over intervals [r1, r2] (r1 = r2: the value at r)
# --------------------------------------------------------------------------------------

def _chi3_cross(n: _Numbers, r1: NDArray[np.float64], r2: NDArray[np.float64]) -> NDArray[np.float64]:
    """Positive root of r2 m k x^2 + (c - (r1 + r2) m) x - r1 c y = 0 (tau2 term at r2 = tau3 term at r1)."""
    qb = n.c - (r1 + r2) * n.m
    disc = np.sqrt(qb * qb + 4 * r2 * n.m * n.k * r1 * n.cy)
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(qb > 0, 2 * r1 * n.cy / (qb + disc), (disc - qb) / (2 * r2 * n.m * n.k))


def _hbar(n: _Numbers, r1: NDArray[np.float64], r2: NDArray[np.float64]) -> NDArray[np.float64]:
    return 2 * r2 * (1 - n.k * _chi3_cross(n, r1, r2))


def _Gbar(n: _Numbers, w: NDArray[np.float64], r1: NDArray[np.float64], r2: NDArray[np.float64]
          ) -> NDArray[np.float64]:
    """2 k1 w - (k1 w + dist(1, [r1 w, r2 w]))^2 >= G_r(w) for r in [r1, r2]."""
    a = np.maximum(0.0, np.maximum(1 - r2 * w, r1 * w - 1))
    return 2 * n.k1 * w - (n.k1 * w + a) ** 2


def _T1_max(n: _Numbers, r: NDArray[np.float64]) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """max over w in (0, W] of T1(w, r) and its maximiser (candidates: kink, W, vertex of b <= 1)."""
    kink = np.minimum(1 / r, n.W)
    d = n.k1 - r
    with np.errstate(divide="ignore", invalid="ignore"):
        vertex = np.where(d > 0, np.minimum(1 / d, kink), kink)
    best_w, best = kink, _T1(n, kink, r)
    for w in (np.full_like(r, n.W), vertex):
        value = _T1(n, w, r)
        better = value > best
        best_w, best = np.where(better, w, best_w), np.where(better, value, best)
    return best, best_w


def _T1(n: _Numbers, w: Any, r: Any) -> Any:
    return 2 * n.k1 - (n.k1 * w + abs(r * w - 1)) ** 2 / w


def _quadratic_roots(qa: NDArray[np.float64], qb: NDArray[np.float64], qc: float
                     ) -> list[NDArray[np.float64]]:
    disc = qb * qb - 4 * qa * qc
    root = np.sqrt(np.maximum(disc, 0.0))
    with np.errstate(divide="ignore", invalid="ignore"):
        out = [(-qb - root) / (2 * qa), (-qb + root) / (2 * qa)]
    return [np.where(disc >= 0, x, np.nan) for x in out]


def _P_bar(n: _Numbers, r1: NDArray[np.float64], r2: NDArray[np.float64], c0: NDArray[np.float64]
           ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """max over w in (0, W] of min(w c0, Gbar(w)) and the maximiser (all kinks, vertices, crossings)."""
    d2, d1 = n.k1 - r2, n.k1 + r1
    with np.errstate(divide="ignore", invalid="ignore"):
        candidates = [1 / r2, 1 / r1, np.full_like(r1, n.W), r2 / d2 ** 2, np.full_like(r1, 1 / n.k1),
                      (2 * n.k1 + r1) / d1 ** 2, (2 * n.k1 - c0) / n.k1 ** 2]
    candidates += _quadratic_roots(d2 ** 2, -(2 * r2 - c0), 1.0)          # piece b <= 1 at r2
    candidates += _quadratic_roots(d1 ** 2, -(4 * n.k1 + 2 * r1 - c0), 1.0)  # piece b >= 1 at r1
    best_w = np.full_like(r1, n.W)
    best = np.minimum(best_w * c0, _Gbar(n, best_w, r1, r2))
    for w in candidates:
        w = np.where(np.isfinite(w) & (w > 0), np.minimum(w, n.W), n.W)
        value = np.minimum(w * c0, _Gbar(n, w, r1, r2))
        better = value > best
        best_w, best = np.where(better, w, best_w), np.where(better, value, best)
    return best, best_w


def _bound(objective: str, n: _Numbers, r1: NDArray[np.float64], r2: NDArray[np.float64]
           ) -> NDArray[np.float64]:
    """Upper bound of the objective (sigma, or J = 2 s/K) over each [r1, r2]; the value at r1 = r2."""
    h = _hbar(n, r1, r2)
    if objective == "decay-rate":
        T1, _ = _T1_max(n, r2)
        return np.minimum(n.cap, np.minimum(h, T1)) / (1 + n.omega * r1)
    P, _ = _P_bar(n, r1, r2, np.minimum(n.cap, h))
    return (1 - n.omega * r1) / (1 + n.omega * r1) * P


# --------------------------------------------------------------------------------------
# exact: the point at a rational r, and the bound of an interval
# --------------------------------------------------------------------------------------

def _point(cset: ConditionSet, plant: Plant, gains: Gains, objective: str, r: Fraction
           ) -> tuple[PointCheck, Fraction] | None:
    """The best exactly valid point of the elimination at a rational r, with its exact value.

    w: the exact maximiser of T1 (decay rate: rational candidates), or rationals near the float
    maximiser of min(w c0, G_r) -- its exact kinks W and 1/r among them (bound); chi3: the
    rationalised crossing of the tau2 and tau3 terms.
    """
    nf = _Numbers.of(cset, plant, gains, exact=False)
    nq = _Numbers.of(cset, plant, gains, exact=True)
    ra = np.array([float(r)])
    chi3 = Fraction(float(_chi3_cross(nf, ra, ra)[0]))
    if objective == "decay-rate":
        kink = min(1 / r, nq.W)
        cands = [kink, nq.W] + ([min(1 / (nq.k1 - r), kink)] if nq.k1 > r else [])
        ws = [max(cands, key=lambda x: _T1(nq, x, r))]
    else:
        h = _hbar(nf, ra, ra)
        _, wf = _P_bar(nf, ra, ra, np.minimum(nf.cap, h))
        w_float = float(wf[0])
        near = [Fraction(w_float)] + [Fraction(w_float).limit_denominator(10 ** k) for k in (3, 6, 9, 12)]
        ws = [x for x in [nq.W, 1 / r, *near] if 0 < x <= nq.W and abs(float(x) - w_float) <= 1e-9 * w_float]
        ws = ws or [min(Fraction(w_float), nq.W)]
    best: tuple[PointCheck, Fraction] | None = None
    for w in ws:
        if not (w > 0 and chi3 > 0):
            continue
        check = check_point(cset, plant, gains, point_at(cset, plant, gains, w, r * w, chi3))
        if not check.ok:
            continue
        value = _exact_value(cset, plant, gains, objective, check)
        if best is None or (value > best[1] if objective == "decay-rate" else value < best[1]):
            best = (check, value)
    return best


def _exact_value(cset: ConditionSet, plant: Plant, gains: Gains, objective: str, check: PointCheck
                 ) -> Fraction:
    consts = LemmaConstants.at(cset.values(plant, gains, check.aux, exact=True))
    return consts.sigma if objective == "decay-rate" else consts.ultimate_coefficient


def _h_at_least(n: _Numbers, r1: Fraction, r2: Fraction, level: Fraction) -> bool:
    """Exactly: some chi3 > 0 has 2 r2 (1 - k chi3) >= level and (2/m)(c - r1 m - r1 c y/chi3) >= level."""
    upper = (1 - level / (2 * r2)) / n.k
    room = n.c - r1 * n.m - level * n.m / 2
    return bool(upper > 0 and room > 0 and r1 * n.cy / room <= upper)


def _Gbar_max_exact(n: _Numbers, r1: Fraction, r2: Fraction, lo: Fraction, hi: Fraction) -> Fraction | None:
    """Exact max of Gbar over [lo, hi] (None if empty): three quadratic pieces split at 1/r2, 1/r1."""
    pieces = ((Fraction(0), 1 / r2, -(n.k1 - r2) ** 2, 2 * r2, Fraction(-1)),
              (1 / r2, 1 / r1, -n.k1 ** 2, 2 * n.k1, Fraction(0)),
              (1 / r1, None, -(n.k1 + r1) ** 2, 4 * n.k1 + 2 * r1, Fraction(-1)))
    best: Fraction | None = None
    for a, b, alpha, beta, gamma in pieces:
        left, right = max(a, lo), hi if b is None else min(b, hi)
        if left <= right:
            _, value = _quadratic_max(alpha, beta, gamma, left, right)
            best = value if best is None else max(best, value)
    return best


def _bound_below_exact(objective: str, n: _Numbers, r1: Fraction, r2: Fraction, level: Fraction) -> bool:
    """Exactly: the objective's upper bound over [r1, r2] is < level (sigma) or <= level (J)."""
    if objective == "decay-rate":
        s = level * (1 + n.omega * r1)
        if n.cap < s:
            return True
        kink = min(1 / r2, n.W)
        cands = [kink, n.W] + ([min(1 / (n.k1 - r2), kink)] if n.k1 > r2 else [])
        if max(_T1(n, w, r2) for w in cands) < s:
            return True
        return not _h_at_least(n, r1, r2, s)
    if n.omega * r1 >= 1:
        return True
    p = level * (1 + n.omega * r1) / (1 - n.omega * r1)
    # a rational c_up >= min(cap, hbar): cap itself, or a level hbar does not reach
    nf = n.as_floats()
    h_float = float(_hbar(nf, np.array([float(r1)]), np.array([float(r2)]))[0])
    c_up = n.cap
    for factor in (1e-12, 1e-9, 1e-6):
        trial = Fraction(h_float) + abs(Fraction(h_float)) * Fraction(factor) + Fraction(1, 10 ** 300)
        if trial < c_up and not _h_at_least(n, r1, r2, trial):
            c_up = trial
            break
    if c_up <= 0:
        return True
    best = _Gbar_max_exact(n, r1, r2, p / c_up, n.W)
    return best is None or best < p


@dataclass(frozen=True)
class Optimum:
    """A certified optimum: an exact point, its exact value, and an exactly verified bound."""

    objective: str
    point: PointCheck
    value: Fraction                 # sigma (decay-rate) or K (bound), exact at the point
    bound: Fraction                 # sup sigma <= bound, or inf K >= bound (exactly verified)
    varpi: Fraction
    intervals: int                  # branch-and-bound intervals of the final partition
    bracket_width: float            # width in varpi of the interval holding the optimum
    bound_exact: bool               # the bound re-checked in Fractions on every interval

    @property
    def relative_gap(self) -> float:
        return float(abs(self.bound - self.value) / abs(self.value))

    def to_dict(self) -> dict[str, Any]:
        side = "sup sigma <=" if self.objective == "decay-rate" else "inf K >="
        return {"method": "exact reduction to varpi, branch and bound, bound re-checked in Fractions",
                "value": float(self.value), "value_exact": f"{self.value.numerator}/{self.value.denominator}",
                "bound": float(self.bound), "bound_exact": f"{self.bound.numerator}/{self.bound.denominator}",
                "bound_meaning": f"{side} bound", "relative_gap": self.relative_gap,
                "varpi": float(self.varpi), "intervals": self.intervals, "bracket_width": self.bracket_width,
                "bound_check": ("exact (Fractions) on every interval" if self.bound_exact else
                                "floating point on every interval, widened by 1e-12 relative")}


def _snap(r: float, lo: float, hi: float) -> list[Fraction]:
    """Rationals near r: small denominators first (an exact optimum is often one), then r itself."""
    out = [Fraction(r).limit_denominator(10 ** k) for k in (2, 3, 4, 6, 8, 10, 12)] + [Fraction(r)]
    seen: list[Fraction] = []
    for x in out:
        if lo < x < hi and x not in seen and abs(float(x) - r) <= 1e-9 * abs(r):
            seen.append(x)
    return seen


def _golden(f: Any, a: float, b: float, start: float, iterations: int = 90) -> float:
    """Maximise a unimodal f on [a, b] by golden section (no derivatives: kinks are fine);
    returns the best point seen, ``start`` included."""
    best_x, best_f = start, f(start)
    g = (5 ** 0.5 - 1) / 2
    c, d = b - g * (b - a), a + g * (b - a)
    fc, fd = f(c), f(d)
    for _ in range(iterations):
        if not b - a > 4e-16 * max(abs(a), abs(b)):
            break
        if fc >= fd:
            b, d, fd = d, c, fc
            c = b - g * (b - a)
            fc = f(c)
        else:
            a, c, fc = c, d, fd
            d = a + g * (b - a)
            fd = f(d)
        for x, fx in ((c, fc), (d, fd)):
            if fx > best_f:
                best_x, best_f = x, fx
    return best_x


def certified_optimum(cset: ConditionSet, plant: Plant, gains: Gains, objective: str) -> Optimum | None:
    """The certified optimum of ``objective`` ("decay-rate" or "bound") over the full condition set.

    None when no point has sigma3 > 0 (the design is infeasible).
    """
    if objective not in ("decay-rate", "bound"):
        raise ValueError(f"objective must be 'decay-rate' or 'bound', got {objective!r}")
    nq = _Numbers.of(cset, plant, gains, exact=True)
    if nq.cap <= 0 or nq.c <= 0:
        return None
    nf = nq.as_floats()
    r_lo, r_hi = nq.k1 / 2, 1 / nq.omega
    if r_lo >= r_hi:
        return None
    # log-spaced: the range (k1/2, 1/omega) can span many decades
    edges = np.geomspace(float(r_lo), float(r_hi), BB_INITIAL_INTERVALS + 1)
    edges[0], edges[-1] = float(r_lo), float(r_hi)
    open_lo, open_hi = edges[:-1], edges[1:]
    done: list[tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]] = []
    best, best_r = -np.inf, float("nan")
    for _ in range(BB_MAX_ROUNDS):
        mids = 0.5 * (open_lo + open_hi)
        values = _bound(objective, nf, mids, mids)
        if np.any(np.isfinite(values)):
            i = int(np.nanargmax(values))
            if values[i] > best:
                best, best_r = float(values[i]), float(mids[i])
        upper = np.nan_to_num(_bound(objective, nf, open_lo, open_hi), nan=np.inf)
        keep = upper > best + BB_RELATIVE_TOLERANCE * abs(best)
        done.append((open_lo[~keep], open_hi[~keep], upper[~keep]))
        open_lo, open_hi, upper = open_lo[keep], open_hi[keep], upper[keep]
        tiny = open_hi - open_lo <= 4e-16 * np.abs(open_hi)
        if open_lo.size == 0 or open_lo.size > BB_MAX_OPEN or np.all(tiny):
            break
        open_lo, open_hi = (np.concatenate([open_lo, 0.5 * (open_lo + open_hi)]),
                            np.concatenate([0.5 * (open_lo + open_hi), open_hi]))
    done.append((open_lo, open_hi, np.nan_to_num(_bound(objective, nf, open_lo, open_hi), nan=np.inf)))
    if not best > 0:
        return None
    lo_all, hi_all, up_all = (np.concatenate([d[i] for d in done]) for i in range(3))
    # polish the float optimum inside its final bracket (golden section: kinks included), then
    # the exact point: the best of a few rationals near it, and of the decay rate's usual kink
    # r = k1^2/(2 k1 - cap) (2 tau1 = cap at b = 1: its tight constraints solved exactly)
    holding = np.flatnonzero((lo_all <= best_r) & (best_r <= hi_all))
    if holding.size:
        a, b = float(np.min(lo_all[holding])), float(np.max(hi_all[holding]))
        best_r = _golden(lambda x: float(_bound(objective, nf, np.array([x]), np.array([x]))[0]), a, b, best_r)
    candidates = _snap(best_r, float(r_lo), float(r_hi))
    if objective == "decay-rate" and nq.cap < 2 * nq.k1:
        kink = nq.k1 ** 2 / (2 * nq.k1 - nq.cap)
        if r_lo < kink < r_hi and abs(float(kink) - best_r) <= 1e-6 * best_r:
            candidates.insert(0, kink)
    found: tuple[Fraction, PointCheck, Fraction] | None = None
    for r in candidates:
        point = _point(cset, plant, gains, objective, r)
        if point is None:
            continue
        check, value = point
        if found is None or (value > found[2] if objective == "decay-rate" else value < found[2]):
            found = (r, check, value)
    if found is None:
        return None
    r, check, value = found
    # the bound: every interval of the partition, re-checked in Fractions when there are few
    level_float = max(float(np.max(up_all)), best)
    if not np.isfinite(level_float):
        raise ArithmeticError("the branch-and-bound upper bound is not finite")
    exact_check = lo_all.size <= EXACT_CHECK_INTERVALS
    if exact_check:
        edges_q = sorted(set(Fraction(x) for x in np.concatenate([lo_all, hi_all])))
        edges_q[0], edges_q[-1] = r_lo, r_hi   # cover the whole closed domain exactly
        # the float bounds lose digits to cancellation near a feasibility boundary (G is a small
        # difference of O(1) terms there), so the level is raised until the exact check passes
        for slack in (Fraction(1, 10 ** k) for k in (12, 11, 10, 9, 8, 6, 3)):
            level = Fraction(level_float) * (1 + slack)
            if all(_bound_below_exact(objective, nq, a, b, level)
                   for a, b in zip(edges_q[:-1], edges_q[1:], strict=True)):
                break
        else:  # a float bound far too optimistic: say nothing rather than something false
            raise ArithmeticError("the branch-and-bound upper bound failed its exact re-check")
    else:
        level = Fraction(level_float) * (1 + Fraction(1, 10 ** 12))
    bound = level if objective == "decay-rate" else 2 * nq.s / level
    holding = np.flatnonzero((lo_all <= best_r) & (best_r <= hi_all))
    width = float(np.max(hi_all[holding] - lo_all[holding])) * float(nq.omega) if holding.size else float("nan")
    return Optimum(objective, check, value, bound, nq.omega * r, int(lo_all.size), width, exact_check)
