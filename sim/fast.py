"""The continuous-time closed loop in the fast Nussbaum regime: a multirate method.

The problem
-----------
At the paper's gains x' = omega_x M v3 eps_bar (25) is about -2.4e11 omega_x per second
from t = 0, so N(x) = x^2 cos x (24) turns through about 4e10 cycles per second while the
string's fastest mode (on the default grid) has omega_max = 282 rad/s.  No macro step
resolves the phase of x; stepping (18), (25) with a step of 1e-4 s samples the phase at
random, and single runs do not converge in dt or dz.

Assumptions
-----------
* Scale separation: the fast cycle (period 2.6e-11 s at t = 0) is shorter than the string's
  fastest period by a factor of order 1e9, so over one cycle the plant is frozen to relative
  accuracy period * omega_max.  The tip's response to the switching input (a velocity of
  order uM period / M_tip) is kept only through its one secular effect, the drift -c_u <ub u>
  of the invariant (:mod:`sim.fastcycle`).
* With the plant frozen and |gamma2| > uM (v3 of one sign), ub is slaved to the phase of x on
  the level set of S = G(ub) - P(x)/(omega_x M): ub = G^{-1}(S + P(x)/(omega_x M)), and the
  averaged (first-order averaging in the phase) slow system is

      d x / dt = <x'>,    d S / dt = <S'> = <-kappa ub v3 - ub (c_u u + r)>,    u_bar = <u>,

  with <.> the time mean over one cycle at the present (S, |x|, plant)
  (:func:`sim.fastcycle.cycle_means`).  Its error is relative: the change of S over R and of
  x^2 per cycle, O(period |<S'>| / R) and O(4 pi/|x|).

Modes (chosen at the start of every macro step; :data:`MODES`)
--------------------------------------------------------------
* ``averaged`` while the limits of :data:`CHECK_LIMITS` hold: (x, S) by Heun's rule
  (explicit trapezoid) on the averaged system, plant data at t^k and their linear
  extrapolation to t^{k+1}; the input's interval mean is the trapezoid of the cycle means.
* ``resolved_level`` where the cycle is too slow for the averaging (near |gamma2| = uM the
  period grows like 1/v3^2): (S, x, q) by RK4 at substeps with |x'| h <= ``max_phase_step``
  (0.05 rad), plant data interpolated over the step, q = int (u - u_ref) dt the tip's response
  to the input beyond what the interpolation assumes (it shifts gamma2 by c_u q).
* ``resolved_command`` where |gamma2| is near or below uM and G is not invertible (the
  Nussbaum gain can lock: x' ~ v3^2 vanishes where u = gamma2): (ub, x, q) by ROS2
  (linearly implicit, L-stable: the relaxation of ub, at rates up to N |d eps_bar/d ub| ~ 1e26
  per second, is taken in one step), same substeps.
* The phase of x is not a result of the averaged mode (it would need |x| ~ 4e10 to absolute
  accuracy << 1 rad).  At a hand-over to a resolved mode the phase is either that of the
  averaged x (``phase_seed=None``) or drawn from the cycle's own time distribution
  (:func:`sim.fastcycle.sample_phase`); ensembles over seeds show what it decides.

Macro step (dt; the string by the leapfrog of :mod:`sim.scheme`, second order)
----------------------------------------------------------------------------
1. plant data at t^k (boundary values, gamma2 and partials, model accelerations without u)
   from p^k and the second-order backward velocity (3 p^k - 4 p^{k-1} + p^{k-2}) / (2 dt)
   (the given p_t(z,0) at k = 0), so that they need no input of level k; gamma2's rate is
   c_u u + r_slow along the semi-discrete model (not differences of the data, whose
   extrapolation jumps at step boundaries and would cost an order);
2. the fast states advance over [t^k, t^{k+1}] in their mode, giving the exact mean u_bar of
   the input over the interval (stored as ``u``);
3. the string advances p^k -> p^{k+1} with the tip force (u_bar^{k-1/2} + u_bar^{k+1/2}) / 2 + d^k,
   the second-order approximation of the hat-weighted mean that the leapfrog's second
   difference integrates.

Order: second in dt and dz for the slow variables (tip, S/R, u_bar, |x|) while the averaged
mode runs, plus the averaging error (relative 1e-7 at the paper's state; the substeps of the
resolved modes are second (ROS2) and fourth (RK4) order in the phase step).  Signals that
depend on the phase (ub, N, eps, ...) are stored as cycle means in the averaged mode.

Checks (every step; :class:`FastChecks`): the fast frequency over omega_max, the drift of S
per cycle, the growth of x^2 per cycle and |gamma2|/uM over the averaged steps; the steps
of each mode, the first failure of the averaging, the first step of the command form and
of a locked x (|x'| dt < 0.01 rad); the run stops (``"fast_substep_limit"``) if a macro step
would need more than :data:`MAX_SUBSTEPS` substeps.
"""

from __future__ import annotations

import math
from collections.abc import Iterator
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numba import njit
from numpy.typing import NDArray

from stabcheck.model.params import Gains, Plant

from .control import ControllerConstants
from .fastcycle import (
    CM,
    CYCLE_MEANS,
    CYCLE_OK,
    PD,
    PLANT_DATA,
    _shifted_point,
    command_from_level,
    command_rates,
    cycle_means,
    g_function,
    gauss_legendre,
    level_rates,
    nussbaum_integral,
    plant_data,
    rk4_level_step,
    ros2_step,
    sample_phase,
)
from .grid import Grid
from .run import Disturbance, SimulationError, paper_disturbance, paper_initial_deflection
from .scheme import (
    SIGNALS,
    _scheme_coefficients,
    check_stability,
    highest_frequency,
    initial_previous_level,
    model_acceleration,
    string_step,
    tip_data,
)
from .settings import SimSettings
from .trajectory import STOP_BARRIER, STOP_COMPLETED, STOP_NONFINITE, Trajectory, recorded_gains

