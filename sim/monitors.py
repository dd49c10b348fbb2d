"""Monitors of a run: reductions the kernel accumulated at every time level, and a verdict.

:func:`compute_monitors` gives the constraint |p(s,t)| < B, the input bound
|u| <= uM (4), the command ub (18), the Nussbaum state x and gain N(x) (24),
chattering (sign changes of u) and saturation (the fraction of time levels with
|u| >= 0.99 uM), the running Nussbaum integral (1/omega_x) int (eta N(x) - 1) x' dt,
the barrier margin min (B - |p(s,t)|), finiteness, whether the controller's fast
dynamics are resolved by dt, and a verdict that says plainly what happened.  All of
these come from ``Trajectory.step_monitors``, accumulated inside the compiled step at
every level (:func:`sim.controller.monitor_level`), so ``store_every`` changes only
what is stored.  A trajectory without them (an old file) falls back to its stored samples.

:func:`energy_balance` checks the scheme's discrete energy identity (needs ``store_every=1``).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from collections.abc import Mapping
from typing import Any

import numpy as np
from numpy.typing import NDArray

from stabcheck.model.params import Plant

from .controller import RESOLVED_STEP, SATURATION_LEVEL
from .trajectory import STOP_BARRIER, STOP_COMPLETED, STOP_NONFINITE, STOP_STIFF, Trajectory

__all__ = ["Monitors", "compute_monitors", "EnergyBalance", "energy_balance", "discrete_energy",
           "CHATTER_RATE", "SATURATION_LEVEL", "GROWTH_FACTOR", "JSON_KEYS", "RESOLVED_STEP", "controller_steps",
           "resolves"]

#: more than this many sign changes of u per second is reported as chattering
#: (the string's third natural frequency is about 7 Hz, i.e. 14 sign changes per second).
CHATTER_RATE = 20.0
#: |ub| > GROWTH_FACTOR * uM or |x| > GROWTH_FACTOR is reported as runaway growth.
GROWTH_FACTOR = 1e6
#: The keys of the ``--json`` output, in order (more keys follow them).
JSON_KEYS = ("max_abs_boundary_deflection", "first_breach_time", "max_abs_u", "max_abs_ub", "x_min",
             "x_max", "u_sign_changes", "saturated_fraction", "finite", "t_end_reached", "verdict")


def _json_float(value: float) -> float | None:
    return float(value) if math.isfinite(value) else None


@dataclass(frozen=True)
class Monitors:
    """What a run did, from its trajectory.  ``to_dict()`` gives :data:`JSON_KEYS` first."""

    max_abs_boundary_deflection: float
    first_breach_time: float | None
    max_abs_u: float
    max_abs_ub: float
    x_min: float
    x_max: float
    u_sign_changes: int
    saturated_fraction: float
    finite: bool
    t_end_reached: bool
    verdict: str
    verdict_code: str
    B: float
    uM: float
    barrier_margin: float
    N_min: float
    N_max: float
    sign_changes_per_second: float
    stop_reason: str
    stop_time: float
    t_end: float
    sample_interval: float
    free: bool
    loop: str = "sampled"
    nussbaum_integral: float = float("nan")
    max_phase_step: float = float("nan")
    phase_resolved: bool = True
    max_growth_step: float = float("nan")
    growth_resolved: bool = True
    explicit_limit_dt: float | None = None
    from_every_level: bool = False

    @property
    def resolved(self) -> bool:
        """dt resolves the controller's fast dynamics: x's phase and the loop's growing rates."""
        return self.phase_resolved and self.growth_resolved

    def to_dict(self) -> dict[str, Any]:
        raw = asdict(self)
        out: dict[str, Any] = {}
        for key in JSON_KEYS + tuple(k for k in raw if k not in JSON_KEYS):
            value = raw[key]
            out[key] = _json_float(value) if isinstance(value, float) else value
        return out


