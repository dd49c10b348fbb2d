"""Classify a changed claim against the certified one.

Valid, valid-but-weaker, wrong (with a counterexample), undecided.

The mutation tests change a certified claim (flip a sign, drop a factor 1/2, replace s
by s^2, add a term) and ask this module what the change did:

* ``valid`` -- the changed claim is certified by its own terms;
* ``valid-but-weaker`` -- (changed slack) - (original slack) >= 0 for every admissible
  value (:func:`proofs.decide.nonnegative`), so the original certificate plus that
  difference certifies the changed claim: it is true, only weaker;
* ``wrong`` -- an explicit admissible point at which the changed claim fails, found
  by a deterministic search and confirmed exactly: rational values of the
  parameters, fields p, pdot realised as polynomials with p(0) = 0 and rational
  coefficients (their integrals and boundary values computed exactly),
  L = ln(1 + v1^2/Q), rho0 >= d^2; "admissible" means that every fact the
  original certificate uses holds there (so the original claim holds at the point);
* ``undecided`` -- none of these.

Identities are ``wrong`` when the residual is nonzero at an exact point (functions
of t replaced by independent values of their derivatives, which is what an
identity in arbitrary functions allows).
"""

from __future__ import annotations

import random
from dataclasses import dataclass
from fractions import Fraction
from typing import Any

import sympy as sp

from .core import Claim, is_zero
from .decide import Point, holds, nonnegative

FIELD = {"I_pp", "I_dp2", "I_pd2", "I_ppd", "v1", "Pprime_s", "pdot_s", "p2"}


@dataclass(frozen=True)
class Classification:
    """What a change did to a claim, with the evidence."""

    kind: str                       # valid | valid-but-weaker | wrong | undecided
    detail: str
    point: Point | None = None


def _rational(rng: random.Random, lo: int = 1, hi: int = 60, denominator: int = 12) -> Fraction:
    return Fraction(rng.randint(lo, hi), rng.randint(1, denominator))


def _field(rng: random.Random, length: sp.Expr) -> dict[str, sp.Expr]:
    """Exact integrals and boundary values of p = sum a_k (z/L)^k, pdot = sum b_k (z/L)^k (k >= 1) on [0, L]."""
    def coefficients() -> list[sp.Rational]:
        return [sp.Rational(rng.randint(-9, 9), rng.randint(1, 4)) for _ in range(rng.randint(1, 3))]
    a, b = coefficients(), coefficients()
    L = sp.nsimplify(length)
    ks = range(1, 4)
    A = {k: (a[k - 1] if k <= len(a) else sp.Integer(0)) for k in ks}       # sympy zeros: exact arithmetic
    Bc = {k: (b[k - 1] if k <= len(b) else sp.Integer(0)) for k in ks}
    theta = sp.Rational(rng.randint(1, 9), 10)
    return {
        "I_pp": L * sum(A[i] * A[j] / (i + j + 1) for i in ks for j in ks),
        "I_dp2": sum(A[i] * A[j] * i * j / (i + j - 1) for i in ks for j in ks) / L,
        "I_pd2": L * sum(Bc[i] * Bc[j] / (i + j + 1) for i in ks for j in ks),
        "I_ppd": L * sum(A[i] * Bc[j] / (i + j + 1) for i in ks for j in ks),
        "v1": sum(A.values()), "Pprime_s": sum(k * A[k] for k in ks) / L, "pdot_s": sum(Bc.values()),
        "p2": sum(A[k] * theta ** k for k in ks) ** 2,
    }


def sample(names: dict[str, sp.Symbol], substitutions: dict[Any, Any], rng: random.Random) -> dict[sp.Symbol, Any]:
    """One admissible-looking point for the symbols ``names`` (facts are checked by the caller)."""
    values: dict[sp.Symbol, Any] = {}
    for name, x in sorted(names.items()):
        if name in FIELD or name in ("L", "rho0"):
            continue
        value = sp.Rational(_rational(rng)) * sp.Rational(1, 10) ** rng.randint(0, 2)
        if x.is_nonnegative and not x.is_positive and rng.random() < 0.2:
            value = sp.Integer(0)
        values[x] = value if (x.is_nonnegative or x.is_positive) else value * rng.choice((1, -1))
    if names.keys() & FIELD:
        s_sym = sp.Symbol("s", positive=True)
        length = sp.sympify(substitutions.get(s_sym, names.get("s", s_sym))).subs(values)
        if not length.is_number:
            length = sp.Rational(_rational(rng), 10)
        for key, value in _field(rng, length).items():
            if key in names:
                values[names[key]] = value
    if "L" in names:
        if "v1" in names and "Q" in names:
            values[names["L"]] = sp.log(1 + values[names["v1"]] ** 2 / values[names["Q"]])
        else:                                   # L = ln(B^2/(B^2 - v1^2)) takes every value >= 0
            values[names["L"]] = sp.log(1 + sp.Rational(rng.randint(0, 40), 4))
    if "rho0" in names:
        d = values.get(names["d"], 0) if "d" in names else 0
        values[names["rho0"]] = d ** 2 + sp.Rational(rng.randint(0, 20), 4)
    return values