__all__ = ["simulate_fast", "FastRun", "FastChecks", "STOP_SUBSTEPS", "QUADRATURE_NODES", "CHECK_LIMITS",
           "compare_runs", "MODES", "MAX_PHASE_STEP", "EXTRA"]

STOP_SUBSTEPS = "fast_substep_limit"
#: Gauss-Legendre nodes per piece of the cycle (two pieces).
QUADRATURE_NODES = 24
#: the resolved modes advance x by at most this many radians per substep
MAX_PHASE_STEP = 0.05
#: substeps allowed in one macro step before the run stops (STOP_SUBSTEPS)
MAX_SUBSTEPS = 2_000_000

#: The averaged mode is used while all of these hold at the start of a step (and re-entered from
#: a resolved mode only with the margin of the second value):
CHECK_LIMITS = {
    "fast_over_plant_min": (1e3, 3e3),        # (2 pi / period) / omega_max
    "level_drift_per_cycle_max": (1e-3, 3e-4),  # |S'| period / max(R, |S|)
    "gamma2_over_uM_min": (2.0, 2.0),         # |gamma2| / uM (the level form needs > 1)
}
#: the level form hands over to the command form below this |gamma2|/uM and back above the second
LEVEL_FORM_LIMITS = (1.5, 2.0)

MODE_AVERAGED = 0
MODE_LEVEL = 1
MODE_COMMAND = 2
MODES = ("averaged", "resolved_level", "resolved_command")

_OK = 0
_BARRIER = 1
_NONFINITE = 2
_SUBSTEPS = 3

#: extra per-record arrays (besides SIGNALS) returned in :attr:`FastRun.extra`
EXTRA = ("S", "amplitude", "abs_ub", "positive_fraction", "period", "mode", "x_rate")
_N_CHECKS = 25
_C_U = 0
_C_S_RATE = 1
_C_X_RATE = 2
_C_ABS_UB = 4
_C_PERIOD = 12
_C_AMPLITUDE = 15
_C_POSITIVE_FRACTION = 16


@njit(cache=True)
def _data_at(p: NDArray[np.float64], vel: NDArray[np.float64], d: float, plant: NDArray[np.float64],
             consts: NDArray[np.float64], uses_d: bool, out: NDArray[np.float64]) -> None:  # pragma: no cover
    """:func:`sim.fastcycle.plant_data` of the state (p, p_t) with the disturbance d (the measurements
    and model accelerations of :func:`sim.scheme.tip_data`)."""
    n = p.shape[0] - 1
    # tip_data reads only the constants that do not involve dt (so any dt > 0 serves)
    co = _scheme_coefficients(plant[0], plant[1], plant[2], plant[3], plant[4], 1.0)
    mass_tip = co[0]
    dz = plant[4]
    levels = np.empty((1, n + 1, 1))
    velocity = np.empty((1, n + 1, 1))
    levels[0, :, 0] = p
    velocity[0, :, 0] = vel
    y1, y2, w, wd, a0, a1, spring, damping = tip_data(levels, 0, velocity, 0, 0, co)
    tip = -spring - damping
    a2p = (tip + d) / mass_tip
    a2c = a2p if uses_d else tip / mass_tip
    plant_data(p[n], vel[n], w, wd, a0, a1, a2c, a2p, vel[n - 2], vel[n - 1], vel[n], dz, mass_tip, consts, out)


@njit(cache=True)
def _interpolate(a: NDArray[np.float64], b: NDArray[np.float64], theta: float,
                 out: NDArray[np.float64]) -> None:  # pragma: no cover - compiled
    for j in range(a.shape[0]):
        out[j] = a[j] + theta * (b[j] - a[j])


@njit(cache=True)
def _point_means(ub: float, x: float, S: float, pd: NDArray[np.float64], consts: NDArray[np.float64],
                 out: NDArray[np.float64]) -> None:  # pragma: no cover - compiled
    """The record of a resolved state (ub, x) in the layout of :data:`CYCLE_MEANS` (no means)."""
    kappa = consts[0]
    omega_x = consts[7]
    M = consts[9]
    u, eta, v3, mu, epsbar, xdot, _ = _shifted_point(ub, pd, consts, 0.0, 0.0)
    N = x * x * math.cos(x)
    out[0] = u
    out[1] = math.nan
    out[2] = xdot
    out[3] = ub
    out[4] = abs(ub)
    out[5] = eta
    out[6] = epsbar
    out[7] = N
    out[8] = N * epsbar
    out[9] = N * epsbar - kappa * ub
    out[10] = v3
    out[11] = mu
    out[12] = math.nan
    out[13] = xdot
    out[14] = xdot
    out[15] = math.hypot(x * x - 2.0, 2.0 * x) / (omega_x * M)
    out[16] = 1.0 if ub > 0.0 else 0.0


@njit(cache=True)
def _averaging_holds(code: int, cm: NDArray[np.float64], S: float, gamma2: float, uM: float, omega_max: float,
                     strict: bool) -> bool:  # pragma: no cover - compiled
    if code != CYCLE_OK:
        return False
    j = 0 if strict else 1
    fast_lim = (1e3, 3e3)[j]
    drift_lim = (1e-3, 3e-4)[j]
    fast = (2.0 * math.pi / cm[_C_PERIOD]) / omega_max
    drift = abs(cm[_C_S_RATE]) * cm[_C_PERIOD] / max(cm[_C_AMPLITUDE], abs(S))
    return fast >= fast_lim and drift <= drift_lim and abs(gamma2) > 2.0 * uM


