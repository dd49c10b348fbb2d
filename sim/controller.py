"""The controller states ub (18) and x (25): their Jacobian, the explicit step's stability limit, two integrators.

Both integrators advance (ub, x) from t^k to t^{k+1} with the plant's boundary
measurements m = (y1, y2, p'(s,t), p_t'(s,t), p_tt'(s,t)) given by the string
scheme (:mod:`sim.scheme`); the string itself is advanced by its explicit
central scheme in both cases.

The stiff part and its rates
----------------------------
With the plant frozen, f(ub, x) = (ub', x') of (18), (25) has the Jacobian

    J = [[a, b], [c, 0]],   a = N(x) d(eps_bar)/d(ub) - kappa,   b = N'(x) eps_bar,
                            c = omega_x M (eta eps_bar + v3 d(eps_bar)/d(ub)),

where u = uM tanh(ub/uM) (4), d u/d ub = eta (21), v3 = u - gamma2 (9) and, from (20), (23),

    d(eps_bar)/d(ub) = kappa (eta + ub d(eta)/d(ub))
                       + eta [ (dgamma2/dy2 + M dgamma2/dp_t' beta)/M - k4/M - (dgamma2/dy2)^2/(2M) ].

beta = d p_tt'(s,t) / du is the controller's estimate's dependence on its own input
(3/(2 dz (M + m dz/2)) for the model-based estimate, 0 for the difference).  The last
term makes a about -N(x) eta (dgamma2/dy2)^2/(2M): at the paper's initial state
(dgamma2/dy2)^2/(2M) = 5.5e5 s^-1, so wherever |N(x)| is of order one and the input is not
saturated the loop is stiff on the scale of dt = 1e-4.  (The string enters through the
measurements, whose own rates are bounded by the wave limit of :mod:`sim.scheme`.)

Sampled loop: Adams-Bashforth 2
-------------------------------
ub^{k+1} = ub^k + dt (3/2 f^k - 1/2 f^{k-1}) (forward Euler on the first step); order 2,
explicit.  For an eigenvalue lambda of J, z = dt lambda, the step's amplification is the
largest root of zeta^2 - (1 + 3z/2) zeta + z/2 = 0.  The step is refused
(:func:`ab2_spurious_rate` above :data:`SPURIOUS_RATE`) where that root grows faster than
the true mode, max(Re lambda, 0), by more than SPURIOUS_RATE per second; on the negative
real axis that is dt > 1/|lambda|.  :func:`ab2_limit` gives the largest such dt.

Continuous loop: ROS2 (linearly implicit Rosenbrock)
----------------------------------------------------
With gamma = 1 + 1/sqrt(2) and W = I - gamma dt J (J as above, at t^k)::

    W k1 = f(y^k, m^k),   W k2 = f(y^k + dt k1, m^{k+1}) - 2 k1,   y^{k+1} = y^k + dt (3 k1 + k2)/2.

Order 2 for any matrix J (a W-method: Verwer, Spee, Blom, Hundsdorfer, SIAM J. Sci. Comput.
20 (1999)), L-stable (stability function R(z) = (1 + (1 - 2 gamma) z)/(1 - gamma z)^2, R(inf) = 0),
linearly implicit: one 2x2 solve per stage.  m^{k+1} = 2 m^k - m^{k-1} (linear extrapolation,
second order; on the first step m^{k+1} = m^k, a single first-order step that leaves the global
order 2).  The L-stable damping is right for decaying stiff modes; a growing mode with
dt Re(lambda) not small is damped too, which is wrong, so the run records
max dt Re(lambda)^+ (:data:`MON_GROWTH_STEP`) and max |x'| dt (:data:`MON_PHASE_STEP`) and says
when they exceed :data:`RESOLVED_STEP`.
"""

from __future__ import annotations

import cmath
import math

import numpy as np
from numba import njit
from numpy.typing import NDArray

from .control import control_law_given_u

