"""Hypothesis spot checks of the scalar facts and lemmas: Lemma 2, Poincare-Wirtinger, the log bound,
(35)-(36), (51), (57)-(59)."""

from __future__ import annotations

import math
from fractions import Fraction

from hypothesis import example, given, settings
from hypothesis import strategies as st
from proofs_helpers import coefficient, field_values, positive

lengths = st.floats(0.05, 30, allow_nan=False)


@given(st.lists(coefficient, min_size=1, max_size=5), lengths, st.floats(0, 1))
def test_lemma2_pointwise(a: list[float], s: float, frac: float) -> None:
    """psi(z)^2 <= z int_0^z psi'^2 <= s int_0^s psi'^2 for psi(0) = 0."""
    z = frac * s
    f = field_values(a, [0.0], s)
    from numpy.polynomial import Polynomial
    scale = Polynomial([0.0, 1.0 / s])
    p = sum((ak * scale ** (k + 1) for k, ak in enumerate(a)), Polynomial([0.0]))
    dp2 = (p.deriv() ** 2).integ()
    assert p(z) ** 2 <= z * (dp2(z) - dp2(0)) * (1 + 1e-9) + 1e-12
    assert p(z) ** 2 <= s * f["I_dp2"] * (1 + 1e-9) + 1e-12


@given(st.lists(coefficient, min_size=1, max_size=6), lengths)
def test_poincare_wirtinger(a: list[float], s: float) -> None:
    f = field_values(a, [0.0], s)
    assert f["I_pp"] <= 4 * s * s / math.pi ** 2 * f["I_dp2"] * (1 + 1e-9) + 1e-12


@given(st.floats(0, 1e6, allow_nan=False))
def test_log_bound(x: float) -> None:
    assert math.log1p(x) <= x + 1e-15


@given(st.floats(-50, 50, allow_nan=False), positive)
@example(0.7717, 1.0)
def test_tanh_facts_57_58_59(ub: float, uM: float) -> None:
    w = ub / uM
    eta = 4 / (math.exp(w) + math.exp(-w)) ** 2 if abs(w) < 300 else 0.0
    assert abs(uM * math.tanh(w)) <= uM
    assert 0 <= eta <= 1
    assert abs(ub * eta) <= uM / 2


#: exact rationals: the equality cases (frac = +-1, varpi -> 0) are part of the claim, so no tolerance
fractions = st.fractions(min_value=Fraction(1, 10 ** 6), max_value=10 ** 6, max_denominator=10 ** 6)


@given(fractions, fractions, st.fractions(Fraction(1, 1000), Fraction(999, 1000), max_denominator=10 ** 6),
       st.fractions(-1, 1, max_denominator=10 ** 6))
@example(Fraction(1), Fraction(1), Fraction(1, 2), Fraction(1))
@example(Fraction(1), Fraction(1), Fraction(1, 2), Fraction(-1))
def test_sandwich_35_36(Ha: Fraction, Hb: Fraction, varpi: Fraction, frac: Fraction) -> None:
    """(35)-(36) in exact arithmetic, including the equality cases |Hc| = varpi Hb."""
    Hc = frac * varpi * Hb                      # |Hc| <= varpi Hb, i.e. (34)
    H = Ha + Hb + Hc
    assert (1 - varpi) * Hb <= Hb + Hc <= (1 + varpi) * Hb
    sigma1, sigma2 = min(1 - varpi, Fraction(1)), max(1 + varpi, Fraction(1))
    assert sigma1 * (Ha + Hb) <= H <= sigma2 * (Ha + Hb)
    assert sigma1 == 1 - varpi and sigma2 == 1 + varpi


@given(st.floats(0, 10), st.floats(0, 1))
def test_51_disturbance_bound(D: float, frac: float) -> None:
    d = frac * D
    assert d * d <= D * D


@settings(max_examples=10)
@given(st.floats(0.1, 3), st.floats(0, 1), st.floats(0, 2), st.lists(st.floats(-2, 2), min_size=3, max_size=3),
       st.floats(0, 1))
def test_comparison_lemma_55_56(sigma: float, rho0: float, H0: float, amps: list[float], slack_amp: float) -> None:
    """Any H with Hdot = -sigma H + X(t) + rho0 - slack(t), slack >= 0, satisfies (55) and (56) with rho(t)."""
    import numpy as np
    from scipy.integrate import cumulative_trapezoid, solve_ivp

    def X(t: float) -> float:
        return amps[0] * math.sin(t) + amps[1] * math.cos(3 * t) + amps[2] * math.sin(0.5 * t)

    def slack(t: float) -> float:
        return slack_amp * (1 + math.sin(2 * t)) ** 2

    ts = np.linspace(0, 10, 4001)
    sol = solve_ivp(lambda t, h: [-sigma * h[0] + X(t) + rho0 - slack(t)], (0, 10), [H0], t_eval=ts,
                    rtol=1e-9, atol=1e-11)
    H = sol.y[0]
    Xs = np.array([X(t) for t in ts])
    J = cumulative_trapezoid(Xs * np.exp(sigma * ts), ts, initial=0.0)    # int_0^t X e^{sigma tau}
    rhs55 = H0 * np.exp(-sigma * ts) + np.exp(-sigma * ts) * J + rho0 / sigma * (1 - np.exp(-sigma * ts))
    assert np.all(H <= rhs55 + 1e-4)
    rho_t = rho0 + sigma * np.exp(-sigma * ts) * J                          # (56) with omega_x = 1
    assert np.all(H <= H0 * np.exp(-sigma * ts) + rho_t / sigma + 1e-4)


@settings(max_examples=10)
@given(st.integers(1, 30))
def test_nussbaum_24_closed_form(k: int) -> None:
    from scipy.integrate import quad
    n = math.pi / 2 + 2 * k * math.pi
    mean = quad(lambda y: y * y * math.cos(y), 0, n, limit=2000)[0] / n
    assert abs(mean - (n - 2 / n)) < 1e-6 * n
