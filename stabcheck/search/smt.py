"""The exact decision of any condition spec by two SMT solvers for nonlinear real arithmetic.

A verdict is never a solver's word alone:

* ``feasible`` -- a rational point at which every condition holds in exact
  :class:`fractions.Fraction` arithmetic (checked by
  :meth:`stabcheck.model.spec.SpecInstance.check`, not by the encoding); the
  point comes from a z3 model (rounded, or re-solved with the unknowns fixed
  one by one to rationals when the model is algebraic);
* ``infeasible`` -- an ``unsat`` answer from both z3 (nlsat, a complete
  cylindrical-algebraic procedure) and cvc5 (cylindrical algebraic coverings
  with incremental linearisation), each on every case of the encoding below;
* ``undecided`` -- anything else: a timeout, an ``unknown``, a solver that
  contradicts the other or an exact witness, a model with no rational witness.

The encoding (one for both solvers).  With the parameters folded in, each
condition is an expression in the unknowns (all > 0).  Each ``abs``, ``max``
and ``min`` that contains an unknown is split into cases (``abs(e)``: e >= 0
with e, or e <= 0 with -e; ``max(e1, .., ek)``: ei >= every ej with ei, ...):
a point satisfies the conditions iff it does in one case, so the question is
"is some case satisfiable".  In a case every expression is a rational function
N/D; the sign analysis of :mod:`stabcheck.model.spec` gives the sign s of each
denominator (it never vanishes on the domain, which reading the spec checked),
so ``N/D > 0`` becomes the polynomial constraint ``s N > 0`` and ``s D > 0`` is
asserted beside it.  Denominators that are monomials in the unknowns are
combined through their least common multiple, and a monomial factor of N (a
product of positive unknowns) is divided out: both keep the sign.  Cases
beyond ``MAX_CASES`` are refused (an error, not a verdict).  z3 gets the
divided form; cvc5 first the form with the monomial factors kept (on this
paper's set the divided form makes its coverings procedure time out, the kept
one decides a case in about 0.1 s), then, if half its time passes without an
answer, the divided form.

cvc5 runs in a worker process: its time limit is not always honoured inside
the coverings procedure, so the worker is killed at the deadline and the
answer is ``timeout``.  The schedule (:func:`decide`): the cases go to a pool
of ``CVC5_WORKERS`` workers side by side, and cvc5 starts beside z3 (before
it where an exact elimination has said infeasible, after z3's first unsat case
otherwise); the answers are read in case order and cut at the first that is
not unsat, so the verdict and the statuses are those of the serial loop
(``parallel=False``).  Each worker builds a fresh solver for its next job
while it waits (cvc5's start-up, about 10 ms, then falls between jobs); a
solver is never reused, because a reused one (push/pop, or resetAssertions)
answers ``unknown`` on this paper's sets where a fresh one answers unsat.
"""

from __future__ import annotations

import itertools
import math
import pickle
import select
import subprocess
import sys
import time
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from fractions import Fraction
from pathlib import Path
from typing import Any

import z3

from stabcheck.model.params import rational_entry
from stabcheck.model.spec import (
    POS,
    Bin,
    Call,
    Neg,
    Node,
    Num,
    Pow,
    SpecInstance,
    SpecPointCheck,
    Sym,
    children,
    sign_set,
    symbols,
    unparse,
)

MAX_CASES = 256
DEFAULT_TIMEOUT = 10.0            # seconds per solver call
#: z3: simplify, then nlsat with Brown's variable ordering (robust on this paper's sets)
Z3_TACTIC = ("qfnra-nlsat", {"variable_ordering_strategy": 1, "simple_check": True})
#: cvc5 gets this share of the time limit on its own form of a case, the rest on z3's form
CVC5_FIRST_SHARE = 0.5
#: and this share of the whole on the full set, the rest (if needed) on z3's infeasible subset
CVC5_FULL_SHARE = 0.5


class EncodingError(ValueError):
    """The spec cannot be encoded (too many cases); no verdict."""


# --- polynomials over the unknowns -----------------------------------------------------

Monomial = tuple[int, ...]


class Poly:
    """A polynomial with Fraction coefficients: {exponent tuple: coefficient}."""

    __slots__ = ("n", "terms")

    def __init__(self, n: int, terms: Mapping[Monomial, Fraction] | None = None) -> None:
        self.n = n
        self.terms: dict[Monomial, Fraction] = {k: v for k, v in (terms or {}).items() if v != 0}

    @classmethod
    def const(cls, n: int, c: Fraction) -> Poly:
        return cls(n, {(0,) * n: Fraction(c)})

    @classmethod
    def var(cls, n: int, i: int) -> Poly:
        return cls(n, {tuple(1 if j == i else 0 for j in range(n)): Fraction(1)})

    def __add__(self, other: Poly) -> Poly:
        out = dict(self.terms)
        for k, v in other.terms.items():
            out[k] = out.get(k, Fraction(0)) + v
        return Poly(self.n, out)

    def __neg__(self) -> Poly:
        return Poly(self.n, {k: -v for k, v in self.terms.items()})

    def __sub__(self, other: Poly) -> Poly:
        return self + (-other)

    def __mul__(self, other: Poly) -> Poly:
        out: dict[Monomial, Fraction] = {}
        for k1, v1 in self.terms.items():
            for k2, v2 in other.terms.items():
                k = tuple(a + b for a, b in zip(k1, k2, strict=True))
                out[k] = out.get(k, Fraction(0)) + v1 * v2
        return Poly(self.n, out)

    def scale(self, c: Fraction) -> Poly:
        return Poly(self.n, {k: v * c for k, v in self.terms.items()})

    def __pow__(self, e: int) -> Poly:
        out = Poly.const(self.n, Fraction(1))
        for _ in range(e):
            out = out * self
        return out

    def constant(self) -> Fraction | None:
        if not self.terms:
            return Fraction(0)
        if len(self.terms) == 1 and (0,) * self.n in self.terms:
            return self.terms[(0,) * self.n]
        return None

    def monomial(self) -> tuple[Monomial, Fraction] | None:
        return next(iter(self.terms.items())) if len(self.terms) == 1 else None

    def monomial_factor(self) -> Monomial:
        """The largest monomial dividing every term."""
        if not self.terms:
            return (0,) * self.n
        return tuple(min(k[i] for k in self.terms) for i in range(self.n))

    def divide_monomial(self, m: Monomial) -> Poly:
        return Poly(self.n, {tuple(a - b for a, b in zip(k, m, strict=True)): v for k, v in self.terms.items()})

    def times_monomial(self, m: Monomial) -> Poly:
        return Poly(self.n, {tuple(a + b for a, b in zip(k, m, strict=True)): v for k, v in self.terms.items()})

    def primitive(self) -> Poly:
        """Divided by a positive rational so that the coefficients are coprime integers."""
        if not self.terms:
            return self
        den = 1
        for v in self.terms.values():
            den = den * v.denominator // math.gcd(den, v.denominator)
        num = 0
        for v in self.terms.values():
            num = math.gcd(num, (v * den).numerator)
        return self.scale(Fraction(den, num))

    def evaluate(self, point: tuple[Fraction, ...]) -> Fraction:
        total = Fraction(0)
        for k, v in self.terms.items():
            term = v
            for x, e in zip(point, k, strict=True):
                if e:
                    term *= x ** e
            total += term
        return total

    def key(self) -> tuple[tuple[Monomial, Fraction], ...]:
        return tuple(sorted(self.terms.items()))

    def text(self, names: tuple[str, ...]) -> str:
        if not self.terms:
            return "0"
        parts = []
        for k, v in sorted(self.terms.items(), reverse=True):
            mono = "*".join(f"{names[i]}^{e}" if e > 1 else names[i] for i, e in enumerate(k) if e)
            parts.append(f"{v}" if not mono else (mono if v == 1 else f"{v}*{mono}"))
        return " + ".join(parts)