@njit(cache=True)
def _macro_run(p_m1: NDArray[np.float64], p_0: NDArray[np.float64], v_0: NDArray[np.float64], S0: float,
               x0: float, ub0: float, n_steps: int, plant: NDArray[np.float64], consts: NDArray[np.float64],
               uses_d: bool, d_arr: NDArray[np.float64], nodes: NDArray[np.float64], weights: NDArray[np.float64],
               omega_max: float, store_every: int, max_phase_step: float, max_substeps: int,
               phases: NDArray[np.float64],
               p_out: NDArray[np.float64], v_out: NDArray[np.float64], sig_out: NDArray[np.float64],
               extra_out: NDArray[np.float64], step_out: NDArray[np.int64],
               checks: NDArray[np.float64]) -> tuple:  # pragma: no cover - compiled
    """Advance the multirate method over levels 0..n_steps (see the module docstring).

    Returns (status, stop level, records stored, |p(s)| at the stop).
    """
    m, c, T, M, dz, dt = plant[0], plant[1], plant[2], plant[3], plant[4], plant[5]
    uM, B, omega_x = consts[5], consts[6], consts[7]
    n = p_0.shape[0] - 1
    co = _scheme_coefficients(m, c, T, M, dz, dt)
    mass_tip = co[0]
    inv_2dz = co[5]
    inv_2dt = co[6]
    # p^{k-1}, p^k, p^{k+1} in the layout of the scheme's kernel (one run): views pm, pc, pn
    levels = np.zeros((3, n + 1, 1))
    levels[0, :, 0] = p_m1
    levels[1, :, 0] = p_0
    pm = levels[0, :, 0]
    pc = levels[1, :, 0]
    pn = levels[2, :, 0]
    vel = v_0.copy()
    vc = np.zeros(n + 1)
    force = np.zeros(1)
    total = np.zeros(1)
    no_src_space = np.zeros((0, n + 1))
    no_src_time = np.zeros((0, 1))
    n_pd = len(PLANT_DATA)
    n_cm = len(CYCLE_MEANS)
    pd_prev = np.zeros(n_pd)
    pd_k = np.zeros(n_pd)
    pd_e = np.zeros(n_pd)
    pa = np.zeros(n_pd)
    pb = np.zeros(n_pd)
    p0v = np.zeros(n_pd)
    pmv = np.zeros(n_pd)
    p1v = np.zeros(n_pd)
    cm0 = np.zeros(n_cm)
    cm1 = np.zeros(n_cm)
    rec_cm = np.zeros(n_cm)
    _data_at(pc, vel, d_arr[0], plant, consts, uses_d, pd_k)
    S = S0
    x = x0
    ub = ub0
    scale = 1.0 / (omega_x * M)
    if abs(pd_k[8]) > 2.0 * uM:
        code = cycle_means(S, x, pd_k, consts, nodes, weights, cm0)
        mode = MODE_AVERAGED if _averaging_holds(code, cm0, S, pd_k[8], uM, omega_max, True) else MODE_LEVEL
    else:
        mode = MODE_COMMAND
    checks[0] = math.inf
    checks[3] = math.inf
    checks[5] = math.inf
    checks[8] = math.inf
    checks[9] = -math.inf
    checks[18] = -1.0
    checks[19] = -1.0
    checks[21] = -1.0
    rate = 0.0
    u_sum = 0.0
    u_prev = 0.0
    prev_sign = 0.0
    status = _OK
    stop_level = n_steps
    rec = 0
    for k in range(n_steps + 1):
        if not abs(pc[n]) < B:
            status = _BARRIER
            stop_level = k
            break
        # plant data over [t_k, t_{k+1}]: level k and the linear extrapolation to k+1
        for j in range(n_pd):
            pd_e[j] = pd_k[j] if k == 0 else 2.0 * pd_k[j] - pd_prev[j]
        u_ref = u_prev
        for j in range(n_pd):
            pa[j] = pd_k[j]
            pb[j] = pd_e[j]
        start_mode = mode
        # the record of level k (state at t_k)
        if mode == MODE_AVERAGED:
            code = cycle_means(S, x, pa, consts, nodes, weights, cm0)
            if not _averaging_holds(code, cm0, S, pa[8], uM, omega_max, True):
                if checks[18] < 0:
                    checks[18] = k
                if abs(pa[8]) > LEVEL_FORM_LIMITS[0] * uM:
                    mode = MODE_LEVEL
                else:
                    mode = MODE_COMMAND
                    checks[22] += 1.0
                if phases.shape[0] > 0 and abs(pa[8]) > uM:
                    # the phase of x is not carried by the averaged mode: draw it from the cycle
                    x = sample_phase(S, x, pa, consts, phases[int(checks[16]) % phases.shape[0]], 512)
                level = S + nussbaum_integral(x) * scale
                if abs(pa[8]) > uM:
                    ub = command_from_level(level, pa[8], uM)
                else:
                    ub = uM * math.atanh(max(-1.0 + 1e-12, min(1.0 - 1e-12, pa[8] / uM)))
            else:
                for j in range(n_cm):
                    rec_cm[j] = cm0[j]
        if mode == MODE_LEVEL:
            ub = level_rates(S, x, 0.0, pa, consts, u_ref, mass_tip)[0]
            if not math.isfinite(ub):
                mode = MODE_COMMAND
                ub = uM * math.atanh(max(-1.0 + 1e-12, min(1.0 - 1e-12, pa[8] / uM)))
        if mode != MODE_AVERAGED:
            _point_means(ub, x, S, pa, consts, rec_cm)
            if mode == MODE_COMMAND:
                rec_cm[1] = math.nan
        if mode != start_mode:
            checks[16] += 1.0
        mode_rec = mode
        integral_u = 0.0
        x_start = x
        S_start = S
        rate_start = abs(rec_cm[_C_X_RATE])
        if mode == MODE_AVERAGED:
            x_p = x + dt * cm0[_C_X_RATE]
            S_p = S + dt * cm0[_C_S_RATE]
            code = cycle_means(S_p, x_p, pb, consts, nodes, weights, cm1)
            x = x + 0.5 * dt * (cm0[_C_X_RATE] + cm1[_C_X_RATE]) if code == CYCLE_OK else x_p
            S = S + 0.5 * dt * (cm0[_C_S_RATE] + cm1[_C_S_RATE]) if code == CYCLE_OK else S_p
            u1 = cm1[_C_U] if code == CYCLE_OK else cm0[_C_U]
            if code != CYCLE_OK:
                checks[24] += 1.0   # the end of the step left the averaging's domain: Euler step, counted
            integral_u = 0.5 * dt * (cm0[_C_U] + u1)
            rate = abs(cm0[_C_X_RATE])
            fast = (2.0 * math.pi / cm0[_C_PERIOD]) / omega_max
            drift = abs(cm0[_C_S_RATE]) * cm0[_C_PERIOD] / max(cm0[_C_AMPLITUDE], abs(S_start))
            if fast < checks[0]:
                checks[0] = fast
            if k > 0 and drift > checks[1]:
                checks[1] = drift
            if k > 0 and 4.0 * math.pi / max(abs(x), 1e-300) > checks[2]:
                checks[2] = 4.0 * math.pi / max(abs(x), 1e-300)
            if abs(pa[8]) / uM < checks[3]:
                checks[3] = abs(pa[8]) / uM
            checks[13] += 1.0
        else:
            q = 0.0
            tau = 0.0
            nsub = 0
            if mode == MODE_LEVEL:
                rate = abs(level_rates(S, x, 0.0, pa, consts, u_ref, mass_tip)[3])
            else:
                rate = abs(command_rates(ub, x, 0.0, pa, consts, mass_tip, u_ref)[1])
            while tau < dt * (1.0 - 1e-12):
                h = dt - tau
                if rate * h > max_phase_step:
                    h = max_phase_step / rate
                _interpolate(pa, pb, tau / dt, p0v)
                _interpolate(pa, pb, (tau + 0.5 * h) / dt, pmv)
                _interpolate(pa, pb, (tau + h) / dt, p1v)
                if mode == MODE_LEVEL:
                    S_n, x_n, q_n, du, r0 = rk4_level_step(S, x, q, h, p0v, pmv, p1v, consts, u_ref, mass_tip)
                    if not (math.isfinite(S_n) and math.isfinite(x_n)):
                        # the level form left its domain inside the substep: hand over to the command form
                        ub = level_rates(S, x, q, p0v, consts, u_ref, mass_tip)[0]
                        if not math.isfinite(ub):
                            ub = uM * math.atanh(max(-1.0 + 1e-12, min(1.0 - 1e-12, (p0v[8] + p0v[13] * q) / uM)))
                        mode = MODE_COMMAND
                        checks[16] += 1.0
                        continue
                    S = S_n
                    x = x_n
                    q = q_n
                    integral_u += du
                    g2e = p1v[8] + p1v[13] * q
                    res = level_rates(S, x, q, p1v, consts, u_ref, mass_tip)
                    rate = abs(res[3]) if math.isfinite(res[3]) else rate
                    if abs(g2e) < LEVEL_FORM_LIMITS[0] * uM and math.isfinite(res[0]):
                        ub = res[0]
                        mode = MODE_COMMAND
                        checks[16] += 1.0
                else:
                    ub, x, q, du, rate = ros2_step(ub, x, q, h, p0v, p1v, consts, mass_tip, u_ref)
                    integral_u += du
                    g2e = p1v[8] + p1v[13] * q
                    if abs(g2e) > LEVEL_FORM_LIMITS[1] * uM:
                        S = g_function(ub, g2e, uM) - nussbaum_integral(x) * scale
                        mode = MODE_LEVEL
                        checks[16] += 1.0
                        rate = abs(level_rates(S, x, q, p1v, consts, u_ref, mass_tip)[3])
                tau += h
                nsub += 1
                if nsub > max_substeps:
                    status = _SUBSTEPS
                    break
            if status != _OK:
                stop_level = k
                break
            checks[23] += nsub
            if nsub > checks[17]:
                checks[17] = nsub
            if mode == MODE_LEVEL:
                checks[14] += 1.0
                # back to the averaged mode when it holds with margin at the end of the step
                code = cycle_means(S, x, pb, consts, nodes, weights, cm1)
                if _averaging_holds(code, cm1, S, pb[8], uM, omega_max, False):
                    mode = MODE_AVERAGED
                    checks[16] += 1.0
            else:
                checks[15] += 1.0
                if checks[19] < 0:
                    checks[19] = k
                if rate * dt < 1e-2:
                    checks[20] += 1.0
                    if checks[21] < 0:
                        checks[21] = k
        u_mean = integral_u / dt
        u_force = u_mean if k == 0 else 0.5 * (u_prev + u_mean)
        # string: p^{k+1} by the scheme's leapfrog, with the input's hat mean around t_k
        force[0] = u_force + d_arr[k]
        string_step(levels, 0, 1, 2, force, co, no_src_space, no_src_time, k, total)
        finite = True
        for i in range(n + 1):
            vc[i] = (pn[i] - pm[i]) * inv_2dt
            if not math.isfinite(pn[i]):
                finite = False
        if not (finite and math.isfinite(u_mean) and math.isfinite(x)):
            status = _NONFINITE
            stop_level = k
            break
        # monitors of level k
        if abs(pc[n]) > checks[4]:
            checks[4] = abs(pc[n])
        if B - abs(pc[n]) < checks[5]:
            checks[5] = B - abs(pc[n])
        if x_start < checks[8]:
            checks[8] = x_start
        if x_start > checks[9]:
            checks[9] = x_start
        if rec_cm[_C_ABS_UB] > checks[10]:
            checks[10] = rec_cm[_C_ABS_UB]
        if abs(u_mean) > 0.99 * uM:
            checks[6] += 1.0
        sgn = 1.0 if u_mean > 0.0 else (-1.0 if u_mean < 0.0 else 0.0)
        if sgn != 0.0 and prev_sign != 0.0 and sgn != prev_sign:
            checks[7] += 1.0
        if sgn != 0.0:
            prev_sign = sgn
        checks[12] += u_mean * dt
        checks[11] = k + 1
        if k % store_every == 0 or k == n_steps:
            for i in range(n + 1):
                p_out[rec, i] = pc[i]
                v_out[rec, i] = vc[i]
            _record(sig_out[rec], pa, rec_cm, x_start, vc, pc, d_arr[k], inv_2dz, u_sum, k, store_every, step_out,
                    rec, dt, rec_cm[_C_U])
            extra_out[rec, 0] = S_start if mode_rec != MODE_COMMAND else math.nan
            extra_out[rec, 1] = rec_cm[_C_AMPLITUDE]
            extra_out[rec, 2] = rec_cm[_C_ABS_UB]
            extra_out[rec, 3] = rec_cm[_C_POSITIVE_FRACTION]
            extra_out[rec, 4] = rec_cm[_C_PERIOD]
            extra_out[rec, 5] = mode_rec
            extra_out[rec, 6] = rate_start
            rec += 1
            u_sum = 0.0
        u_sum += u_mean * dt
        u_prev = u_mean
        if k == n_steps:
            break
        # plant data at t^{k+1}: second-order backward velocity (needs no input of level k+1)
        for i in range(n + 1):
            vel[i] = (3.0 * pn[i] - 4.0 * pc[i] + pm[i]) * inv_2dt
        for j in range(n_pd):
            pd_prev[j] = pd_k[j]
        _data_at(pn, vel, d_arr[k + 1], plant, consts, uses_d, pd_k)
        for i in range(n + 1):
            pm[i] = pc[i]
            pc[i] = pn[i]
    return status, stop_level, rec, abs(pc[n])


