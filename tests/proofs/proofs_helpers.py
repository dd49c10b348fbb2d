"""Helpers for the proof-audit tests: realisable random fields and value draws for spot checks."""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import sympy as sp
from hypothesis import HealthCheck, settings
from hypothesis import strategies as st
from numpy.polynomial import Polynomial

#: for tests that keep only samples satisfying a certificate's facts (hypothesis.assume)
FILTERING = settings(suppress_health_check=[HealthCheck.filter_too_much, HealthCheck.too_slow])


def field_values(a: list[float], b: list[float], length: float) -> dict[str, float]:
    """Integrals and boundary values of p = sum a_k (z/s)^k, pdot = sum b_k (z/s)^k (k >= 1) on [0, s]."""
    scale = Polynomial([0.0, 1.0 / length])
    p = sum((ak * scale ** (k + 1) for k, ak in enumerate(a)), Polynomial([0.0]))
    pd = sum((bk * scale ** (k + 1) for k, bk in enumerate(b)), Polynomial([0.0]))
    dp = p.deriv()

    def integral(q: Polynomial) -> float:
        anti = q.integ()
        return float(anti(length) - anti(0.0))

    return {"I_pp": integral(p * p), "I_dp2": integral(dp * dp), "I_pd2": integral(pd * pd),
            "I_ppd": integral(p * pd), "v1": float(p(length)), "Pprime_s": float(dp(length)),
            "pdot_s": float(pd(length))}


FIELD_NAMES = {"I_pp", "I_dp2", "I_pd2", "I_ppd", "v1", "Pprime_s", "pdot_s"}
coefficient = st.floats(-3, 3, allow_nan=False, allow_infinity=False)
positive = st.floats(0.05, 20, allow_nan=False, allow_infinity=False)
signal = st.floats(-5, 5, allow_nan=False, allow_infinity=False)


def draw_values(data: Any, expr_symbols: set[sp.Symbol], subs: Mapping[Any, Any],
                s_max: float | None = None) -> dict[sp.Symbol, float]:
    """Draw a value for every free symbol: fields realisable, L = ln(1 + v1^2/Q), rho0 >= d^2."""
    names = {sym.name: sym for sym in expr_symbols}
    values: dict[sp.Symbol, float] = {}
    for name, sym in sorted(names.items()):
        if name in FIELD_NAMES or name in ("L", "rho0"):
            continue
        if sym.is_positive:
            hi = s_max if (name == "s" and s_max is not None) else 20
            values[sym] = data.draw(st.floats(0.05, hi, allow_nan=False), label=name)
        elif sym.is_nonnegative:
            values[sym] = data.draw(st.floats(0, 20, allow_nan=False), label=name)
        else:
            values[sym] = data.draw(signal, label=name)
    s_sym = sp.Symbol("s", positive=True)
    if names.keys() & FIELD_NAMES:
        length_expr = sp.sympify(subs.get(s_sym, s_sym)).subs(values)
        length = float(length_expr) if length_expr.is_number else data.draw(positive, label="s")
        a = data.draw(st.lists(coefficient, min_size=1, max_size=4), label="p coefficients")
        b = data.draw(st.lists(coefficient, min_size=1, max_size=4), label="pdot coefficients")
        for key, value in field_values(a, b, length).items():
            if key in names:
                values[names[key]] = value
    if "B" in names and "v1" in names:
        values[names["B"]] = math.sqrt(values[names["v1"]] ** 2 + data.draw(positive, label="B^2 - v1^2"))
    if "L" in names:
        v1 = values.get(names.get("v1"), 0.0) if "v1" in names else 0.0
        Q = values.get(names.get("Q"), 1.0) if "Q" in names else 1.0
        values[names["L"]] = math.log1p(v1 ** 2 / Q)
    if "rho0" in names:
        d = values.get(names["d"], 0.0) if "d" in names else 0.0
        values[names["rho0"]] = d ** 2 + data.draw(st.floats(0, 5), label="rho0 - d^2")
    return values


def numeric(expr: sp.Expr, values: Mapping[sp.Symbol, float]) -> float:
    return float(sp.lambdify(list(values), expr, modules="math")(*values.values()))
