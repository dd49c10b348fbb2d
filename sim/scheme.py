"""The finite-difference scheme for (1)-(4) with the control law, and its stability limit.

Scheme (second order in space and time)
---------------------------------------
Nodes z_i = i dz, i = 0..n (see :class:`sim.grid.Grid`), time levels t^k = k dt.

* Interior nodes, (1) with central differences in space and time and a central
  (time-symmetric) damping term::

      m (p_i^{k+1} - 2 p_i^k + p_i^{k-1}) / dt^2 + c (p_i^{k+1} - p_i^{k-1}) / (2 dt)
          = T (p_{i+1}^k - 2 p_i^k + p_{i-1}^k) / dz^2 + f_i^k

  (f is an optional distributed load, zero for the paper's model; the
  manufactured-solution test uses it).
* Clamped end (2): p_0^k = 0.
* Tip node (3), a half cell of string lumped with the tip mass::

      (M + m dz/2) (p_n^{k+1} - 2 p_n^k + p_n^{k-1}) / dt^2 + (c dz/2) (p_n^{k+1} - p_n^{k-1}) / (2 dt)
          + T (p_n^k - p_{n-1}^k) / dz = u^k + d^k + (dz/2) f_n^k.

  This is the ghost-node treatment (central p'(s), ghost value eliminated with (1)
  at z = s) and keeps second order at the tip; it is also the scheme whose discrete
  energy is exactly balanced (:func:`sim.monitors.energy_balance`).
* Start: p^{-1} = p^0 - dt v^0 + (dt^2/2) a^0 with a^0 from the semi-discrete
  model, so that p^1 is the second-order Taylor step and the central velocity at
  t = 0 equals the given p_t(z,0).
* Velocities at the levels: v^k = (p^{k+1} - p^{k-1}) / (2 dt) (second order).
* Controller: u^k = uo(ub^k) (4) needs only ub^k, so the string advances first; the
  control law is then evaluated at t^k from p^k, v^k and the boundary slopes
  (second-order one-sided differences, :meth:`sim.grid.Grid.boundary_slope`), and
  (ub, x) of (18), (25) advance to t^{k+1} by the loop's integrator
  (:func:`sim.controller.advance_controller`: Adams-Bashforth 2 for the sampled loop,
  the L-stable ROS2 for the continuous one; both order 2).

Stability: the explicit string scheme is stable for dt < 2 / omega_max, omega_max the
largest natural frequency of the semi-discrete undamped string
(:func:`stability_limit`; about dz / sqrt(T/m), the CFL limit, for the paper's
plant).  A run with dt at or above it is refused before it starts.  The controller
states have their own, usually far smaller, limit under the explicit step; the sampled
loop checks it at every level (:mod:`sim.controller`) and stops with STATUS_STIFF.

p_tt'(s,t) in mu (20)
---------------------
No sensor measures it.  ``pddot_mode = MODEL`` (default) evaluates it from the
semi-discrete model: the accelerations of the last three nodes from (1) and the
tip equation (3) with the present p, p_t, u, and with d only if the controller is
allowed to know it (``uses_d``), then the one-sided slope of those accelerations.
``pddot_mode = DIFFERENCE`` uses the causal backward difference of the measured
p_t'(s,t): (p_t'(s,t^k) - p_t'(s,t^{k-1})) / dt (first order, no model needed; on the
first step, where no previous value exists, the model estimate).

Implementations: :func:`advance` (numba, compiled once and cached on disk), its
ensemble form :func:`advance_block` (runs side by side so that the string update
vectorises over them, the same operations per run, so bitwise the same results)
with :func:`advance_blocks` (threads over blocks), and :func:`run_numpy_reference`,
a straightforward per-step numpy loop used to cross-check the compiled kernel and
as the benchmark baseline.
"""

from __future__ import annotations

import math
import types
from typing import Any

import numpy as np
from numba import njit, prange
from numba.core.registry import CPUDispatcher as Dispatcher
from numpy.typing import NDArray
from scipy.linalg import eigvalsh_tridiagonal

from .control import CONTROL_OUTPUTS, control_law_given_u
from .controller import (
    LOOP_SAMPLED,
    advance_controller,
    close_interval,
    initial_monitors,
    monitor_level,
)
from .grid import Grid

__all__ = ["SIGNALS", "MODEL", "DIFFERENCE", "STATUS_OK", "STATUS_BARRIER", "STATUS_NONFINITE", "STATUS_STIFF",
           "stability_limit", "StabilityError", "ControllerStiffnessError", "advance", "advance_block",
           "advance_blocks", "run_numpy_reference",
           "semi_discrete_matrices"]