def controller_steps(step_monitors: Mapping[str, Any]) -> tuple[float, float]:
    """(max |x'| dt, max dt Re(lambda)) over a run, from the step loop's monitors (0 where not recorded)."""
    return (float(step_monitors.get("max_phase_step") or 0.0), float(step_monitors.get("max_growth_step") or 0.0))


def resolves(step: float) -> bool:
    """Whether a per-step phase or growth of the controller is resolved (at most :data:`RESOLVED_STEP`)."""
    return not step > RESOLVED_STEP


def compute_monitors(traj: Trajectory) -> Monitors:
    """Monitors of one run (see the module docstring); the verdict names the first problem and its time."""
    params = traj.parameters
    B = float(params["gains"]["B"]["float"])
    uM = float(params["gains"]["uM"]["float"])
    free = bool(params["free"])
    t = traj.t
    ps = np.abs(traj.signals["p_s"])
    u = traj.signals["u"]
    ub = traj.signals["ub"]
    x = traj.signals["x"]
    N = traj.signals["N"]
    arrays = [traj.p, traj.pdot] + list(traj.signals.values())
    finite = traj.stop_reason != STOP_NONFINITE and all(bool(np.all(np.isfinite(a))) for a in arrays)
    sm = traj.step_monitors
    every = bool(sm) and bool(sm.get("levels"))
    duration = float(t[-1] - t[0]) if t.size > 1 else 0.0
    sample_interval = float(np.median(np.diff(t))) if t.size > 1 else 0.0
    if every:
        max_ps = float(sm["max_abs_boundary_deflection"])
        breach_time = sm.get("first_breach_time")
        sign_changes = int(sm["u_sign_changes"])
        saturated_fraction = float(sm["saturated_fraction"])
        max_u = float(sm["max_abs_u"] or 0.0)
        lo_ub, hi_ub = sm["ub_min"], sm["ub_max"]
        max_ub = max(abs(lo_ub), abs(hi_ub)) if lo_ub is not None and hi_ub is not None else 0.0
        x_min = float(sm["x_min"]) if sm["x_min"] is not None else 0.0
        x_max = float(sm["x_max"]) if sm["x_max"] is not None else 0.0
        N_min = float(sm["N_min"]) if sm["N_min"] is not None else 0.0
        N_max = float(sm["N_max"]) if sm["N_max"] is not None else 0.0
        duration = (float(sm["levels"]) - 1.0) * float(params["dt"])
    else:
        max_ps = float(ps.max()) if ps.size else float("nan")
        hit = np.nonzero(ps >= B)[0]
        breach_time = float(t[hit[0]]) if hit.size else None
        signs = np.sign(u[u != 0.0])
        sign_changes = int(np.count_nonzero(signs[1:] != signs[:-1])) if signs.size > 1 else 0
        if t.size > 1:
            saturated = (np.abs(u[:-1]) >= SATURATION_LEVEL * uM)
            saturated_fraction = float((np.diff(t) * saturated).sum() / (t[-1] - t[0]))
        else:
            saturated_fraction = float(abs(u[0]) >= SATURATION_LEVEL * uM) if u.size else 0.0
        max_u = float(np.abs(u).max()) if u.size else 0.0
        max_ub = float(np.abs(ub).max()) if ub.size else 0.0
        x_min = float(x.min()) if x.size else 0.0
        x_max = float(x.max()) if x.size else 0.0
        N_min = float(N.min()) if N.size else 0.0
        N_max = float(N.max()) if N.size else 0.0
    if traj.stop_reason == STOP_BARRIER and math.isfinite(traj.stop_value):
        max_ps = max(max_ps, traj.stop_value)
    if breach_time is not None:
        first_breach: float | None = float(breach_time)
    elif traj.stop_reason == STOP_BARRIER:
        first_breach = traj.stop_time
    else:
        first_breach = None
    rate = sign_changes / duration if duration > 0 else 0.0
    t_end = float(params["t_end"])
    reached = traj.stop_reason == STOP_COMPLETED
    phase_step, growth_step = controller_steps(sm) if every else (float("nan"), float("nan"))
    code, verdict = _verdict(traj, free=free, B=B, uM=uM, first_breach=first_breach, max_ps=max_ps,
                             max_u=max_u, max_ub=max_ub, x=np.array([x_min, x_max]),
                             saturated_fraction=saturated_fraction, sign_changes=sign_changes, rate=rate,
                             finite=finite)
    nussbaum = sm.get("nussbaum_integral") if every else None
    if not free and every and not (resolves(phase_step) and resolves(growth_step)):
        verdict += (f"; UNRESOLVED by dt = {float(params['dt']):g}: max |x'| dt = {phase_step:.3g} rad, "
                    "max dt Re(lambda) "
                    f"= {growth_step:.3g} of the controller's growing rate (both must stay below {RESOLVED_STEP:g}): "
                    "this run is not the continuous-time loop")
    return Monitors(
        max_abs_boundary_deflection=max_ps, first_breach_time=first_breach, max_abs_u=max_u,
        max_abs_ub=max_ub, x_min=x_min, x_max=x_max,
        u_sign_changes=sign_changes, saturated_fraction=saturated_fraction, finite=finite,
        t_end_reached=reached, verdict=verdict, verdict_code=code, B=B, uM=uM, barrier_margin=B - max_ps,
        N_min=N_min, N_max=N_max, sign_changes_per_second=rate, stop_reason=traj.stop_reason,
        stop_time=traj.stop_time, t_end=t_end, sample_interval=sample_interval, free=free,
        loop=str(params.get("loop", "sampled")),
        nussbaum_integral=float(nussbaum) if nussbaum is not None else float("nan"),
        max_phase_step=phase_step, phase_resolved=free or resolves(phase_step),
        max_growth_step=growth_step, growth_resolved=free or resolves(growth_step),
        explicit_limit_dt=sm.get("explicit_limit_dt") if every else None, from_every_level=every)