@njit(cache=True)
def _record(rec: NDArray[np.float64], pd: NDArray[np.float64], cm: NDArray[np.float64], x: float,
            vc: NDArray[np.float64], pc: NDArray[np.float64], d: float, inv_2dz: float, u_sum: float, k: int,
            store_every: int, step_out: NDArray[np.int64], r: int, dt: float,
            u_k: float) -> None:  # pragma: no cover - compiled
    """One stored record in the order of :data:`sim.scheme.SIGNALS` (phase-dependent ones as cycle means)."""
    n = pc.shape[0] - 1
    rec[0] = pc[n]
    rec[1] = vc[n]
    rec[2] = pd[2]
    rec[3] = (3.0 * vc[n] - 4.0 * vc[n - 1] + vc[n - 2]) * inv_2dz
    rec[4] = pd[4] + pd[5] * cm[0]
    rec[5] = d
    rec[6] = cm[3]            # ub (cycle mean in the averaged mode)
    rec[7] = x
    rec[8] = pd[0]            # v1
    rec[9] = pd[7]            # v2
    rec[10] = cm[10]          # v3
    rec[11] = pd[6]           # gamma1
    rec[12] = pd[8]           # gamma2
    rec[13] = pd[9]
    rec[14] = pd[10]
    rec[15] = pd[11]
    rec[16] = pd[12]
    rec[17] = cm[11]          # mu
    rec[18] = cm[5]           # eta
    rec[19] = cm[6]           # eps_bar
    rec[20] = cm[7]           # N
    rec[21] = cm[8]           # eps
    rec[22] = cm[9]           # ub'
    rec[23] = cm[2]           # x'
    # u: the mean of the input over the stored interval ending here (at t = 0: its value there)
    span = store_every if k % store_every == 0 else k % store_every
    rec[24] = u_k if k == 0 else u_sum / (span * dt)
    step_out[r] = k