#: Scalar signals recorded at every stored instant, in column order.
SIGNALS = ("p_s", "pdot_s", "slope", "slope_dot", "slope_ddot", "d", "ub", "x") + CONTROL_OUTPUTS
SIG = {name: j for j, name in enumerate(SIGNALS)}
N_SIGNALS = len(SIGNALS)
U_COLUMN = SIG["u"]

MODEL = 0
DIFFERENCE = 1

STATUS_OK = 0
STATUS_BARRIER = 1
STATUS_NONFINITE = 2
#: the sampled loop's explicit controller step is beyond its stability limit (:mod:`sim.controller`)
STATUS_STIFF = 4


class StabilityError(ValueError):
    """The time step is at or above the explicit scheme's stability limit."""


class ControllerStiffnessError(StabilityError):
    """The sampled loop's explicit controller step (AB2) is beyond its stability limit.

    ``limit`` is the largest dt at which the step is stable for the stiffest rate met,
    ``rate`` that rate's modulus [1/s], ``time`` where it was met [s], ``dt`` the step tried.
    """

    def __init__(self, message: str, *, dt: float, limit: float, rate: float, time: float) -> None:
        super().__init__(message)
        self.dt = dt
        self.limit = limit
        self.rate = rate
        self.time = time


def semi_discrete_matrices(grid: Grid, m: float, c: float, T: float, M: float
                           ) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """Lumped mass, damping (diagonals) and stiffness (dense) of nodes 1..n of the scheme.

    mass = (m dz, ..., m dz, M + m dz/2), damping = (c dz, ..., c dz, c dz/2),
    stiffness = (T/dz) tridiag(-1, 2, -1) with the last diagonal entry 1.
    """
    n, dz = grid.n, grid.dz
    mass = np.full(n, m * dz)
    mass[-1] = M + 0.5 * m * dz
    damping = np.full(n, c * dz)
    damping[-1] = 0.5 * c * dz
    main = np.full(n, 2.0 * T / dz)
    main[-1] = T / dz
    stiffness = np.diag(main) - np.diag(np.full(n - 1, T / dz), 1) - np.diag(np.full(n - 1, T / dz), -1)
    return mass, damping, stiffness


def highest_frequency(grid: Grid, m: float, T: float, M: float) -> float:
    """omega_max: the largest natural frequency of the semi-discrete undamped string [rad/s]."""
    n, dz = grid.n, grid.dz
    mass = np.full(n, m * dz)
    mass[-1] = M + 0.5 * m * dz
    main = np.full(n, 2.0 * T / dz)
    main[-1] = T / dz
    inv_sqrt = 1.0 / np.sqrt(mass)
    diag = main * inv_sqrt * inv_sqrt
    off = -(T / dz) * inv_sqrt[:-1] * inv_sqrt[1:]
    top = eigvalsh_tridiagonal(diag, off, select="i", select_range=(n - 1, n - 1))
    return float(math.sqrt(top[0]))


def stability_limit(grid: Grid, m: float, T: float, M: float) -> float:
    """The explicit scheme's limit: stable for dt < 2 / omega_max (leapfrog, central damping)."""
    return 2.0 / highest_frequency(grid, m, T, M)


def check_stability(grid: Grid, m: float, T: float, M: float, dt: float) -> float:
    """Raise :class:`StabilityError` giving the limit when dt is not below it; return the limit."""
    limit = stability_limit(grid, m, T, M)
    if not dt < limit:
        raise StabilityError(
            f"dt = {dt:g} s is not below the stability limit of the explicit scheme on this grid: "
            f"dt < 2/omega_max = {limit:.6g} s (omega_max = {2.0 / limit:.6g} rad/s for dz = "
            f"{grid.dz:g}, CFL dz/sqrt(T/m) = {grid.dz / math.sqrt(T / m):.6g} s); choose dt < "
            f"{limit:.6g}")
    return limit


@njit(cache=True)
def _source(src_space: NDArray[np.float64], src_time: NDArray[np.float64], i: int, k: int) -> float:
    total = 0.0
    for q in range(src_space.shape[0]):
        total += src_space[q, i] * src_time[q, k]
    return total


