"""Every `error` (and every misprint's literal reading) evaluated numerically, independently of sympy.

Integrals by scipy quadrature of the concrete functions; the PDE enters through
pddot = (T p'' - c pdot)/m, not through the audit's integration by parts.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.integrate import quad

from proofs.steps import conclusion, derivatives, design, lyapunov


def integral(f, a: float, b: float) -> float:
    return quad(f, a, b, limit=2000)[0]


def test_33_counterexample_s3() -> None:
    s = 3.0
    k = math.pi / (2 * s)
    p = lambda z: math.sin(k * z)
    dp = lambda z: k * math.cos(k * z)
    lhs = integral(lambda z: p(z) * p(z), 0, s)               # |Hc|/(beta m) with pdot = p
    rhs = s / 2 * integral(lambda z: dp(z) ** 2, 0, s) + integral(lambda z: p(z) ** 2, 0, s) / 2
    assert lhs > rhs + 0.1
    assert lyapunov.counterexample_33()["violated"]


def test_lemma2_integrated_with_constant_s_fails_beyond_pi2_over_4() -> None:
    for s in (2.6, 3.0, 10.0):
        k = math.pi / (2 * s)
        ip = integral(lambda z, k=k: math.sin(k * z) ** 2, 0, s)
        ip2 = integral(lambda z, k=k: (k * math.cos(k * z)) ** 2, 0, s)
        assert ip > s * ip2
    s = 2.4          # below pi^2/4 = 2.467 the constant s is valid for this (extremal) function
    k = math.pi / (2 * s)
    assert integral(lambda z: math.sin(k * z) ** 2, 0, s) <= s * integral(lambda z: (k * math.cos(k * z)) ** 2, 0, s)


def test_42_counterexample_s20() -> None:
    s, beta, c, m, T, chi3 = 20.0, 1.0, 1.0, 1.0, 1.0, 1.0
    k = math.pi / (2 * s)
    p = lambda z: math.sin(k * z)
    pd = lambda z: -chi3 / 2 * p(z)
    ddp = lambda z: -k * k * p(z)
    pdd = lambda z: (T * ddp(z) - c * pd(z)) / m
    hc_dot = beta * m * integral(lambda z: pd(z) ** 2 + p(z) * pdd(z), 0, s)   # d/dt beta m int p pdot
    dp_s = k * math.cos(k * s)
    bound = (-(beta * T - beta * chi3 * c * s) * integral(lambda z: (k * math.cos(k * z)) ** 2, 0, s)
             + beta * T * p(s) * dp_s + (beta * m + beta * c / chi3) * integral(lambda z: pd(z) ** 2, 0, s))
    assert hc_dot > bound + 1.0
    assert derivatives.counterexample_42()["violated"]


def test_42_alpha_literal_counterexample() -> None:
    # alpha = 0, s = 1, p = z, pdot = -z/2, all constants 1
    hc_dot = integral(lambda z: 0.25 * z * z + z * (0 - (-z / 2)), 0, 1)     # m pdot^2 + p (T p'' - c pdot)
    bound = -(1.0) * integral(lambda z: 1.0, 0, 1) + 1 * 1 * 1 + (1 + 1) * integral(lambda z: z * z / 4, 0, 1)
    assert hc_dot > bound
    assert derivatives.counterexample_42_alpha()["violated"]


def test_theorem_p2_not_bounded_by_energy() -> None:
    for n in (10, 100, 1000):
        energy = integral(lambda z, n=n: math.cos(n * z) ** 2, 0, 1)                 # int p_n'^2
        assert energy <= 0.5 + 1 / (4 * n) + 1e-12
        assert abs(-n * math.sin(n * math.pi / (2 * n))) == n               # |p_n''| at z = pi/(2n)
    assert conclusion.p2_counterexample()["unbounded curvature"]


def test_rho_is_not_a_positive_constant() -> None:
    rho0 = 0.01
    rho = lambda t: rho0 + integral(lambda u: (u * u * math.cos(u) - 1) * math.exp(-(t - u)), 0, t)
    assert rho(math.pi) < 0
    assert abs(rho(60.0)) > 1000
    assert conclusion.rho_along_path()["negative"]


def test_misprints_read_literally_fail() -> None:
    # (28): M v3 (eta eps - eps) vs M v3 (eta eps - epsbar): difference M v3 (epsbar - eps)
    M, v3, eps, epsbar = 1.0, 1.0, 2.0, 1.0
    assert M * v3 * (epsbar - eps) != 0
    assert design.step_28().status.value == "misprint"
    # (41) with z1 = 0: the chi1 term vanishes and the bound fails
    zT, k1, chi1, chi2, B, v1, P, pds = 1.0, 1.0, 1.0, 1.0, 0.12, -0.05, 0.01, 0.05
    Q = B * B - v1 * v1
    exact_cross = -zT * k1 * pds * v1 / Q - k1 * zT * v1 * P
    bound_cross = zT * k1 * pds ** 2 / (2 * chi2 * Q) + zT * k1 * chi2 * v1 ** 2 / (2 * Q) + k1 * zT * chi1 * Q * P ** 2 / 2
    assert exact_cross > bound_cross
    # (52) with z1 near B and v1 = 0: -tau1 ln(B^2/(B^2 - z1^2)) makes the bound negative
    tau1, z1 = 1.0, 0.119
    assert -tau1 * math.log(B * B / (B * B - z1 * z1)) + 0.0 < 0.0
    # (59) read literally (d uo/d uo = 1): |ub| <= uM/2 fails at ub = uM; the intended bound holds
    uM = 0.25
    assert abs(uM) > uM / 2
    w = np.linspace(-10, 10, 200001)
    assert float(np.max(np.abs(w) / np.cosh(w) ** 2)) < 0.5
