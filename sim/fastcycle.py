"""The fast Nussbaum cycle with the plant frozen: invariant, slaved command and cycle means.

With the plant's boundary values frozen, the controller states of (18) and (25) obey

    ub' = N(x) eps_bar - kappa ub,        x' = omega_x M v3 eps_bar,       v3 = uo(ub) - gamma2,

and, whatever eps_bar (23) is, the function

    S = G(ub) - P(x) / (omega_x M),   G(ub) = uM^2 log cosh(ub/uM) - gamma2 ub,
                                      P(x) = x^2 sin x + 2 x cos x - 2 sin x,

(G' = v3, P' = N (24)) changes only through kappa and through the motion of gamma2:

    S' = v3 ub' - N x' / (omega_x M) - ub gamma2' = -kappa ub v3 - ub gamma2'.        (*)

The tip accelerates with the input, p_tt(s) = (u + ...)/M_tip, so gamma2' contains a part
proportional to u: gamma2' = c_u u + r, with c_u = (dgamma2/dy2 + dgamma2/dwd 3/(2 dz)) / M_tip
(p_t'(s) is the one-sided slope, whose tip weight is 3/(2 dz)) and r the rest (no u).  Because
ub u = |ub| uM tanh(|ub|/uM) >= 0, the term -c_u ub u of (*) never averages out: it is a
secular drift of S of the size of |ub|, which the plant's response inside one fast cycle
produces (a tip velocity of order 1e-12 m/s times a command of order 1e20).

When |gamma2| > uM, v3 has one sign, G is strictly monotone and convex, and the command is a
function of the phase: ub = G^{-1}(S + P(x)/(omega_x M)) (:func:`command_from_level`).  For
|x| >> 1 one turn of x (2 pi) changes x^2 by a relative 4 pi/|x|, so a cycle is parameterised
by theta = x mod 2 pi with the amplitude frozen:

    P = (x^2 - 2) sin theta + 2 x cos theta = R sin(theta + phi),    N = x^2 cos theta.

:func:`cycle_means` returns the time means over one cycle (time weight d theta / |x'|) of
the input u, of S' from (*), of x', ub and the other controller signals, by Gauss-Legendre
quadrature on the pieces between the zeros of ub (where u switches sign; there ub has a kink
|ub| and u a layer of width uM |gamma2| / R in theta).

Plant data (:data:`PLANT_DATA`) are the frozen boundary values and gamma2 with its partial
derivatives: see :func:`plant_data`.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit
from numpy.typing import NDArray

from ._gamma2 import gamma2_and_partials

__all__ = ["PLANT_DATA", "CYCLE_MEANS", "g_function", "command_from_level", "nussbaum_integral", "plant_data",
           "cycle_means", "gauss_legendre", "LOG2", "locked_input", "CYCLE_OK", "CYCLE_V3_CAN_VANISH",
           "CYCLE_X_STOPS", "level_rates", "command_rates", "ros2_step", "rk4_level_step",
           "sample_phase"]

LOG2 = math.log(2.0)
CYCLE_OK = 0
CYCLE_V3_CAN_VANISH = 1
CYCLE_X_STOPS = 2

#: Entries of the plant-data array of :func:`plant_data`, in order.
PLANT_DATA = ("y1", "y2", "w", "wd", "wdd_rest", "wdd_per_u", "gamma1", "v2", "gamma2", "dgamma2_dy1",
              "dgamma2_dy2", "dgamma2_dw", "dgamma2_dwd", "c_u", "r_slow")
PD = {name: j for j, name in enumerate(PLANT_DATA)}

#: Entries returned by :func:`cycle_means`, in order (time means over one fast cycle, except
#: ``period`` [s], ``x_rate_min`` and ``x_rate_max`` (the extremes of x' on the cycle) and
#: ``amplitude`` (R of P/(omega_x M)).
CYCLE_MEANS = ("u", "S_rate", "x_rate", "ub", "abs_ub", "eta", "epsbar", "N", "eps", "ubdot", "v3", "mu",
               "period", "x_rate_min", "x_rate_max", "amplitude", "positive_fraction")
CM = {name: j for j, name in enumerate(CYCLE_MEANS)}


def gauss_legendre(count: int) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Gauss-Legendre nodes and weights on [0, 1]."""
    nodes, weights = np.polynomial.legendre.leggauss(count)
    return 0.5 * (nodes + 1.0), 0.5 * weights