@njit(cache=True)
def _scheme_coefficients(m: float, c: float, T: float, M: float, dz: float, dt: float) -> tuple:
    """The constants of one step, shared by :func:`advance` and :func:`advance_block`.

    Interior update p+ = a_side (p_{i+1} + p_{i-1}) + a_mid p_i - a_prev p-_i (+ dt^2 f_i inv_int);
    tip update with the lumped mass M + m dz/2 and damping c dz/2 (see the module docstring).
    """
    mass_tip = M + 0.5 * m * dz
    damp_tip = 0.5 * c * dz
    dt2 = dt * dt
    inv_dz = 1.0 / dz
    inv_dz2 = inv_dz * inv_dz
    inv_2dz = 0.5 * inv_dz
    inv_2dt = 0.5 / dt
    inv_m = 1.0 / m
    inv_mass_tip = 1.0 / mass_tip
    inv_int = 1.0 / (m + 0.5 * c * dt)
    a_side = dt2 * T * inv_dz2 * inv_int
    a_mid = (2.0 * m - 2.0 * dt2 * T * inv_dz2) * inv_int
    a_prev = (m - 0.5 * c * dt) * inv_int
    inv_tip = 1.0 / (mass_tip + 0.5 * damp_tip * dt)
    coef_tip = mass_tip - 0.5 * damp_tip * dt
    return (mass_tip, damp_tip, dt2, inv_dz, inv_dz2, inv_2dz, inv_2dt, inv_m, inv_mass_tip, inv_int,
            a_side, a_mid, a_prev, inv_tip, coef_tip)