def counterexample(original: Claim, changed: Claim, tries: int = 1500, seed: int = 13) -> Point | None:
    """An admissible point (the original certificate's facts hold) at which ``changed`` fails, confirmed exactly."""
    subs = dict(original.substitutions)
    slack = sp.sympify(changed.rhs - changed.lhs).subs(dict(changed.substitutions))
    quantities = [sp.sympify(t.quantity).subs(subs) for t in original.terms]
    syms = set(slack.free_symbols).union(*(q.free_symbols for q in quantities))
    names = {x.name: x for x in syms}
    ordered = sorted(syms, key=lambda x: x.name)
    fast = sp.lambdify(ordered, [slack] + quantities, modules="math")
    rng = random.Random(seed)
    for _ in range(tries):
        values = sample(names, subs, rng)
        if any(x not in values for x in ordered):
            continue
        try:
            numbers = fast(*[float(values[x]) for x in ordered])
        except (ValueError, ZeroDivisionError, OverflowError, TypeError):
            continue
        if not numbers[0] < 0 or any(q < 0 for q in numbers[1:]):
            continue
        exact_slack = slack.subs(values)
        if holds(exact_slack, "<") and all(holds(q.subs(values), ">=") for q in quantities):
            return Point({x: values[x] for x in ordered})
    return None


def _jets(expr: sp.Expr) -> sp.Expr:
    """Functions of t and their derivatives replaced by independent symbols (highest derivatives first)."""
    atoms = sorted(expr.atoms(sp.Derivative), key=lambda d: -sum(c for _, c in d.variable_count))
    mapping: dict[Any, Any] = {}
    for i, d in enumerate(atoms):
        mapping[d] = sp.Symbol(f"jet{i}", real=True)
    expr = expr.subs(mapping)
    functions = {f: sp.Symbol(f"fn{i}", real=True) for i, f in enumerate(expr.atoms(sp.core.function.AppliedUndef))}
    return expr.subs(functions)


def _negative_somewhere(expr: sp.Expr, tries: int = 30) -> bool:
    """A quick float screen: is ``expr`` clearly negative at some random value of its symbols (by their signs)?"""
    syms = sorted(expr.free_symbols, key=lambda x: x.name)
    if not syms:
        return bool(expr.is_negative)
    fast = sp.lambdify(syms, expr, modules="math")
    rng = random.Random(3)
    for _ in range(tries):
        args = [rng.uniform(0.05, 5) * (1 if (x.is_nonnegative or x.is_positive) or rng.random() < 0.5 else -1)
                for x in syms]
        try:
            if fast(*args) < -1e-9:
                return True
        except (ValueError, ZeroDivisionError, OverflowError, TypeError):
            continue
    return False


def classify(original: Claim, changed: Claim) -> Classification:
    """Compare a changed claim with the certified original (see the module docstring)."""
    own = changed.check()
    if own.ok:
        return Classification("valid", f"certified by its own terms: {own.describe()}")
    if changed.kind == "identity":
        residual = _jets(sp.sympify(changed.lhs - changed.rhs).subs(dict(changed.substitutions)))
        if is_zero(residual):
            return Classification("valid", "the residual simplifies to zero")
        rng = random.Random(7)
        syms = sorted(residual.free_symbols, key=lambda x: x.name)
        for _ in range(50):
            values = {x: sp.Rational(rng.randint(1, 9), rng.randint(1, 5)) for x in syms}
            number = residual.subs(values)
            if number.is_number and holds(sp.Abs(number), ">") :
                return Classification("wrong", f"lhs - rhs = {sp.sstr(sp.N(number, 6))} != 0", Point(values))
        return Classification("undecided", "nonzero residual, no point found where it is nonzero")
    if not original.check().ok:
        return Classification("undecided", "the original claim is not certified")
    difference = sp.sympify((changed.rhs - changed.lhs) - (original.rhs - original.lhs)).subs(
        dict(original.substitutions))
    if not _negative_somewhere(difference) and nonnegative(difference):
        return Classification("valid-but-weaker", f"changed slack - certified slack = {sp.sstr(sp.factor(difference))} "
                              ">= 0: the original certificate plus this term certifies it")
    point = counterexample(original, changed)
    if point is not None:
        slack = sp.sympify(changed.rhs - changed.lhs).subs(dict(changed.substitutions)).subs(dict(point.values))
        return Classification("wrong", f"at an admissible point the changed claim fails: rhs - lhs = "
                              f"{sp.sstr(sp.N(slack, 6))} < 0", point)
    return Classification("undecided", "neither weaker nor refuted by the search")