@njit(cache=True)
def _log_cosh(r: float) -> float:
    a = abs(r)
    return a + math.log1p(math.exp(-2.0 * a)) - LOG2


@njit(cache=True)
def g_function(ub: float, gamma2: float, uM: float) -> float:
    """G(ub) = integral of v3 d ub = uM^2 log cosh(ub/uM) - gamma2 ub (v3 (9) with u = uo(ub) (4))."""
    return uM * uM * _log_cosh(ub / uM) - gamma2 * ub


@njit(cache=True)
def nussbaum_integral(x: float) -> float:
    """P(x) = integral_0^x N = x^2 sin x + 2 x cos x - 2 sin x, N(x) = x^2 cos x (24)."""
    s = math.sin(x)
    return x * x * s + 2.0 * x * math.cos(x) - 2.0 * s


@njit(cache=True)
def _inverse_increasing(level: float, gamma2: float, uM: float) -> float:
    """The root of G(ub) = level for gamma2 <= -uM (G increasing and convex).

    Start from the root of the asymptote L(ub) = sigma uM ub - uM^2 log 2 - gamma2 ub, which lies
    below G everywhere, so the start is right of the root and Newton's iterates decrease
    monotonically to it.
    """
    if level == 0.0:
        return 0.0
    sigma = 1.0 if level > 0.0 else -1.0
    ub = (level + uM * uM * LOG2) / (sigma * uM - gamma2)
    for _ in range(100):
        slope = uM * math.tanh(ub / uM) - gamma2
        step = (g_function(ub, gamma2, uM) - level) / slope
        # exact iterates decrease monotonically: a step that does not is rounding, and ends it
        if step <= 4e-16 * abs(ub):
            if step > 0.0:
                ub -= step
            break
        ub -= step
    return ub


@njit(cache=True)
def command_from_level(level: float, gamma2: float, uM: float) -> float:
    """ub with G(ub) = level, for |gamma2| > uM (G strictly monotone); NaN otherwise.

    Uses G(ub; gamma2) = G(-ub; -gamma2) for gamma2 >= uM.
    """
    if gamma2 <= -uM:
        return _inverse_increasing(level, gamma2, uM)
    if gamma2 >= uM:
        return -_inverse_increasing(level, -gamma2, uM)
    return math.nan


@njit(cache=True)
def plant_data(y1: float, y2: float, w: float, wd: float, ac0: float, ac1: float, ac2: float, ap2: float,
               v0: float, v1: float, v2: float, dz: float, mass_tip: float, consts: NDArray[np.float64],
               out: NDArray[np.float64]) -> None:  # pragma: no cover - compiled
    """Fill ``out`` (:data:`PLANT_DATA`) from the boundary values at one instant.

    ac0, ac1, ac2 are the model accelerations of the last three nodes without the input u as
    the controller's estimate sees them, ap2 the tip's with the true disturbance (the other two
    do not contain d), v0, v1, v2 the velocities of the last three nodes.  Then p_tt'(s)
    estimated by the controller is wdd_rest + wdd_per_u u (the tip acceleration gains
    u / M_tip), and gamma2' = c_u u + r_slow along the semi-discrete model (module docstring).
    """
    k1 = consts[1]
    k2 = consts[2]
    k3 = consts[3]
    B = consts[6]
    T = consts[8]
    M = consts[9]
    inv_2dz = 0.5 / dz
    g2, g_y1, g_y2, g_w, g_wd = gamma2_and_partials(y1, y2, w, wd, k1, k2, k3, B, T, M)
    gamma1 = -k1 * y1 - (B * B - y1 * y1) * w
    wdd_rest = (3.0 * ac2 - 4.0 * ac1 + ac0) * inv_2dz
    wdd_per_u = 3.0 * inv_2dz / mass_tip
    slope_v = (3.0 * v2 - 4.0 * v1 + v0) * inv_2dz
    slope_a = (3.0 * ap2 - 4.0 * ac1 + ac0) * inv_2dz
    out[0] = y1
    out[1] = y2
    out[2] = w
    out[3] = wd
    out[4] = wdd_rest
    out[5] = wdd_per_u
    out[6] = gamma1
    out[7] = y2 - gamma1
    out[8] = g2
    out[9] = g_y1
    out[10] = g_y2
    out[11] = g_w
    out[12] = g_wd
    out[13] = (g_y2 + g_wd * 3.0 * inv_2dz) / mass_tip
    out[14] = g_y1 * y2 + g_y2 * ap2 + g_w * slope_v + g_wd * slope_a