@dataclass(frozen=True)
class Constraint:
    """``poly > 0`` (strict) or ``poly >= 0``; ``tag`` names the condition (None: domain or case)."""

    poly: Poly
    strict: bool
    tag: str | None
    what: str = ""


@dataclass(frozen=True)
class Case:
    """One sign case of the abs/max/min terms: a conjunction of polynomial constraints."""

    description: str
    constraints: tuple[Constraint, ...]


@dataclass(frozen=True)
class Encoding:
    """The polynomial encoding of a subset of conditions, one :class:`Case` per branch choice."""

    names: tuple[str, ...]              # the unknowns, in order
    subset: tuple[str, ...]
    cases: tuple[Case, ...]
    constant_false: tuple[str, ...]     # conditions without unknowns that fail (the set is empty)

    def divided(self) -> Encoding:
        """Each constraint divided by its largest monomial factor (a product of positive unknowns: the
        sign is kept), duplicates of side constraints dropped."""
        cases = []
        for case in self.cases:
            out: list[Constraint] = []
            seen: set[tuple[Any, bool]] = set()
            for c in case.constraints:
                m = c.poly.monomial_factor()
                # a monomial (a domain constraint x > 0, a denominator chi1 > 0) stays: divided it is 1 > 0
                poly = c.poly.divide_monomial(m).primitive() if any(m) and c.poly.monomial() is None else c.poly
                key = (poly.key(), c.strict)
                if c.tag is None and (key in seen or _constant_true(Constraint(poly, c.strict, None))):
                    continue
                seen.add(key)
                out.append(Constraint(poly, c.strict, c.tag, c.what))
            cases.append(Case(case.description, tuple(out)))
        return Encoding(self.names, self.subset, tuple(cases), self.constant_false)


def _branch_nodes(node: Node) -> list[Call]:
    found: list[Call] = []
    for c in children(node):
        for b in _branch_nodes(c):
            if b not in found:
                found.append(b)
    if isinstance(node, Call) and node.fn in ("abs", "max", "min") and symbols(node) and node not in found:
        found.append(node)
    return found


def _choice_free(expressions: Iterable[Node]) -> dict[int, Node]:
    """The subexpressions of ``expressions`` that contain no abs/max/min of an unknown (their rational
    form is the same in every case), by ``id`` (the dict keeps them alive, so no id is reused)."""
    free: dict[int, Node] = {}

    def walk(node: Node) -> tuple[bool, bool]:   # (mentions an unknown, choice-free)
        results = [walk(c) for c in children(node)]
        mentions = isinstance(node, Sym) or any(m for m, _ in results)
        ok = all(f for _, f in results) and not (isinstance(node, Call) and node.fn in ("abs", "max", "min")
                                                 and mentions)
        if ok:
            free[id(node)] = node
        return mentions, ok

    for expr in expressions:
        walk(expr)
    return free