@njit(cache=True)
def advance(p_prev: NDArray[np.float64], p_curr: NDArray[np.float64], ctrl: NDArray[np.float64],
            k_start: int, k_stop: int, final: bool,
            plant: NDArray[np.float64], consts: NDArray[np.float64], free: bool, pddot_mode: int,
            uses_d: bool, d_arr: NDArray[np.float64], src_space: NDArray[np.float64],
            src_time: NDArray[np.float64], store_every: int,
            p_out: NDArray[np.float64], v_out: NDArray[np.float64], sig_out: NDArray[np.float64],
            step_out: NDArray[np.int64], counters: NDArray[np.int64],
            scratch: NDArray[np.float64], loop: int, mon: NDArray[np.float64],
            u_mean_out: NDArray[np.float64]) -> int:  # pragma: no cover - compiled
    """Advance one trajectory over the levels k = k_start .. k_stop - 1.

    State (mutated in place): ``p_prev`` = p^{k-1}, ``p_curr`` = p^k, ``ctrl`` =
    [ub, x, ub'_prev, x'_prev, p_t'(s)_prev, have_prev, the five measurements at t^{k-1}]
    (:data:`sim.controller.CTRL_SIZE`), advanced by the ``loop``'s integrator
    (:func:`sim.controller.advance_controller`).  ``plant`` = [m, c, T, M, dz, dt].
    ``mon`` accumulates the monitors of every level (:func:`sim.controller.monitor_level`);
    ``u_mean_out[r]`` is the exact mean of the applied input over the interval from the
    previous stored instant to row r's (:func:`sim.controller.close_interval`).
    Each level's record (p^k, v^k, SIGNALS) is written to row counters[0] of the
    outputs when k is a multiple of ``store_every``; a run that stops, and the
    last level when ``final``, always leaves its last good record stored.
    counters = [records stored, event level, last stored level].  ``scratch``
    (:func:`scratch_size`) carries the previous level's velocity and record between calls.
    Returns STATUS_OK, STATUS_BARRIER (|p(s,t^k)| >= B: the control law is
    undefined there), STATUS_NONFINITE (record k not finite) or STATUS_STIFF (the sampled
    loop's explicit step is beyond its limit at level k; nothing of level k is recorded).
    """
    m = plant[0]
    c = plant[1]
    T = plant[2]
    M = plant[3]
    dz = plant[4]
    dt = plant[5]
    B = consts[6]
    uM = consts[5]
    n = p_curr.shape[0] - 1
    (mass_tip, damp_tip, dt2, inv_dz, inv_dz2, inv_2dz, inv_2dt, inv_m, inv_mass_tip, inv_int,
     a_side, a_mid, a_prev, inv_tip, coef_tip) = _scheme_coefficients(m, c, T, M, dz, dt)
    src_coef = dt2 * inv_int
    has_src = src_space.shape[0] > 0
    # d p_tt'(s,t) / du of the model-based estimate: (3/(2 dz)) / (M + m dz/2)
    beta_model = 3.0 * inv_2dz * inv_mass_tip
    # work buffers: three rotating levels, two velocity and two record buffers
    w0 = scratch[0:n + 1]
    w1 = scratch[n + 1:2 * n + 2]
    w2 = scratch[2 * n + 2:3 * n + 3]
    vb0 = scratch[3 * n + 3:4 * n + 4]
    vb1 = scratch[4 * n + 4:5 * n + 5]
    rb0 = scratch[5 * n + 5:5 * n + 5 + N_SIGNALS]
    rb1 = scratch[5 * n + 5 + N_SIGNALS:5 * n + 5 + 2 * N_SIGNALS]
    for i in range(n + 1):
        w0[i] = p_prev[i]
        w1[i] = p_curr[i]
    pm = w0      # p^{k-1}
    pc = w1      # p^k
    pn = w2      # p^{k+1}
    v = vb1      # v^k (being computed)
    v_prev = vb0  # v^{k-1} (kept from the previous call in vb0)
    rec = rb1
    rec_prev = rb0
    have_prev_rec = k_start > 0
    prev_stored = counters[2] == k_start - 1
    status = STATUS_OK
    parity = 0
    # levels until the next stored one (k_start % store_every == 0 stores at once)
    countdown = (store_every - k_start % store_every) % store_every
    if free:
        for j in range(6, N_SIGNALS):
            rb0[j] = 0.0
            rb1[j] = 0.0
    for k in range(k_start, k_stop):
        if not free and not abs(pc[n]) < B:
            status = STATUS_BARRIER
            counters[1] = k
            break
        ub = ctrl[0]
        x = ctrl[1]
        u = 0.0 if free else uM * math.tanh(ub / uM)
        dk = d_arr[k]
        # string: p^{k+1}
        pn[0] = 0.0
        total = 0.0
        for i in range(1, n):
            val = a_side * (pc[i + 1] + pc[i - 1]) + a_mid * pc[i] - a_prev * pm[i]
            if has_src:
                val += src_coef * _source(src_space, src_time, i, k)
            pn[i] = val
            total += val
        force = u + dk - T * (pc[n] - pc[n - 1]) * inv_dz
        if has_src:
            force += 0.5 * dz * _source(src_space, src_time, n, k)
        pn[n] = (dt2 * force + 2.0 * mass_tip * pc[n] - coef_tip * pm[n]) * inv_tip
        total += pn[n]
        for i in range(n + 1):
            v[i] = (pn[i] - pm[i]) * inv_2dt
        y1 = pc[n]
        y2 = v[n]
        w = (3.0 * pc[n] - 4.0 * pc[n - 1] + pc[n - 2]) * inv_2dz
        wd = (3.0 * v[n] - 4.0 * v[n - 1] + v[n - 2]) * inv_2dz
        # model accelerations of the last three nodes (semi-discrete (1) and (3))
        i = n - 2
        acc0 = T * (pc[i + 1] - 2.0 * pc[i] + pc[i - 1]) * inv_dz2 - c * v[i]
        i = n - 1
        acc1 = T * (pc[i + 1] - 2.0 * pc[i] + pc[i - 1]) * inv_dz2 - c * v[i]
        if has_src:
            acc0 += _source(src_space, src_time, n - 2, k)
            acc1 += _source(src_space, src_time, n - 1, k)
        acc0 *= inv_m
        acc1 *= inv_m
        f_tip = u - T * (pc[n] - pc[n - 1]) * inv_dz - damp_tip * v[n]
        if uses_d:
            f_tip += dk
        if has_src:
            f_tip += 0.5 * dz * _source(src_space, src_time, n, k)
        acc2 = f_tip * inv_mass_tip
        wdd_model = (3.0 * acc2 - 4.0 * acc1 + acc0) * inv_2dz
        if pddot_mode == DIFFERENCE and ctrl[5] > 0.5:
            wdd = (wd - ctrl[4]) / dt
            beta = 0.0
        else:
            wdd = wdd_model
            beta = beta_model
        rec[0] = y1
        rec[1] = y2
        rec[2] = w
        rec[3] = wd
        rec[4] = wdd
        rec[5] = dk
        if not free:
            rec[6] = ub
            rec[7] = x
            out = control_law_given_u(y1, y2, w, wd, wdd, ub, x, u, consts)
            for j in range(len(out)):
                rec[8 + j] = out[j]
        finite = math.isfinite(total)
        for j in range(N_SIGNALS):
            if not math.isfinite(rec[j]):
                finite = False
        if not finite:
            status = STATUS_NONFINITE
            counters[1] = k
            break
        if not free:
            if not advance_controller(ctrl, mon, out, (y1, y2, w, wd, wdd - beta * u), beta, dt, k * dt, k,
                                      consts, loop, wd):
                status = STATUS_STIFF
                counters[1] = k
                break
        monitor_level(mon, y1, u, ub, x, rec[20], rec[18], rec[23], dt, uM, B, consts[7], free)
        if countdown == 0:
            countdown = store_every - 1
            r = counters[0]
            for i in range(n + 1):
                p_out[r, i] = pc[i]
                v_out[r, i] = v[i]
            for j in range(N_SIGNALS):
                sig_out[r, j] = rec[j]
            u_mean_out[r] = close_interval(mon, rec[U_COLUMN], k)
            step_out[r] = k
            counters[0] = r + 1
            counters[2] = k
            prev_stored = True
        else:
            countdown -= 1
            prev_stored = False
        have_prev_rec = True
        # rotate: (p^{k-1}, p^k, p^{k+1}) <- (p^k, p^{k+1}, p^{k-1}); v and record buffers swap
        tmp = pm
        pm = pc
        pc = pn
        pn = tmp
        tmp = v_prev
        v_prev = v
        v = tmp
        tmp = rec_prev
        rec_prev = rec
        rec = tmp
        parity = 1 - parity
    # here (pm, v_prev, rec_prev) is the last good record, (pm, pc) the state
    if (status != STATUS_OK or final) and have_prev_rec and not prev_stored:
        r = counters[0]
        for i in range(n + 1):
            p_out[r, i] = pm[i]
            v_out[r, i] = v_prev[i]
        for j in range(N_SIGNALS):
            sig_out[r, j] = rec_prev[j]
        last = counters[1] - 1 if status != STATUS_OK else k_stop - 1
        u_mean_out[r] = close_interval(mon, rec_prev[U_COLUMN], last)
        step_out[r] = last
        counters[0] = r + 1
        counters[2] = last
    for i in range(n + 1):
        p_prev[i] = pm[i]
        p_curr[i] = pc[i]
    # keep the previous level's velocity and record in their fixed slots for the next call
    if parity == 1:
        for i in range(n + 1):
            vb0[i] = v_prev[i]
        for j in range(N_SIGNALS):
            rb0[j] = rec_prev[j]
    return status