__all__ = ["LOOP_SAMPLED", "LOOP_CONTINUOUS", "LOOP_SAMPLED_UNCHECKED", "LOOPS", "CTRL_SIZE", "N_MON", "SPURIOUS_RATE",
           "RESOLVED_STEP",
           "SATURATION_LEVEL", "controller_jacobian", "eigenvalues_2x2", "ab2_spurious_rate", "ab2_limit",
           "initial_monitors", "ROS2_GAMMA", "MONITOR_NAMES", "close_interval"]

LOOP_SAMPLED = 0
LOOP_CONTINUOUS = 1
#: the sampled loop without the refusal: what the simulator did before it knew the controller's limit
#: (kept to show that its violations are the integrator's; never a default, not offered by the CLI)
LOOP_SAMPLED_UNCHECKED = 2
#: ``loop`` names and their kernel codes
LOOPS = {"sampled": LOOP_SAMPLED, "continuous": LOOP_CONTINUOUS, "sampled_unchecked": LOOP_SAMPLED_UNCHECKED}

#: ROS2's gamma (L-stable choice)
ROS2_GAMMA = 1.0 + 1.0 / math.sqrt(2.0)
#: spurious growth [1/s] of the explicit step beyond which it is refused
SPURIOUS_RATE = 1.0
#: below dt |lambda| = PREFILTER the explicit step's spurious growth is < 1e-6 per step: not evaluated
PREFILTER = 0.05
#: a continuous run is resolved while max |x'| dt and max dt Re(lambda)^+ stay below this
RESOLVED_STEP = 0.1
#: |u| >= SATURATION_LEVEL uM counts as saturated
SATURATION_LEVEL = 0.99
#: levels between evaluations of the explicit limit in a continuous run (a report, not a check)
LIMIT_EVERY = 64

# controller state: ub, x, ub'(t^{k-1}), x'(t^{k-1}), p_t'(s,t^{k-1}), have_previous, m^{k-1} (5 values)
CTRL_UB = 0
CTRL_X = 1
CTRL_HAVE_PREV = 5
CTRL_M_PREV = 6
CTRL_SIZE = 11

# monitors accumulated at every level (see MONITOR_NAMES)
MON_LEVELS = 0
MON_SATURATED = 1
MON_SIGN_CHANGES = 2
MON_LAST_SIGN = 3
MON_UB_MIN = 4
MON_UB_MAX = 5
MON_X_MIN = 6
MON_X_MAX = 7
MON_NUSSBAUM = 8
MON_NUSSBAUM_PREV = 9
MON_MARGIN_MIN = 10
MON_U_MAX = 11
MON_PS_MAX = 12
MON_N_MIN = 13
MON_N_MAX = 14
MON_PHASE_STEP = 15
MON_STIFF_STEP = 16
MON_GROWTH_STEP = 17
MON_LIMIT = 18
MON_LIMIT_TIME = 19
MON_LIMIT_RATE = 20
MON_USUM = 21
MON_UCOUNT = 22
MON_FIRST_BREACH = 23
MON_UCARRY = 24
N_MON = 25

#: names of the monitor slots reported (the others are the kernel's work slots)
MONITOR_NAMES = {
    "levels": MON_LEVELS, "saturated_levels": MON_SATURATED, "u_sign_changes": MON_SIGN_CHANGES,
    "ub_min": MON_UB_MIN, "ub_max": MON_UB_MAX, "x_min": MON_X_MIN, "x_max": MON_X_MAX,
    "nussbaum_integral": MON_NUSSBAUM, "barrier_margin": MON_MARGIN_MIN, "max_abs_u": MON_U_MAX,
    "max_abs_boundary_deflection": MON_PS_MAX, "N_min": MON_N_MIN, "N_max": MON_N_MAX,
    "max_phase_step": MON_PHASE_STEP, "max_stiffness_step": MON_STIFF_STEP, "max_growth_step": MON_GROWTH_STEP,
    "explicit_limit_dt": MON_LIMIT, "explicit_limit_time": MON_LIMIT_TIME, "explicit_limit_rate": MON_LIMIT_RATE,
    "first_breach_time": MON_FIRST_BREACH,
}