class _Converter:
    """Rational form N/D (with the sign of D) of a folded expression under one branch choice.

    ``shared`` carries the forms of the choice-free subexpressions ``free`` from one case to the next
    (with the denominators they add, replayed in order): every case gives the same constraints as a
    conversion from scratch, the shared parts are converted once."""

    def __init__(self, names: tuple[str, ...], choice: Mapping[Call, int], free: Mapping[int, Node] | None = None,
                 shared: dict[int, tuple[Poly, Poly, int, list[tuple[Poly, int, str]]]] | None = None) -> None:
        self.names, self.n, self.choice = names, len(names), choice
        self.index = {name: i for i, name in enumerate(names)}
        self.denominators: list[tuple[Poly, int, str]] = []
        self.free = free if free is not None else {}
        self.shared = shared if shared is not None else {}

    def sign(self, node: Node) -> int:
        s = sign_set(node, lambda _name: POS)
        if s == POS or s == frozenset({-1}):
            return next(iter(s))
        raise EncodingError(f"cannot fix the sign of the denominator {unparse(node)} (signs {sorted(s)})")

    def branch(self, node: Call) -> Node:
        i = self.choice[node]
        if node.fn == "abs":
            return node.args[0] if i == 0 else Neg(node.args[0])
        return node.args[i]

    def rational(self, node: Node) -> tuple[Poly, Poly, int]:
        key = id(node)
        if key not in self.free or self.free[key] is not node:
            return self._rational(node)
        hit = self.shared.get(key)
        if hit is not None:
            self.denominators.extend(hit[3])
            return hit[0], hit[1], hit[2]
        mark = len(self.denominators)
        N, D, s = self._rational(node)
        self.shared[key] = (N, D, s, self.denominators[mark:])
        return N, D, s

    def _rational(self, node: Node) -> tuple[Poly, Poly, int]:
        one = Poly.const(self.n, Fraction(1))
        if isinstance(node, Num):
            return Poly.const(self.n, node.value), one, 1
        if isinstance(node, Sym):
            return Poly.var(self.n, self.index[node.name]), one, 1
        if isinstance(node, Neg):
            N, D, s = self.rational(node.arg)
            return -N, D, s
        if isinstance(node, Call):
            return self.rational(self.branch(node))
        if isinstance(node, Pow):
            N, D, s = self.rational(node.base)
            e = node.exponent
            if e >= 0:
                return N ** e, D ** e, s ** e
            sigma = self.sign(node.base)
            out = (D ** -e, N ** -e, (s * sigma) ** -e)
            self.denominators.append((out[1], out[2], unparse(node.base)))
            return out
        assert isinstance(node, Bin)
        N1, D1, s1 = self.rational(node.left)
        if node.op == "/":
            c = _number(node.right)
            if c is not None:
                return N1.scale(1 / c), D1, s1
            N2, D2, s2 = self.rational(node.right)
            sigma = self.sign(node.right)
            N, D, s = _times(N1, D1, s1, D2, N2, s2 * sigma)
            self.denominators.append((D, s, unparse(node.right)))
            return N, D, s
        c = _number(node.right) if node.op == "*" else None
        if c is not None:
            return N1.scale(c), D1, s1
        N2, D2, s2 = self.rational(node.right)
        if node.op == "*":
            return _times(N1, D1, s1, N2, D2, s2)
        if node.op == "-":
            N2 = -N2
        return _plus(N1, D1, s1, N2, D2, s2)


def _number(node: Node) -> Fraction | None:
    return node.value if isinstance(node, Num) else None


def _times(N1: Poly, D1: Poly, s1: int, N2: Poly, D2: Poly, s2: int) -> tuple[Poly, Poly, int]:
    N, D = N1 * N2, D1 * D2
    m = D.monomial()
    if m is not None:   # cancel a common monomial factor (unknowns are > 0, so the sign is kept)
        common = tuple(min(a, b) for a, b in zip(N.monomial_factor(), m[0], strict=True))
        if any(common):
            N, D = N.divide_monomial(common), D.divide_monomial(common)
    return N, D, s1 * s2


def _plus(N1: Poly, D1: Poly, s1: int, N2: Poly, D2: Poly, s2: int) -> tuple[Poly, Poly, int]:
    if D1.key() == D2.key():
        return N1 + N2, D1, s1
    m1, m2 = D1.monomial(), D2.monomial()
    if m1 is not None and m2 is not None:   # lcm of two monomial denominators
        lcm = tuple(max(a, b) for a, b in zip(m1[0], m2[0], strict=True))
        f1 = tuple(a - b for a, b in zip(lcm, m1[0], strict=True))
        f2 = tuple(a - b for a, b in zip(lcm, m2[0], strict=True))
        D = Poly(D1.n, {lcm: Fraction(1)})
        return (N1.times_monomial(f1).scale(1 / m1[1]) + N2.times_monomial(f2).scale(1 / m2[1]), D, 1)
    # a common sign for the product: N1/D1 + N2/D2 = (N1 D2 + N2 D1)/(D1 D2)
    return N1 * D2 + N2 * D1, D1 * D2, s1 * s2


def _constraint(N: Poly, s: int, strict: bool, tag: str | None, what: str) -> Constraint:
    return Constraint((N if s > 0 else -N).primitive(), strict, tag, what)


def encode(instance: SpecInstance, subset: Iterable[str] | None = None, divide_monomials: bool = True
           ) -> Encoding:
    encoding = _encode(instance, subset)
    return encoding.divided() if divide_monomials else encoding


def _encode(instance: SpecInstance, subset: Iterable[str] | None) -> Encoding:
    """The polynomial encoding of ``subset`` (default: every condition) at the instance's parameters.

    ``divide_monomials`` divides each constraint by its largest monomial factor (a
    product of positive unknowns, so the sign is kept).  z3's nlsat is faster with
    it, cvc5's coverings without it (measured on this paper's sets, where cvc5 then
    decides a case in about 0.1 s instead of timing out): :func:`decide` gives each
    solver its own.
    """
    cset = instance.cset
    names = cset.unknown_names
    chosen = tuple(cset.condition_names if subset is None else subset)
    n = len(names)
    conditions = {c: instance.conditions[c] for c in chosen}
    constant_false = []
    live = {}
    for c, expr in conditions.items():
        if isinstance(expr, Num):
            strict = cset.condition(c).strict
            if not (expr.value > 0 if strict else expr.value >= 0):
                constant_false.append(c)
        else:
            live[c] = expr
    branches: list[Call] = []
    for expr in live.values():
        for b in _branch_nodes(expr):
            if b not in branches:
                branches.append(b)
    sizes = [2 if b.fn == "abs" else len(b.args) for b in branches]
    total = 1
    for k in sizes:
        total *= k
    if total > MAX_CASES:
        raise EncodingError(f"{len(branches)} abs/max/min terms with unknowns give {total} cases "
                            f"(> {MAX_CASES}); simplify the spec")
    domain = []
    for i, u in enumerate(cset.unknowns):
        x = Poly.var(n, i)
        domain.append(Constraint(x, True, None, f"{u.name} > 0"))
        if u.lower is not None:
            domain.append(Constraint(x - Poly.const(n, u.lower), False, None, f"{u.name} >= {u.lower}"))
        if u.upper is not None:
            domain.append(Constraint(Poly.const(n, u.upper) - x, False, None, f"{u.name} <= {u.upper}"))
    cases = []
    free = _choice_free(list(live.values()) + [a for b in branches for a in b.args])
    shared: dict[int, tuple[Poly, Poly, int, list[tuple[Poly, int, str]]]] = {}
    for combo in itertools.product(*(range(k) for k in sizes)):
        choice = dict(zip(branches, combo, strict=True))
        conv = _Converter(names, choice, free, shared)
        constraints: list[Constraint] = list(domain)
        described = []
        for b, i in choice.items():   # the case conditions: the chosen branch is the right one
            text = _describe_branch(b, i)
            described.append(text)
            picked = conv.branch(b)
            others = ([Neg(b.args[0])] if i == 0 else [b.args[0]]) if b.fn == "abs" else \
                [a for j, a in enumerate(b.args) if j != i]
            for other in others:
                diff = Bin("-", picked, other) if b.fn in ("abs", "max") else Bin("-", other, picked)
                N, _D, s = conv.rational(diff)
                constraints.append(_constraint(N, s, False, None, f"case {text}"))
        for c, expr in live.items():
            N, _D, s = conv.rational(expr)
            constraints.append(_constraint(N, s, cset.condition(c).strict, c, f"condition {c}"))
        for D, s, text in conv.denominators:
            if D.constant() is None:
                constraints.append(_constraint(D, s, True, None, f"denominator {text} {'>' if s > 0 else '<'} 0"))
        unique: list[Constraint] = []
        seen_keys: set[tuple[Any, bool]] = set()
        for item in constraints:
            key = (item.poly.key(), item.strict)
            if item.tag is None and (key in seen_keys or _constant_true(item)):
                continue
            seen_keys.add(key)
            unique.append(item)
        constraints = unique
        cases.append(Case(", ".join(described) or "no case split", tuple(constraints)))
    return Encoding(names, chosen, tuple(cases), tuple(constant_false))