@njit(cache=True)
def _store_record(p_src: NDArray[np.float64], v_src: NDArray[np.float64], rec_src: NDArray[np.float64], j: int,
                  level: int, p_out: NDArray[np.float64], v_out: NDArray[np.float64], sig_out: NDArray[np.float64],
                  step_out: NDArray[np.int64], counters: NDArray[np.int64], mon: NDArray[np.float64],
                  u_mean_out: NDArray[np.float64]) -> None:  # pragma: no cover
    r = counters[j, 0]
    u_mean_out[j, r] = close_interval(mon[j], rec_src[j, U_COLUMN], level)
    for i in range(p_src.shape[0]):
        p_out[j, r, i] = p_src[i, j]
        v_out[j, r, i] = v_src[i, j]
    for q in range(N_SIGNALS):
        sig_out[j, r, q] = rec_src[j, q]
    step_out[j, r] = level
    counters[j, 0] = r + 1
    counters[j, 2] = level


@njit(cache=True)
def advance_block(W: NDArray[np.float64], V: NDArray[np.float64], REC: NDArray[np.float64], rot: NDArray[np.int64],
                  ctrl: NDArray[np.float64], status: NDArray[np.int64], k_start: int, k_stop: int, final: bool,
                  plant: NDArray[np.float64], consts: NDArray[np.float64], free: bool, pddot_mode: int,
                  uses_d: bool, d_arr: NDArray[np.float64], store_every: int, p_out: NDArray[np.float64],
                  v_out: NDArray[np.float64], sig_out: NDArray[np.float64], step_out: NDArray[np.int64],
                  counters: NDArray[np.int64], stop_value: NDArray[np.float64], loop: int, mon: NDArray[np.float64],
                  u_mean_out: NDArray[np.float64]) -> None:  # pragma: no cover
    """:func:`advance` for a block of K trajectories stored side by side (no distributed load).

    The levels are ``W[rot[0]]`` = p^{k-1}, ``W[rot[1]]`` = p^k (each (n+1, K), trajectories on
    the last axis so that the string update vectorises over them); ``V[rot[3]]`` and
    ``REC[rot[3]]`` hold the previous level's velocity and record.  Every operation on one
    trajectory is the one :func:`advance` performs, in the same order, so the results are
    identical to single runs.  Trajectories whose ``status`` is not STATUS_OK are not advanced
    (their columns are still computed, and ignored).
    """
    m = plant[0]
    c = plant[1]
    T = plant[2]
    M = plant[3]
    dz = plant[4]
    dt = plant[5]
    B = consts[6]
    uM = consts[5]
    n = W.shape[1] - 1
    K = W.shape[2]
    (mass_tip, damp_tip, dt2, inv_dz, inv_dz2, inv_2dz, inv_2dt, inv_m, inv_mass_tip, inv_int,
     a_side, a_mid, a_prev, inv_tip, coef_tip) = _scheme_coefficients(m, c, T, M, dz, dt)
    beta_model = 3.0 * inv_2dz * inv_mass_tip
    ia = rot[0]
    ib = rot[1]
    ic = rot[2]
    iv = rot[3]
    u = np.zeros(K)
    total = np.zeros(K)
    have_prev = np.zeros(K, dtype=np.bool_)
    prev_stored = np.zeros(K, dtype=np.bool_)
    for j in range(K):
        have_prev[j] = k_start > 0
        prev_stored[j] = counters[j, 2] == k_start - 1
    if free:
        for q in range(2):
            for j in range(K):
                for g in range(6, N_SIGNALS):
                    REC[q, j, g] = 0.0
    countdown = (store_every - k_start % store_every) % store_every
    for k in range(k_start, k_stop):
        pm = W[ia]
        pc = W[ib]
        pn = W[ic]
        vp = V[iv]
        v = V[1 - iv]
        recp = REC[iv]
        rec = REC[1 - iv]
        active = 0
        for j in range(K):
            if status[j] != STATUS_OK:
                continue
            if not free and not abs(pc[n, j]) < B:
                status[j] = STATUS_BARRIER
                counters[j, 1] = k
                stop_value[j] = abs(pc[n, j])
                if have_prev[j] and not prev_stored[j]:
                    _store_record(pm, vp, recp, j, k - 1, p_out, v_out, sig_out, step_out, counters, mon, u_mean_out)
                continue
            active += 1
            u[j] = 0.0 if free else uM * math.tanh(ctrl[j, 0] / uM)
        if active == 0:
            break
        for j in range(K):
            pn[0, j] = 0.0
            total[j] = 0.0
        for i in range(1, n):
            for j in range(K):
                pn[i, j] = a_side * (pc[i + 1, j] + pc[i - 1, j]) + a_mid * pc[i, j] - a_prev * pm[i, j]
        for i in range(1, n):
            for j in range(K):
                total[j] += pn[i, j]
        for j in range(K):
            force = u[j] + d_arr[j, k] - T * (pc[n, j] - pc[n - 1, j]) * inv_dz
            pn[n, j] = (dt2 * force + 2.0 * mass_tip * pc[n, j] - coef_tip * pm[n, j]) * inv_tip
            total[j] += pn[n, j]
        for i in range(n + 1):
            for j in range(K):
                v[i, j] = (pn[i, j] - pm[i, j]) * inv_2dt
        store_now = countdown == 0
        for j in range(K):
            if status[j] != STATUS_OK:
                continue
            dk = d_arr[j, k]
            y1 = pc[n, j]
            y2 = v[n, j]
            w = (3.0 * pc[n, j] - 4.0 * pc[n - 1, j] + pc[n - 2, j]) * inv_2dz
            wd = (3.0 * v[n, j] - 4.0 * v[n - 1, j] + v[n - 2, j]) * inv_2dz
            i = n - 2
            acc0 = T * (pc[i + 1, j] - 2.0 * pc[i, j] + pc[i - 1, j]) * inv_dz2 - c * v[i, j]
            i = n - 1
            acc1 = T * (pc[i + 1, j] - 2.0 * pc[i, j] + pc[i - 1, j]) * inv_dz2 - c * v[i, j]
            acc0 *= inv_m
            acc1 *= inv_m
            f_tip = u[j] - T * (pc[n, j] - pc[n - 1, j]) * inv_dz - damp_tip * v[n, j]
            if uses_d:
                f_tip += dk
            acc2 = f_tip * inv_mass_tip
            wdd_model = (3.0 * acc2 - 4.0 * acc1 + acc0) * inv_2dz
            if pddot_mode == DIFFERENCE and ctrl[j, 5] > 0.5:
                wdd = (wd - ctrl[j, 4]) / dt
                beta = 0.0
            else:
                wdd = wdd_model
                beta = beta_model
            rec[j, 0] = y1
            rec[j, 1] = y2
            rec[j, 2] = w
            rec[j, 3] = wd
            rec[j, 4] = wdd
            rec[j, 5] = dk
            ub = ctrl[j, 0]
            x = ctrl[j, 1]
            if not free:
                rec[j, 6] = ub
                rec[j, 7] = x
                out = control_law_given_u(y1, y2, w, wd, wdd, ub, x, u[j], consts)
                for g in range(len(out)):
                    rec[j, 8 + g] = out[g]
            finite = math.isfinite(total[j])
            for g in range(N_SIGNALS):
                if not math.isfinite(rec[j, g]):
                    finite = False
            if not finite:
                status[j] = STATUS_NONFINITE
                counters[j, 1] = k
                if have_prev[j] and not prev_stored[j]:
                    _store_record(pm, vp, recp, j, k - 1, p_out, v_out, sig_out, step_out, counters, mon, u_mean_out)
                continue
            if not free:
                if not advance_controller(ctrl[j], mon[j], out, (y1, y2, w, wd, wdd - beta * u[j]), beta, dt,
                                          k * dt, k, consts, loop, wd):
                    status[j] = STATUS_STIFF
                    counters[j, 1] = k
                    if have_prev[j] and not prev_stored[j]:
                        _store_record(pm, vp, recp, j, k - 1, p_out, v_out, sig_out, step_out, counters, mon,
                                      u_mean_out)
                    continue
            monitor_level(mon[j], y1, u[j], ub, x, rec[j, 20], rec[j, 18], rec[j, 23], dt, uM, B, consts[7], free)
            if store_now:
                _store_record(pc, v, rec, j, k, p_out, v_out, sig_out, step_out, counters, mon, u_mean_out)
                prev_stored[j] = True
            else:
                prev_stored[j] = False
            have_prev[j] = True
        if store_now:
            countdown = store_every - 1
        else:
            countdown -= 1
        tmp = ia
        ia = ib
        ib = ic
        ic = tmp
        iv = 1 - iv
    if final:
        for j in range(K):
            if status[j] == STATUS_OK and have_prev[j] and not prev_stored[j]:
                _store_record(W[ia], V[iv], REC[iv], j, k_stop - 1, p_out, v_out, sig_out, step_out, counters,
                               mon, u_mean_out)
    rot[0] = ia
    rot[1] = ib
    rot[2] = ic
    rot[3] = iv