@dataclass(frozen=True)
class FastChecks:
    """The assumption checks of one run of the multirate method, and whether it is converged.

    Over the steps of the averaged mode: ``fast_over_plant_min`` (the fast cycle's frequency over
    the string's omega_max), ``level_drift_per_cycle_max``, ``amplitude_growth_per_cycle_max``
    (4 pi/|x|) and ``gamma2_over_uM_min``; the averaged mode is only used while the limits of
    :data:`CHECK_LIMITS` hold, elsewhere the phase is resolved.  ``steps`` counts the macro steps
    of each mode, ``averaging_first_failed`` is the first time the averaged mode's assumptions
    failed (the run then resolved the phase), ``command_form_first`` the first step in the
    command form, ``lock_first`` the first step with |x'| dt < 0.01 rad (the Nussbaum gain
    locked) and ``locked_steps`` how many; ``euler_steps`` counts averaged steps whose end left
    the averaging's domain (taken by Euler's rule, first order; zero in the paper's runs).  ``converged`` is
    None unless the run was refined
    (``refine=True``): then it says whether the run at dt/2 and dz/2 agrees within ``rtol`` on
    the tip, the interval-mean input, log|x| and S/R (``refinement`` gives the differences).
    """

    fast_over_plant_min: float
    level_drift_per_cycle_max: float
    amplitude_growth_per_cycle_max: float
    gamma2_over_uM_min: float
    steps: dict[str, int]
    mode_switches: int
    max_substeps_per_step: int
    total_substeps: int
    averaging_first_failed: float | None
    command_form_first: float | None
    lock_first: float | None
    locked_steps: int
    direct_handovers: int
    stop_reason: str
    max_abs_tip: float
    min_barrier_margin: float
    saturated_fraction: float
    sign_changes_of_u: int
    x_range: tuple[float, float]
    max_abs_ub: float
    mean_input: float
    euler_steps: int = 0
    converged: bool | None = None
    refinement: dict[str, float] = field(default_factory=dict)

    @property
    def averaging_assumptions_hold(self) -> bool:
        """True when every averaged step met the limits of :data:`CHECK_LIMITS`."""
        return (self.steps.get("averaged", 0) == 0 or (
            self.fast_over_plant_min >= CHECK_LIMITS["fast_over_plant_min"][0]
            and self.level_drift_per_cycle_max <= CHECK_LIMITS["level_drift_per_cycle_max"][0]
            and self.gamma2_over_uM_min > 1.0))

    def to_dict(self) -> dict[str, Any]:
        out: dict[str, Any] = {name: getattr(self, name) for name in self.__dataclass_fields__}
        out["x_range"] = list(self.x_range)
        out["averaging_assumptions_hold"] = self.averaging_assumptions_hold
        out["limits"] = {k: list(v) for k, v in CHECK_LIMITS.items()}
        return {k: (None if isinstance(v, float) and not math.isfinite(v) else v) for k, v in out.items()}