def _constant_true(c: Constraint) -> bool:
    k = c.poly.constant()
    return k is not None and (k > 0 if c.strict else k >= 0)


def _describe_branch(b: Call, i: int) -> str:
    if b.fn == "abs":
        return f"{unparse(b.args[0])} {'>=' if i == 0 else '<='} 0"
    return f"{b.fn} = {unparse(b.args[i])}"


# --- SMT-LIB ---------------------------------------------------------------------------

def _smt_number(v: Fraction) -> str:
    text = f"{abs(v.numerator)}.0" if v.denominator == 1 else f"(/ {abs(v.numerator)}.0 {v.denominator}.0)"
    return f"(- {text})" if v < 0 else text


def _smt_poly(P: Poly, names: tuple[str, ...]) -> str:
    terms = []
    for k, v in sorted(P.terms.items()):
        factors = [names[i] for i, e in enumerate(k) for _ in range(e)]
        if not factors:
            terms.append(_smt_number(v))
        elif v == 1:
            terms.append(factors[0] if len(factors) == 1 else f"(* {' '.join(factors)})")
        else:
            terms.append(f"(* {_smt_number(v)} {' '.join(factors)})")
    if not terms:
        return "0.0"
    return terms[0] if len(terms) == 1 else f"(+ {' '.join(terms)})"


def to_smtlib(encoding: Encoding) -> list[str]:
    """One self-contained SMT-LIB 2 script (QF_NRA) per case, to re-check with any solver."""
    scripts = []
    for index, case in enumerate(encoding.cases):
        lines = [f"; case {index + 1} of {len(encoding.cases)}: {case.description}",
                 f"; conditions: {', '.join(encoding.subset)}", "(set-logic QF_NRA)"]
        lines += [f"(declare-fun {n} () Real)" for n in encoding.names]
        for c in case.constraints:
            rel = ">" if c.strict else ">="
            body = f"({rel} {_smt_poly(c.poly, encoding.names)} 0.0)"
            lines.append(f"(assert (! {body} :named {_smt_name(c.tag)}))" if c.tag else
                         f"(assert {body}) ; {c.what}")
        lines += ["(check-sat)", "(exit)"]
        scripts.append("\n".join(lines) + "\n")
    return scripts


def _smt_name(tag: str) -> str:
    return "|" + tag.replace("|", "_") + "|"


# --- the solvers -----------------------------------------------------------------------

def _z3_term(P: Poly, xs: list[Any]) -> Any:
    terms = []
    for k, v in P.terms.items():
        factors = [xs[i] for i, e in enumerate(k) for _ in range(e)]
        coef = z3.RealVal(f"{v.numerator}/{v.denominator}")
        if not factors:
            terms.append(coef)
        else:
            prod = factors[0]
            for f in factors[1:]:
                prod = prod * f
            terms.append(prod if v == 1 else coef * prod)
    return z3.Sum(terms) if len(terms) > 1 else (terms[0] if terms else z3.RealVal(0))


def _z3_value(v: Any) -> Fraction | None:
    if v is None:
        return None
    if z3.is_rational_value(v):
        return Fraction(v.numerator_as_long(), v.denominator_as_long())
    if z3.is_algebraic_value(v):
        approx = v.approx(30)
        return Fraction(approx.numerator_as_long(), approx.denominator_as_long())
    return None


def z3_check(names: tuple[str, ...], constraints: Iterable[Constraint], timeout: float
             ) -> tuple[str, dict[str, Fraction] | None, bool]:
    """z3 on one conjunction: (status, model as Fractions, model exact?).  The conjunction is handed
    over as SMT-LIB text (parsed by z3 itself: faster than building terms through the Python API)."""
    tactic, params = Z3_TACTIC
    solver = z3.Then(z3.Tactic("simplify"), z3.With(tactic, **params)).solver()
    solver.set("timeout", max(1, int(timeout * 1000)))
    lines = [f"(declare-fun {n} () Real)" for n in names]
    for c in constraints:
        lines.append(f"(assert ({'>' if c.strict else '>='} {_smt_poly(c.poly, names)} 0.0))")
    solver.from_string("\n".join(lines))
    result = solver.check()
    if result == z3.sat:
        model = solver.model()
        evaluated = [model.eval(z3.Real(n), model_completion=True) for n in names]
        values = {n: _z3_value(v) for n, v in zip(names, evaluated, strict=True)}
        exact = all(z3.is_rational_value(v) for v in evaluated)
        return "sat", {k: v for k, v in values.items() if v is not None}, exact
    if result == z3.unsat:
        return "unsat", None, True
    reason = solver.reason_unknown()
    return ("timeout" if "timeout" in reason or "canceled" in reason else "unknown"), None, False


