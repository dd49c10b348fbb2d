"""The audit's vocabulary: statuses, facts, certificates and the :class:`ProofStep` result.

An inequality ``lesser <= greater`` is *certified* when sympy reduces

    greater - lesser - sum_i coefficient_i * quantity_i

to zero, every coefficient is nonnegative (decided by sympy from the signs of
the symbols), and every quantity is nonnegative by a named :class:`Fact`
(a square, the integral of a square, Lemma 2, the Poincare-Wirtinger
inequality, the logarithm inequality, ...).  A fact may hold only on part of
the parameter space (the Poincare inequality with constant C needs
C >= 4 s^2/pi^2); the certificate then says where the step holds.

An identity ``lhs = rhs`` is certified when ``lhs - rhs`` simplifies to zero.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from enum import StrEnum
from typing import Any

import sympy as sp


class Status(StrEnum):
    """The verdict on one step, given by :meth:`Findings.status` (the one rule for every row)."""

    VERIFIED = "verified"
    MISPRINT = "misprint"
    ERROR = "error"
    GAP = "gap"
    UNDECIDED = "undecided"


#: the rule, as documented in docs/proof-audit.md (printed by ``python -m proofs --audit-doc``)
RULE = (
    "Each row states a claim and what it rests on. The computation records four findings: "
    "certified (a sympy certificate or identity proves the claim for every admissible value of its "
    "stated range), refuted (explicit admissible values or functions at which the claim, read as printed, "
    "is false), symbol fix (replacing one printed symbol by the one the derivation means -- notation, not "
    "a constant or a range -- gives a certified claim), inference refuted (an explicit example satisfies "
    "every premise the step cites but not its conclusion). Then: certified -> verified; refuted with a "
    "symbol fix -> misprint; refuted without one -> error; not refuted but inference refuted -> gap; "
    "none of these -> undecided. A certified claim that is also refuted is a contradiction and stops the audit."
)


@dataclass(frozen=True)
class Findings:
    """What the computation found about a step's claim; :meth:`status` applies :data:`RULE`."""

    certified: bool
    refuted: bool = False
    symbol_fix: bool = False
    inference_refuted: bool = False

    def __post_init__(self) -> None:
        for name in ("certified", "refuted", "symbol_fix", "inference_refuted"):
            object.__setattr__(self, name, bool(getattr(self, name)))       # sympy's true/false -> bool
        if self.certified and (self.refuted or self.inference_refuted):
            raise ValueError("a claim cannot be both certified and refuted: the audit contradicts itself")

    def status(self) -> Status:
        """The rule: verified / misprint / error / gap / undecided."""
        if self.certified:
            return Status.VERIFIED
        if self.refuted:
            return Status.MISPRINT if self.symbol_fix else Status.ERROR
        if self.inference_refuted:
            return Status.GAP
        return Status.UNDECIDED

    def to_dict(self) -> dict[str, bool]:
        return {"certified": self.certified, "refuted": self.refuted, "symbol_fix": self.symbol_fix,
                "inference_refuted": self.inference_refuted}


#: a definition proves nothing and can be wrong only where it is used: verified, checked at its uses
DEFINITION = Findings(certified=True)


@dataclass(frozen=True)
class ProofStep:
    """One audited step: equation number, the claim, the findings (hence the status), the evidence and the fix.

    ``reason`` is the one-line summary shown in the table; ``to_dict`` gives the
    JSON record (keys step, status, claim, evidence, corrected, findings).
    """

    step: str
    claim: str
    findings: Findings
    reason: str
    evidence: str
    corrected: str | None = None

    def __post_init__(self) -> None:
        if not isinstance(self.findings, Findings):
            raise TypeError(f"step {self.step}: the status is computed from Findings, got {self.findings!r}")
        if self.status in (Status.MISPRINT, Status.ERROR, Status.GAP) and not self.corrected:
            raise ValueError(f"step {self.step}: a {self.status.value} step needs a corrected form")

    @property
    def status(self) -> Status:
        return self.findings.status()

    def to_dict(self) -> dict[str, Any]:
        """The JSON record of the step."""
        return {"step": self.step, "status": self.status.value, "claim": self.claim,
                "evidence": self.evidence, "corrected": self.corrected, "findings": self.findings.to_dict()}


@dataclass(frozen=True)
class Fact:
    """A nonnegativity fact used by certificates.

    ``condition`` is a sympy relation (or ``sp.true``) on the parameters under
    which the fact holds; ``source`` names the step of the audit that proves it.
    """

    name: str
    statement: str
    source: str
    condition: Any = sp.true

    def unconditional(self) -> bool:
        """True when the fact holds for every admissible parameter value."""
        return self.condition is sp.true


@dataclass(frozen=True)
class Term:
    """``coefficient * quantity`` with ``coefficient >= 0`` and ``quantity >= 0`` by ``fact``."""

    coefficient: sp.Expr
    quantity: sp.Expr
    fact: Fact


SQUARE = Fact("square", "a real square is nonnegative", "algebra")
INTEGRAL_SQUARE = Fact("integral of a square", "int_0^s f^2 dz >= 0", "algebra")
GIVEN = Fact("hypothesis", "nonnegative by the step's hypotheses", "hypothesis")


def square(expr: sp.Expr) -> sp.Expr:
    """``expr**2`` (kept unevaluated in structure so the reader sees the square)."""
    return sp.Pow(expr, 2)


