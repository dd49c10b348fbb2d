"""The Lyapunov functional (31) along a run, the Nussbaum integrals of (54)-(56) and their errors.

Pure functions of a :class:`~stabcheck.validation.simulation.Run` (or of plain arrays),
each with the discretisation it uses and its order:

* H(t) = Ha + Hb + Hc of (31) from the stored state, with the quadratures of
  :class:`sim.Grid` under which the scheme conserves its energy: ``integral``
  (trapezoidal, the lumped masses; second order) for int p_t^2 and int p p_t, and
  ``integral_of_squared_gradient`` (cell slopes; second order) for int p'^2.  Ha uses
  the controller's own v1, v2, v3 (7)-(9) as recorded by the simulator.  The
  quadrature error is estimated by Richardson against the same rules on every second
  node (:func:`quadrature_correction`, (I_2h - I_h)/3).
* the Nussbaum term (1/omega_x)(eta N(x) - 1) x' of (30), (54) integrated over each
  stored interval (:func:`nussbaum_increments`), exactly in the parts that jump;
* J(t) = (1/omega_x) int_0^t (eta N - 1) x' e^{-sigma (t - tau)} d tau of (55), (56)
  (:func:`discounted_nussbaum`, the weight at each interval's midpoint: second order).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from stabcheck.model.params import Auxiliary, Gains, Plant
from stabcheck.validation.simulation import Run

__all__ = ["LyapunovFunctional", "lyapunov_from_fields", "lyapunov_functional", "quadrature_correction",
           "time_derivative", "nussbaum_term", "nussbaum_antiderivative", "nussbaum_increments",
           "discounted_nussbaum", "discounted_integral"]

Array = NDArray[np.float64]


@dataclass(frozen=True)
class LyapunovFunctional:
    """Ha, Hb, Hc and H of (31) at the stored instants ``t``; Ha1 is the barrier term (10)."""

    t: Array
    Ha1: Array
    Ha: Array
    Hb: Array
    Hc: Array

    @property
    def H(self) -> Array:
        """(31): H = Ha + Hb + Hc."""
        return self.Ha + self.Hb + self.Hc


def _trapezoid(f: Array, dz: float) -> Array:
    return dz * (f[..., 1:-1].sum(axis=-1) + 0.5 * (f[..., 0] + f[..., -1]))


def _squared_gradient(p: Array, dz: float) -> Array:
    g = np.diff(p, axis=-1) / dz
    return (g * g).sum(axis=-1) * dz


def _hb_hc(p: Array, pdot: Array, dz: float, *, m: float, T: float, zeta: float, beta: float
           ) -> tuple[Array, Array]:
    Hb = 0.5 * zeta * m * _trapezoid(pdot * pdot, dz) + 0.5 * zeta * T * _squared_gradient(p, dz)
    Hc = beta * m * _trapezoid(p * pdot, dz)
    return Hb, Hc


def lyapunov_from_fields(t: Array, grid: object, p: Array, pdot: Array, v1: Array, v2: Array, v3: Array,
                         *, m: float, T: float, M: float, B: float, zeta: float, beta: float
                         ) -> LyapunovFunctional:
    """(10), (14), (26), (31) from fields on ``grid`` (a :class:`sim.Grid`; its spacing ``dz``).

    Ha1 = 1/2 ln(B^2/(B^2 - v1^2)), Ha = Ha1 + M v2^2/2 + M v3^2/2,
    Hb = (zeta m/2) int p_t^2 + (zeta T/2) int p'^2, Hc = beta m int p p_t.
    Outside the barrier's domain (|v1| >= B) Ha1 is +inf.
    """
    v1 = np.asarray(v1, dtype=np.float64)
    gap = B * B - v1 * v1
    with np.errstate(divide="ignore", invalid="ignore"):
        Ha1 = np.where(gap > 0, 0.5 * np.log(B * B / np.where(gap > 0, gap, 1.0)), np.inf)
    Ha = Ha1 + 0.5 * M * np.asarray(v2) ** 2 + 0.5 * M * np.asarray(v3) ** 2
    Hb, Hc = _hb_hc(np.asarray(p, dtype=np.float64), np.asarray(pdot, dtype=np.float64),
                    float(grid.dz), m=m, T=T, zeta=zeta, beta=beta)  # type: ignore[attr-defined]
    return LyapunovFunctional(np.asarray(t, dtype=np.float64), Ha1, Ha, np.asarray(Hb), np.asarray(Hc))


def lyapunov_functional(run: Run, plant: Plant, gains: Gains, aux: Auxiliary) -> LyapunovFunctional:
    """(31) along a run, with the simulator's quadratures and recorded v1, v2, v3."""
    pf, gf, af = plant.as_floats(), gains.as_floats(), aux.as_floats()
    s = run.signals
    return lyapunov_from_fields(run.t, run.grid, run.p, run.pdot, s["v1"], s["v2"], s["v3"],
                                m=pf["m"], T=pf["T"], M=pf["M"], B=gf["B"], zeta=af["zeta"], beta=af["beta"])