@dataclass(frozen=True, eq=False)
class FastRun:
    """A run of the multirate method: the :class:`Trajectory`, its :class:`FastChecks` and extras.

    ``extra`` holds, at the stored instants: ``S`` (the level of the invariant; NaN in the
    command form), ``amplitude`` (R of P(x)/(omega_x M) on the cycle), ``abs_ub`` (|ub|, its
    cycle mean in the averaged mode), ``positive_fraction`` (of time with ub > 0), ``period``
    (of the fast cycle [s], NaN when resolved), ``mode`` (index into :data:`MODES`) and
    ``x_rate`` (|x'|).  Unpacks as ``trajectory, checks = run``.
    """

    trajectory: Trajectory
    checks: FastChecks
    extra: dict[str, NDArray[np.float64]]

    def __iter__(self) -> Iterator[Any]:
        return iter((self.trajectory, self.checks))


def simulate_fast(plant: Plant, gains: Gains, *, t_end: float, dt: float, dz: float, p0: Any = None,
                  pdot0: Any = None, disturbance: Disturbance | None = None, omega_x: float | None = None,
                  x0: float = 0.0, ub0: float = 0.0, store_every: int = 10, controller_uses_d: bool = False,
                  refine: bool = False, rtol: float = 1e-2, quadrature_nodes: int = QUADRATURE_NODES,
                  max_phase_step: float = MAX_PHASE_STEP, phase_seed: int | None = None) -> FastRun:
    """The continuous-time closed loop (1)-(4), (12), (16), (18), (20)-(25) by the multirate method.

    Parameters
    ----------
    plant, gains
        :class:`stabcheck.model.params.Plant` and :class:`stabcheck.model.params.Gains`.
    t_end, dt, dz
        horizon [s], macro time step (below the string scheme's stability limit) and grid spacing.
    p0, pdot0, disturbance, omega_x, x0, ub0
        as :func:`sim.run.simulate` (defaults 0.1 z, 0, 0.1 sin 2t, ``gains.omega_x``, 0, 0).
    store_every
        store every k-th macro level (the last one always); ``u`` is the mean over each stored interval.
    controller_uses_d
        whether the model estimate of p_tt'(s,t) in (20) knows d (default False).
    refine, rtol
        ``refine`` repeats the run at dt/2 and dz/2 and sets ``checks.converged`` (agreement within
        ``rtol`` on the phase-independent quantities of :func:`compare_runs`).
    quadrature_nodes
        Gauss-Legendre nodes per piece of the fast cycle (>= 8).
    max_phase_step
        the largest advance of x [rad] in one substep of the resolved modes (0 < . <= 0.5).
    phase_seed
        None keeps the averaged x at a hand-over from the averaged to a resolved mode; an integer
        draws the phase there from the cycle's time distribution (:func:`sim.fastcycle.sample_phase`,
        a seeded generator), so that an ensemble of seeds samples what the unresolvable phase decides.

    Returns a :class:`FastRun` (``trajectory, checks = simulate_fast(...)``).
    """
    options = dict(t_end=t_end, p0=p0, pdot0=pdot0, disturbance=disturbance, omega_x=omega_x, x0=x0, ub0=ub0,
                   controller_uses_d=controller_uses_d, quadrature_nodes=quadrature_nodes,
                   max_phase_step=max_phase_step, phase_seed=phase_seed)
    run = _simulate_once(plant, gains, dt=dt, dz=dz, store_every=store_every, **options)
    if not refine:
        return run
    fine = _simulate_once(plant, gains, dt=dt / 2, dz=dz / 2, store_every=2 * store_every, **options)
    diffs = compare_runs(run, fine)
    converged = (run.trajectory.completed and fine.trajectory.completed and run.checks.averaging_assumptions_hold
                 and fine.checks.averaging_assumptions_hold and all(v <= rtol for v in diffs.values()))
    checks = FastChecks(**{**run.checks.__dict__, "converged": bool(converged), "refinement": diffs})
    return FastRun(run.trajectory, checks, run.extra)


