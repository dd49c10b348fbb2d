"""H of (31), its quadrature error estimate and the (54) margin on manufactured fields with known
integrals and known H'."""

from __future__ import annotations

import math

import numpy as np
import pytest

from hypothesis import given, settings
from hypothesis import strategies as st

from sim import Grid
from stabcheck.model.conditions import SHARPENED, condition_set
from stabcheck.model.constants import sigma
from stabcheck.model.params import PRESETS, Auxiliary, Design
from stabcheck.validation.cases import Case
from stabcheck.validation.lyapunov import (
    discounted_integral,
    discounted_nussbaum,
    lyapunov_functional,
    nussbaum_increments,
    quadrature_correction,
    time_derivative,
)
from stabcheck.validation.point import PointChoice
from stabcheck.validation.runner import validate_trajectory
from stabcheck.validation.simulation import RunSettings, simulate_case
from validation_helpers import synthetic_run

PLANT, GAINS = PRESETS["paper"]
AUX = Auxiliary(zeta="0.12", beta="0.2", chi1="1/3", chi2=3, chi3=40, chi4="0.32")


def sine_mode_field(dz: float, t: np.ndarray, amplitude: np.ndarray, rate: np.ndarray):
    """p = a(t) sin(pi z/(2s)) and p_t = a'(t) sin(pi z/(2s)) on the grid of spacing dz."""
    s = float(PLANT.s)
    z = np.linspace(0.0, s, int(round(s / dz)) + 1)
    phi = np.sin(math.pi * z / (2 * s))
    return z, amplitude[:, None] * phi[None, :], rate[:, None] * phi[None, :]


def exact_H(a: np.ndarray, adot: np.ndarray, v1, v2, v3) -> np.ndarray:
    """(31) with the analytic integrals of the sine mode: int phi^2 = s/2, int phi'^2 = (pi/2s)^2 s/2."""
    s, m, T, M = (float(PLANT.s), float(PLANT.m), float(PLANT.T), float(PLANT.M))
    B = float(GAINS.B)
    zeta, beta = float(AUX.zeta), float(AUX.beta)
    Ha = 0.5 * np.log(B * B / (B * B - v1 ** 2)) + 0.5 * M * v2 ** 2 + 0.5 * M * v3 ** 2
    Hb = 0.5 * zeta * m * adot ** 2 * s / 2 + 0.5 * zeta * T * a ** 2 * (math.pi / (2 * s)) ** 2 * s / 2
    Hc = beta * m * a * adot * s / 2
    return Ha + Hb + Hc


def test_H_matches_analytic_integrals_with_second_order_error(make_run):
    t = np.linspace(0.0, 1.0, 11)
    a = 0.05 * np.cos(3 * t)
    adot = -0.15 * np.sin(3 * t)
    v1, v2, v3 = 0.01 * np.sin(t), 0.2 * np.cos(t), 0.3 * np.sin(2 * t)
    errors = []
    for dz in (0.1, 0.05, 0.025, 0.0125):
        z, p, pd = sine_mode_field(dz, t, a, adot)
        traj = make_run(t, z, p, pd, {"v1": v1, "v2": v2, "v3": v3}, s=float(PLANT.s), dz=dz)
        L = lyapunov_functional(traj, PLANT, GAINS, AUX)
        errors.append(float(np.max(np.abs(L.H - exact_H(a, adot, v1, v2, v3)))))
    assert errors[-1] < 1e-6
    rates = [math.log2(e0 / e1) for e0, e1 in zip(errors, errors[1:], strict=False)]
    assert all(abs(r - 2.0) < 0.1 for r in rates), rates


