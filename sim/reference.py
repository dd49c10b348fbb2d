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
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy.integrate import solve_ivp
from scipy.optimize import brentq

from .control import ControllerConstants, control_law
from .grid import Grid
from .scheme import model_acceleration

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


def method_of_lines(plant: Any, gains: Any, *, p0: Callable[[Any], Any], pdot0: Callable[[Any], Any] | None = None,
                    disturbance: Callable[[Any], Any] | None = None, free: bool = False, omega_x: float | None = None,
                    x0: float = 0.0, ub0: float = 0.0, dz: float = 0.05, times: NDArray[np.float64],
                    controller_uses_d: bool = False, rtol: float = 1e-10, atol: float = 1e-12) -> dict[str, Any]:
    """The semi-discrete closed loop (the scheme's spatial discretisation, exact in time), by DOP853.

    State: p and p_t at nodes 1..n, ub and x.  The tip and interior accelerations are those of
    :func:`sim.scheme.model_acceleration` with the true d; the controller sees p'(s,t), p_t'(s,t)
    through the same one-sided differences as the scheme and p_tt'(s,t) from the model (with
    d only if ``controller_uses_d``).  The finite-difference scheme is a second-order time
    discretisation of exactly this system, so it must converge to it as dt -> 0: a check of the
    time coupling of string, controller and auxiliary states that shares no time stepping with it.
    Returns p(s,t), u, ub, x at ``times``.
    """

    pf, gf = plant.as_floats(), gains.as_floats()
    grid = Grid(pf["s"], dz)
    z = grid.z
    n = grid.n
    consts = ControllerConstants(kappa=gf["kappa"], k1=gf["k1"], k2=gf["k2"], k3=gf["k3"], k4=gf["k4"], uM=gf["uM"],
                                 B=gf["B"], omega_x=gf["omega_x"] if omega_x is None else float(omega_x),
                                 T=pf["T"], M=pf["M"]).as_array()
    law = control_law.py_func
    dist = disturbance if disturbance is not None else (lambda t: 0.0)
    m, c, T, M = pf["m"], pf["c"], pf["T"], pf["M"]

    def slope(f: NDArray[np.float64]) -> float:
        return float((3.0 * f[-1] - 4.0 * f[-2] + f[-3]) / (2.0 * dz))

    def evaluate(t: float, y: NDArray[np.float64]) -> tuple[NDArray[np.float64], NDArray[np.float64], float, float,
                                                            float, float]:
        p = np.concatenate([[0.0], y[:n]])
        v = np.concatenate([[0.0], y[n:2 * n]])
        ub, x = float(y[2 * n]), float(y[2 * n + 1])
        d = float(np.asarray(dist(t), dtype=float))
        if free:
            u, ubdot, xdot = 0.0, 0.0, 0.0
        else:
            u = consts[5] * math.tanh(ub / consts[5])
            a_ctrl = model_acceleration(p, v, u + (d if controller_uses_d else 0.0), None, m, c, T, M, dz)
            out = law(p[-1], v[-1], slope(p), slope(v), slope(a_ctrl), ub, x, consts)
            ubdot, xdot = float(out[14]), float(out[15])
        a = model_acceleration(p, v, u + d, None, m, c, T, M, dz)
        return p, a, u, ubdot, xdot, d

    def rhs(t: float, y: NDArray[np.float64]) -> NDArray[np.float64]:
        _, a, _, ubdot, xdot, _ = evaluate(t, y)
        return np.concatenate([y[n:2 * n], a[1:], [ubdot, xdot]])

    p_init = np.asarray(p0(z), dtype=float)
    v_init = np.zeros_like(z) if pdot0 is None else np.asarray(pdot0(z), dtype=float)
    y0 = np.concatenate([p_init[1:], v_init[1:], [ub0, x0]])
    sol = solve_ivp(rhs, (float(times[0]), float(times[-1])), y0, method="DOP853", t_eval=times, rtol=rtol, atol=atol)
    if not sol.success:
        raise RuntimeError(f"method-of-lines reference failed: {sol.message}")
    u = np.array([evaluate(t, sol.y[:, j])[2] for j, t in enumerate(sol.t)])
    return {"t": sol.t, "p_s": sol.y[n - 1], "u": u, "ub": sol.y[2 * n], "x": sol.y[2 * n + 1]}