WORKER_SCRIPT = Path(__file__).with_name("cvc5_worker.py")


class Cvc5Worker:
    """A cvc5 worker process (:mod:`stabcheck.search.cvc5_worker`), started on first use and killed at
    a missed deadline.

    A job is :meth:`submit`-ted and its answer :meth:`collect`-ed later, so that the caller can work
    (z3, the encoding) while cvc5 solves; :meth:`solve` does both.  A job whose answer is no longer
    wanted is :meth:`abandon`-ed: its answer is read and dropped before the next job is sent (or the
    worker killed at the job's deadline), so an answer never reaches the wrong question."""

    GRACE = 0.5       # seconds beyond the time limit before the worker is killed
    STARTUP = 60.0    # seconds a new worker may take to load cvc5

    def __init__(self, prepare: bool = True) -> None:
        self.prepare = prepare                  # False: a new solver per job, built on the job's time
        self._proc: subprocess.Popen[bytes] | None = None
        self._ready = False                     # the process has said "ready"
        self._deadline: float | None = None     # of the job in flight (None: idle)
        self._failed = False                    # the job could not be sent (collect says "error")

    # -- the process ---------------------------------------------------------------------------------
    def _alive(self) -> bool:
        return self._proc is not None and self._proc.poll() is None

    def spawn(self) -> None:
        """Start the process if it is not running (without waiting for cvc5 to load)."""
        if not self._alive():
            self.close()
            command = [sys.executable, str(WORKER_SCRIPT)] + ([] if self.prepare else ["--cold"])
            self._proc = subprocess.Popen(command, stdin=subprocess.PIPE, stdout=subprocess.PIPE)
            self._ready = False

    def _await_ready(self) -> bool:
        if self._alive() and self._ready:
            return True
        self.spawn()
        proc = self._proc
        assert proc is not None and proc.stdout is not None
        ready, _, _ = select.select([proc.stdout], [], [], self.STARTUP)
        try:
            if ready and pickle.load(proc.stdout) == "ready":
                self._ready = True
                return True
        except (OSError, EOFError, pickle.UnpicklingError):
            pass
        self.close()
        return False

    def fileno(self) -> int | None:
        """The descriptor an answer arrives on (None when no job is in flight)."""
        if self._deadline is None or self._failed or self._proc is None or self._proc.stdout is None:
            return None
        return self._proc.stdout.fileno()

    @property
    def deadline(self) -> float:
        return float("inf") if self._deadline is None else self._deadline

    # -- jobs ----------------------------------------------------------------------------------------
    def submit(self, names: tuple[str, ...], constraints: Iterable[Constraint], timeout: float) -> None:
        """Send one conjunction to cvc5 (time limit ``timeout`` seconds); the answer is :meth:`collect`-ed."""
        if self._deadline is not None:
            self.collect()     # an abandoned (or uncollected) job: its answer is dropped
        payload = [([(k, (v.numerator, v.denominator)) for k, v in c.poly.terms.items()], c.strict)
                   for c in constraints]
        self._deadline = time.monotonic() + timeout + self.GRACE
        self._failed = not self._await_ready()
        if self._failed:
            return
        proc = self._proc
        assert proc is not None and proc.stdin is not None
        try:
            pickle.dump((names, payload, timeout), proc.stdin)
            proc.stdin.flush()
        except OSError:
            self._failed = True
        if not self._failed:   # the worker's clock starts when it has the job
            self._deadline = time.monotonic() + timeout + self.GRACE

    def collect(self) -> tuple[str, dict[str, Fraction] | None]:
        """The answer of the job in flight: (status, rational model or None); waits until its deadline,
        then kills the worker and answers ``timeout``."""
        if self._deadline is None:
            raise RuntimeError("Cvc5Worker.collect: no job in flight")
        deadline, failed = self._deadline, self._failed
        self._deadline, self._failed = None, False
        if failed:
            self.close()
            return "error", None
        proc = self._proc
        assert proc is not None and proc.stdout is not None
        try:
            ready, _, _ = select.select([proc.stdout], [], [], max(0.0, deadline - time.monotonic()))
            if not ready:
                self.close()
                return "timeout", None
            reply = pickle.load(proc.stdout)
        except (OSError, EOFError, pickle.UnpicklingError):
            self.close()
            return "error", None
        if reply[0] == "error":
            return "error", None
        status, model = reply[1], reply[2]
        return status, (None if model is None else {k: Fraction(*v) for k, v in model.items()})

    def abandon(self) -> None:
        """The job in flight is no longer wanted: its answer is dropped when the worker is next used."""

    def solve(self, names: tuple[str, ...], constraints: Iterable[Constraint], timeout: float
              ) -> tuple[str, dict[str, Fraction] | None]:
        """cvc5 on one conjunction: (status, rational model or None); a missed deadline kills the worker."""
        self.submit(names, constraints, timeout)
        return self.collect()

    def close(self) -> None:
        if self._proc is not None:
            if self._proc.poll() is None:
                self._proc.kill()
            self._proc.wait(timeout=5)
        self._proc = None
        self._ready = False


class _Synchronous:
    """Adapts an object with only ``solve(names, constraints, timeout)`` (a stand-in solver) to the
    job interface of :class:`Cvc5Worker`: the job is solved when it is collected."""

    def __init__(self, solver: Any) -> None:
        self.solver = solver
        self._job: tuple[Any, ...] | None = None

    def fileno(self) -> int | None:
        return None

    @property
    def deadline(self) -> float:
        return float("inf")

    def spawn(self) -> None:
        pass

    def submit(self, names: tuple[str, ...], constraints: Iterable[Constraint], timeout: float) -> None:
        self._job = (names, list(constraints), timeout)

    def collect(self) -> tuple[str, dict[str, Fraction] | None]:
        job, self._job = self._job, None
        assert job is not None
        status, model = self.solver.solve(*job)
        return status, model

    def abandon(self) -> None:
        self._job = None