def test_quadrature_correction_estimates_the_actual_error():
    """Richardson (I_h - I_2h)/3 against the analytic integrals of a sine mode: the estimate is the error
    to leading order (within 5 %) and H - dH is fourth-order accurate."""
    t = np.linspace(0.0, 1.0, 6)
    a, adot = 0.05 * np.cos(3 * t), -0.15 * np.sin(3 * t)
    zero = np.zeros_like(t)
    remaining = []
    for dz in (0.1, 0.05, 0.025):
        z, p, pd = sine_mode_field(dz, t, a, adot)
        run = make_run_static(t, z, p, pd, {"v1": zero, "v2": zero, "v3": zero}, dz)
        H = lyapunov_functional(run, PLANT, GAINS, AUX).H
        dHb, dHc = quadrature_correction(p, pd, dz, m=float(PLANT.m), T=float(PLANT.T), zeta=float(AUX.zeta),
                                         beta=float(AUX.beta))
        actual = H - exact_H(a, adot, zero, zero, zero)
        np.testing.assert_allclose(dHb + dHc, actual, rtol=0.05)
        remaining.append(float(np.max(np.abs(actual - dHb - dHc))))
    assert remaining[1] < remaining[0] / 12 and remaining[2] < remaining[1] / 12


def make_run_static(t, z, p, pd, signals, dz):
    return synthetic_run(t, z, p, pd, signals, s=float(PLANT.s), dz=dz)


@settings(max_examples=30)
@given(st.integers(3, 40), st.integers(0, 2 ** 31 - 1))
def test_quadratures_are_the_simulators(cells: int, seed: int):
    """The functional's trapezoid and cell-slope rules are sim.Grid's (the scheme's energy), on random fields."""
    rng = np.random.default_rng(seed)
    dz = 1.0 / cells
    p, pd = rng.normal(size=(3, cells + 1)), rng.normal(size=(3, cells + 1))
    grid = Grid(1.0, dz)
    run = make_run_static(np.arange(3.0), grid.z, p, pd, {"v1": np.zeros(3), "v2": np.zeros(3), "v3": np.zeros(3)},
                          dz)
    L = lyapunov_functional(run, PLANT, GAINS, AUX)
    zeta, beta, m, T = float(AUX.zeta), float(AUX.beta), float(PLANT.m), float(PLANT.T)
    np.testing.assert_allclose(L.Hb, 0.5 * zeta * m * grid.integral(pd * pd)
                               + 0.5 * zeta * T * grid.integral_of_squared_gradient(p), rtol=1e-13)
    np.testing.assert_allclose(L.Hc, beta * m * grid.integral(p * pd), rtol=1e-12, atol=1e-14)


def test_Ha_part_is_exact(make_run):
    t = np.linspace(0.0, 1.0, 5)
    zero = np.zeros_like(t)
    z, p, pd = sine_mode_field(0.05, t, zero, zero)
    v1 = np.array([0.0, 0.05, 0.1, 0.119, -0.11])
    traj = make_run(t, z, p, pd, {"v1": v1, "v2": zero + 1.0, "v3": zero}, s=1.0, dz=0.05)
    L = lyapunov_functional(traj, PLANT, GAINS, AUX)
    np.testing.assert_allclose(L.Ha, 0.5 * np.log(0.0144 / (0.0144 - v1 ** 2)) + 1.0, rtol=1e-14)
    np.testing.assert_array_equal(L.Hb, 0.0)


def _decaying_case(make_run, h: float, lam: float = 0.8, nussbaum: bool = True):
    """a(t) = 0.05 e^{-lam t}: H = 1 + K a^2 on the grid; x = 1 - cos t (x' = sin t), eta = 1.

    The controller signals obey the identity the validator uses, eta N x'/omega_x = M v3 (u' + kappa eta ub):
    v3 = 1 (Ha = M/2 = 1), ub = 0 and u = F(x)/M with F the antiderivative of N.
    """
    t = np.arange(0.0, 4.0 + h / 2, h)
    a = 0.05 * np.exp(-lam * t)
    z, p, pd = sine_mode_field(0.05, t, a, -lam * a)
    zero = np.zeros_like(t)
    x = 1.0 - np.cos(t) if nussbaum else zero
    xdot = np.sin(t) if nussbaum else zero
    F = x * x * np.sin(x) + 2 * x * np.cos(x) - 2 * np.sin(x)
    v3 = zero + 1.0 if nussbaum else zero
    traj = make_run(t, z, p, pd, {"v1": zero, "v2": zero, "v3": v3, "eta": zero + 1.0, "ub": zero,
                                         "u": F / float(PLANT.M), "x": x, "N": x * x * np.cos(x), "xdot": xdot},
                           s=1.0, dz=0.05)
    return t, traj


