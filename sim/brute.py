"""Phase-resolved brute force of the closed loop over short windows: the reference for :mod:`sim.fast`.

The semi-discrete loop (the scheme's spatial discretisation, its boundary sensors and its
model estimate of p_tt'(s,t)) is advanced with a step h that resolves the phase of the
Nussbaum state: |x'| h <= ``phase_step`` (a small fraction of a radian), h <= ``h_max``.

* The string: velocity Verlet (kick-drift-kick, second order) in (p, p_t), with the tip force
  u(t_j) + d(t_j) held over the step.  At steps of 1e-13 s the position form of the leapfrog
  would lose the velocity to rounding (p^{k+1} - 2 p^k + p^{k-1} = h^2 a is below the spacing
  of doubles near p); the velocity form keeps p_t to full precision, and the sensors y2,
  p_t'(s) are read from it.
* The controller: (18), (25) in the level form (S, x) by classical RK4 while |gamma2| > 2 uM
  is reached (hand-over below 1.5 uM), in the command form (ub, x) by ROS2 (L-stable) where
  |gamma2| is near or below uM; the string's motion over the step enters through gamma2 and
  the plant data interpolated linearly between t_j and t_{j+1} (both computed from the
  resolved string), the input's deviation from u(t_j) inside the step through q (see
  :func:`sim.fastcycle.level_rates`).  Nothing is averaged and no plant is frozen over more
  than one phase step.

Order: first in h in the coupling of the string to u (u held over a step), second otherwise;
:func:`brute_force` at two phase steps shows the observed convergence (``python -m
sim.fast_study``).  The disturbance is d(t) = amplitude sin(omega t) (the paper's 0.1 sin 2t
by default).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from numba import njit
from numpy.typing import NDArray

from stabcheck.model.params import Gains, Plant

from .control import ControllerConstants
from .fast import LEVEL_FORM_LIMITS, _data_at
from .fastcycle import PLANT_DATA, command_rates, g_function, level_rates, nussbaum_integral, ros2_step, rk4_level_step
from .grid import Grid
from .run import SimulationError

__all__ = ["BruteResult", "brute_force"]


@njit(cache=True)
def _accelerations(p: NDArray[np.float64], v: NDArray[np.float64], force: float, m: float, c: float, T: float,
                   M: float, dz: float, out: NDArray[np.float64]) -> None:  # pragma: no cover - compiled
    n = p.shape[0] - 1
    inv_dz2 = 1.0 / (dz * dz)
    out[0] = 0.0
    for i in range(1, n):
        out[i] = (T * (p[i + 1] - 2.0 * p[i] + p[i - 1]) * inv_dz2 - c * v[i]) / m
    out[n] = (force - T * (p[n] - p[n - 1]) / dz - 0.5 * c * dz * v[n]) / (M + 0.5 * m * dz)


@njit(cache=True)
def _brute_run(p: NDArray[np.float64], v: NDArray[np.float64], S: float, ub: float, x: float, form: int, t0: float,
               edges: NDArray[np.float64], d_amp: float, d_omega: float, plant: NDArray[np.float64],
               consts: NDArray[np.float64], uses_d: bool, phase_step: float, h_max: float,
               out: NDArray[np.float64]) -> tuple:  # pragma: no cover - compiled
    """Advance from t0 through the bin edges; out[b] = (int u over bin b, tip, x, S, ub, form) at edge b+1."""
    m = plant[0]
    c = plant[1]
    T = plant[2]
    M = plant[3]
    dz = plant[4]
    uM = consts[5]
    omega_x = consts[7]
    mass_tip = M + 0.5 * m * dz
    scale = 1.0 / (omega_x * M)
    n_pd = len(PLANT_DATA)
    pd0 = np.zeros(n_pd)
    pd1 = np.zeros(n_pd)
    pdm = np.zeros(n_pd)
    acc = np.zeros(p.shape[0])
    vh = np.zeros(p.shape[0])
    t = t0
    steps = 0
    max_dx = 0.0
    _data_at(p, v, d_amp * math.sin(d_omega * t), plant, consts, uses_d, pd0)
    n = p.shape[0] - 1
    for b in range(edges.shape[0]):
        t_edge = edges[b]
        u_int = 0.0
        while t < t_edge * (1.0 - 1e-15) and t_edge - t > 1e-300:
            if form == 0:
                res = level_rates(S, x, 0.0, pd0, consts, 0.0, mass_tip)
                ub = res[0]
                u = res[1]
                rate = abs(res[3])
            else:
                res2 = command_rates(ub, x, 0.0, pd0, consts, mass_tip, 0.0)
                u = res2[3]
                rate = abs(res2[1])
            h = t_edge - t
            if h > h_max:
                h = h_max
            if rate * h > phase_step:
                h = phase_step / rate
            d0 = d_amp * math.sin(d_omega * t)
            d1 = d_amp * math.sin(d_omega * (t + h))
            # string: kick-drift-kick with the force u(t_j) + d over the step (d at both ends)
            _accelerations(p, v, u + d0, m, c, T, M, dz, acc)
            for i in range(n + 1):
                vh[i] = v[i] + 0.5 * h * acc[i]
                p[i] = p[i] + h * vh[i]
            _accelerations(p, vh, u + d1, m, c, T, M, dz, acc)
            for i in range(n + 1):
                v[i] = vh[i] + 0.5 * h * acc[i]
            p[0] = 0.0
            v[0] = 0.0
            _data_at(p, v, d1, plant, consts, uses_d, pd1)
            for j in range(n_pd):
                pdm[j] = 0.5 * (pd0[j] + pd1[j])
            x_old = x
            if form == 0:
                S_n, x_n, q_n, du, _ = rk4_level_step(S, x, 0.0, h, pd0, pdm, pd1, consts, u, mass_tip)
                if math.isfinite(S_n) and math.isfinite(x_n):
                    S = S_n
                    x = x_n
                    u_int += du
                    g2 = pd1[8] + pd1[13] * q_n
                    if abs(g2) < LEVEL_FORM_LIMITS[0] * uM:
                        ub = level_rates(S, x, q_n, pd1, consts, u, mass_tip)[0]
                        form = 1
                else:
                    form = 1
                    ub_n, x, q_n, du, _ = ros2_step(ub, x, 0.0, h, pd0, pd1, consts, mass_tip, u)
                    ub = ub_n
                    u_int += du
            else:
                ub, x, q_n, du, _ = ros2_step(ub, x, 0.0, h, pd0, pd1, consts, mass_tip, u)
                u_int += du
                g2 = pd1[8] + pd1[13] * q_n
                if abs(g2) > LEVEL_FORM_LIMITS[1] * uM:
                    S = g_function(ub, g2, uM) - nussbaum_integral(x) * scale
                    form = 0
            if abs(x - x_old) > max_dx:
                max_dx = abs(x - x_old)
            for j in range(n_pd):
                pd0[j] = pd1[j]
            t += h
            steps += 1
        out[b, 0] = u_int
        out[b, 1] = p[n]
        out[b, 2] = x
        out[b, 3] = S if form == 0 else math.nan
        out[b, 4] = ub
        out[b, 5] = form
    return steps, max_dx, S, ub, x, form


@dataclass(frozen=True, eq=False)
class BruteResult:
    """The brute force over bins: ``u_mean[b]`` the exact mean input over bin b, and at each bin's end
    the tip ``p_s``, ``x``, the level ``S`` (NaN in the command form), ``ub`` and ``form`` (0 level,
    1 command); ``steps`` taken and ``max_phase_advance`` (the largest |x| change in one step, rad)."""

    edges: NDArray[np.float64]
    u_mean: NDArray[np.float64]
    p_s: NDArray[np.float64]
    x: NDArray[np.float64]
    S: NDArray[np.float64]
    ub: NDArray[np.float64]
    form: NDArray[np.float64]
    steps: int
    max_phase_advance: float
    p_final: NDArray[np.float64]
    v_final: NDArray[np.float64]

    def to_dict(self) -> dict[str, Any]:
        return {"edges": self.edges.tolist(), "u_mean": self.u_mean.tolist(), "p_s": self.p_s.tolist(),
                "x": self.x.tolist(), "S": [None if not math.isfinite(s) else s for s in self.S.tolist()],
                "steps": self.steps, "max_phase_advance": self.max_phase_advance}


def brute_force(plant: Plant, gains: Gains, *, p: NDArray[np.float64], pdot: NDArray[np.float64], x: float,
                t0: float, edges: NDArray[Any] | list[float], dz: float, S: float | None = None,
                ub: float | None = None, omega_x: float | None = None, disturbance: tuple[float, float] = (0.1, 2.0),
                controller_uses_d: bool = False, phase_step: float = 0.05, h_max: float = 1e-6) -> BruteResult:
    """Brute force from the state (p, p_t, x and S or ub) at t0 to the last of ``edges``.

    ``plant`` and ``gains`` are the design; ``p``, ``pdot`` the nodal deflection and velocity on
    the grid of ``dz``; ``x`` the Nussbaum state; ``S`` (the level of :mod:`sim.fastcycle`) starts
    the level form, ``ub`` the command form (give one); ``t0`` the start time and ``edges`` the
    increasing ends of the bins over which the input is averaged.  ``omega_x`` overrides ``gains.omega_x``;
    ``disturbance`` = (amplitude, omega)
    of d(t) = amplitude sin(omega t); ``controller_uses_d`` as :func:`sim.run.simulate`;
    ``phase_step`` bounds |x'| h [rad] and ``h_max`` the step [s].
    """
    pf, gf = plant.as_floats(), gains.as_floats()
    grid = Grid(pf["s"], dz)
    p = np.array(p, dtype=np.float64)
    v = np.array(pdot, dtype=np.float64)
    if p.shape != (grid.n + 1,) or v.shape != (grid.n + 1,):
        raise SimulationError(f"p and pdot need {grid.n + 1} values on the grid of dz = {dz:g}")
    if (S is None) == (ub is None):
        raise SimulationError("give exactly one of S (level form) and ub (command form)")
    edges_arr = np.asarray(edges, dtype=np.float64)
    if edges_arr.ndim != 1 or edges_arr.size < 1 or not np.all(np.diff(np.concatenate([[t0], edges_arr])) > 0):
        raise SimulationError("edges must be increasing times after t0")
    if not (0 < phase_step <= 0.5):
        raise SimulationError(f"phase_step = {phase_step!r} must lie in (0, 0.5] radians")
    if not (h_max > 0):
        raise SimulationError(f"h_max = {h_max!r} must be positive")
    wx = gf["omega_x"] if omega_x is None else float(omega_x)
    consts = ControllerConstants(kappa=gf["kappa"], k1=gf["k1"], k2=gf["k2"], k3=gf["k3"], k4=gf["k4"],
                                 uM=gf["uM"], B=gf["B"], omega_x=wx, T=pf["T"], M=pf["M"]).as_array()
    plant_arr = np.array([pf["m"], pf["c"], pf["T"], pf["M"], grid.dz, 0.0])
    out = np.zeros((edges_arr.size, 6))
    form = 0 if S is not None else 1
    steps, max_dx, _, _, _, _ = _brute_run(p, v, float(S if S is not None else 0.0),
                                           float(ub if ub is not None else 0.0),
                                           float(x), form, float(t0), edges_arr, float(disturbance[0]),
                                           float(disturbance[1]), plant_arr, consts, bool(controller_uses_d),
                                           float(phase_step), float(h_max), out)
    widths = np.diff(np.concatenate([[t0], edges_arr]))
    return BruteResult(edges=edges_arr, u_mean=out[:, 0] / widths, p_s=out[:, 1].copy(), x=out[:, 2].copy(),
                       S=out[:, 3].copy(), ub=out[:, 4].copy(), form=out[:, 5].copy(), steps=int(steps),
                       max_phase_advance=float(max_dx), p_final=p, v_final=v)