def initial_monitors() -> NDArray[np.float64]:
    """The monitor array before the first level (extremes at +-inf, the limit at +inf)."""
    mon = np.zeros(N_MON)
    mon[MON_UB_MIN] = mon[MON_X_MIN] = mon[MON_N_MIN] = mon[MON_MARGIN_MIN] = np.inf
    mon[MON_UB_MAX] = mon[MON_X_MAX] = mon[MON_N_MAX] = -np.inf
    mon[MON_LIMIT] = np.inf
    mon[MON_LIMIT_TIME] = np.nan
    mon[MON_LIMIT_RATE] = np.nan
    mon[MON_FIRST_BREACH] = np.nan
    return mon


@njit(cache=True)
def monitor_level(mon: NDArray[np.float64], y1: float, u: float, ub: float, x: float, N: float, eta: float,
                  xdot: float, dt: float, uM: float, B: float, omega_x: float, free: bool) -> None:  # pragma: no cover
    """Accumulate one level's monitors (every level, whatever is stored; levels counted from t = 0).

    Nussbaum integral: (1/omega_x) int (eta N(x) - 1) x' dt, the term of the proof's (54),
    by the trapezoidal rule on the levels (second order).
    """
    mon[MON_LEVELS] += 1.0
    a = abs(y1)
    if a >= B and math.isnan(mon[MON_FIRST_BREACH]):
        mon[MON_FIRST_BREACH] = (mon[MON_LEVELS] - 1.0) * dt
    if a > mon[MON_PS_MAX]:
        mon[MON_PS_MAX] = a
    if B - a < mon[MON_MARGIN_MIN]:
        mon[MON_MARGIN_MIN] = B - a
    mon[MON_USUM] += u
    mon[MON_UCOUNT] += 1.0
    if free:
        return
    au = abs(u)
    if au > mon[MON_U_MAX]:
        mon[MON_U_MAX] = au
    if au >= SATURATION_LEVEL * uM:
        mon[MON_SATURATED] += 1.0
    if u != 0.0:
        sgn = 1.0 if u > 0.0 else -1.0
        if mon[MON_LAST_SIGN] != 0.0 and sgn != mon[MON_LAST_SIGN]:
            mon[MON_SIGN_CHANGES] += 1.0
        mon[MON_LAST_SIGN] = sgn
    if ub < mon[MON_UB_MIN]:
        mon[MON_UB_MIN] = ub
    if ub > mon[MON_UB_MAX]:
        mon[MON_UB_MAX] = ub
    if x < mon[MON_X_MIN]:
        mon[MON_X_MIN] = x
    if x > mon[MON_X_MAX]:
        mon[MON_X_MAX] = x
    if N < mon[MON_N_MIN]:
        mon[MON_N_MIN] = N
    if N > mon[MON_N_MAX]:
        mon[MON_N_MAX] = N
    step = abs(xdot) * dt
    if step > mon[MON_PHASE_STEP]:
        mon[MON_PHASE_STEP] = step
    g = (eta * N - 1.0) * xdot / omega_x
    if mon[MON_LEVELS] > 1.0:
        mon[MON_NUSSBAUM] += 0.5 * dt * (g + mon[MON_NUSSBAUM_PREV])
    mon[MON_NUSSBAUM_PREV] = g


@njit(cache=True)
def close_interval(mon: NDArray[np.float64], u: float, level: int) -> float:  # pragma: no cover - compiled
    """The exact mean of the applied input over the stored interval ending at ``level`` (u of that level).

    In the scheme u^l acts on the tip as a constant force over [t^l - dt/2, t^l + dt/2] (the
    central difference's momentum balance), so over [t^a, t^b] the mean is the trapezoidal
    (u^a/2 + u^{a+1} + ... + u^{b-1} + u^b/2) / (b - a); at t = 0 it is u^0.  Resets the sums.
    """
    if level == 0:
        mean = u
    else:
        mean = (mon[MON_UCARRY] + mon[MON_USUM] - 0.5 * u) / mon[MON_UCOUNT]
    mon[MON_UCARRY] = 0.5 * u
    mon[MON_USUM] = 0.0
    mon[MON_UCOUNT] = 0.0
    return mean