def _verdict(traj: Trajectory, *, free: bool, B: float, uM: float, first_breach: float | None, max_ps: float,
             max_u: float, max_ub: float, x: NDArray[np.float64], saturated_fraction: float,
             sign_changes: int, rate: float, finite: bool) -> tuple[str, str]:
    problems: list[str] = []
    code = "ok"
    if traj.stop_reason == STOP_NONFINITE:
        code = "non_finite"
        problems.append(f"BLOW-UP: a non-finite value appeared at t = {traj.stop_time:.6g} s; the run "
                        "stopped there")
    elif traj.stop_reason == STOP_STIFF:
        code = "explicit_step_refused"
        problems.append(f"REFUSED: the sampled loop's explicit controller step is unstable at t = "
                        f"{traj.stop_time:.6g} s; the run stopped there")
    elif traj.stop_reason == STOP_BARRIER:
        code = "constraint_violated"
        problems.append(f"CONSTRAINT VIOLATED: |p(s,t)| reached {traj.stop_value:.6g} >= B = {B:g} at "
                        f"t = {traj.stop_time:.6g} s, where the control law is undefined; the run stopped there")
    elif first_breach is not None:
        code = "constraint_violated"
        problems.append(f"|p(s,t)| >= B = {B:g} first at t = {first_breach:.6g} s (max {max_ps:.6g})")
    if free:
        if not problems:
            problems.append(f"free string (u = 0): max |p(s,t)| = {max_ps:.6g}, B = {B:g} not reached")
        return code, "; ".join(problems)
    misbehaves = []
    if saturated_fraction > 0.5:
        misbehaves.append(f"input saturated (|u| >= {SATURATION_LEVEL:g} uM) {100 * saturated_fraction:.1f}% "
                          "of the time")
    if rate > CHATTER_RATE:
        misbehaves.append(f"chattering: {sign_changes} sign changes of u ({rate:.3g} per second)")
    x_abs = float(np.abs(x).max()) if x.size else 0.0
    if max_ub > GROWTH_FACTOR * uM or x_abs > GROWTH_FACTOR:
        misbehaves.append(f"runaway controller states: |ub| up to {max_ub:.3g}, |x| up to {x_abs:.3g}")
    if max_u > uM * (1 + 1e-12):
        misbehaves.append(f"|u| = {max_u:.6g} exceeds uM = {uM:g}")
    if misbehaves and code == "ok":
        code = "misbehaves"
    problems.extend(misbehaves)
    if not problems:
        return code, (f"OK: |p(s,t)| <= {max_ps:.6g} < B = {B:g} up to t_end, |u| <= {max_u:.3g} <= uM, "
                      f"saturated {100 * saturated_fraction:.1f}% of the time, {sign_changes} sign changes of u")
    return code, "; ".join(problems)