@njit(cache=True)
def _fast_point(ub: float, pd: NDArray[np.float64], consts: NDArray[np.float64]) -> tuple:
    """u, eta, v3, mu, eps_bar, x', S' of (4), (9), (20), (21), (23), (25), (*) at one command
    (:func:`_shifted_point` unshifted, and S')."""
    u, eta, v3, mu, epsbar, xdot, _ = _shifted_point(ub, pd, consts, 0.0, 0.0)
    sdot = -consts[0] * ub * v3 - ub * (pd[13] * u + pd[14])
    return u, eta, v3, mu, epsbar, xdot, sdot


@njit(cache=True)
def cycle_means(S: float, x: float, pd: NDArray[np.float64], consts: NDArray[np.float64],
                nodes: NDArray[np.float64], weights: NDArray[np.float64],
                out: NDArray[np.float64]) -> int:  # pragma: no cover - compiled
    """Time means over one fast cycle at the level S and amplitude x (:data:`CYCLE_MEANS`).

    Returns CYCLE_OK, or (leaving ``out`` undefined) a code for a cycle this averaging does not
    cover: CYCLE_V3_CAN_VANISH (|gamma2| <= uM: v3 can vanish, G is not invertible, the
    Nussbaum gain can lock) or CYCLE_X_STOPS (x' vanishes or changes sign on the cycle).
    """
    kappa = consts[0]
    uM = consts[5]
    omega_x = consts[7]
    M = consts[9]
    gamma2 = pd[8]
    if not abs(gamma2) > uM:
        return CYCLE_V3_CAN_VANISH
    scale = 1.0 / (omega_x * M)
    A = (x * x - 2.0) * scale
    Bc = 2.0 * x * scale
    R = math.hypot(A, Bc)
    phi = math.atan2(Bc, A)
    # pieces in psi = theta + phi between the zeros of Q = S + R sin(psi)
    if R > abs(S):
        a = math.asin(S / R)
        p0 = -a
        p1 = math.pi + a
        p2 = 2.0 * math.pi - a
    else:
        p0 = 0.0
        p1 = math.pi
        p2 = 2.0 * math.pi
    for j in range(out.shape[0]):
        out[j] = 0.0
    time = 0.0
    xmin = math.inf
    xmax = -math.inf
    pos = 0.0
    for piece in range(2):
        lo = p0 if piece == 0 else p1
        hi = p1 if piece == 0 else p2
        span = hi - lo
        for q in range(nodes.shape[0]):
            psi = lo + span * nodes[q]
            level = S + R * math.sin(psi)
            ub = command_from_level(level, gamma2, uM)
            u, eta, v3, mu, epsbar, xdot, sdot = _fast_point(ub, pd, consts)
            if xdot < xmin:
                xmin = xdot
            if xdot > xmax:
                xmax = xdot
            if xdot == 0.0 or not math.isfinite(xdot):
                return CYCLE_X_STOPS
            wt = span * weights[q] / abs(xdot)
            time += wt
            N = x * x * math.cos(psi - phi)
            out[0] += wt * u
            out[1] += wt * sdot
            out[2] += wt * xdot
            out[3] += wt * ub
            out[4] += wt * abs(ub)
            out[5] += wt * eta
            out[6] += wt * epsbar
            out[7] += wt * N
            out[8] += wt * N * epsbar
            out[9] += wt * (N * epsbar - kappa * ub)
            out[10] += wt * v3
            out[11] += wt * mu
            if ub > 0.0:
                pos += wt
    if not (xmin > 0.0 or xmax < 0.0):
        return CYCLE_X_STOPS
    for j in range(12):
        out[j] /= time
    out[12] = time
    out[13] = xmin
    out[14] = xmax
    out[15] = R
    out[16] = pos / time
    return CYCLE_OK


