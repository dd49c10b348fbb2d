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

Implementation: one compiled step kernel, :func:`advance_block` (numba, compiled once and
cached on disk): a block of runs side by side, so that the string update
(:func:`string_step`, the package's one string step; the fast-Nussbaum method of
:mod:`sim.fast` takes it too) vectorises over them; a single run is a block of one, an
ensemble many blocks in threads (:func:`advance_blocks`), so an ensemble's run j is
bitwise the single run.  :func:`run_numpy_reference` is a straightforward per-step numpy
loop used to cross-check the compiled kernel and as the benchmark baseline.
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
           "stability_limit", "StabilityError", "ControllerStiffnessError", "advance_block",
           "advance_blocks", "string_step", "tip_data", "run_numpy_reference",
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
    """The constants of one step, shared by every kernel that takes the scheme's step.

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
            a_side, a_mid, a_prev, inv_tip, coef_tip, T, c, dz)


@njit(cache=True)
def string_step(W: NDArray[np.float64], im: int, ic: int, inn: int, force: NDArray[np.float64], co: tuple,
                src_space: NDArray[np.float64], src_time: NDArray[np.float64], k: int,
                total: NDArray[np.float64]) -> None:  # pragma: no cover - compiled
    """The leapfrog step p^{k+1} of (1)-(3) for K runs side by side: the one string step of the package.

    ``W[im]``, ``W[ic]``, ``W[inn]`` = p^{k-1}, p^k, p^{k+1}, each (n+1, K) (runs on the last axis,
    so that the loops over runs vectorise; indexed in place, no views per step); ``force[j]`` the
    tip force u + d of run j at t^k (the tip equation (3) adds the string's pull -T p'(s) and, with
    a distributed load, its half cell); ``co`` = :func:`_scheme_coefficients`.  ``src_space``
    (Q, n+1), ``src_time`` (Q, levels): the distributed load f = sum_q src_space[q] src_time[q]
    shared by the runs (Q = 0: none).  ``total[j]`` receives the sum of run j's new level (its
    finiteness is the kernels' check).
    """
    mass_tip = co[0]
    dt2 = co[2]
    inv_dz = co[3]
    inv_int = co[9]
    a_side = co[10]
    a_mid = co[11]
    a_prev = co[12]
    inv_tip = co[13]
    coef_tip = co[14]
    T = co[15]
    n = W.shape[1] - 1
    K = W.shape[2]
    has_src = src_space.shape[0] > 0
    for j in range(K):
        W[inn, 0, j] = 0.0
        total[j] = 0.0
    if K == 1 and not has_src:
        # one run: the same operations without the loop over runs (whose set-up would cost more than them)
        acc = 0.0
        for i in range(1, n):
            val = a_side * (W[ic, i + 1, 0] + W[ic, i - 1, 0]) + a_mid * W[ic, i, 0] - a_prev * W[im, i, 0]
            W[inn, i, 0] = val
            acc += val
        total[0] = acc
    else:
        for i in range(1, n):
            f = dt2 * inv_int * _source(src_space, src_time, i, k) if has_src else 0.0
            for j in range(K):
                val = a_side * (W[ic, i + 1, j] + W[ic, i - 1, j]) + a_mid * W[ic, i, j] - a_prev * W[im, i, j]
                if has_src:
                    val += f
                W[inn, i, j] = val
                total[j] += val
    tip_load = 0.5 * co[17] * _source(src_space, src_time, n, k) if has_src else 0.0
    for j in range(K):
        f_tip = force[j] + tip_load - T * (W[ic, n, j] - W[ic, n - 1, j]) * inv_dz
        W[inn, n, j] = (dt2 * f_tip + 2.0 * mass_tip * W[ic, n, j] - coef_tip * W[im, n, j]) * inv_tip
        total[j] += W[inn, n, j]


@njit(cache=True)
def tip_data(W: NDArray[np.float64], ic: int, V: NDArray[np.float64], iv: int, j: int,
             co: tuple) -> tuple:  # pragma: no cover - compiled
    """What the controller measures of run j at one level: p = W[ic] and p_t = V[iv], each (n+1, K).

    Returns (y1, y2, w, wd, acc0, acc1, spring, damping): y1 = p(s), y2 = p_t(s) (7), w = p'(s) and
    wd = p_t'(s) by the second-order one-sided difference, acc0 and acc1 the semi-discrete
    accelerations (1) of nodes n-2 and n-1 (no distributed load), spring = T (p_n - p_{n-1}) / dz and
    damping = (c dz/2) p_t(s), the string's pull and its half cell's damping in the tip equation (3)
    (the tip accelerates at (u + d - spring - damping) / (M + m dz/2)).
    """
    inv_dz2 = co[4]
    inv_2dz = co[5]
    inv_m = co[7]
    inv_dz = co[3]
    damp_tip = co[1]
    T = co[15]
    c = co[16]
    n = W.shape[1] - 1
    y1 = W[ic, n, j]
    y2 = V[iv, n, j]
    w = (3.0 * W[ic, n, j] - 4.0 * W[ic, n - 1, j] + W[ic, n - 2, j]) * inv_2dz
    wd = (3.0 * V[iv, n, j] - 4.0 * V[iv, n - 1, j] + V[iv, n - 2, j]) * inv_2dz
    i = n - 2
    acc0 = (T * (W[ic, i + 1, j] - 2.0 * W[ic, i, j] + W[ic, i - 1, j]) * inv_dz2 - c * V[iv, i, j]) * inv_m
    i = n - 1
    acc1 = (T * (W[ic, i + 1, j] - 2.0 * W[ic, i, j] + W[ic, i - 1, j]) * inv_dz2 - c * V[iv, i, j]) * inv_m
    return y1, y2, w, wd, acc0, acc1, T * (W[ic, n, j] - W[ic, n - 1, j]) * inv_dz, damp_tip * V[iv, n, j]


@njit(cache=True)
def _store_record(W: NDArray[np.float64], ip: int, V: NDArray[np.float64], REC: NDArray[np.float64], iv: int, j: int,
                  level: int, p_out: NDArray[np.float64], v_out: NDArray[np.float64], sig_out: NDArray[np.float64],
                  step_out: NDArray[np.int64], counters: NDArray[np.int64], mon: NDArray[np.float64],
                  u_mean_out: NDArray[np.float64]) -> None:  # pragma: no cover
    """Store run j's record of ``level``: p = W[ip], p_t = V[iv], the signals REC[iv, j]."""
    r = counters[j, 0]
    u_mean_out[j, r] = close_interval(mon[j], REC[iv, j, U_COLUMN], level)
    for i in range(W.shape[1]):
        p_out[j, r, i] = W[ip, i, j]
        v_out[j, r, i] = V[iv, i, j]
    for q in range(N_SIGNALS):
        sig_out[j, r, q] = REC[iv, j, q]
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
                  u_mean_out: NDArray[np.float64], src_space: NDArray[np.float64],
                  src_time: NDArray[np.float64]) -> None:  # pragma: no cover
    """Advance a block of K trajectories over the levels k = k_start .. k_stop - 1: the simulator's kernel.

    A single run is a block of one (:func:`sim.run.simulate`); an ensemble is many blocks
    (:func:`advance_blocks`).  The levels are ``W[rot[0]]`` = p^{k-1}, ``W[rot[1]]`` = p^k (each
    (n+1, K), trajectories on the last axis so that the string update vectorises over them);
    ``V[rot[3]]`` and ``REC[rot[3]]`` hold the previous level's velocity and record; ``rot`` is
    updated so that the next call continues.  Per trajectory j: ``ctrl[j]`` = [ub, x, ub'_prev,
    x'_prev, p_t'(s)_prev, have_prev, the five measurements at t^{k-1}] (:data:`sim.controller.CTRL_SIZE`),
    advanced by the ``loop``'s integrator (:func:`sim.controller.advance_controller`); ``plant`` =
    [m, c, T, M, dz, dt]; ``mon[j]`` accumulates the monitors of every level
    (:func:`sim.controller.monitor_level`); ``u_mean_out[j, r]`` is the exact mean of the applied
    input over the interval from the previous stored instant to row r's
    (:func:`sim.controller.close_interval`).  Each level's record (p^k, v^k, SIGNALS) is written to
    row counters[j, 0] of the outputs when k is a multiple of ``store_every``; a run that stops, and
    the last level when ``final``, always leaves its last good record stored.  counters[j] =
    [records stored, event level, last stored level].  ``status[j]`` becomes STATUS_BARRIER
    (|p(s,t^k)| >= B: the control law is undefined there; ``stop_value[j]`` = |p(s,t^k)|),
    STATUS_NONFINITE (record k not finite) or STATUS_STIFF (the sampled loop's explicit step is
    beyond its limit at level k; nothing of level k is recorded); trajectories whose status is not
    STATUS_OK are not advanced (their columns are still computed, and ignored).  ``src_space``,
    ``src_time``: an optional distributed load shared by the block (:func:`string_step`).
    """
    m, c, T, M, dz, dt = plant[0], plant[1], plant[2], plant[3], plant[4], plant[5]
    B, uM = consts[6], consts[5]
    n = W.shape[1] - 1
    K = W.shape[2]
    co = _scheme_coefficients(m, c, T, M, dz, dt)
    inv_2dt = co[6]
    inv_2dz = co[5]
    inv_mass_tip = co[8]
    inv_m = co[7]
    has_src = src_space.shape[0] > 0
    # d p_tt'(s,t) / du of the model-based estimate: (3/(2 dz)) / (M + m dz/2)
    beta_model = 3.0 * inv_2dz * inv_mass_tip
    ia = rot[0]
    ib = rot[1]
    ic = rot[2]
    iv = rot[3]
    u = np.zeros(K)
    force = np.zeros(K)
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
    # levels W[ia] = p^{k-1}, W[ib] = p^k, W[ic] = p^{k+1}; V[iv], REC[iv] the previous level's velocity
    # and record, V[jv], REC[jv] this level's (indexed in place: no views per step)
    for k in range(k_start, k_stop):
        jv = 1 - iv
        active = 0
        for j in range(K):
            if status[j] != STATUS_OK:
                continue
            if not free and not abs(W[ib, n, j]) < B:
                status[j] = STATUS_BARRIER
                counters[j, 1] = k
                stop_value[j] = abs(W[ib, n, j])
                if have_prev[j] and not prev_stored[j]:
                    _store_record(W, ia, V, REC, iv, j, k - 1, p_out, v_out, sig_out, step_out, counters, mon,
                                  u_mean_out)
                continue
            active += 1
            u[j] = 0.0 if free else uM * math.tanh(ctrl[j, 0] / uM)
            force[j] = u[j] + d_arr[j, k]
        if active == 0:
            break
        string_step(W, ia, ib, ic, force, co, src_space, src_time, k, total)
        if K == 1:
            for i in range(n + 1):
                V[jv, i, 0] = (W[ic, i, 0] - W[ia, i, 0]) * inv_2dt
        else:
            for i in range(n + 1):
                for j in range(K):
                    V[jv, i, j] = (W[ic, i, j] - W[ia, i, j]) * inv_2dt
        store_now = countdown == 0
        for j in range(K):
            if status[j] != STATUS_OK:
                continue
            dk = d_arr[j, k]
            y1, y2, w, wd, acc0, acc1, spring, damping = tip_data(W, ib, V, jv, j, co)
            f_tip = u[j] - spring - damping
            if uses_d:
                f_tip += dk
            if has_src:
                acc0 += _source(src_space, src_time, n - 2, k) * inv_m
                acc1 += _source(src_space, src_time, n - 1, k) * inv_m
                f_tip += 0.5 * dz * _source(src_space, src_time, n, k)
            acc2 = f_tip * inv_mass_tip
            wdd_model = (3.0 * acc2 - 4.0 * acc1 + acc0) * inv_2dz
            if pddot_mode == DIFFERENCE and ctrl[j, 5] > 0.5:
                wdd = (wd - ctrl[j, 4]) / dt
                beta = 0.0
            else:
                wdd = wdd_model
                beta = beta_model
            REC[jv, j, 0] = y1
            REC[jv, j, 1] = y2
            REC[jv, j, 2] = w
            REC[jv, j, 3] = wd
            REC[jv, j, 4] = wdd
            REC[jv, j, 5] = dk
            ub = ctrl[j, 0]
            x = ctrl[j, 1]
            if not free:
                REC[jv, j, 6] = ub
                REC[jv, j, 7] = x
                out = control_law_given_u(y1, y2, w, wd, wdd, ub, x, u[j], consts)
                for g in range(len(out)):
                    REC[jv, j, 8 + g] = out[g]
            finite = math.isfinite(total[j])
            for g in range(N_SIGNALS):
                if not math.isfinite(REC[jv, j, g]):
                    finite = False
            if not finite:
                status[j] = STATUS_NONFINITE
                counters[j, 1] = k
                if have_prev[j] and not prev_stored[j]:
                    _store_record(W, ia, V, REC, iv, j, k - 1, p_out, v_out, sig_out, step_out, counters, mon,
                                  u_mean_out)
                continue
            if not free:
                if not advance_controller(ctrl[j], mon[j], out, (y1, y2, w, wd, wdd - beta * u[j]), beta, dt,
                                          k * dt, k, consts, loop, wd):
                    status[j] = STATUS_STIFF
                    counters[j, 1] = k
                    if have_prev[j] and not prev_stored[j]:
                        _store_record(W, ia, V, REC, iv, j, k - 1, p_out, v_out, sig_out, step_out, counters,
                                      mon, u_mean_out)
                    continue
            monitor_level(mon[j], y1, u[j], ub, x, REC[jv, j, 20], REC[jv, j, 18], REC[jv, j, 23], dt, uM, B,
                          consts[7], free)
            if store_now:
                _store_record(W, ib, V, REC, jv, j, k, p_out, v_out, sig_out, step_out, counters, mon, u_mean_out)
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
        iv = jv
    if final:
        for j in range(K):
            if status[j] == STATUS_OK and have_prev[j] and not prev_stored[j]:
                _store_record(W, ia, V, REC, iv, j, k_stop - 1, p_out, v_out, sig_out, step_out, counters, mon,
                              u_mean_out)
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
                   u_mean_out: NDArray[np.float64], src_space: NDArray[np.float64],
                   src_time: NDArray[np.float64]) -> None:  # pragma: no cover
    """:func:`advance_block` over the blocks (first axis of every argument but the shared ones), in threads."""
    for b in prange(W.shape[0]):
        advance_block(W[b], V[b], REC[b], rot[b], ctrl[b], status[b], k_start, k_stop, final, plant, consts, free,
                      pddot_mode, uses_d, d_arr[b], store_every, p_out[b], v_out[b], sig_out[b], step_out[b],
                      counters[b], stop_value[b], loop, mon[b], u_mean_out[b], src_space, src_time)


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
    check and the sampled loop's stiffness refusal: this is the cross-check of :func:`advance_block`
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