@njit(cache=True, parallel=True)
def advance_blocks(W: NDArray[np.float64], V: NDArray[np.float64], REC: NDArray[np.float64], rot: NDArray[np.int64],
                   ctrl: NDArray[np.float64], status: NDArray[np.int64], k_start: int, k_stop: int, final: bool,
                   plant: NDArray[np.float64], consts: NDArray[np.float64], free: bool, pddot_mode: int,
                   uses_d: bool, d_arr: NDArray[np.float64], store_every: int, p_out: NDArray[np.float64],
                   v_out: NDArray[np.float64], sig_out: NDArray[np.float64], step_out: NDArray[np.int64],
                   counters: NDArray[np.int64], stop_value: NDArray[np.float64], loop: int, mon: NDArray[np.float64],
                   u_mean_out: NDArray[np.float64]) -> None:  # pragma: no cover
    """:func:`advance_block` over the blocks (first axis of every argument but the shared ones), in threads."""
    for b in prange(W.shape[0]):
        advance_block(W[b], V[b], REC[b], rot[b], ctrl[b], status[b], k_start, k_stop, final, plant, consts, free,
                      pddot_mode, uses_d, d_arr[b], store_every, p_out[b], v_out[b], sig_out[b], step_out[b],
                      counters[b], stop_value[b], loop, mon[b], u_mean_out[b])


