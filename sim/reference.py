"""Exact references and an independent discretisation for cross-checks.

* :func:`natural_frequencies` -- the exact frequency equation of the undamped string
  fixed at z = 0 with a tip mass M at z = s.  With p = sin(beta z) cos(omega t) and
  omega = beta sqrt(T/m), (1) and (2) hold, and (3) with u = d = 0 gives
  ``-M omega^2 sin(beta s) + T beta cos(beta s) = 0``, i.e.

      m cos(beta s) = M beta sin(beta s)      (tan(beta s) = m / (M beta)),

  whose k-th positive root lies in ((k-1) pi / s, ((k-1) pi + pi/2) / s).
* :class:`ModalModel` -- a Galerkin model on the first K exact modes sin(beta_k z),
  integrated with scipy's DOP853 at tight tolerance: a spectral discretisation that
  shares no code with the finite-difference scheme.  The modes are orthogonal in
  the mass inner product <f, g> = m int f g dz + M f(s) g(s) and in the stiffness
  T int f' g' dz; damping c couples them (the tip mass is undamped) and the tip force
  u + d enters through sin(beta_k s).  The free case (u = 0) with any d(t).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any
from collections.abc import Callable

import numpy as np
from numpy.typing import NDArray
from scipy.integrate import solve_ivp
from scipy.optimize import brentq

__all__ = ["natural_frequencies", "mode_wavenumbers", "mode_shape", "ModalModel"]


def mode_wavenumbers(count: int, s: float, m: float, M: float) -> NDArray[np.float64]:
    """The first ``count`` roots beta_k of m cos(beta s) = M beta sin(beta s)."""
    def f(beta: float) -> float:
        return M * beta * math.sin(beta * s) - m * math.cos(beta * s)

    roots = []
    for k in range(1, count + 1):
        lo = (k - 1) * math.pi / s
        hi = ((k - 1) * math.pi + 0.5 * math.pi) / s
        roots.append(brentq(f, lo + 1e-300 if k == 1 else lo, hi, xtol=1e-15, rtol=4 * np.finfo(float).eps,
                            maxiter=200))
    return np.array(roots)


def natural_frequencies(count: int, s: float, m: float, T: float, M: float) -> NDArray[np.float64]:
    """The first ``count`` natural frequencies omega_k = beta_k sqrt(T/m) [rad/s] (undamped, u = d = 0)."""
    return mode_wavenumbers(count, s, m, M) * math.sqrt(T / m)


def mode_shape(beta: float) -> Callable[[Any], Any]:
    """The exact mode sin(beta z)."""
    return lambda z: np.sin(beta * np.asarray(z, dtype=float))


@dataclass(frozen=True)
class ModalModel:
    """Galerkin model of (1)-(3) on the first ``modes`` exact undamped modes (free case, u = 0)."""

    s: float
    c: float
    m: float
    T: float
    M: float
    modes: int = 40

    def _basis(self) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64],
                              NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
        beta = mode_wavenumbers(self.modes, self.s, self.m, self.M)
        nodes, weights = np.polynomial.legendre.leggauss(max(400, 8 * self.modes))
        zq = 0.5 * self.s * (nodes + 1.0)
        wq = 0.5 * self.s * weights
        phi_q = np.sin(np.outer(beta, zq))
        phi_s = np.sin(beta * self.s)
        mass = self.m * (phi_q * wq) @ phi_q.T + self.M * np.outer(phi_s, phi_s)
        damping = self.c * (phi_q * wq) @ phi_q.T
        stiffness = self.T * (beta[:, None] * np.cos(np.outer(beta, zq)) * wq) @ (
            beta[:, None] * np.cos(np.outer(beta, zq))).T
        return beta, zq, wq, mass, damping, stiffness

    def simulate(self, p0: Callable[[Any], Any], pdot0: Callable[[Any], Any] | None,
                 disturbance: Callable[[Any], Any] | None, times: NDArray[np.float64],
                 rtol: float = 1e-11, atol: float = 1e-13) -> NDArray[np.float64]:
        """p(s, t) at ``times`` for the free string from p(z,0) = p0, p_t(z,0) = pdot0, tip force d(t)."""
        beta, zq, wq, mass, damping, stiffness = self._basis()
        phi_q = np.sin(np.outer(beta, zq))
        phi_s = np.sin(beta * self.s)

        def project(f: Callable[[Any], Any] | None) -> NDArray[np.float64]:
            if f is None:
                return np.zeros(beta.size)
            fq = np.asarray(f(zq), dtype=float)
            fs = float(np.asarray(f(np.array([self.s])), dtype=float).ravel()[0])
            rhs = self.m * (phi_q * wq) @ fq + self.M * phi_s * fs
            return np.linalg.solve(mass, rhs)

        q0 = project(p0)
        qd0 = project(pdot0)
        mass_inv = np.linalg.inv(mass)
        a_k = mass_inv @ stiffness
        a_c = mass_inv @ damping
        b = mass_inv @ phi_s
        dist = disturbance if disturbance is not None else (lambda t: 0.0)

        def rhs(t: float, y: NDArray[np.float64]) -> NDArray[np.float64]:
            q, qd = y[:beta.size], y[beta.size:]
            force = float(np.asarray(dist(t), dtype=float))
            return np.concatenate([qd, -a_k @ q - a_c @ qd + b * force])

        sol = solve_ivp(rhs, (float(times[0]), float(times[-1])), np.concatenate([q0, qd0]), method="DOP853",
                        t_eval=times, rtol=rtol, atol=atol)
        if not sol.success:
            raise RuntimeError(f"modal reference integration failed: {sol.message}")
        return phi_s @ sol.y[:beta.size]
