"""Deciding signs, implications and thresholds: the tools behind the checker link and the mutation tests.

Three kinds of decision, each either a proof or an explicit witness:

* :func:`nonnegative` -- sympy decides ``expr >= 0`` for every positive value of
  the symbols (from their signs, after factoring, expanding and, for each
  ``Abs``, the two sign cases of its argument); ``False`` means "not shown",
  never "false";
* :func:`search` -- a deterministic search (seeded random rationals, float
  screening, then exact confirmation with sympy) for a point at which given
  relations hold; a point it returns has been checked exactly;
* :func:`sign_changes` -- the positive roots in one variable of an expression
  whose other factors have a known sign: where a family's slack changes sign.

:func:`symbolic_builtins` lets functions written for numbers (``min``, ``max``
on Fractions) run on sympy symbols, so the audit can evaluate the checker's own
functions on a general plant.
"""

from __future__ import annotations

import builtins
import random
from collections.abc import Callable, Iterable, Iterator, Mapping, Sequence
from contextlib import contextmanager
from dataclasses import dataclass
from functools import lru_cache
from fractions import Fraction
from typing import Any

import sympy as sp

from .core import _nonnegative

_BUILTIN_MIN, _BUILTIN_MAX = builtins.min, builtins.max


def _symbolic_extremum(pick: Callable[..., Any], sympy_op: Any) -> Callable[..., Any]:
    def extremum(*args: Any, **kwargs: Any) -> Any:
        items = list(args[0]) if len(args) == 1 else list(args)
        if kwargs or not any(isinstance(a, sp.Basic) and a.free_symbols for a in items):
            return pick(*args, **kwargs)
        return sympy_op(*[sp.sympify(a) for a in items])
    return extremum


@contextmanager
def symbolic_builtins() -> Iterator[None]:
    """Within the block, ``min``/``max`` of symbolic sympy values give ``sp.Min``/``sp.Max``.

    Numbers behave as before; ``abs`` needs no change (sympy's ``Abs``).  The
    audit evaluates the checker's condition and coefficient functions inside
    this block, so a ``min`` in Lemma 3's expression stays a ``Min`` to reason about.
    """
    builtins.min = _symbolic_extremum(_BUILTIN_MIN, sp.Min)  # type: ignore[assignment]
    builtins.max = _symbolic_extremum(_BUILTIN_MAX, sp.Max)  # type: ignore[assignment]
    try:
        yield
    finally:
        builtins.min, builtins.max = _BUILTIN_MIN, _BUILTIN_MAX  # type: ignore[assignment]


def rationalize(expr: Any) -> sp.Expr:
    """sympify, with every Float replaced by the rational of its decimal form (0.5 -> 1/2)."""
    expr = sp.sympify(expr)
    floats = expr.atoms(sp.Float)
    return expr.xreplace({f: sp.Rational(str(f)) for f in floats}) if floats else expr


def _abs_cases(expr: sp.Expr) -> list[sp.Expr]:
    """``expr`` with each Abs(arg) replaced by +-u (u >= 0), arg = +-u solved for a linear symbol."""
    cases = [expr]
    for atom in sorted(expr.atoms(sp.Abs), key=sp.default_sort_key):
        arg = atom.args[0]
        linear = [x for x in sorted(arg.free_symbols, key=sp.default_sort_key)
                  if sp.degree(arg, x) == 1 and not sp.diff(arg, x).free_symbols & {x}]
        if not linear:
            return [expr]
        x = linear[0]
        u = sp.Dummy("u", nonnegative=True)
        out = []
        for case in cases:
            for sign in (1, -1):
                solution = sp.solve(sp.Eq(arg, sign * u), x)
                if len(solution) != 1:
                    return [expr]
                out.append(case.subs(atom, u).subs(x, solution[0]))
        cases = out
    return cases


def _positive_coefficients(expr: sp.Expr) -> bool:
    """A polynomial in nonnegative symbols whose coefficients are all nonnegative numbers."""
    syms = sorted(expr.free_symbols, key=lambda x: x.name)
    if not syms or not all(x.is_nonnegative for x in syms):
        return bool(expr.is_nonnegative)
    try:
        poly = sp.Poly(sp.expand(expr), *syms)
    except sp.PolynomialError:
        return False
    coeffs = poly.coeffs()
    return bool(coeffs) and all(sp.sympify(k).is_nonnegative for k in coeffs)


def _factorwise(expr: sp.Expr) -> bool:
    """Every factor of the factored rational function is of known sign, with an even number negative."""
    numerator, denominator = sp.fraction(sp.factor(sp.together(expr)))
    negatives = 0
    for f in sp.Mul.make_args(numerator) + sp.Mul.make_args(denominator):
        base, exponent = f.as_base_exp()
        if exponent.is_even and base.is_real:
            continue
        if _positive_coefficients(f):
            continue
        if _positive_coefficients(-f):
            negatives += 1
            continue
        return False
    return negatives % 2 == 0


def nonnegative(expr: Any) -> bool:
    """``expr >= 0`` for every admissible value of its symbols, shown by sympy (False = not shown)."""
    return _nonnegative_cached(sp.sympify(expr))