class Cvc5Pool:
    """Up to ``size`` cvc5 workers that decide the cases of an encoding side by side (each case is an
    independent question; the machine's cores, not the solver, bound how many run at once)."""

    def __init__(self, size: int = 2) -> None:
        if size < 1:
            raise ValueError(f"Cvc5Pool: size must be >= 1, got {size}")
        self.workers: list[Any] = [Cvc5Worker() for _ in range(size)]

    @classmethod
    def of(cls, workers: Iterable[Any]) -> Cvc5Pool:
        pool = cls(1)
        pool.workers = [w if hasattr(w, "submit") else _Synchronous(w) for w in workers]
        return pool

    def close(self) -> None:
        for w in self.workers:
            if isinstance(w, Cvc5Worker):
                w.close()


#: cvc5 workers that decide cases side by side (two: the cores of a small machine)
CVC5_WORKERS = 2
_POOL = Cvc5Pool(CVC5_WORKERS)


def _as_pool(worker: Cvc5Worker | Cvc5Pool | Any | None, parallel: bool = True) -> Cvc5Pool:
    """The pool a decision uses: the module's (the first worker only if not ``parallel``), a given pool,
    or a pool of the one given worker (a real one, or any object with ``solve``)."""
    if worker is None:
        return _POOL if parallel else Cvc5Pool.of(_POOL.workers[:1])
    if isinstance(worker, Cvc5Pool):
        return worker if parallel else Cvc5Pool.of(worker.workers[:1])
    return Cvc5Pool.of([worker])


class _Cvc5Cases:
    """cvc5 on every case of an encoding, the cases spread over a pool's workers: each case is asked in
    cvc5's form first (``CVC5_FIRST_SHARE`` of the time), and in z3's form if that gives timeout or
    unknown.  :meth:`finish` gives the statuses in case order up to the first that is not unsat, and
    that case's model: the same answer as asking the cases one after another and stopping there."""

    def __init__(self, pool: Cvc5Pool, names: tuple[str, ...], kept: Encoding, divided: Encoding,
                 timeout: float) -> None:
        self.pool, self.names, self.timeout = pool, names, timeout
        self.forms = list(zip(kept.cases, divided.cases, strict=True))
        self.todo = list(range(len(self.forms)))          # cases not yet sent
        self.running: dict[int, tuple[Any, int, int]] = {}  # worker slot -> (worker, case, stage)
        self.final: dict[int, tuple[str, dict[str, Fraction] | None]] = {}
        for w in pool.workers:   # start every process before waiting for any to load cvc5
            w.spawn()
        self._fill()

    def _send(self, slot: int, case: int, stage: int) -> None:
        worker = self.pool.workers[slot]
        form = self.forms[case][stage]
        share = CVC5_FIRST_SHARE if stage == 0 else 1 - CVC5_FIRST_SHARE
        worker.submit(self.names, form.constraints, self.timeout * share)
        self.running[slot] = (worker, case, stage)

    def _fill(self) -> None:
        for slot in range(len(self.pool.workers)):
            if slot not in self.running and self.todo and not self._settled():
                self._send(slot, self.todo.pop(0), 0)

    def _settled(self) -> bool:
        """A case below every open one is not unsat: the rest cannot change the answer."""
        open_cases = set(self.todo) | {case for _, case, _ in self.running.values()}
        bad = [c for c, (s, _) in self.final.items() if s != "unsat"]
        return bool(bad) and (not open_cases or min(bad) < min(open_cases))

    def _next_answer(self) -> int:
        """The slot of a worker whose answer is in (or whose deadline has passed)."""
        for slot, (worker, _, _) in self.running.items():
            if worker.fileno() is None:
                return slot
        fds = {worker.fileno(): slot for slot, (worker, _, _) in self.running.items()}
        wait = max(0.0, min(w.deadline for w, _, _ in self.running.values()) - time.monotonic())
        ready, _, _ = select.select(list(fds), [], [], wait)
        if ready:
            return fds[ready[0]]
        return min(self.running, key=lambda s: self.running[s][0].deadline)

    def finish(self) -> tuple[list[str], dict[str, Fraction] | None]:
        while self.running:
            slot = self._next_answer()
            worker, case, stage = self.running.pop(slot)
            status, model = worker.collect()
            if stage == 0 and status in ("timeout", "unknown"):
                self._send(slot, case, 1)
                continue
            self.final[case] = (status, model)
            if self._settled():
                self.abandon()
                break
            self._fill()
        statuses: list[str] = []
        for case in range(len(self.forms)):
            status, model = self.final[case]
            statuses.append(status)
            if status != "unsat":
                return statuses, model
        return statuses, None

    def abandon(self) -> None:
        for worker, _, _ in self.running.values():
            worker.abandon()
        self.running.clear()
        self.todo.clear()


# --- the decision ----------------------------------------------------------------------

@dataclass(frozen=True)
class SolverRun:
    """What one solver said about every case of an encoding."""

    solver: str
    status: str                  # sat | unsat | unknown | timeout | error | not run
    seconds: float
    case_status: tuple[str, ...] = ()

    def to_dict(self) -> dict[str, Any]:
        return {"solver": self.solver, "status": self.status, "seconds": self.seconds,
                "cases": list(self.case_status)}


@dataclass(frozen=True)
class SmtDecision:
    """The exact verdict on a subset of a spec's conditions (see the module docstring)."""

    verdict: str                             # feasible | infeasible | undecided
    subset: tuple[str, ...]
    reason: str
    runs: tuple[SolverRun, ...] = ()
    witness: SpecPointCheck | None = None
    cases: tuple[str, ...] = ()

    @property
    def decided_by(self) -> tuple[str, ...]:
        if self.verdict == "infeasible":
            return tuple(r.solver for r in self.runs if r.status == "unsat")
        if self.verdict == "feasible":
            return ("exact rational witness",)
        return ()

    def to_dict(self) -> dict[str, Any]:
        return {"verdict": self.verdict, "subset": list(self.subset), "reason": self.reason,
                "decided_by": list(self.decided_by), "runs": [r.to_dict() for r in self.runs],
                "cases": list(self.cases),
                "witness": None if self.witness is None else
                {k: rational_entry(v) for k, v in self.witness.point.items()}}


