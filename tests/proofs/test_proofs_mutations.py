"""Teeth: mutate a step's claim (flip a sign, drop a factor 1/2, swap s for s^2) and its check fails."""

from __future__ import annotations

import pytest
import sympy as sp

from proofs.audit import inequality_claims
from proofs.core import Claim
from proofs.steps import derivatives, design, lyapunov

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


@pytest.mark.parametrize("name", sorted(ALL))
def test_sign_flip_breaks_the_check(name: str) -> None:
    claim = ALL[name]
    n = len(terms_of(claim.rhs))
    for index in sorted({0, n // 2, n - 1}):
        assert not flip_sign(claim, index).check().ok, (name, index)


@pytest.mark.parametrize("name", sorted(ALL))
def test_dropping_a_half_breaks_the_check(name: str) -> None:
    mutated = drop_half(ALL[name])
    if mutated is None:
        pytest.skip("no factor 1/2 in this claim")
    assert not mutated.check().ok


@pytest.mark.parametrize("name", sorted(k for k, v in ALL.items() if S in v.rhs.free_symbols))
def test_s_for_s_squared_breaks_the_check(name: str) -> None:
    claim = ALL[name]
    assert not claim.replace_rhs(claim.rhs.subs(S, S ** 2)).check().ok


def test_named_mutations_fail_numerically_too() -> None:
    """Beyond the certificate: the mutated bound is actually violated at some point."""
    from proofs.symbols import B, Id2, Ip2, Ipp, Ps, T, X, beta, c, chi3, dd, g, k1, k2, k3, k4, m, v1, v2, v3
    # (30) with +d^2 replaced by -d^2: fails at d != 0, everything else 0
    mutated = design.claim_30().replace_rhs(design.claim_30().rhs - 2 * dd ** 2)
    point = {dd: 1, v1: 0, Ps: 0, X: 0, v2: 1, v3: 0, g: 0, k1: 1, k2: 1, k3: 1, k4: 1, B: 1}
    assert float((mutated.rhs - mutated.lhs).subs(point)) < 0
    # (42) with s -> s^2 in the denominator sense, i.e. the constant s/4 (a dropped factor 4): fails at s = 3
    from proofs.lemmas import eigenfunction, field_integrals
    zz = sp.Symbol("z", positive=True)
    f = field_integrals(eigenfunction(sp.Integer(3), zz), -eigenfunction(sp.Integer(3), zz) / 2, 3, zz)
    weak = derivatives.rhs_42(C_=S / 4)
    vals = {beta: 1, c: 1, m: 1, T: 1, chi3: 1, S: 3, Ip2: f["Ip2"], Id2: f["Id2"], Ipp: f["Ipp"],
            v1: f["v1"], Ps: f["P"]}
    assert float((weak - derivatives.hc_dot()).subs(vals)) < 0


def test_status_flips_when_the_constant_is_fixed() -> None:
    """(33) with the corrected constant s^2 has no counterexample at s = 3; with s it has."""
    assert lyapunov.counterexample_33()["violated"]
    cert = lyapunov.claim_33a(1, S ** 2).check()
    assert cert.unconditional
    assert not lyapunov.claim_33a(1, S).check().unconditional