def compare_runs(coarse: FastRun, fine: FastRun) -> dict[str, float]:
    """Differences of two runs on their common stored instants (phase-independent quantities).

    ``tip``: max |p(s,t)| difference over B; ``u``: max difference of the interval-mean input over
    uM (the fine run's means over the coarse run's intervals, from its finer intervals);
    ``log_abs_x``: max |log|x_c| - log|x_f|| (relative difference of |x|) where |x| > 1;
    ``level``: max difference of S/R.
    """
    tc, tf = coarse.trajectory, fine.trajectory
    common = np.intersect1d(np.round(tc.t, 12), np.round(tf.t, 12))
    ic = np.searchsorted(np.round(tc.t, 12), common)
    jf = np.searchsorted(np.round(tf.t, 12), common)
    gains = tc.made_with[1]
    B, uM = float(gains.B), float(gains.uM)
    # interval means of the fine run over the coarse intervals: cumulative integrals at the common instants
    cum_c = _cumulative_input(tc)
    cum_f = _cumulative_input(tf)
    mean_c = np.diff(cum_c[ic]) / np.diff(common) if common.size > 1 else np.zeros(0)
    mean_f = np.diff(cum_f[jf]) / np.diff(common) if common.size > 1 else np.zeros(0)
    xc, xf = tc.x[ic], tf.x[jf]
    big = (np.abs(xc) > 1.0) & (np.abs(xf) > 1.0)
    lc = coarse.extra["S"][ic] / coarse.extra["amplitude"][ic]
    lf = fine.extra["S"][jf] / fine.extra["amplitude"][jf]
    both = np.isfinite(lc) & np.isfinite(lf)
    return {
        "tip": float(np.max(np.abs(tc.p_s[ic] - tf.p_s[jf]))) / B,
        "u": float(np.max(np.abs(mean_c - mean_f))) / uM if mean_c.size else 0.0,
        "log_abs_x": float(np.max(np.abs(np.log(np.abs(xc[big])) - np.log(np.abs(xf[big]))))) if big.any() else 0.0,
        "level": float(np.max(np.abs(lc[both] - lf[both]))) if both.any() else 0.0,
    }


def _cumulative_input(tr: Trajectory) -> NDArray[np.float64]:
    """int_0^t u at the stored instants, from the stored interval means."""
    t = tr.t
    out = np.zeros_like(t)
    out[1:] = np.cumsum(tr.u[1:] * np.diff(t))
    return out