@njit(cache=True)
def _locked_residual(r: float, pd: NDArray[np.float64], consts: NDArray[np.float64], N: float) -> tuple:
    """eps_bar - kappa ub / N at u = r uM (ub = uM artanh r): zero where ub' = N eps_bar - kappa ub = 0."""
    uM = consts[5]
    kappa = consts[0]
    if r >= 1.0 or r <= -1.0:
        ub = math.copysign(math.inf, r)
        u = math.copysign(uM, r)
        eta = 0.0
        eta_ub = 0.0
        tail = 0.0
    else:
        ub = uM * math.atanh(r)
        u = r * uM
        eta = 1.0 - r * r
        eta_ub = eta * ub
        tail = kappa * ub / N
    k4 = consts[4]
    omega_x = consts[7]
    T = consts[8]
    M = consts[9]
    v3 = u - pd[8]
    wdd = pd[4] + pd[5] * u
    mu = pd[10] * (u - T * pd[2]) + M * pd[9] * pd[1] + M * pd[11] * pd[3] + M * pd[12] * wdd
    epsbar = kappa * eta_ub + mu / M - k4 * v3 / M - pd[7] / M - pd[10] * pd[10] * v3 / (2.0 * M)
    return epsbar - tail, u, ub, eta, v3, mu, epsbar, omega_x * M * v3 * epsbar


@njit(cache=True)
def locked_input(pd: NDArray[np.float64], consts: NDArray[np.float64], N: float) -> tuple:  # pragma: no cover
    """The input of the locked Nussbaum gain: x frozen with N(x) = N > 0, ub on its slow manifold.

    With N of order 1e21, ub' = N eps_bar - kappa ub relaxes at the rate N |d eps_bar/d ub|
    (about 1e26 /s), so ub sits where eps_bar = kappa ub / N: an equation in u = uo(ub) whose
    left side decreases in u (the term -(dgamma2/dy2)^2 v3 / (2M) dominates).  Solved by
    bisection in r = u/uM on (-1, 1).  Returns (ok, u, ub, eta, v3, mu, eps_bar, x', relaxation
    rate); ok is False when the root is not inside (-1, 1) (the lock needs |u| < uM).
    """
    lo = -1.0
    hi = 1.0
    f_lo = _locked_residual(lo, pd, consts, N)[0]
    f_hi = _locked_residual(hi, pd, consts, N)[0]
    if not (f_lo > 0.0 and f_hi < 0.0):
        return False, math.nan, math.nan, math.nan, math.nan, math.nan, math.nan, math.nan, math.nan
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        if mid == lo or mid == hi:
            break
        if _locked_residual(mid, pd, consts, N)[0] > 0.0:
            lo = mid
        else:
            hi = mid
    r = 0.5 * (lo + hi)
    f, u, ub, eta, v3, mu, epsbar, xdot = _locked_residual(r, pd, consts, N)
    # d eps_bar / d ub at the root: eta * d eps_bar / d u (finite difference in r, relative 1e-7)
    h = 1e-7 * max(1.0 - abs(r), 1e-12)
    f2 = _locked_residual(r - h, pd, consts, N)[0]
    deps_du = (f - f2) / (h * consts[5])
    relax = N * eta * abs(deps_du)
    return True, u, ub, eta, v3, mu, epsbar, xdot, relax


@njit(cache=True)
def _shifted_point(ub: float, pd: NDArray[np.float64], consts: NDArray[np.float64], dg2: float,
                   dy2: float) -> tuple:
    """:func:`_fast_point` with gamma2 shifted by dg2 and the tip velocity by dy2 (x', eps_bar, u, ...)."""
    kappa = consts[0]
    k4 = consts[4]
    uM = consts[5]
    omega_x = consts[7]
    T = consts[8]
    M = consts[9]
    u = uM * math.tanh(ub / uM)
    tr = u / uM
    eta = 1.0 - tr * tr
    v3 = u - (pd[8] + dg2)
    wdd = pd[4] + pd[5] * u
    mu = pd[10] * (u - T * pd[2]) + M * pd[9] * (pd[1] + dy2) + M * pd[11] * pd[3] + M * pd[12] * wdd
    epsbar = eta * kappa * ub + mu / M - k4 * v3 / M - (pd[7] + dy2) / M - pd[10] * pd[10] * v3 / (2.0 * M)
    xdot = omega_x * M * v3 * epsbar
    deps_dub = kappa * (eta - 2.0 * tr * eta * ub / uM) + eta * (
        (pd[10] + M * pd[12] * pd[5]) / M - k4 / M - pd[10] * pd[10] / (2.0 * M))
    return u, eta, v3, mu, epsbar, xdot, deps_dub


