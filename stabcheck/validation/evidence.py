"""What the checks read: the quantities of one run, computed once (H, the Nussbaum integrals, (55)-(61)).

:func:`gather` evaluates, from a :class:`~stabcheck.validation.simulation.Run`, the design
and the auxiliary point, every series the checks of :mod:`stabcheck.validation.checks`
compare, each with its error estimate:

* the field: |p(s,t)|, |u|, max_z |p(z,t)| at the nodes and where it is (the maximum
  between nodes can exceed the nodes' by up to dz^2 max|p''|/8, estimated by the second
  differences: ``between_nodes``);
* with constants (:class:`LyapunovEvidence`): Ha, Hb, Hc, H of (31) and the Richardson
  estimates of the quadrature errors of Hb, Hc; sigma, sigma1, sigma2, rho0 of
  :mod:`stabcheck.model.constants`; the Nussbaum increments and J(t) of
  :mod:`stabcheck.validation.lyapunov`; the right-hand sides of (55), (56); rho(t) of (56);
  R(t) of (61) (``bound61_squared``, the signed root when the bracket is negative); the
  tip bound B sqrt(1 - exp(-2 rhs56/sigma1)) that (10), (36), (56) guarantee.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from stabcheck.model.conditions import rho0
from stabcheck.model.constants import bound61_squared, sigma, sigma1, sigma2, ultimate_coefficient
from stabcheck.model.params import Design
from stabcheck.validation.lyapunov import (
    LyapunovFunctional,
    discounted_nussbaum,
    lyapunov_functional,
    nussbaum_increments,
    quadrature_correction,
)
from stabcheck.validation.point import PointChoice
from stabcheck.validation.simulation import Run

__all__ = ["Evidence", "LyapunovEvidence", "gather", "tip_guarantee"]

Array = NDArray[np.float64]


def tip_guarantee(B: float, rhs56: Array, sigma1_value: float) -> Array:
    """(10), (36), (56): Ha1 <= H/sigma1 <= rhs56/sigma1 gives |p(s,t)| <= B sqrt(1 - exp(-2 rhs56/sigma1))."""
    with np.errstate(over="ignore"):
        return B * np.sqrt(-np.expm1(-2.0 * np.maximum(rhs56, 0.0) / sigma1_value))


@dataclass(frozen=True)
class LyapunovEvidence:
    """The Lyapunov quantities of one run at a valid auxiliary point (see the module docstring)."""

    L: LyapunovFunctional
    dHb: Array
    dHc: Array
    sigma: float
    sigma1: float
    sigma2: float
    rho0: float
    c61: float
    ultimate: float
    increments: Array
    increment_errors: Array
    J: Array
    J_err: Array
    rhs55: Array
    rhs56: Array
    rho: Array
    R: Array
    guarantee: Array

    @property
    def H(self) -> Array:
        return self.L.H

    @property
    def dH(self) -> Array:
        """The signed quadrature error estimate of H (that of Hb + Hc; Ha is exact)."""
        return self.dHb + self.dHc

    @property
    def H0(self) -> float:
        return float(self.H[0])

    def rhs_error(self) -> Array:
        """Error estimate of the right-hand sides of (55), (56): J's, and H(0)'s quadrature."""
        decay = np.exp(-self.sigma * (self.L.t - self.L.t[0]))
        return self.J_err + abs(float(self.dH[0])) * decay


@dataclass(frozen=True)
class Evidence:
    """The quantities of one run the checks compare (see the module docstring)."""

    run: Run
    design: Design
    t: Array
    B: float
    uM: float
    abs_tip: Array
    abs_u: Array
    max_abs_p: Array
    worst_z: Array
    between_nodes: Array
    finite: bool
    lyapunov: LyapunovEvidence | None


def _lyapunov(run: Run, design: Design, choice: PointChoice) -> LyapunovEvidence:
    assert choice.aux is not None
    plant, gains = design.plant, design.gains
    v = choice.values(design)
    sg, s1, s2, r0 = float(sigma(v)), float(sigma1(v)), float(sigma2(v)), float(rho0(v))
    L = lyapunov_functional(run, plant, gains, choice.aux)
    pf, af = plant.as_floats(), choice.aux.as_floats()
    dHb, dHc = quadrature_correction(run.p, run.pdot, float(run.grid.dz), m=pf["m"], T=pf["T"],
                                     zeta=af["zeta"], beta=af["beta"])
    inc, inc_err = nussbaum_increments(run, M=pf["M"], kappa=float(gains.kappa))
    t = run.t
    J, J_err = discounted_nussbaum(t, inc, inc_err, sg)
    decay = np.exp(-sg * (t - t[0]))
    H0 = float(L.H[0])
    rhs55 = H0 * decay + J + (r0 / sg) * (1.0 - decay)
    rho_t = r0 + sg * J
    rhs56 = H0 * decay + rho_t / sg
    R2 = np.asarray(bound61_squared(v, H0, rho_t), dtype=np.float64)
    R = np.sign(R2) * np.sqrt(np.abs(R2))
    c61 = float(bound61_squared(v, 1.0, 0.0))       # 2 s/(zeta sigma1 T): (61) at H(0) = 1, rho = 0
    ultimate = float(np.sqrt(float(ultimate_coefficient(v)) * r0))
    return LyapunovEvidence(L, dHb, dHc, sg, s1, s2, r0, c61, ultimate, inc, inc_err, J, J_err, rhs55, rhs56,
                            rho_t, R, tip_guarantee(float(gains.B), rhs56, s1))


def gather(run: Run, design: Design, choice: PointChoice) -> Evidence:
    """Every series the checks compare, for one run (the Lyapunov part only at a valid point)."""
    gf = design.gains.as_floats()
    s = run.signals
    p = run.p
    abs_p = np.abs(p)
    worst_node = np.argmax(abs_p, axis=1)
    if p.shape[1] >= 3:
        between = np.abs(np.diff(p, 2, axis=1)).max(axis=1) / 8.0
    else:
        between = np.zeros(p.shape[0])
    finite = all(bool(np.all(np.isfinite(a))) for a in (p, run.pdot, *s.values()))
    return Evidence(run, design, run.t, gf["B"], gf["uM"], np.abs(s["p_s"]), np.abs(s["u"]), abs_p.max(axis=1),
                    run.z[worst_node], between, finite,
                    _lyapunov(run, design, choice) if choice.valid else None)