def _simulate_once(plant: Plant, gains: Gains, *, t_end: float, dt: float, dz: float, p0: Any, pdot0: Any,
                   disturbance: Disturbance | None, omega_x: float | None, x0: float, ub0: float, store_every: int,
                   controller_uses_d: bool, quadrature_nodes: int, max_phase_step: float,
                   phase_seed: int | None) -> FastRun:
    pf, gf = plant.as_floats(), gains.as_floats()
    for name, value in (("dt", dt), ("t_end", t_end)):
        if not (math.isfinite(value) and value > 0):
            raise SimulationError(f"{name} = {value!r} must be a positive number")
    if int(store_every) != store_every or store_every < 1:
        raise SimulationError(f"store_every = {store_every!r} must be a positive integer")
    if int(quadrature_nodes) != quadrature_nodes or quadrature_nodes < 8:
        raise SimulationError(f"quadrature_nodes = {quadrature_nodes!r} must be an integer >= 8")
    if not (math.isfinite(max_phase_step) and 0 < max_phase_step <= 0.5):
        raise SimulationError(f"max_phase_step = {max_phase_step!r} must lie in (0, 0.5] radians")
    for name, value in (("x0", x0), ("ub0", ub0)):
        if not math.isfinite(value):
            raise SimulationError(f"{name} = {value!r} must be finite")
    grid = Grid(pf["s"], dz)
    m, c, T, M = pf["m"], pf["c"], pf["T"], pf["M"]
    limit = check_stability(grid, m, T, M, dt)
    n_steps = int(round(t_end / dt))
    if n_steps < 1:
        raise SimulationError(f"t_end = {t_end:g} is shorter than one step dt = {dt:g}")
    wx = gf["omega_x"] if omega_x is None else float(omega_x)
    if not (math.isfinite(wx) and wx > 0):
        raise SimulationError(f"omega_x = {omega_x!r} must be a positive number (25)")
    consts = ControllerConstants(kappa=gf["kappa"], k1=gf["k1"], k2=gf["k2"], k3=gf["k3"], k4=gf["k4"],
                                 uM=gf["uM"], B=gf["B"], omega_x=wx, T=T, M=M).as_array()
    dist = paper_disturbance(float(plant.D)) if disturbance is None else disturbance
    t_levels = np.arange(n_steps + 1) * dt
    d_arr = dist.sample(t_levels)
    p = grid.sample(paper_initial_deflection if p0 is None else p0, "p0 = p(z,0)")
    v = grid.sample((lambda z: np.zeros_like(z)) if pdot0 is None else pdot0, "pdot0 = p_t(z,0)")
    if abs(p[0]) > 1e-12 * max(1.0, float(np.max(np.abs(p)))) or abs(v[0]) > 1e-12 * max(1.0, float(np.max(np.abs(v)))):
        raise SimulationError("p(0,0) and p_t(0,0) must vanish at the clamped end z = 0 (boundary condition (2))")
    p[0] = v[0] = 0.0
    if not abs(p[-1]) < gf["B"]:
        raise SimulationError(f"|p(s,0)| = {abs(p[-1]):g} is not below B = {gf['B']:g}: the control law is "
                              "undefined outside |p(s,t)| < B")
    # the invariant's level at t = 0 from ub(0), x(0) and gamma2 at t = 0
    pd0 = np.zeros(len(PLANT_DATA))
    _data_at(p, v, float(d_arr[0]), np.array([m, c, T, M, grid.dz, dt]), consts, controller_uses_d, pd0)
    gamma2_0 = float(pd0[PD["gamma2"]])
    S0 = g_function(ub0, gamma2_0, gf["uM"]) - nussbaum_integral(x0) / (wx * M)
    nodes, weights = gauss_legendre(int(quadrature_nodes))
    omega_max = highest_frequency(grid, m, T, M)
    # the input at t = 0 for the Taylor start: the cycle mean if the run starts averaged, else uo(ub0)
    probe = np.zeros(len(CYCLE_MEANS))
    code = cycle_means(S0, x0, pd0, consts, nodes, weights, probe) if abs(gamma2_0) > 2.0 * gf["uM"] else -1
    averaged = code >= 0 and _averaging_holds(code, probe, S0, gamma2_0, gf["uM"], omega_max, True)
    u0 = float(probe[CM["u"]]) if averaged else gf["uM"] * math.tanh(ub0 / gf["uM"])
    a0 = model_acceleration(p, v, u0 + float(d_arr[0]), None, m, c, T, M, grid.dz)
    p_m1 = initial_previous_level(p, v, a0, dt)
    n_rec = n_steps // store_every + 2
    n = grid.n
    p_out = np.zeros((n_rec, n + 1))
    v_out = np.zeros((n_rec, n + 1))
    sig_out = np.zeros((n_rec, len(SIGNALS)))
    extra_out = np.zeros((n_rec, len(EXTRA)))
    step_out = np.zeros(n_rec, dtype=np.int64)
    checks = np.zeros(_N_CHECKS)
    plant_arr = np.array([m, c, T, M, grid.dz, dt])
    phases = np.zeros(0) if phase_seed is None else np.random.default_rng(phase_seed).random(256)
    status, stop_level, count, tip_now = _macro_run(p_m1, p, v, float(S0), float(x0), float(ub0), n_steps,
                                                    plant_arr, consts, controller_uses_d, d_arr, nodes, weights,
                                                    omega_max, int(store_every), float(max_phase_step),
                                                    int(MAX_SUBSTEPS), phases, p_out, v_out, sig_out, extra_out,
                                                    step_out, checks)
    reason = {_OK: STOP_COMPLETED, _BARRIER: STOP_BARRIER, _NONFINITE: STOP_NONFINITE,
              _SUBSTEPS: STOP_SUBSTEPS}[int(status)]
    stop_time = n_steps * dt if status == _OK else stop_level * dt
    gains_dict = recorded_gains(gains, omega_x)
    params = {
        "plant": plant.to_dict(), "gains": gains_dict, "omega_x": wx, "t_end": n_steps * dt, "dt": dt,
        "dz": grid.dz, "cells": n, "store_every": int(store_every), "free": False,
        "controller_uses_d": bool(controller_uses_d), "pddot_estimate": "model", "distributed_load": False,
        "scheme": "string: leapfrog (sim.scheme); (ub, x): averaged over the fast Nussbaum cycle "
                  "(sim.fast), Heun in time; second order",
        "loop": "continuous", "method": "fast_multirate", "quadrature_nodes": int(quadrature_nodes),
        "max_phase_step": float(max_phase_step), "phase_seed": phase_seed,
        "stability_limit_dt": limit, "x0": float(x0), "ub0": float(ub0),
        "disturbance": dist.to_dict() | {"within_plant_D": dist.bound <= float(plant.D)},
        "initial_condition": {"p0": "0.1*z" if p0 is None else "given", "pdot0": "0" if pdot0 is None else "given"},
        "signals_note": "ub, v3, mu, eta, epsbar, N, eps, ubdot, xdot, slope_ddot: means over the fast cycle; "
                        "u: mean over each stored interval",
    }
    signals = {name: sig_out[:count, j].copy() for j, name in enumerate(SIGNALS)}
    traj = Trajectory(t=(step_out[:count] * dt).astype(np.float64), z=grid.z, p=p_out[:count].copy(),
                      pdot=v_out[:count].copy(),
                      signals=signals, parameters=params, stop_reason=reason, stop_time=float(stop_time), grid=grid,
                      stop_value=float(tip_now) if status == _BARRIER else float("nan"), plant=plant, gains=gains,
                      settings=SimSettings(t_end=n_steps * dt, dt=dt, dz=grid.dz, store_every=int(store_every),
                                           omega_x=omega_x, controller_uses_d=bool(controller_uses_d),
                                           loop="continuous"))
    steps = max(int(checks[11]), 1)

    def when(j: int) -> float | None:
        return float(checks[j] * dt) if checks[j] >= 0 else None

    fc = FastChecks(
        fast_over_plant_min=float(checks[0]), level_drift_per_cycle_max=float(checks[1]),
        amplitude_growth_per_cycle_max=float(checks[2]), gamma2_over_uM_min=float(checks[3]),
        steps={"averaged": int(checks[13]), "resolved_level": int(checks[14]), "resolved_command": int(checks[15])},
        mode_switches=int(checks[16]), max_substeps_per_step=int(checks[17]), total_substeps=int(checks[23]),
        averaging_first_failed=when(18), command_form_first=when(19), lock_first=when(21),
        locked_steps=int(checks[20]), direct_handovers=int(checks[22]), stop_reason=reason,
        max_abs_tip=float(checks[4]), min_barrier_margin=float(checks[5]),
        saturated_fraction=float(checks[6]) / steps, sign_changes_of_u=int(checks[7]),
        x_range=(float(checks[8]), float(checks[9])), max_abs_ub=float(checks[10]),
        mean_input=float(checks[12]) / (steps * dt), euler_steps=int(checks[24]))
    extra = {name: extra_out[:count, j].copy() for j, name in enumerate(EXTRA)}
    return FastRun(traj, fc, extra)