def test_time_derivative_error_estimate_bounds_the_actual_error(make_run):
    for h in (0.02, 0.01):
        t, traj = _decaying_case(make_run, h)
        H = lyapunov_functional(traj, PLANT, GAINS, AUX).H
        dH, err = time_derivative(t, H)
        actual = np.abs(dH - (-1.6 * (H - 1.0)))
        interior = slice(2, -2)
        assert np.all(actual[interior] <= 1.5 * err[interior] + 1e-15)
        assert np.all(actual[interior] >= 0.5 * err[interior] - 1e-15)


def _exact_interval_margins(t, H0, lam, sg, r0, nussbaum=True, offset=0.0):
    """(54) averaged over each [t_k, t_k+1] with exact integrals (scipy quad for the Nussbaum term).

    H(t) = offset + (H0 - offset) e^{-2 lam t}.
    """
    from scipy.integrate import quad

    out = []
    K = H0 - offset
    for t0, t1 in zip(t[:-1], t[1:], strict=False):
        h = t1 - t0
        H_a, H_b = K * math.exp(-2 * lam * t0), K * math.exp(-2 * lam * t1)
        mean_H = offset + (H_a - H_b) / (2 * lam * h)
        if nussbaum:
            g = quad(lambda tau: ((1 - math.cos(tau)) ** 2 * math.cos(1 - math.cos(tau)) - 1) * math.sin(tau),
                     t0, t1, epsabs=1e-14, epsrel=1e-13)[0] / h
        else:
            g = 0.0
        out.append(-((H_b - H_a) / h + sg * mean_H - g - r0))
    return np.array(out)


def test_54_margin_on_a_synthetic_case_with_known_derivative(make_run):
    design = Design(PLANT, GAINS)
    v = condition_set("sharpened").values(PLANT, GAINS, AUX, exact=False)
    choice = PointChoice(SHARPENED, AUX, "given")
    sg, r0 = float(sigma(v)), float(v.D) ** 2
    gaps = []
    for h in (0.02, 0.01):
        t, traj = _decaying_case(make_run, h)
        H = lyapunov_functional(traj, PLANT, GAINS, AUX).H
        exact = _exact_interval_margins(t, float(H[0]), 0.8, sg, r0, offset=1.0)
        result = validate_trajectory(traj, design, choice)
        c54 = result.check("(54)")
        computed = result.margins["(54)"]
        # every interval's margin lies within its error estimate of the exact interval average
        assert np.all(np.abs(computed.margin - exact) <= computed.error + 1e-13)
        assert np.max(np.abs(computed.margin - exact)) <= sg * float(H[0] - 1.0) * (1.6 * h) ** 2 / 12 * 1.01 + 1e-9
        # the Nussbaum term of this manufactured case makes (54) fail on part of the horizon, by far more
        # than the error estimates: a violation candidate (undecided until refined), never "holds"
        assert exact.min() < -100 * computed.error.max()
        assert c54.candidate and c54.verdict == "undecided" and c54.margin < -c54.error_estimate
        assert c54.margin == pytest.approx(float(computed.margin[np.argmin(computed.margin + computed.error)]))
        assert computed.t.shape == exact.shape
        # the averaged form tends to the pointwise (54) margin at the midpoints
        tm = 0.5 * (t[1:] + t[:-1])
        Hm = (float(H[0]) - 1.0) * np.exp(-1.6 * tm)
        xm = 1 - np.cos(tm)
        pointwise = -(-1.6 * Hm + sg * (Hm + 1.0) - (xm * xm * np.cos(xm) - 1) * np.sin(tm) - r0)
        gaps.append(float(np.max(np.abs(exact - pointwise))))
    assert gaps[1] < gaps[0] / 3.5          # second order at the midpoints