def scratch_size(n: int) -> int:
    """Length of the work array :func:`advance` needs for a grid of n cells."""
    return 5 * (n + 1) + 2 * N_SIGNALS


def initial_previous_level(p0: NDArray[np.float64], v0: NDArray[np.float64], a0: NDArray[np.float64],
                           dt: float) -> NDArray[np.float64]:
    """p^{-1} = p^0 - dt v^0 + (dt^2/2) a^0 (the second-order Taylor start)."""
    p_prev = p0 - dt * v0 + 0.5 * dt * dt * a0
    p_prev[0] = 0.0
    return p_prev


def model_acceleration(p: NDArray[np.float64], v: NDArray[np.float64], force_tip: float,
                       f: NDArray[np.float64] | None, m: float, c: float, T: float, M: float,
                       dz: float) -> NDArray[np.float64]:
    """Accelerations of every node from the semi-discrete model (1), (3) (zero at the clamp)."""
    a = np.zeros_like(p)
    a[1:-1] = (T * (p[2:] - 2.0 * p[1:-1] + p[:-2]) / dz**2 - c * v[1:-1]) / m
    tip = force_tip - T * (p[-1] - p[-2]) / dz - 0.5 * c * dz * v[-1]
    if f is not None:
        a[1:-1] += f[1:-1] / m
        tip += 0.5 * dz * f[-1]
    a[-1] = tip / (M + 0.5 * m * dz)
    return a


def pure_python(func: Any, _memo: dict[int, Any] | None = None) -> Any:
    """The plain-Python version of a numba-compiled function: its ``py_func`` with every compiled
    function it calls (through its module's globals) replaced, recursively, by theirs.

    No compiled code runs inside the result; it is the benchmark's baseline and the
    cross-check of the kernels.
    """
    memo: dict[int, Any] = {} if _memo is None else _memo
    if id(func) in memo:
        return memo[id(func)]
    base = func.py_func
    namespace = dict(base.__globals__)
    result = types.FunctionType(base.__code__, namespace, base.__name__, base.__defaults__, base.__closure__)
    memo[id(func)] = result
    for name, value in base.__globals__.items():
        if isinstance(value, Dispatcher):
            namespace[name] = pure_python(value, memo)
    return result