def quadrature_correction(p: Array, pdot: Array, dz: float, *, m: float, T: float, zeta: float,
                          beta: float) -> tuple[Array, Array]:
    """Richardson estimates (signed) of the quadrature errors of Hb and Hc: (I_2h - I_h)/3.

    I_2h uses the same rules on every second node (spacing 2 dz); both rules are second
    order (I_h = I + C dz^2 + O(dz^4)), so I_h - I = (I_2h - I_h)/3 + O(dz^4).  Zero when the grid has an odd number of
    cells (no coarse grid).
    """
    p = np.asarray(p, dtype=np.float64)
    pdot = np.asarray(pdot, dtype=np.float64)
    if (p.shape[-1] - 1) % 2:
        zero = np.zeros(p.shape[:-1])
        return zero, zero.copy()
    fine = _hb_hc(p, pdot, dz, m=m, T=T, zeta=zeta, beta=beta)
    coarse = _hb_hc(p[..., ::2], pdot[..., ::2], 2 * dz, m=m, T=T, zeta=zeta, beta=beta)
    return (coarse[0] - fine[0]) / 3.0, (coarse[1] - fine[1]) / 3.0


def time_derivative(t: Array, f: Array) -> tuple[Array, Array]:
    """f'(t) by second-order differences (central inside, one-sided at the ends) and its error estimate.

    The estimate is |D_h - D_2h| / 3 where D_2h is the central difference over t[k-2], t[k+2]
    (Richardson: D_h = f' + h^2 f'''/6 + O(h^4), D_2h = f' + 4 h^2 f'''/6 + ...).  At the two
    first and last instants, where D_2h does not exist, the nearest interior estimate is used.
    Kept for reference; (54) is checked in its interval-averaged form instead.
    """
    t = np.asarray(t, dtype=np.float64)
    f = np.asarray(f, dtype=np.float64)
    if t.size < 3:
        return np.zeros_like(f), np.full_like(f, np.inf)
    d1 = np.gradient(f, t, edge_order=2)
    err = np.zeros_like(f)
    if t.size >= 5:
        d2 = (f[4:] - f[:-4]) / (t[4:] - t[:-4])
        err[2:-2] = np.abs(d1[2:-2] - d2) / 3.0
        err[:2] = err[2]
        err[-2:] = err[-3]
    else:
        err[:] = np.abs(np.diff(d1)).max()
    return d1, err


def nussbaum_term(run: Run) -> Array:
    """(1/omega_x)(eta N(x) - 1) x' of (30), (54) from the recorded eta (21), N (24), x' (25)."""
    s = run.signals
    return (s["eta"] * s["N"] - 1.0) * s["xdot"] / run.omega_x


def nussbaum_antiderivative(x: Array) -> Array:
    """F(x) = int_0^x N(y) dy for N(y) = y^2 cos y (24): x^2 sin x + 2 x cos x - 2 sin x."""
    x = np.asarray(x, dtype=np.float64)
    return x * x * np.sin(x) + 2.0 * x * np.cos(x) - 2.0 * np.sin(x)


