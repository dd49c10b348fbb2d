"""H of (31) and the (54) margin on manufactured fields with known integrals and known H'."""

from __future__ import annotations

import math

import numpy as np
import pytest

from stabcheck.model.conditions import condition_set
from stabcheck.model.constants import sigma
from stabcheck.model.params import PRESETS, Auxiliary, Design
from stabcheck.validation.validate import (
    PointChoice,
    discounted_integral,
    lyapunov_functional,
    time_derivative,
    validate_trajectory,
)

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


def test_H_matches_analytic_integrals_with_second_order_error(make_trajectory):
    t = np.linspace(0.0, 1.0, 11)
    a = 0.05 * np.cos(3 * t)
    adot = -0.15 * np.sin(3 * t)
    v1, v2, v3 = 0.01 * np.sin(t), 0.2 * np.cos(t), 0.3 * np.sin(2 * t)
    errors = []
    for dz in (0.1, 0.05, 0.025, 0.0125):
        z, p, pd = sine_mode_field(dz, t, a, adot)
        traj = make_trajectory(t, z, p, pd, {"v1": v1, "v2": v2, "v3": v3}, s=float(PLANT.s), dz=dz)
        L = lyapunov_functional(traj, PLANT, GAINS, AUX)
        errors.append(float(np.max(np.abs(L.H - exact_H(a, adot, v1, v2, v3)))))
    assert errors[-1] < 1e-6
    rates = [math.log2(e0 / e1) for e0, e1 in zip(errors, errors[1:], strict=False)]
    assert all(abs(r - 2.0) < 0.1 for r in rates), rates


def test_Ha_part_is_exact(make_trajectory):
    t = np.linspace(0.0, 1.0, 5)
    zero = np.zeros_like(t)
    z, p, pd = sine_mode_field(0.05, t, zero, zero)
    v1 = np.array([0.0, 0.05, 0.1, 0.119, -0.11])
    traj = make_trajectory(t, z, p, pd, {"v1": v1, "v2": zero + 1.0, "v3": zero}, s=1.0, dz=0.05)
    L = lyapunov_functional(traj, PLANT, GAINS, AUX)
    np.testing.assert_allclose(L.Ha, 0.5 * np.log(0.0144 / (0.0144 - v1 ** 2)) + 1.0, rtol=1e-14)
    np.testing.assert_array_equal(L.Hb, 0.0)


def _decaying_case(make_trajectory, h: float, lam: float = 0.8, nussbaum: bool = True):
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
    traj = make_trajectory(t, z, p, pd, {"v1": zero, "v2": zero, "v3": v3, "eta": zero + 1.0, "ub": zero,
                                         "u": F / float(PLANT.M), "x": x, "N": x * x * np.cos(x), "xdot": xdot},
                           s=1.0, dz=0.05)
    return t, traj


def test_time_derivative_error_estimate_bounds_the_actual_error(make_trajectory):
    for h in (0.02, 0.01):
        t, traj = _decaying_case(make_trajectory, h)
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


def test_54_margin_on_a_synthetic_case_with_known_derivative(make_trajectory):
    design = Design(PLANT, GAINS)
    v = condition_set("sharpened").values(PLANT, GAINS, AUX, exact=False)
    choice = PointChoice("sharpened", AUX, "given")
    sg, r0 = float(sigma(v)), float(v.D) ** 2
    gaps = []
    for h in (0.02, 0.01):
        t, traj = _decaying_case(make_trajectory, h)
        H = lyapunov_functional(traj, PLANT, GAINS, AUX).H
        exact = _exact_interval_margins(t, float(H[0]), 0.8, sg, r0, offset=1.0)
        result = validate_trajectory(traj, design, choice)
        c54 = result.check("(54)")
        computed = result.series["margin:(54)"]
        assert c54.margin == pytest.approx(exact.min(), abs=3 * c54.error_estimate + 1e-13)
        assert abs(c54.margin - exact.min()) <= sg * float(H[0] - 1.0) * (1.6 * h) ** 2 / 12 * 1.01 + 1e-9
        assert c54.worst_time == pytest.approx(0.5 * (t[1:] + t[:-1])[np.argmin(exact)], abs=2 * h)
        assert c54.verdict == ("holds" if exact.min() >= 0 else "violated")
        assert computed.shape == exact.shape
        # the averaged form tends to the pointwise (54) margin at the midpoints
        tm = 0.5 * (t[1:] + t[:-1])
        Hm = (float(H[0]) - 1.0) * np.exp(-1.6 * tm)
        xm = 1 - np.cos(tm)
        pointwise = -(-1.6 * Hm + sg * (Hm + 1.0) - (xm * xm * np.cos(xm) - 1) * np.sin(tm) - r0)
        gaps.append(float(np.max(np.abs(exact - pointwise))))
    assert gaps[1] < gaps[0] / 3.5          # second order at the midpoints


def test_54_detects_a_violation_of_known_size(make_trajectory):
    """With lam < sigma/2 the decay is slower than (54) allows and rho0 = 0: a violation of known size."""
    design = Design(PLANT.replace(D=0), GAINS)
    choice = PointChoice("sharpened", AUX, "given")
    v = condition_set("sharpened").values(PLANT, GAINS, AUX, exact=False)
    lam = 0.05
    assert 2 * lam < float(sigma(v))
    t, traj = _decaying_case(make_trajectory, 0.01, lam=lam, nussbaum=False)
    H = lyapunov_functional(traj, PLANT, GAINS, AUX).H
    exact = _exact_interval_margins(t, float(H[0]), lam, float(sigma(v)), 0.0, nussbaum=False)
    c54 = validate_trajectory(traj, design, choice).check("(54)")
    assert exact.min() < 0
    assert c54.verdict == "violated"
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


def test_the_two_nussbaum_quadratures_agree_on_a_resolved_run():
    """On a gentle run the u-form and the x-form of the Nussbaum integral agree within their bounds."""
    from stabcheck.validation.cases import Case
    from stabcheck.validation.validate import RunSettings, nussbaum_increments, simulate_case

    vector = [0.0] * 24
    vector[5], vector[6] = 0.05, 1.0          # a small initial velocity (ramp), nothing else
    case = Case.from_vector(vector)
    traj = simulate_case(Design(PLANT, GAINS), case, RunSettings(t_end=2.0))
    assert traj.stop_reason == "completed"
    gu, eu = nussbaum_increments(traj, "u")
    gx, ex = nussbaum_increments(traj, "x")
    assert np.max(np.abs(np.cumsum(gu))) > 1e-6          # not trivially zero
    assert np.all(np.abs(np.cumsum(gu - gx)) <= np.cumsum(eu + ex) * 1.01 + 1e-12)