def _candidates(x: Fraction) -> list[Fraction]:
    out = [x]
    for d in (10 ** 3, 10 ** 6, 10 ** 9, 10 ** 12):
        q = x.limit_denominator(d)
        if q > 0 and q not in out:
            out.append(q)
    return out


def _witness(instance: SpecInstance, subset: tuple[str, ...], names: tuple[str, ...], case: Case,
             model: dict[str, Fraction], timeout: float) -> SpecPointCheck | None:
    """A rational point that passes the exact check, from a model of ``case``."""
    def exact(point: Mapping[str, Fraction]) -> SpecPointCheck | None:
        if set(point) != set(names) or any(v <= 0 for v in point.values()):
            return None
        try:
            check = instance.check(point, subset)
        except (ValueError, ZeroDivisionError):
            return None
        return check if check.ok else None

    for digits in (None, 10 ** 6, 10 ** 12):
        point = model if digits is None else {k: v.limit_denominator(digits) for k, v in model.items()}
        found = exact(point)
        if found is not None:
            return found
    # the interior of the case: every constraint strict
    strict = [Constraint(c.poly, True, c.tag, c.what) for c in case.constraints]
    status, interior, _ = z3_check(names, strict, timeout)
    if status == "sat" and interior is not None:
        for digits in (None, 10 ** 6, 10 ** 12):
            point = interior if digits is None else {k: v.limit_denominator(digits) for k, v in interior.items()}
            found = exact(point)
            if found is not None:
                return found
    # fix the unknowns one at a time to rationals near the model and re-solve
    fixed: dict[str, Fraction] = {}
    current = dict(model)
    n = len(names)
    for i, name in enumerate(names):
        for q in _candidates(current[name]):
            pin = Constraint(Poly.var(n, i) - Poly.const(n, q), False, None, f"{name} >= {q}")
            pin2 = Constraint(Poly.const(n, q) - Poly.var(n, i), False, None, f"{name} <= {q}")
            pins = [Constraint(Poly.var(n, names.index(k)) - Poly.const(n, v), False, None, "")
                    for k, v in fixed.items()]
            pins += [Constraint(Poly.const(n, v) - Poly.var(n, names.index(k)), False, None, "")
                     for k, v in fixed.items()]
            status, again, _ = z3_check(names, list(case.constraints) + pins + [pin, pin2], timeout)
            if status == "sat" and again is not None:
                fixed[name] = q
                current = again
                break
        else:
            return None
    return exact(fixed)


def decide(instance: SpecInstance, subset: Iterable[str] | None = None, timeout: float = DEFAULT_TIMEOUT,
           solvers: tuple[str, ...] = ("z3", "cvc5"), worker: Cvc5Worker | Cvc5Pool | None = None, *,
           expect_infeasible: bool | None = None, parallel: bool = True) -> SmtDecision:
    """Decide exactly whether the conditions in ``subset`` (default: all) can hold together.

    The verdict is the same whatever the schedule; only the wall time changes.  With ``parallel``
    the cases go to cvc5 side by side (the workers of the pool) and cvc5 works while z3 does:
    it is asked before z3 starts if ``expect_infeasible`` (e.g. the exact elimination has said so:
    cvc5 is then needed), once z3 has answered unsat on the first of several cases if it is None,
    and only after z3 if it is False (a feasible design never needs cvc5).  An answer that turns out
    not to be needed is dropped.  ``parallel=False`` is the serial arrangement: cvc5 after z3, one
    worker, one case after another.
    """
    pool = _as_pool(worker, parallel)
    kept = encode(instance, subset, divide_monomials=False)
    encoding = kept.divided()
    chosen = encoding.subset
    descriptions = tuple(c.description for c in encoding.cases)
    names = encoding.names
    if encoding.constant_false:
        bad = ", ".join(encoding.constant_false)
        runs = []
        for solver in solvers:   # a false constant is unsat for every solver: asked all the same
            runs.append(SolverRun(solver, "unsat", 0.0, ("constant condition false",)))
        return SmtDecision("infeasible", chosen, f"{bad} contains no unknown and fails exactly at these "
                           "parameters", tuple(runs), cases=descriptions)
    cvc5_jobs: _Cvc5Cases | None = None
    cvc5_start = 0.0

    def start_cvc5() -> None:
        nonlocal cvc5_jobs, cvc5_start
        if cvc5_jobs is None and "cvc5" in solvers:
            cvc5_start = time.perf_counter()
            cvc5_jobs = _Cvc5Cases(pool, names, kept, encoding, timeout * CVC5_FULL_SHARE)

    if parallel and expect_infeasible:
        start_cvc5()
    z3_status: list[str] = []
    start = time.perf_counter()
    witness: SpecPointCheck | None = None
    for case in encoding.cases:
        status, model, _ = z3_check(names, case.constraints, timeout)
        z3_status.append(status)
        if status == "sat" and model is not None:
            witness = _witness(instance, chosen, names, case, model, timeout)
            if witness is not None:
                break
        if parallel and expect_infeasible is None and status == "unsat" and len(z3_status) < len(encoding.cases):
            start_cvc5()
    z3_run = SolverRun("z3", _overall(z3_status), time.perf_counter() - start, tuple(z3_status))
    if z3_run.status != "unsat" and cvc5_jobs is not None:
        cvc5_jobs.abandon()     # cvc5's answers are not needed: no verdict of infeasibility can follow
    if witness is not None:
        return SmtDecision("feasible", chosen, "an exact rational point satisfies every condition "
                           "(found from a z3 model, checked in Fraction arithmetic)", (z3_run,), witness,
                           descriptions)
    if "sat" in z3_status:
        return SmtDecision("undecided", chosen, "z3 finds the conditions satisfiable but no rational point "
                           "passes the exact check (the satisfying set may be a lower-dimensional algebraic "
                           "set)", (z3_run,), cases=descriptions)
    runs = [z3_run]
    if z3_run.status != "unsat":
        return SmtDecision("undecided", chosen, f"z3 answered {z3_run.status} on some case "
                           f"({', '.join(z3_status)}): no verdict", tuple(runs), cases=descriptions)
    if "cvc5" in solvers:
        start_cvc5()
        assert cvc5_jobs is not None
        cvc5_status, cvc5_model = cvc5_jobs.finish()
        on_subset: tuple[str, ...] = ()
        if "sat" not in cvc5_status and any(st != "unsat" for st in cvc5_status):
            # a subset's infeasibility implies the set's: ask cvc5 about the subset that z3 finds infeasible
            core = z3_core(instance, chosen, timeout)
            if core is not None and len(core) < len(chosen):
                core_kept = encode(instance, core, divide_monomials=False)
                cvc5_status, cvc5_model = _Cvc5Cases(pool, names, core_kept, core_kept.divided(),
                                                     timeout * (1 - CVC5_FULL_SHARE)).finish()
                on_subset = core
        run = SolverRun("cvc5", _overall(cvc5_status), time.perf_counter() - cvc5_start, tuple(cvc5_status))
        runs.append(run)
        if run.status == "sat":
            point = None if cvc5_model is None else _exact_or_none(instance, chosen, cvc5_model)
            detail = ("and its model passes the exact check: z3's unsat is wrong, please report this"
                      if point is not None else "(its model is not an exact witness)")
            return SmtDecision("undecided", chosen, f"z3 says unsat but cvc5 says sat {detail}",
                               tuple(runs), point, descriptions)
        if run.status != "unsat":
            return SmtDecision("undecided", chosen, f"z3 says unsat, cvc5 answered {run.status}: no verdict",
                               tuple(runs), cases=descriptions)
        if on_subset:
            return SmtDecision("infeasible", chosen, f"unsat from z3 on each of the {len(encoding.cases)} "
                               f"case(s); unsat from cvc5 on every case of the subset {', '.join(on_subset)} "
                               "(z3's infeasible subset; a subset's infeasibility implies the set's)",
                               tuple(runs), cases=descriptions)
    agreed = " and ".join(r.solver for r in runs)
    return SmtDecision("infeasible" if "cvc5" in solvers and "z3" in solvers else "undecided", chosen,
                       f"unsat from {agreed} on each of the {len(encoding.cases)} case(s)"
                       + ("" if len(runs) == 2 else "; infeasible needs both z3 and cvc5"),
                       tuple(runs), cases=descriptions)


