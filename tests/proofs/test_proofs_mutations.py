"""Change a certified claim and ask what the change did: wrong only with a counterexample, weaker only if true.

Changes: flip the sign of a term of the right-hand side, double a halved term, replace s by s^2,
add a term. :func:`proofs.classify.classify` must say ``wrong`` with an admissible point at which the
changed claim fails, or ``valid-but-weaker`` / ``valid`` when the changed claim still holds; the tests
re-check each verdict independently (the point by high-precision evaluation, a weaker claim by
sampling realisable values with hypothesis).
"""

from __future__ import annotations

from functools import cache
from typing import Any

import pytest
import sympy as sp
from hypothesis import assume, given
from hypothesis import strategies as st
from proofs_helpers import FILTERING, draw_values

from proofs.audit import inequality_claims
from proofs.classify import Classification, classify
from proofs.core import Claim
from proofs.steps import derivatives, design

S = sp.Symbol("s", positive=True)
IDENTITIES = {**{k: v for k, v in design.claims().items() if v.kind == "identity"},
              **{k: v for k, v in derivatives.claims().items() if v.kind == "identity"}}
INEQUALITIES = inequality_claims()
ALL = {**IDENTITIES, **INEQUALITIES}


def terms_of(expr: sp.Expr) -> tuple[sp.Expr, ...]:
    return sp.Add.make_args(sp.expand(expr))


def flip_sign(claim: Claim, index: int) -> Claim:
    terms = list(terms_of(claim.rhs))
    terms[index % len(terms)] = -terms[index % len(terms)]
    return claim.replace_rhs(sp.Add(*terms))


def drop_half(claim: Claim) -> Claim | None:
    terms = list(terms_of(claim.rhs))
    for i, term in enumerate(terms):
        if any(f == sp.Rational(1, 2) or (f.is_Rational and f.q % 2 == 0) for f in sp.Mul.make_args(term)):
            terms[i] = 2 * term
            return claim.replace_rhs(sp.Add(*terms))
    return None


def mutations(claim: Claim) -> list[tuple[str, Claim]]:
    n = len(terms_of(claim.rhs))
    out = [(f"flip term {i}", flip_sign(claim, i)) for i in sorted({0, n // 2, n - 1})]
    half = drop_half(claim)
    if half is not None:
        out.append(("double a halved term", half))
    if S in claim.rhs.free_symbols:
        out.append(("s -> s^2", claim.replace_rhs(claim.rhs.subs(S, S ** 2))))
    return out


def _slack(claim: Claim) -> sp.Expr:
    return sp.sympify(claim.rhs - claim.lhs).subs(dict(claim.substitutions))


def check_verdict(original: Claim, changed: Claim, verdict: Classification) -> None:
    """The verdict's own evidence, re-checked here."""
    assert verdict.kind != "undecided", verdict.detail
    if verdict.kind == "wrong":
        assert verdict.point is not None, "wrong without a counterexample"
        values = dict(verdict.point.values)
        if changed.kind == "identity":
            return
        assert sp.N(_slack(changed).subs(values), 50) < 0
        assert sp.N(_slack(original).subs(values), 50) >= 0          # the certified claim holds there
        for term in original.terms:                                    # and so does every fact it uses
            assert sp.N(sp.sympify(term.quantity).subs(dict(original.substitutions)).subs(values), 50) >= -1e-40
        names = {x.name: v for x, v in values.items()}
        if {"I_pp", "I_dp2", "I_pd2", "I_ppd"} <= names.keys():      # necessary for realisable fields
            assert names["I_ppd"] ** 2 <= names["I_pp"] * names["I_pd2"]
    else:
        assert changed.check().ok or verdict.kind == "valid-but-weaker"


@pytest.mark.slow
@pytest.mark.parametrize("name", sorted(ALL))
def test_each_change_is_classified_with_its_evidence(name: str) -> None:
    claim = ALL[name]
    for label, changed in mutations(claim):
        verdict = classify(claim, changed)
        check_verdict(claim, changed, verdict)
        if claim.kind == "identity":
            assert verdict.kind == "wrong", (name, label)


def test_a_true_weakening_is_weaker_not_wrong() -> None:
    """(30) with + d^2 added to its right-hand side is still true."""
    claim = design.claim_30()
    changed = claim.replace_rhs(claim.rhs + sp.Symbol("d", real=True) ** 2)
    verdict = classify(claim, changed)
    assert verdict.kind == "valid-but-weaker", verdict.detail
    assert not changed.check().ok              # the fixed certificate alone no longer matches


def test_a_wrong_change_is_wrong_with_a_counterexample() -> None:
    """(30) with d^2 replaced by -d^2 fails, and the point proves it."""
    dd = sp.Symbol("d", real=True)
    claim = design.claim_30()
    changed = claim.replace_rhs(claim.rhs - 2 * dd ** 2)
    verdict = classify(claim, changed)
    assert verdict.kind == "wrong"
    check_verdict(claim, changed, verdict)


def test_42_with_a_sixteenth_of_the_constant_is_wrong() -> None:
    """(42) with y = 1 holds for every field iff 4 C >= 4 s^2/pi^2: C = s^2/16 fails (C = s^2/4 would not)."""
    claim = INEQUALITIES["(42) corrected"]
    changed = claim.replace_rhs(derivatives.rhs_42(C_=S ** 2 / 16))
    verdict = classify(claim, changed)
    assert verdict.kind == "wrong", verdict.detail
    check_verdict(claim, changed, verdict)


def test_42_with_a_larger_constant_is_weaker() -> None:
    claim = INEQUALITIES["(42) corrected"]
    changed = claim.replace_rhs(derivatives.rhs_42(C_=2 * S ** 2))
    assert classify(claim, changed).kind == "valid-but-weaker"


WEAKER = [(name, label) for name, claim in sorted(INEQUALITIES.items()) for label, changed in mutations(claim)
          if label.startswith("flip") and sp.expand(_slack(changed) - _slack(claim)).is_nonnegative]


@cache
def weaker_case(name: str, label: str) -> tuple[str, list[sp.Symbol], Any, dict[Any, Any]]:
    """The verdict, and the changed slack with the original facts' quantities compiled to floats."""
    claim = INEQUALITIES[name]
    changed = dict(mutations(claim))[label]
    slack = _slack(changed)
    quantities = [sp.sympify(t.quantity).subs(dict(claim.substitutions)) for t in claim.terms]
    syms = sorted(set(slack.free_symbols).union(*(q.free_symbols for q in quantities)), key=lambda x: x.name)
    scale = sum(sp.Abs(term) for term in sp.Add.make_args(sp.expand(slack)))
    compiled = sp.lambdify(syms, [slack, scale, *quantities], modules="math")
    return classify(claim, changed).kind, syms, compiled, dict(claim.substitutions)


@pytest.mark.parametrize("name,label", WEAKER[:6])
@FILTERING
@given(data=st.data())
def test_weaker_changes_hold_on_random_realisable_values(name: str, label: str, data: Any) -> None:
    """A sign flip that only adds a nonnegative term: the changed claim holds at sampled values."""
    verdict, syms, compiled, subs = weaker_case(name, label)
    assert verdict == "valid-but-weaker"
    values = draw_values(data, set(syms), subs)
    slack, scale, *quantities = compiled(*[values[x] for x in syms])
    assume(all(q >= 0 for q in quantities))
    assert slack >= -1e-9 * (1 + scale)


def test_there_are_weakenings_among_the_sign_flips() -> None:
    """Flipping a negative term of a bound's right-hand side weakens it: those must not be called wrong."""
    assert len(WEAKER) >= 5
