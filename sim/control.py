"""The control law (4), (7)-(25) as pure, compiled functions of the boundary measurements.

Inputs at one instant: y1 = p(s,t), y2 = p_t(s,t), w = p'(s,t), wd = p_t'(s,t),
wdd = p_tt'(s,t) (an estimate: no sensor measures it, see :mod:`sim.run`), the
auxiliary state ub (18) and the Nussbaum state x (25).  Output: every
intermediate quantity of the design, so that a trajectory records what the
controller computed, and the right-hand sides ub' (18) and x' (25).

gamma2 and its partial derivatives come from :mod:`sim._gamma2`, generated from
the sympy derivation in :mod:`sim.symbolic` (never hand-derived).

mu (20) is used exactly as printed: it contains no disturbance term.  (19)
shows that M v3' then carries -(dgamma2/dy2) d, which the design leaves to the
robust term -(1/(2M)) (dgamma2/dy2)^2 v3 of (23).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit
from numpy.typing import NDArray

from ._gamma2 import gamma2_and_partials

__all__ = ["ControllerConstants", "saturation", "saturation_slope", "nussbaum", "control_law", "control_law_given_u",
           "CONTROL_OUTPUTS"]

#: Names of the values returned by :func:`control_law`, in order.
CONTROL_OUTPUTS = ("v1", "v2", "v3", "gamma1", "gamma2", "dgamma2_dy1", "dgamma2_dy2",
                   "dgamma2_dw", "dgamma2_dwd", "mu", "eta", "epsbar", "N", "eps", "ubdot", "xdot",
                   "u")


@dataclass(frozen=True)
class ControllerConstants:
    """The numbers the control law uses, as floats (from Plant and Gains)."""

    kappa: float
    k1: float
    k2: float
    k3: float
    k4: float
    uM: float
    B: float
    omega_x: float
    T: float
    M: float

    def as_array(self) -> NDArray[np.float64]:
        """Packed for the compiled kernels, in field order."""
        return np.array([self.kappa, self.k1, self.k2, self.k3, self.k4, self.uM, self.B,
                         self.omega_x, self.T, self.M], dtype=np.float64)


@njit(cache=True)
def saturation(ub: float, uM: float) -> float:
    """Input saturation (4): u = uo(ub) = uM tanh(ub / uM)."""
    return uM * math.tanh(ub / uM)


@njit(cache=True)
def saturation_slope(ub: float, uM: float) -> float:
    """eta (21): d uo / d ub = 4 / (exp(ub/uM) + exp(-ub/uM))^2 = 1 / cosh^2(ub/uM).

    Written as 1/cosh^2 so that large |ub| gives 0 instead of an overflow.
    """
    r = ub / uM
    if abs(r) > 350.0:
        return 0.0
    ch = math.cosh(r)
    return 1.0 / (ch * ch)


@njit(cache=True)
def nussbaum(x: float) -> float:
    """Nussbaum function (24): N(x) = x^2 cos(x)."""
    return x * x * math.cos(x)


@njit(cache=True)
def control_law(y1: float, y2: float, w: float, wd: float, wdd: float, ub: float, x: float,
                consts: NDArray[np.float64]) -> tuple:
    """Evaluate (7)-(9), (12), (16), (20)-(25) at one instant (see :func:`control_law_given_u`)."""
    return control_law_given_u(y1, y2, w, wd, wdd, ub, x, consts[5] * math.tanh(ub / consts[5]), consts)


@njit(cache=True)
def control_law_given_u(y1: float, y2: float, w: float, wd: float, wdd: float, ub: float, x: float, u: float,
                        consts: NDArray[np.float64]) -> tuple:
    """Evaluate (7)-(9), (12), (16), (20)-(25) at one instant.

    ``consts`` is :meth:`ControllerConstants.as_array`; ``u`` = uo(ub) (4), computed once by the
    caller.  eta (21) is evaluated as 1 - (u/uM)^2, which equals 4/(e^r + e^-r)^2 = 1/cosh^2(r),
    r = ub/uM, and costs no further exponential.  Returns the values named in
    :data:`CONTROL_OUTPUTS`:

    * v1 = y1 (7), v2 = y2 - gamma1 (8), v3 = uo(ub) - gamma2 (9);
    * gamma1 (12), gamma2 (16) and its partial derivatives;
    * mu (20) = dg2/dy2 (uo(ub) - T w) + M dg2/dy1 y2 + M dg2/dw wd + M dg2/dwd wdd;
    * eta (21), eps_bar (23), N(x) (24), eps = N(x) eps_bar (22);
    * ub' = eps - kappa ub (18), x' = omega_x M v3 eps_bar (25), u = uo(ub) (4).

    The caller guarantees |y1| < B (the barrier's domain); outside it the law is undefined.
    """
    kappa = consts[0]
    k1 = consts[1]
    k2 = consts[2]
    k3 = consts[3]
    k4 = consts[4]
    uM = consts[5]
    B = consts[6]
    omega_x = consts[7]
    T = consts[8]
    M = consts[9]
    v1 = y1
    gamma1 = -k1 * v1 - (B * B - v1 * v1) * w
    v2 = y2 - gamma1
    gamma2, dg2_dy1, dg2_dy2, dg2_dw, dg2_dwd = gamma2_and_partials(y1, y2, w, wd, k1, k2, k3, B,
                                                                    T, M)
    v3 = u - gamma2
    mu = dg2_dy2 * (u - T * w) + M * dg2_dy1 * y2 + M * dg2_dw * wd + M * dg2_dwd * wdd
    tanh_r = u / uM
    eta = 1.0 - tanh_r * tanh_r
    epsbar = (eta * kappa * ub + mu / M - k4 * v3 / M - v2 / M
              - dg2_dy2 * dg2_dy2 * v3 / (2.0 * M))
    N = nussbaum(x)
    eps = N * epsbar
    ubdot = eps - kappa * ub
    xdot = omega_x * M * v3 * epsbar
    return (v1, v2, v3, gamma1, gamma2, dg2_dy1, dg2_dy2, dg2_dw, dg2_dwd, mu, eta, epsbar, N,
            eps, ubdot, xdot, u)