@njit(cache=True)
def level_rates(S: float, x: float, q: float, pd: NDArray[np.float64], consts: NDArray[np.float64],
                u_ref: float, mass_tip: float) -> tuple:  # pragma: no cover - compiled
    """Phase-resolved right-hand side in the level form: (ub, u, S', x', q').

    gamma2 = pd's gamma2 + c_u q, with q = int (u - u_ref) dt (the tip's velocity beyond what the
    interpolated plant data assume, times M_tip; u_ref the input they assume);
    gamma2' = c_u u + r_slow (:func:`plant_data`, the rate along the semi-discrete model) in S' of
    (*), and ub = G^{-1}(S + P(x)/(omega_x M)).  NaN rates when |gamma2| <= uM (the level form
    does not apply).
    """
    kappa = consts[0]
    uM = consts[5]
    omega_x = consts[7]
    M = consts[9]
    c_u = pd[13]
    dg2 = c_u * q
    g2 = pd[8] + dg2
    level = S + nussbaum_integral(x) / (omega_x * M)
    ub = command_from_level(level, g2, uM)
    if not math.isfinite(ub):
        return math.nan, math.nan, math.nan, math.nan, math.nan
    u, eta, v3, mu, epsbar, xdot, deps = _shifted_point(ub, pd, consts, dg2, q / mass_tip)
    sdot = -kappa * ub * v3 - ub * (pd[14] + c_u * u)
    return ub, u, sdot, xdot, u - u_ref


@njit(cache=True)
def command_rates(ub: float, x: float, q: float, pd: NDArray[np.float64], consts: NDArray[np.float64],
                  mass_tip: float, u_ref: float) -> tuple:  # pragma: no cover - compiled
    """(18), (25) with gamma2 shifted by c_u q: (ub', x', q', u, d ub'/d ub, d ub'/d x, d x'/d ub)."""
    kappa = consts[0]
    c_u = pd[13]
    dg2 = c_u * q
    u, eta, v3, mu, epsbar, xdot, deps = _shifted_point(ub, pd, consts, dg2, q / mass_tip)
    N = x * x * math.cos(x)
    dN = 2.0 * x * math.cos(x) - x * x * math.sin(x)
    ubdot = N * epsbar - kappa * ub
    omega_x = consts[7]
    M = consts[9]
    j11 = N * deps - kappa
    j12 = dN * epsbar
    j21 = omega_x * M * (eta * epsbar + v3 * deps)
    return ubdot, xdot, u - u_ref, u, j11, j12, j21


ROS2_GAMMA = 1.0 + 1.0 / math.sqrt(2.0)


@njit(cache=True)
def ros2_step(ub: float, x: float, q: float, h: float, pd0: NDArray[np.float64], pd1: NDArray[np.float64],
              consts: NDArray[np.float64], mass_tip: float, u_ref: float) -> tuple:  # pragma: no cover - compiled
    """One ROS2 step (Verwer et al. 1999; L-stable, order 2 for any Jacobian approximation) of (ub, x, q).

    The plant data are pd0 at the start and pd1 at the end of the step (linear in time); the
    Jacobian is that of (ub, x) at the start (q enters explicitly).  Returns
    (ub, x, q, int_0^h u dt by the trapezoid of the stage inputs).
    """
    g = ROS2_GAMMA
    f1, f2, f3, u0, j11, j12, j21 = command_rates(ub, x, q, pd0, consts, mass_tip, u_ref)
    a11 = 1.0 - g * h * j11
    a12 = -g * h * j12
    a21 = -g * h * j21
    det = a11 - a12 * a21
    k1u = (f1 - a12 * f2) / det
    k1x = (a11 * f2 - a21 * f1) / det
    k1q = f3
    e1, e2, e3, u1, _, _, _ = command_rates(ub + h * k1u, x + h * k1x, q + h * k1q, pd1, consts, mass_tip, u_ref)
    r1 = e1 - 2.0 * k1u
    r2 = e2 - 2.0 * k1x
    k2u = (r1 - a12 * r2) / det
    k2x = (a11 * r2 - a21 * r1) / det
    k2q = e3 - 2.0 * k1q
    ub_new = ub + h * (1.5 * k1u + 0.5 * k2u)
    x_new = x + h * (1.5 * k1x + 0.5 * k2x)
    q_new = q + h * (1.5 * k1q + 0.5 * k2q)
    return ub_new, x_new, q_new, 0.5 * h * (u0 + u1), abs(f2)


