"""Every certified inequality, spot-checked numerically on random values drawn by hypothesis.

Fields are realisable (random polynomials with p(0) = 0, integrals computed exactly), the
barrier term L is ln(1 + v1^2/Q), and a sample is kept only if it satisfies the facts the
certificate assumes (so the check is of the implication the step claims).
"""

from __future__ import annotations

from collections.abc import Callable
from functools import cache
from typing import Any

import pytest
import sympy as sp
from hypothesis import assume, given
from hypothesis import strategies as st
from proofs_helpers import FILTERING, draw_values

from proofs.audit import inequality_claims
from proofs.core import Claim

CLAIMS = inequality_claims()


@cache
def compiled(name: str) -> tuple[list[sp.Symbol], Callable[..., float], list[Callable[..., float]], Any]:
    claim = CLAIMS[name]
    subs = dict(claim.substitutions)
    slack = (claim.rhs - claim.lhs).subs(subs)
    scale = (sp.Abs(claim.lhs) + sp.Abs(claim.rhs)).subs(subs)
    quantities = [t.quantity.subs(subs) for t in claim.terms]
    syms = sorted(set().union(slack.free_symbols, scale.free_symbols,
                              *[q.free_symbols for q in quantities]), key=lambda x: x.name)
    f = sp.lambdify(syms, [slack, scale], modules="math")
    qs = [sp.lambdify(syms, q, modules="math") for q in quantities]
    return syms, f, qs, subs


def spot_check(name: str, data: Any, s_max: float | None = None) -> None:
    syms, f, qs, subs = compiled(name)
    values = draw_values(data, set(syms), subs, s_max)
    args = [values[x] for x in syms]
    quantities = [q(*args) for q in qs]
    assume(all(q >= -1e-12 * (1 + abs(q)) for q in quantities))
    slack, scale = f(*args)
    assert slack >= -1e-9 * (1 + scale), (name, dict(zip(map(str, syms), args, strict=True)), slack)


@pytest.mark.parametrize("name", sorted(CLAIMS))
@FILTERING
@given(data=st.data())
def test_inequality_holds_on_random_values(name: str, data: Any) -> None:
    spot_check(name, data)


@FILTERING
@given(data=st.data())
def test_printed_33_holds_where_its_constant_is_valid(data: Any) -> None:
    """(33) with C = s spot-checked for s <= pi^2/4 (where the certificate is valid)."""
    from proofs.steps.lyapunov import claim_33a
    CLAIMS["(33) printed"] = claim_33a(1, sp.Symbol("s", positive=True))
    spot_check("(33) printed", data, s_max=float(sp.pi ** 2 / 4))


@FILTERING
@given(data=st.data())
def test_printed_42_holds_for_s_up_to_pi_squared(data: Any) -> None:
    """(42) as printed (alpha read as beta) spot-checked for s <= pi^2."""
    from proofs.steps.derivatives import claim_42_widest
    CLAIMS["(42) printed"] = claim_42_widest()
    spot_check("(42) printed", data, s_max=float(sp.pi ** 2))


def test_registry_is_certified() -> None:
    for name, claim in CLAIMS.items():
        assert isinstance(claim, Claim)
        assert claim.check().ok, name
