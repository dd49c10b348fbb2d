"""The Nussbaum step (55)-(56): an explicit family for which its conclusion fails.

(32) and (56) claim H(t) <= H(0) e^{-sigma t} + rho/sigma with a *constant* rho > 0,
from (54), dH/dt <= -sigma H + X + rho0 with X = (1/omega_x)(eta N(x) - 1) xdot,
H >= 0, N(x) = x^2 cos x a Nussbaum function and eta = sech^2(ub/uM) in (0, 1],
via "Lemma 3 in [50]".  The family below satisfies every one of these premises,
with x bounded and eta even bounded away from 0, and has H unbounded: no
constant rho exists.  What it uses is that eta varies in time, so the missing
hypothesis is one that rules this out (e.g. a constant control coefficient);
with eta constant the same construction gains nothing (checked below).

The family (all numbers exact):

* x runs back and forth over [x0, x1] = [2 pi - 1/2, 2 pi + 1/2], where N >= x0^2 cos(1/2) > 1;
* up-legs with eta = 1: X = (N - 1) xdot >= 0; down-legs with eta = eta_lo = 1/x1^2, so
  eta_lo N <= 1 and X = (eta_lo N - 1) xdot >= 0 (xdot < 0); at each turning point x
  dwells while eta moves continuously between 1 and eta_lo (X = 0), so the signals are
  continuous;
* loop k (up and down) lasts 1/k: the loops fill [0, oo) (sum 1/k diverges) and each
  adds A = (1 - eta_lo) int_{x0}^{x1} N dx > 0 to int X dt;
* H solves (54) with equality, H(0) >= 0, rho0 >= 0: H >= 0 since X >= 0.

Lower bound: loops j with sum_{i=j}^{n} 1/i <= 1 end within one time unit before
t_n = sum_{i<=n} 1/i, and every j >= n/e + 1 qualifies, so
H(t_n) >= e^{-sigma} (A/omega_x) (n - n/e - 2) -> oo.
"""

from __future__ import annotations

from fractions import Fraction
from functools import cache
from typing import Any

import sympy as sp

X_LOW = 2 * sp.pi - sp.Rational(1, 2)
X_HIGH = 2 * sp.pi + sp.Rational(1, 2)
ETA_LOW = 1 / X_HIGH ** 2


def nussbaum(x: sp.Expr) -> sp.Expr:
    """(24): N(x) = x^2 cos x."""
    return x ** 2 * sp.cos(x)


@cache
def loop_gain() -> dict[str, Any]:
    """The exact facts of one loop: N > 1 and eta_lo N <= 1 on [x0, x1], the gain A > 0, and A = 0 for constant eta."""
    xx = sp.Symbol("x", real=True)
    eta = sp.Symbol("eta", positive=True)
    # on [x0, x1]: cos x = cos(x - 2 pi) >= cos(1/2) > 0 and x >= x0 > 0, so N(x) >= x0^2 cos(1/2)
    n_min = X_LOW ** 2 * sp.cos(sp.Rational(1, 2))
    above_one = bool(n_min > 1)
    # N(x) <= x^2 <= x1^2, so eta_lo N <= 1
    eta_ok = bool(sp.simplify(ETA_LOW * X_HIGH ** 2) == 1)
    # an antiderivative of N, checked by differentiation, then the legs as differences of it
    F = xx ** 2 * sp.sin(xx) + 2 * xx * sp.cos(xx) - 2 * sp.sin(xx)
    antiderivative = sp.simplify(sp.diff(F, xx) - nussbaum(xx)) == 0

    def leg(weight: sp.Expr, start: sp.Expr, end: sp.Expr) -> sp.Expr:
        """int (weight N(x) - 1) dx from start to end."""
        return weight * (F.subs(xx, end) - F.subs(xx, start)) - (end - start)

    integral = F.subs(xx, X_HIGH) - F.subs(xx, X_LOW)
    gain = sp.expand(leg(1, X_LOW, X_HIGH) + leg(ETA_LOW, X_HIGH, X_LOW))   # up with eta = 1, down with eta_lo
    gain_formula = antiderivative and sp.expand(gain - (1 - ETA_LOW) * integral) == 0
    constant = sp.expand(leg(eta, X_LOW, X_HIGH) + leg(eta, X_HIGH, X_LOW))
    return {"N >= x0^2 cos(1/2) > 1": above_one, "eta_lo N <= 1": eta_ok, "A": gain,
            "A float": float(gain), "A > 0": bool(gain > 0), "A = (1 - eta_lo) int N": gain_formula,
            "gain with constant eta": constant}


def loops_in_last_unit(n: int) -> int:
    """How many of the loops 1..n end within one time unit before t_n (exact harmonic sums)."""
    total = Fraction(0)
    count = 0
    for j in range(n, 0, -1):
        total += Fraction(1, j)
        if total > 1:
            break
        count += 1
    return count


def lower_bound(n: int, sigma: sp.Expr = sp.S.One, omega_x: sp.Expr = sp.S.One) -> sp.Expr:
    """H(t_n) >= e^{-sigma} (A/omega_x) * (number of loops in [t_n - 1, t_n])."""
    return sp.exp(-sigma) * loop_gain()["A"] / omega_x * loops_in_last_unit(n)


@cache
def unbounded_family(ns: tuple[int, ...] = (10, 100, 1000)) -> dict[str, Any]:
    """The family's facts and H(t_n)'s lower bound at several n (sigma = omega_x = 1); ``refutes`` if all hold."""
    facts = loop_gain()
    bounds = {n: float(lower_bound(n)) for n in ns}
    counts = {n: loops_in_last_unit(n) for n in ns}
    # the count is at least n - n/e - 2 (the claim of the module docstring), checked at each n
    counting = all(counts[n] >= n - n / sp.E - 2 for n in ns)
    growing = all(bounds[a] < bounds[b] for a, b in zip(ns, ns[1:], strict=False)) and bounds[ns[-1]] > 100
    refutes = facts["N >= x0^2 cos(1/2) > 1"] and facts["eta_lo N <= 1"] and facts["A > 0"] \
        and facts["A = (1 - eta_lo) int N"] and facts["gain with constant eta"] == 0 and counting and growing
    return {"x range": "[2 pi - 1/2, 2 pi + 1/2]", "eta range": "[1/(2 pi + 1/2)^2, 1]",
            "A": sp.sstr(facts["A"]), "A float": facts["A float"], "loops in [t_n - 1, t_n]": counts,
            "H(t_n) >=": bounds, "gain with constant eta": sp.sstr(facts["gain with constant eta"]),
            "refutes": bool(refutes)}


def describe() -> str:
    """One paragraph for the evidence column."""
    f = unbounded_family()
    return (f"Family satisfying every premise of the step ((54) with equality, H >= 0, N(x) = x^2 cos x, "
            f"eta in {f['eta range']} bounded away from 0, x in {f['x range']} bounded, continuous signals): "
            f"x runs up with eta = 1 and down with eta = 1/(2 pi + 1/2)^2, loop k lasting 1/k; each loop adds "
            f"A = (1 - eta_lo) int N dx = {f['A float']:.6g} > 0 to int X dt (exact: {f['A']}); the number of loops "
            f"ending in [t_n - 1, t_n] is {f['loops in [t_n - 1, t_n]']} (exact harmonic sums), so with "
            f"sigma = omega_x = 1, H(t_n) >= {f['H(t_n) >=']}: H is unbounded and no constant rho exists "
            f"(refutes: {f['refutes']}). With eta constant the same loop gains {f['gain with constant eta']}: "
            "the family uses the time variation of eta, which the step's premises allow.")