@njit(cache=True)
def controller_jacobian(out: tuple, ub: float, x: float, consts: NDArray[np.float64],
                        beta: float) -> tuple:  # pragma: no cover - compiled
    """(a, b, c) of J = [[a, b], [c, 0]] (module docstring) from the control law's outputs ``out``."""
    kappa = consts[0]
    k4 = consts[4]
    uM = consts[5]
    omega_x = consts[7]
    M = consts[9]
    v3 = out[2]
    dg2_dy2 = out[6]
    dg2_dwd = out[8]
    eta = out[10]
    epsbar = out[11]
    N = out[12]
    u = out[16]
    deta = -2.0 * (u / uM) * eta / uM
    deps = kappa * (eta + ub * deta) + eta * ((dg2_dy2 + M * dg2_dwd * beta) / M - k4 / M
                                             - dg2_dy2 * dg2_dy2 / (2.0 * M))
    a = N * deps - kappa
    b = (2.0 * x * math.cos(x) - x * x * math.sin(x)) * epsbar
    c = omega_x * M * (eta * epsbar + v3 * deps)
    return a, b, c


@njit(cache=True)
def eigenvalues_2x2(a: float, b: float, c: float) -> tuple:  # pragma: no cover - compiled
    """Eigenvalues (re1, im1, re2, im2) of [[a, b], [c, 0]], the first of largest modulus."""
    half = 0.5 * a
    disc = half * half + b * c
    if disc >= 0.0:
        r = math.sqrt(disc)
        l1 = half + r if half >= 0.0 else half - r
        l2 = -b * c / l1 if l1 != 0.0 else 0.0
        if abs(l2) > abs(l1):
            return l2, 0.0, l1, 0.0
        return l1, 0.0, l2, 0.0
    r = math.sqrt(-disc)
    return half, r, half, -r


@njit(cache=True)
def _ab2_root(zr: float, zi: float) -> float:  # pragma: no cover - compiled
    z = complex(zr, zi)
    p = 1.0 + 1.5 * z
    s = cmath.sqrt(p * p - 2.0 * z)
    return max(abs(0.5 * (p + s)), abs(0.5 * (p - s)))


@njit(cache=True)
def ab2_spurious_rate(lam_re: float, lam_im: float, h: float) -> float:  # pragma: no cover - compiled
    """Growth rate [1/s] of the AB2 step h for the mode lambda beyond the mode's own, max(Re lambda, 0)."""
    root = _ab2_root(h * lam_re, h * lam_im)
    if root == 0.0:
        return -math.inf
    return math.log(root) / h - max(lam_re, 0.0)


@njit(cache=True)
def ab2_limit(lam_re: float, lam_im: float, h: float) -> float:  # pragma: no cover - compiled
    """The largest step <= h whose spurious growth for lambda is at most SPURIOUS_RATE (bisection in log h)."""
    if ab2_spurious_rate(lam_re, lam_im, h) <= SPURIOUS_RATE:
        return h
    lo = math.log(h) - 60.0
    hi = math.log(h)
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        if ab2_spurious_rate(lam_re, lam_im, math.exp(mid)) <= SPURIOUS_RATE:
            lo = mid
        else:
            hi = mid
    return math.exp(lo)


@njit(cache=True)
def _solve_w(a: float, b: float, c: float, gh: float, r0: float, r1: float) -> tuple:  # pragma: no cover
    """Solve (I - gh [[a, b], [c, 0]]) k = r."""
    det = (1.0 - gh * a) - gh * gh * b * c
    k0 = (r0 + gh * b * r1) / det
    return k0, r1 + gh * c * k0