def nussbaum_increments(run: Run, form: str = "u", *, M: float, kappa: float,
                        resolution: bool = True) -> tuple[Array, Array]:
    """int over each stored interval of (1/omega_x)(eta N(x) - 1) x' dt, and an error bound.

    Two quadratures of the same integral, both exact in the part that jumps:

    * ``form="u"`` (default): by (22), (18), (21) and (25), (1/omega_x) eta N x' =
      M v3 eta eps = M v3 (u' + kappa eta ub), so the integral is
      M int v3 du + M kappa int v3 eta ub dt - dx/omega_x.  dx/omega_x is exact, du is the
      actual change of the applied input (|du| <= 2 uM), eta ub is bounded by uM/2 (59);
      v3 is taken as the mean of its end values, the last integral by the trapezoid.
      Error bound: M (|dv3| |du| + kappa h |d(v3 eta ub)|)/2, plus (with ``resolution``) the
      controller's resolution |dx - h (x'_k + x'_k+1)/2| / omega_x: how far the simulated
      increment of x departs from the rate (25) at the interval's ends.  It is large where
      the controller state moves faster than the time step resolves, and there the
      continuous-time (54) cannot be evaluated on the discrete run to better than that.
    * ``form="x"``: (1/omega_x) int (eta N(x) - 1) dx with the antiderivative F of N
      (:func:`nussbaum_antiderivative`) and eta as the mean of its end values; error bound
      |d eta| |dF| / (2 omega_x) plus round-off.  Poorly conditioned when eta jumps from 1
      to 0 while x jumps (the command saturating within one interval).
    """
    s = run.signals
    omega_x = run.omega_x
    x = np.asarray(s["x"], dtype=np.float64)
    eta = np.asarray(s["eta"], dtype=np.float64)
    eps = np.finfo(np.float64).eps
    if form == "x":
        F = nussbaum_antiderivative(x)
        dF = np.diff(F)
        eta_bar = 0.5 * (eta[1:] + eta[:-1])
        increments = (eta_bar * dF - np.diff(x)) / omega_x
        roundoff = 4 * eps * (np.abs(F[1:]) + np.abs(F[:-1]) + np.abs(x[1:]) + np.abs(x[:-1]))
        return increments, (0.5 * np.abs(np.diff(eta)) * np.abs(dF) + roundoff) / omega_x
    if form != "u":
        raise ValueError(f"form must be 'u' or 'x', got {form!r}")
    h = np.diff(run.t)
    v3 = np.asarray(s["v3"], dtype=np.float64)
    u = np.asarray(s["u"], dtype=np.float64)
    q = v3 * eta * np.asarray(s["ub"], dtype=np.float64)
    du = np.diff(u)
    increments = M * (0.5 * (v3[1:] + v3[:-1]) * du + kappa * 0.5 * h * (q[1:] + q[:-1])) - np.diff(x) / omega_x
    roundoff = 4 * eps * (np.abs(x[1:]) + np.abs(x[:-1])) / omega_x
    err = M * 0.5 * (np.abs(np.diff(v3)) * np.abs(du) + kappa * h * np.abs(np.diff(q))) + roundoff
    if resolution:
        xdot = np.asarray(s["xdot"], dtype=np.float64)
        err = err + np.abs(np.diff(x) - 0.5 * h * (xdot[1:] + xdot[:-1])) / omega_x
    return increments, err


def _recurrence(decay: Array, forcing: Array) -> Array:
    """y_0 = 0, y_k+1 = decay_k y_k + forcing_k (a first-order linear recurrence), decay_k in (0, 1].

    With P_k = prod_{i<k} decay_i, y_k = P_k sum_{j<k} forcing_j / P_{j+1}: one cumulative sum
    (its rounding error, eps times the sum of |terms| scaled by P_k, is that of the loop).
    The loop is used where 1/P would overflow.
    """
    forcing = np.broadcast_to(forcing, decay.shape)
    log_p = np.concatenate(([0.0], np.cumsum(np.log(decay))))
    if -log_p[-1] < 600.0:
        return np.exp(log_p) * np.concatenate(([0.0], np.cumsum(forcing * np.exp(-log_p[1:]))))
    out = [0.0]
    acc = 0.0
    for a, f in zip(decay.tolist(), forcing.tolist(), strict=True):
        acc = a * acc + f
        out.append(acc)
    return np.array(out)


def discounted_nussbaum(t: Array, increments: Array, errors: Array, rate: float) -> tuple[Array, Array]:
    """J(t_k) = sum over the intervals before t_k of e^{-rate (t_k - tau_mid)} times the increment.

    J(t) = (1/omega_x) int_0^t (eta N - 1) x' e^{-rate (t - tau)} d tau with the weight taken at
    each interval's midpoint (second order in the interval); the error adds the increments'
    bounds and the weight's variation over an interval, (rate h)^2/8 of |increment|.
    """
    t = np.asarray(t, dtype=np.float64)
    h = np.diff(t)
    decay = np.exp(-rate * h)
    half = np.exp(-0.5 * rate * h)
    J = _recurrence(decay, half * increments)
    err = _recurrence(decay, errors + (rate * h) ** 2 / 8.0 * np.abs(increments))
    return J, err


def _exp_trapezoid(t: Array, g: Array, rate: float) -> Array:
    h = np.diff(t)
    decay = np.exp(-rate * h)
    return _recurrence(decay, 0.5 * h * (g[1:] + decay * g[:-1]))


def discounted_integral(t: Array, g: Array, rate: float) -> tuple[Array, Array]:
    """J(t) = int_0^t g(tau) exp(-rate (t - tau)) d tau at the instants t, and an error estimate.

    Exponential trapezoidal rule J_{k+1} = e^{-rate h} J_k + (h/2)(g_{k+1} + e^{-rate h} g_k)
    (second order); error by Richardson against the same rule on every second instant,
    |J_h - J_2h| / 3 (the odd instants take the estimate of the preceding even one).
    """
    t = np.asarray(t, dtype=np.float64)
    g = np.asarray(g, dtype=np.float64)
    J = _exp_trapezoid(t, g, rate)
    err = np.zeros_like(J)
    if t.size >= 3:
        J2 = _exp_trapezoid(t[::2], g[::2], rate)
        even = np.abs(J[::2] - J2) / 3.0
        err[::2] = even
        err[1::2] = even[:err[1::2].size]
    return J, err