@dataclass(frozen=True)
class Certificate:
    """The result of checking an inequality or identity."""

    ok: bool
    residual: sp.Expr
    negative_coefficients: tuple[str, ...] = ()
    conditions: tuple[str, ...] = ()
    facts: tuple[str, ...] = ()
    identity: bool = False

    @property
    def unconditional(self) -> bool:
        """Certified and every fact used holds for all parameters."""
        return self.ok and not self.conditions

    def describe(self) -> str:
        """One sentence for the evidence column."""
        if not self.ok:
            if self.residual != 0:
                return f"certificate fails: residual {sp.sstr(self.residual)[:160]} != 0"
            return "certificate fails: coefficient(s) not shown nonnegative: " + \
                "; ".join(self.negative_coefficients)
        if self.identity:
            return "sympy: lhs - rhs simplifies to 0"
        text = "sympy: slack - sum(coefficient*nonnegative term) = 0"
        if self.facts:
            text += "; facts used: " + ", ".join(self.facts)
        if self.conditions:
            text += "; valid only when " + " and ".join(self.conditions)
        return text


def is_zero(expr: sp.Expr) -> bool:
    """Decide ``expr == 0`` symbolically (cancel first, simplify as a fallback)."""
    expr = sp.sympify(expr)
    if expr == 0:
        return True
    reduced = sp.cancel(sp.expand(expr))
    if reduced == 0:
        return True
    transcendental = reduced.atoms(sp.Function, sp.Derivative) or any(
        not (a.exp.is_Integer) for a in reduced.atoms(sp.Pow))
    if not transcendental:
        return False          # a nonzero rational function after cancel
    return sp.simplify(reduced) == 0


def _nonnegative(expr: sp.Expr) -> bool:
    """Decide ``expr >= 0`` from the signs of the symbols (no case analysis)."""
    expr = sp.sympify(expr)
    if expr.is_nonnegative:
        return True
    numerator, denominator = sp.fraction(sp.together(expr))
    numerator, denominator = sp.expand(numerator), sp.expand(denominator)
    if (numerator.is_nonnegative and denominator.is_positive) or \
            (numerator.is_nonpositive and denominator.is_negative):
        return True
    return bool(sp.factor(sp.together(expr)).is_nonnegative)


def certify(lesser: sp.Expr, greater: sp.Expr, terms: tuple[Term, ...] | list[Term],
            substitutions: Mapping[Any, Any] | None = None) -> Certificate:
    """Check ``lesser <= greater`` with ``greater - lesser = sum(terms)``.

    ``substitutions`` (e.g. B -> sqrt(Q + v1^2)) are applied to both sides and
    to every term before comparing.
    """
    subs = dict(substitutions or {})
    slack = sp.sympify(greater) - sp.sympify(lesser)
    total = sp.Integer(0)
    negative: list[str] = []
    conditions: list[str] = []
    facts: list[str] = []
    for term in terms:
        total += term.coefficient * term.quantity
        coefficient = sp.sympify(term.coefficient).subs(subs)
        if not _nonnegative(coefficient):
            negative.append(sp.sstr(term.coefficient))
        if term.fact.name not in facts and term.fact not in (SQUARE, INTEGRAL_SQUARE):
            facts.append(term.fact.name)
        if not term.fact.unconditional():
            text = sp.sstr(term.fact.condition)
            if text not in conditions:
                conditions.append(text)
    residual = sp.sympify(slack - total).subs(subs)
    ok_residual = is_zero(residual)
    return Certificate(ok=ok_residual and not negative,
                       residual=sp.Integer(0) if ok_residual else sp.cancel(sp.expand(residual)),
                       negative_coefficients=tuple(negative), conditions=tuple(conditions),
                       facts=tuple(facts))


def certify_identity(lhs: sp.Expr, rhs: sp.Expr,
                     substitutions: Mapping[Any, Any] | None = None) -> Certificate:
    """Check ``lhs = rhs`` (after ``substitutions``)."""
    residual = (sp.sympify(lhs) - sp.sympify(rhs)).subs(dict(substitutions or {}))
    ok = is_zero(residual)
    return Certificate(ok=ok, residual=sp.Integer(0) if ok else sp.cancel(sp.expand(residual)), identity=True)


@dataclass(frozen=True)
class Claim:
    """A step's claim as data, so that tests can mutate it and re-run the check.

    ``kind`` is "identity" (lhs = rhs) or "inequality" (lhs <= rhs); ``terms``
    is the certificate of an inequality.
    """

    step: str
    kind: str
    lhs: sp.Expr
    rhs: sp.Expr
    terms: tuple[Term, ...] = ()
    substitutions: Mapping[Any, Any] = field(default_factory=dict)

    def check(self) -> Certificate:
        """Run the certificate."""
        if self.kind == "identity":
            return certify_identity(self.lhs, self.rhs, self.substitutions)
        return certify(self.lhs, self.rhs, self.terms, self.substitutions)

    def replace_rhs(self, rhs: sp.Expr) -> Claim:
        """The same claim with another right-hand side (for mutation tests)."""
        return Claim(self.step, self.kind, self.lhs, rhs, self.terms, self.substitutions)

    def numeric_slack(self, values: Mapping[Any, float]) -> float:
        """``rhs - lhs`` at numeric values of the symbols (after substitutions)."""
        expr = (self.rhs - self.lhs).subs(dict(self.substitutions))
        return float(sp.N(expr.subs(dict(values))))


def lambdified(claim: Claim, symbols: tuple[sp.Symbol, ...]) -> Callable[..., float]:
    """A fast numeric ``rhs - lhs`` in the given symbols (for spot checks)."""
    expr = (claim.rhs - claim.lhs).subs(dict(claim.substitutions))
    return sp.lambdify(symbols, expr, modules="math")
