"""The control law (7)-(25): generated gamma2 partials against sympy, and the assembly of (20)-(25)."""

from __future__ import annotations

import math

import pytest
import sympy as sp
from hypothesis import given, settings
from hypothesis import strategies as st

from sim import symbolic
from sim._gamma2 import gamma2_and_partials
from sim.control import (
    CONTROL_OUTPUTS,
    ControllerConstants,
    control_law,
    nussbaum,
    saturation,
    saturation_slope,
)

CI = settings(max_examples=60, deadline=None, derandomize=True)
CONSTS = ControllerConstants(kappa=8.0, k1=3.0, k2=1.0, k3=6.5, k4=6.5, uM=0.25, B=0.12, omega_x=1.0, T=5.0, M=2.0)


def test_generated_module_is_up_to_date() -> None:
    """Regenerating gives the committed file (with the sympy that wrote it; other versions may
    print the same expressions differently, and the numeric tests below cover them)."""
    if symbolic.generated_with() != sp.__version__:
        pytest.skip(f"generated with sympy {symbolic.generated_with()}, running {sp.__version__}")
    assert symbolic.GENERATED_PATH.read_text() == symbolic.generate_source()


def test_gamma2_depends_on_the_four_measured_quantities_only() -> None:
    free = symbolic.gamma2_expr().free_symbols
    assert free <= set(symbolic.ARGUMENTS)
    assert {symbolic.y1, symbolic.y2, symbolic.w, symbolic.wd} <= free


def _sympy_reference():
    exprs = symbolic.partials()
    return {name: sp.lambdify(symbolic.ARGUMENTS, expr, "math") for name, expr in exprs.items()}


REFERENCE = _sympy_reference()
finite = dict(allow_nan=False, allow_infinity=False)


@CI
@given(y1=st.floats(-0.119, 0.119, **finite), y2=st.floats(-2, 2, **finite), w=st.floats(-2, 2, **finite),
       wd=st.floats(-20, 20, **finite))
def test_generated_partials_match_sympy(y1: float, y2: float, w: float, wd: float) -> None:
    args = (y1, y2, w, wd, 3.0, 1.0, 6.5, 0.12, 5.0, 2.0)
    got = gamma2_and_partials(*args)
    for value, name in zip(got, ("gamma2", "dgamma2_dy1", "dgamma2_dy2", "dgamma2_dw", "dgamma2_dwd"), strict=False):
        want = REFERENCE[name](*args)
        assert value == pytest.approx(want, rel=1e-9, abs=1e-9 * (1 + abs(want)))


@CI
@given(y1=st.floats(-0.1, 0.1, **finite), y2=st.floats(-1, 1, **finite), w=st.floats(-1, 1, **finite),
       wd=st.floats(-5, 5, **finite))
def test_partials_match_finite_differences(y1: float, y2: float, w: float, wd: float) -> None:
    """An independent check of the derivatives themselves (central differences of gamma2)."""
    base = [y1, y2, w, wd]
    got = gamma2_and_partials(y1, y2, w, wd, 3.0, 1.0, 6.5, 0.12, 5.0, 2.0)
    for j in range(4):
        h = 1e-6 * max(1.0, abs(base[j]))
        up, down = list(base), list(base)
        up[j] += h
        down[j] -= h
        fd = (gamma2_and_partials(*up, 3.0, 1.0, 6.5, 0.12, 5.0, 2.0)[0]
              - gamma2_and_partials(*down, 3.0, 1.0, 6.5, 0.12, 5.0, 2.0)[0]) / (2 * h)
        assert got[1 + j] == pytest.approx(fd, rel=1e-5, abs=1e-5)


@CI
@given(ub=st.floats(-3, 3, **finite))
def test_eta_is_the_slope_of_the_saturation(ub: float) -> None:
    uM = 0.25
    h = 1e-7
    slope = (saturation(ub + h, uM) - saturation(ub - h, uM)) / (2 * h)
    assert saturation_slope(ub, uM) == pytest.approx(slope, rel=1e-6, abs=1e-9)
    r = ub / uM
    assert saturation_slope(ub, uM) == pytest.approx(4 / (math.exp(r) + math.exp(-r))**2, rel=1e-12, abs=1e-300)
    assert abs(saturation(ub, uM)) <= uM                                  # (57)
    assert 0 < saturation_slope(ub, uM) <= 1 or abs(r) > 300              # (58)
    assert abs(ub * saturation_slope(ub, uM)) <= uM / 2 + 1e-15           # (59)


def test_eta_does_not_overflow() -> None:
    assert saturation_slope(1e10, 0.25) == 0.0
    assert saturation(1e300, 0.25) == 0.25


def test_nussbaum_function() -> None:
    assert nussbaum(0.0) == 0.0
    assert nussbaum(math.pi) == pytest.approx(-math.pi**2)
    assert nussbaum(2 * math.pi) == pytest.approx(4 * math.pi**2)


@CI
@given(y1=st.floats(-0.119, 0.119, **finite), y2=st.floats(-1, 1, **finite), w=st.floats(-1, 1, **finite),
       wd=st.floats(-5, 5, **finite), wdd=st.floats(-50, 50, **finite), ub=st.floats(-1, 1, **finite),
       x=st.floats(-10, 10, **finite))
def test_control_law_assembles_20_to_25(y1, y2, w, wd, wdd, ub, x) -> None:
    out = dict(zip(CONTROL_OUTPUTS, control_law(y1, y2, w, wd, wdd, ub, x, CONSTS.as_array()), strict=False))
    c = CONSTS
    args = (y1, y2, w, wd, c.k1, c.k2, c.k3, c.B, c.T, c.M)
    g2 = REFERENCE["gamma2"](*args)
    d1, d2, dw, dwd = (REFERENCE[n](*args) for n in ("dgamma2_dy1", "dgamma2_dy2", "dgamma2_dw", "dgamma2_dwd"))
    u = c.uM * math.tanh(ub / c.uM)
    gamma1 = -c.k1 * y1 - (c.B**2 - y1**2) * w                                    # (12)
    v2 = y2 - gamma1                                                              # (8)
    v3 = u - g2                                                                   # (9)
    mu = d2 * (u - c.T * w) + c.M * d1 * y2 + c.M * dw * wd + c.M * dwd * wdd     # (20)
    eta = 4 / (math.exp(ub / c.uM) + math.exp(-ub / c.uM))**2                     # (21)
    epsbar = eta * c.kappa * ub + mu / c.M - c.k4 * v3 / c.M - v2 / c.M - d2**2 * v3 / (2 * c.M)  # (23)
    N = x**2 * math.cos(x)                                                        # (24)
    expected = {"v1": y1, "v2": v2, "v3": v3, "gamma1": gamma1, "gamma2": g2, "mu": mu, "eta": eta,
                "epsbar": epsbar, "N": N, "eps": N * epsbar, "ubdot": N * epsbar - c.kappa * ub,   # (22), (18)
                "xdot": c.omega_x * c.M * v3 * epsbar, "u": u}                                # (25), (4)
    scale = 1 + abs(epsbar) * (1 + abs(N))
    for name, want in expected.items():
        assert out[name] == pytest.approx(want, rel=1e-9, abs=1e-9 * scale), name