@lru_cache(maxsize=4096)
def _nonnegative_cached(expr: sp.Expr) -> bool:
    if expr.has(sp.Min, sp.Max):
        return False
    for case in _abs_cases(expr):
        forms = (case, sp.factor(sp.together(case)), sp.expand(case))
        if not (any(_nonnegative(f) for f in forms) or _factorwise(case)):
            return False
    return True


def positive(expr: Any) -> bool:
    """``expr > 0`` for every admissible value (False = not shown)."""
    expr = sp.sympify(expr)
    return bool(expr.is_positive) or (nonnegative(expr) and bool(sp.factor(expr).is_positive))


def sign_changes(expr: Any, var: sp.Symbol) -> tuple[sp.Expr, ...]:
    """Positive roots in ``var`` of the one factor of ``expr`` whose sign sympy cannot fix.

    The other factors must have a known sign (then ``expr`` changes sign exactly at
    these roots); returns () when every factor has a known sign or when more than one
    factor is undetermined.
    """
    factors = sp.Mul.make_args(sp.factor(sp.together(sp.sympify(expr))))
    undetermined = []
    for f in factors:
        base, exponent = f.as_base_exp()
        if f.is_positive or f.is_negative or (exponent.is_even and base.is_real):
            continue
        undetermined.append(f)
    if len(undetermined) != 1 or var not in undetermined[0].free_symbols:
        return ()
    roots = sp.solve(sp.Eq(undetermined[0], 0), var)
    return tuple(sorted((r for r in roots if r.is_positive), key=lambda r: float(r)))


# --- points -------------------------------------------------------------------------

@dataclass(frozen=True)
class Point:
    """Exact rational values of symbols, found by :func:`search` (or built by hand)."""

    values: Mapping[sp.Symbol, sp.Rational]

    def subs(self, expr: Any) -> sp.Expr:
        return sp.sympify(expr).subs(dict(self.values))

    def describe(self) -> str:
        return ", ".join(f"{k} = {v}" for k, v in sorted(self.values.items(), key=lambda kv: kv[0].name))

    def to_fractions(self) -> dict[str, Fraction]:
        return {k.name: Fraction(int(v.p), int(v.q)) for k, v in self.values.items()}


#: the magnitudes a search draws from (log-uniform over four decades) and the denominators
_EXPONENTS = (-2, -1, 0, 1, 2)


def _draw(rng: random.Random, symbol: sp.Symbol) -> sp.Rational:
    """A random rational of the symbol's sign: m * 10^e / q, m in 1..99, q in 1..12 (real: either sign)."""
    value = sp.Rational(rng.randint(1, 99), rng.randint(1, 12)) * sp.Integer(10) ** rng.choice(_EXPONENTS) / 10
    if symbol.is_nonnegative or symbol.is_positive:
        return value
    return value if rng.random() < 0.5 else -value


def holds(value: sp.Expr, relation: str) -> bool:
    """Decide ``value relation 0`` for a number (exact for rationals; pi and logs by evalf)."""
    value = sp.nsimplify(value) if isinstance(value, float) else sp.sympify(value)
    return {">": value > 0, ">=": value >= 0, "<": value < 0, "<=": value <= 0}[relation] is sp.true


def search(relations: Sequence[tuple[Any, str]], symbols: Iterable[sp.Symbol] | None = None, *,
           fixed: Mapping[sp.Symbol, Any] | None = None, tries: int = 3000, seed: int = 20200327
           ) -> Point | None:
    """A rational point at which every ``(expr, relation)`` holds (relation in >, >=, <, <=), or None.

    Points are screened in floating point and confirmed exactly; every symbol gets a
    value of its declared sign (``fixed`` pins some symbols).
    """
    exprs = [sp.sympify(e) for e, _ in relations]
    fixed = {k: sp.nsimplify(v) for k, v in (fixed or {}).items()}
    free = set().union(*(e.free_symbols for e in exprs)) - set(fixed)
    syms = sorted(set(symbols) | free if symbols is not None else free, key=lambda x: x.name)
    pinned = [e.subs(fixed) for e in exprs]
    fast = sp.lambdify(syms, pinned, modules="math") if syms else None
    rng = random.Random(seed)
    for _ in range(tries if syms else 1):
        values = {x: _draw(rng, x) for x in syms}
        if fast is not None:
            try:
                screened = fast(*[float(values[x]) for x in syms])
            except (ValueError, ZeroDivisionError, OverflowError):
                continue
            if not all(_float_holds(v, rel) for v, (_, rel) in zip(screened, relations, strict=True)):
                continue
        exact = [e.subs(values) for e in pinned]
        if all(holds(v, rel) for v, (_, rel) in zip(exact, relations, strict=True)):
            return Point({**fixed, **values})
    return None


def _float_holds(value: Any, relation: str) -> bool:
    try:
        v = float(value)
    except TypeError:
        return False
    return {">": v > 0, ">=": v >= 0, "<": v < 0, "<=": v <= 0}[relation]