def test_54_detects_a_violation_of_known_size(make_run):
    """With lam < sigma/2 the decay is slower than (54) allows and rho0 = 0: a violation of known size."""
    design = Design(PLANT.replace(D=0), GAINS)
    choice = PointChoice(SHARPENED, AUX, "given")
    v = condition_set("sharpened").values(PLANT, GAINS, AUX, exact=False)
    lam = 0.05
    assert 2 * lam < float(sigma(v))
    t, traj = _decaying_case(make_run, 0.01, lam=lam, nussbaum=False)
    H = lyapunov_functional(traj, PLANT, GAINS, AUX).H
    exact = _exact_interval_margins(t, float(H[0]), lam, float(sigma(v)), 0.0, nussbaum=False)
    c54 = validate_trajectory(traj, design, choice).check("(54)")
    assert exact.min() < 0
    # a violation beyond its error estimate on one run is a candidate: undecided until refinement confirms it
    assert c54.candidate and c54.verdict == "undecided" and c54.margin < -c54.error_estimate
    assert c54.margin == pytest.approx(exact.min(), rel=1e-4)


def test_discounted_integral_exact_for_constant_integrand():
    t = np.linspace(0.0, 5.0, 501)
    J, err = discounted_integral(t, np.ones_like(t), 0.7)
    np.testing.assert_allclose(J, (1 - np.exp(-0.7 * t)) / 0.7, rtol=1e-4, atol=1e-12)
    J2, err2 = discounted_integral(t, np.cos(t), 0.5)
    exact = (0.5 * np.cos(t) + np.sin(t) - 0.5 * np.exp(-0.5 * t)) / (0.25 + 1.0)
    actual = np.abs(J2 - exact)
    assert actual.max() < 2e-5                       # second order: h^2 = 1e-4
    assert np.all(actual[2::2] <= 1.5 * err2[2::2]) and np.all(actual[2::2] >= 0.5 * err2[2::2])


def test_discounted_nussbaum_exact_for_constant_increments():
    """Constant increments c per interval h: J(t_k) = c sum_j e^{-r (t_k - (j + 1/2) h)}, a geometric sum."""
    h, r, c = 0.01, 0.7, 0.3
    t = np.arange(0.0, 5.0 + h / 2, h)
    J, err = discounted_nussbaum(t, np.full(t.size - 1, c), np.zeros(t.size - 1), r)
    k = np.arange(t.size)
    exact = c * math.exp(-r * h / 2) * (1 - np.exp(-r * h * k)) / (1 - math.exp(-r * h))
    np.testing.assert_allclose(J, exact, rtol=1e-12, atol=1e-15)
    # the weight's variation, (r h)^2/8 of each increment, discounted like the increments themselves
    np.testing.assert_allclose(err, (r * h) ** 2 / 8 * J / math.exp(-r * h / 2), rtol=1e-12, atol=1e-18)


def test_the_two_nussbaum_quadratures_agree_on_a_resolved_run():
    """On a gentle run the u-form and the x-form of the Nussbaum integral agree within their bounds."""
    vector = [0.0] * 24
    vector[5], vector[6] = 0.05, 1.0          # a small initial velocity (ramp), nothing else
    case = Case.from_vector(vector)
    traj = simulate_case(Design(PLANT, GAINS), case, RunSettings(t_end=2.0))
    assert traj.stop_reason == "completed"
    M, kappa = float(PLANT.M), float(GAINS.kappa)
    gu, eu = nussbaum_increments(traj, "u", M=M, kappa=kappa)
    gx, ex = nussbaum_increments(traj, "x", M=M, kappa=kappa)
    assert np.max(np.abs(np.cumsum(gu))) > 1e-6          # not trivially zero
    assert np.all(np.abs(np.cumsum(gu - gx)) <= np.cumsum(eu + ex) * 1.01 + 1e-12)