def discrete_energy(traj: Trajectory, plant: Plant) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """The scheme's conserved energy at the half levels, E^{k+1/2} for consecutive stored levels k, k+1.

    E^{k+1/2} = 1/2 sum_i mass_i ((p_i^{k+1} - p_i^k)/dt)^2 + (T/2) sum_j dz g_j^{k+1} g_j^k
    with the lumped masses m dz (interior), M + m dz/2 (tip) and the cell slopes g_j.
    Returns (t^k + dt/2, E).  Needs ``store_every = 1``.
    """
    _require_every_level(traj)
    pf = plant.as_floats()
    grid = traj.grid
    dt = traj.made_with[2].dt
    mass = grid.weights * pf["m"]
    mass[-1] += pf["M"]
    dp = np.diff(traj.p, axis=0) / dt
    kinetic = 0.5 * (dp * dp) @ mass
    potential = 0.5 * pf["T"] * grid.integral_of_gradient_product(traj.p[1:], traj.p[:-1])
    return traj.t[:-1] + 0.5 * dt, kinetic + potential


@dataclass(frozen=True)
class EnergyBalance:
    """E(t) - E(t0) against the work of damping, of the input u and of the disturbance d."""

    times: NDArray[np.float64]
    energy: NDArray[np.float64]
    damping_work: NDArray[np.float64]
    input_work: NDArray[np.float64]
    disturbance_work: NDArray[np.float64]
    residual: NDArray[np.float64]

    @property
    def max_abs_residual(self) -> float:
        return float(np.abs(self.residual).max())

    @property
    def relative_residual(self) -> float:
        """max |residual| / max(E)."""
        return self.max_abs_residual / float(np.abs(self.energy).max())


def energy_balance(traj: Trajectory, plant: Plant) -> EnergyBalance:
    """Discrete energy identity of the scheme, from E^{1/2} on:

    E^{k+1/2} - E^{1/2} = sum_{l=1}^{k} dt [ -sum_i c_i (v_i^l)^2 + (u^l + d^l) v_n^l ],

    c_i = c dz (interior), c dz/2 (tip), v^l the central velocity.  Holds to round-off
    for the scheme of :mod:`sim.scheme` (no distributed load).  Needs ``store_every = 1``.
    """
    times, energy = discrete_energy(traj, plant)
    pf = plant.as_floats()
    grid = traj.grid
    dt = traj.made_with[2].dt
    damp = grid.weights * pf["c"]
    v = traj.pdot[1:-1]
    power_damping = -(v * v) @ damp
    power_u = traj.signals["u"][1:-1] * v[:, -1]
    power_d = traj.signals["d"][1:-1] * v[:, -1]
    zero = np.zeros(1)
    damping_work = np.concatenate([zero, np.cumsum(dt * power_damping)])
    input_work = np.concatenate([zero, np.cumsum(dt * power_u)])
    disturbance_work = np.concatenate([zero, np.cumsum(dt * power_d)])
    residual = (energy - energy[0]) - (damping_work + input_work + disturbance_work)
    return EnergyBalance(times, energy, damping_work, input_work, disturbance_work, residual)


def _require_every_level(traj: Trajectory) -> None:
    if traj.made_with[2].store_every != 1:
        raise ValueError("the discrete energy needs every time level: simulate with store_every=1")