@njit(cache=True)
def check_and_rates(mon: NDArray[np.float64], jac: tuple, dt: float, t: float, loop: int,
                    k: int) -> bool:  # pragma: no cover - compiled
    """Record the level's rates; return False when the sampled loop's explicit step is beyond its limit."""
    l1r, l1i, l2r, l2i = eigenvalues_2x2(jac[0], jac[1], jac[2])
    size = dt * math.sqrt(l1r * l1r + l1i * l1i)
    if size > mon[MON_STIFF_STEP]:
        mon[MON_STIFF_STEP] = size
    grow = dt * max(l1r, l2r, 0.0)
    if grow > mon[MON_GROWTH_STEP]:
        mon[MON_GROWTH_STEP] = grow
    if size < PREFILTER:
        return True
    if loop == LOOP_CONTINUOUS and k % LIMIT_EVERY != 0:
        return True
    bad = False
    for lr, li in ((l1r, l1i), (l2r, l2i)):
        if ab2_spurious_rate(lr, li, dt) > SPURIOUS_RATE:
            bad = True
            lim = ab2_limit(lr, li, dt)
            if lim < mon[MON_LIMIT]:
                mon[MON_LIMIT] = lim
                mon[MON_LIMIT_TIME] = t
                mon[MON_LIMIT_RATE] = math.sqrt(lr * lr + li * li)
    return not (bad and loop == LOOP_SAMPLED)


@njit(cache=True)
def advance_controller(ctrl: NDArray[np.float64], mon: NDArray[np.float64], out: tuple, meas: tuple, beta: float,
                       dt: float, t: float, k: int, consts: NDArray[np.float64], loop: int,
                       wd: float) -> bool:  # pragma: no cover - compiled
    """(ub, x) from t^k to t^{k+1} in ``ctrl`` (in place) by the loop's integrator.

    ``out`` is the control law at t^k, ``meas`` = (y1, y2, w, wd, wdd_base) the measurements at
    t^k with p_tt'(s,t) = wdd_base + beta u.  Returns False (nothing advanced) when the sampled
    loop's explicit step is refused.
    """
    ub = ctrl[CTRL_UB]
    x = ctrl[CTRL_X]
    ubdot = out[14]
    xdot = out[15]
    jac = controller_jacobian(out, ub, x, consts, beta)
    if not check_and_rates(mon, jac, dt, t, loop, k):
        return False
    have_prev = ctrl[CTRL_HAVE_PREV] > 0.5
    if loop != LOOP_CONTINUOUS:
        if have_prev:
            ctrl[0] = ub + dt * (1.5 * ubdot - 0.5 * ctrl[2])
            ctrl[1] = x + dt * (1.5 * xdot - 0.5 * ctrl[3])
        else:
            ctrl[0] = ub + dt * ubdot
            ctrl[1] = x + dt * xdot
    else:
        gh = ROS2_GAMMA * dt
        a, b, c = jac
        k10, k11 = _solve_w(a, b, c, gh, ubdot, xdot)
        ub2 = ub + dt * k10
        x2 = x + dt * k11
        uM = consts[5]
        u2 = uM * math.tanh(ub2 / uM)
        if have_prev:
            e0 = 2.0 * meas[0] - ctrl[CTRL_M_PREV]
            e1 = 2.0 * meas[1] - ctrl[CTRL_M_PREV + 1]
            e2 = 2.0 * meas[2] - ctrl[CTRL_M_PREV + 2]
            e3 = 2.0 * meas[3] - ctrl[CTRL_M_PREV + 3]
            e4 = 2.0 * meas[4] - ctrl[CTRL_M_PREV + 4]
        else:
            e0 = meas[0]
            e1 = meas[1]
            e2 = meas[2]
            e3 = meas[3]
            e4 = meas[4]
        out2 = control_law_given_u(e0, e1, e2, e3, e4 + beta * u2, ub2, x2, u2, consts)
        k20, k21 = _solve_w(a, b, c, gh, out2[14] - 2.0 * k10, out2[15] - 2.0 * k11)
        ctrl[0] = ub + dt * (1.5 * k10 + 0.5 * k20)
        ctrl[1] = x + dt * (1.5 * k11 + 0.5 * k21)
    for q in range(5):
        ctrl[CTRL_M_PREV + q] = meas[q]
    ctrl[2] = ubdot
    ctrl[3] = xdot
    ctrl[4] = wd
    ctrl[CTRL_HAVE_PREV] = 1.0
    return True