@njit(cache=True)
def rk4_level_step(S: float, x: float, q: float, h: float, pd0: NDArray[np.float64], pd_mid: NDArray[np.float64],
                   pd1: NDArray[np.float64], consts: NDArray[np.float64], u_ref: float,
                   mass_tip: float) -> tuple:  # pragma: no cover - compiled
    """One classical RK4 step of the level form (S, x, q) (:func:`level_rates`).

    Returns (S, x, q, int u dt by Simpson's rule on the stage inputs, |x'| at the start); NaN
    when a stage leaves the level form's domain.
    """
    _, ua, sa, xa, qa = level_rates(S, x, q, pd0, consts, u_ref, mass_tip)
    _, ub_, sb, xb, qb = level_rates(S + 0.5 * h * sa, x + 0.5 * h * xa, q + 0.5 * h * qa, pd_mid, consts, u_ref,
                                     mass_tip)
    _, uc, sc, xc, qc = level_rates(S + 0.5 * h * sb, x + 0.5 * h * xb, q + 0.5 * h * qb, pd_mid, consts, u_ref,
                                    mass_tip)
    _, ud, sd, xd, qd = level_rates(S + h * sc, x + h * xc, q + h * qc, pd1, consts, u_ref, mass_tip)
    S_new = S + h * (sa + 2.0 * sb + 2.0 * sc + sd) / 6.0
    x_new = x + h * (xa + 2.0 * xb + 2.0 * xc + xd) / 6.0
    q_new = q + h * (qa + 2.0 * qb + 2.0 * qc + qd) / 6.0
    return S_new, x_new, q_new, h * (ua + 2.0 * ub_ + 2.0 * uc + ud) / 6.0, abs(xa)


@njit(cache=True)
def sample_phase(S: float, x: float, pd: NDArray[np.float64], consts: NDArray[np.float64], fraction: float,
                 grid: int) -> float:  # pragma: no cover - compiled
    """The x nearest to ``x`` whose phase is met after ``fraction`` of the cycle's time.

    The phase of x is not a result of the averaged method (see :mod:`sim.fast`); where the phase
    must be resolved again it is drawn from the cycle's own time distribution (density
    1/|x'| in the phase), by inverting the cumulative time on ``grid`` points.
    """
    uM = consts[5]
    omega_x = consts[7]
    M = consts[9]
    scale = 1.0 / (omega_x * M)
    A = (x * x - 2.0) * scale
    Bc = 2.0 * x * scale
    R = math.hypot(A, Bc)
    phi = math.atan2(Bc, A)
    two_pi = 2.0 * math.pi
    weights = np.zeros(grid)
    total = 0.0
    for j in range(grid):
        psi = two_pi * (j + 0.5) / grid
        ub = command_from_level(S + R * math.sin(psi), pd[8], uM)
        xdot = _fast_point(ub, pd, consts)[5]
        weights[j] = 1.0 / max(abs(xdot), 1e-300)
        total += weights[j]
    target = fraction * total
    acc = 0.0
    psi = 0.0
    for j in range(grid):
        if acc + weights[j] >= target:
            psi = two_pi * (j + (target - acc) / weights[j]) / grid
            break
        acc += weights[j]
    theta = psi - phi
    d = theta - (x - two_pi * math.floor(x / two_pi))
    shift = d - two_pi * math.floor(d / two_pi + 0.5)   # in [-pi, pi)
    return x + shift