def run_numpy_reference(p_prev: NDArray[np.float64], p_curr: NDArray[np.float64],
                        ctrl: NDArray[np.float64], n_levels: int, plant: NDArray[np.float64],
                        consts: NDArray[np.float64], free: bool, pddot_mode: int, uses_d: bool,
                        d_arr: NDArray[np.float64], loop: int = LOOP_SAMPLED) -> dict[str, Any]:
    """The same scheme as a straightforward per-step numpy loop (no compiled code anywhere).

    Runs levels 0 .. n_levels - 1 from p^{-1}, p^0 and stores every level.  The string update
    is one vectorised numpy expression per step; the control law, the controller integrator of
    ``loop`` and the monitors are the kernels' own functions run as plain Python
    (:func:`pure_python`).  No distributed load and no stopping rule other than the barrier
    check and the sampled loop's stiffness refusal: this is the cross-check of :func:`advance`
    and the benchmark's baseline.  Returns the stored arrays and the monitors (``mon``).
    """
    m, c, T, M, dz, dt = (float(q) for q in plant)
    B, uM = float(consts[6]), float(consts[5])
    law = pure_python(control_law_given_u)
    step_controller = pure_python(advance_controller)
    monitor = pure_python(monitor_level)
    p_prev = p_prev.copy()
    p_curr = p_curr.copy()
    ctrl = ctrl.astype(np.float64).copy()
    mon = initial_monitors()
    mass_tip = M + 0.5 * m * dz
    damp_tip = 0.5 * c * dz
    beta_model = 3.0 / (2.0 * dz * mass_tip)
    records = np.zeros((n_levels, N_SIGNALS))
    ps = np.zeros((n_levels, p_curr.size))
    vs = np.zeros((n_levels, p_curr.size))
    for k in range(n_levels):
        if not free and not abs(p_curr[-1]) < B:
            records, ps, vs = records[:k], ps[:k], vs[:k]
            break
        ub, x = float(ctrl[0]), float(ctrl[1])
        u = 0.0 if free else uM * math.tanh(ub / uM)
        p_next = np.zeros_like(p_curr)
        lap = (p_curr[2:] - 2.0 * p_curr[1:-1] + p_curr[:-2]) / dz**2
        p_next[1:-1] = ((dt * dt * T * lap + 2.0 * m * p_curr[1:-1] - (m - 0.5 * c * dt) * p_prev[1:-1])
                        / (m + 0.5 * c * dt))
        force = u + d_arr[k] - T * (p_curr[-1] - p_curr[-2]) / dz
        p_next[-1] = ((dt * dt * force + 2.0 * mass_tip * p_curr[-1]
                       - (mass_tip - 0.5 * damp_tip * dt) * p_prev[-1])
                      / (mass_tip + 0.5 * damp_tip * dt))
        v = (p_next - p_prev) / (2.0 * dt)
        w = (3.0 * p_curr[-1] - 4.0 * p_curr[-2] + p_curr[-3]) / (2.0 * dz)
        wd = (3.0 * v[-1] - 4.0 * v[-2] + v[-3]) / (2.0 * dz)
        a = model_acceleration(p_curr[-4:] if p_curr.size > 3 else p_curr, v[-4:], u + (d_arr[k] if uses_d else 0.0),
                               None, m, c, T, M, dz)
        wdd = (3.0 * a[-1] - 4.0 * a[-2] + a[-3]) / (2.0 * dz)
        beta = beta_model
        if pddot_mode == DIFFERENCE and ctrl[5] > 0.5:
            wdd = (wd - ctrl[4]) / dt
            beta = 0.0
        rec = np.zeros(N_SIGNALS)
        rec[:6] = (p_curr[-1], v[-1], w, wd, wdd, d_arr[k])
        if not free:
            rec[6:8] = (ub, x)
            out = law(p_curr[-1], v[-1], w, wd, wdd, ub, x, u, consts)
            rec[8:] = out
            if not step_controller(ctrl, mon, out, (p_curr[-1], v[-1], w, wd, wdd - beta * u), beta, dt, k * dt, k,
                                   consts, loop, wd):
                records, ps, vs = records[:k], ps[:k], vs[:k]
                break
        monitor(mon, p_curr[-1], u, ub, x, rec[20], rec[18], rec[23], dt, uM, B, float(consts[7]), free)
        records[k] = rec
        ps[k] = p_curr
        vs[k] = v
        p_prev, p_curr = p_curr, p_next
    return {"signals": records, "p": ps, "pdot": vs, "mon": mon}