def z3_core(instance: SpecInstance, subset: Iterable[str] | None = None, timeout: float = DEFAULT_TIMEOUT,
            worker: Cvc5Worker | Cvc5Pool | None = None,
            witnesses: dict[str, SpecPointCheck | None] | None = None
            ) -> tuple[str, ...] | None:
    """A subset that z3 finds infeasible and minimal for deletion (None if z3 does not find the set
    infeasible); ``witnesses`` collects, for each kept condition, an exact point of the rest."""
    names = list(instance.cset.condition_names if subset is None else subset)
    current = [n for n in names if not isinstance(instance.conditions[n], Num)]
    for n in names:   # a failing constant condition is a subset by itself
        e = instance.conditions[n]
        if isinstance(e, Num) and not (e.value > 0 if instance.cset.condition(n).strict else e.value >= 0):
            return (n,)
    first = decide(instance, current, timeout, solvers=("z3",), worker=worker)
    if not first.runs or first.runs[0].status != "unsat":
        return None
    for name in list(current):
        rest = [n for n in current if n != name]
        if not rest:
            continue
        trial = decide(instance, rest, timeout, solvers=("z3",), worker=worker)
        if trial.verdict == "undecided" and trial.runs and trial.runs[0].status == "unsat":
            current = rest
        elif witnesses is not None:
            witnesses[name] = trial.witness if trial.verdict == "feasible" else None
    return tuple(current)


def _exact_or_none(instance: SpecInstance, subset: tuple[str, ...], model: Mapping[str, Fraction]
                   ) -> SpecPointCheck | None:
    try:
        check = instance.check(model, subset)
    except (ValueError, ZeroDivisionError):
        return None
    return check if check.ok else None


def _overall(statuses: list[str]) -> str:
    if not statuses:
        return "not run"
    if "sat" in statuses:
        return "sat"
    if all(s == "unsat" for s in statuses):
        return "unsat"
    for s in ("timeout", "error", "unknown"):
        if s in statuses:
            return s
    return statuses[-1]


@dataclass(frozen=True)
class InfeasibleSubset:
    """An irreducible infeasible subset: its certificate, and an exact witness for each proper subset."""

    names: tuple[str, ...]
    certificate: SmtDecision
    witnesses: dict[str, SpecPointCheck | None] = field(default_factory=dict)   # dropped -> point

    @property
    def certified(self) -> bool:
        # a single condition: dropping it leaves the empty set, feasible without a witness
        return self.certificate.verdict == "infeasible" and (
            len(self.names) == 1 or all(w is not None for w in self.witnesses.values()))

    def to_dict(self) -> dict[str, Any]:
        return {"conditions": list(self.names), "certificate": self.certificate.to_dict(),
                "irreducible": self.certified,
                "irreducibility": {f"without {k}": (None if w is None else
                                                    {n: rational_entry(v) for n, v in w.point.items()})
                                   for k, w in self.witnesses.items()}}


def irreducible_subset(instance: SpecInstance, subset: Iterable[str] | None = None,
                       timeout: float = DEFAULT_TIMEOUT, worker: Cvc5Worker | Cvc5Pool | None = None
                       ) -> InfeasibleSubset | None:
    """An irreducible infeasible subset by deletion (z3 guides; the result is certified by both solvers
    and by exact witnesses that dropping any one of its conditions leaves a feasible set)."""
    witnesses: dict[str, SpecPointCheck | None] = {}
    core = z3_core(instance, subset, timeout, worker, witnesses)
    if core is None:
        return None
    current = list(core)
    full = decide(instance, current, timeout, worker=worker, expect_infeasible=True)   # z3 has said so
    if full.verdict != "infeasible":
        return None
    return InfeasibleSubset(tuple(current), full, {n: witnesses.get(n) for n in current})
