"""Run the closed loop (1)-(4), (12), (16), (18), (20)-(25), or the free string (u = 0).

:func:`simulate` runs one initial condition, :func:`simulate_ensemble` many at
once (compiled, parallel over trajectories).  Every option that is not the plant,
the gains or the initial state is a :class:`sim.settings.SimSettings` (each default
written there once, recorded in every result); the initial state's unstated parts:

* ``x0`` = x(0) = 0 (N(0) = 0: the Nussbaum gain starts from zero and adapts);
* ``ub0`` = ub(0) = 0 (the actuator starts at rest, u(0) = 0).

The paper's Section IV supplies the rest: p(z,0) = 0.1 z, p_t(z,0) = 0,
d(t) = 0.1 sin(2t), dz = 0.05, dt = 1e-4.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from stabcheck.model.params import Gains, Plant

from .control import ControllerConstants, saturation
from .controller import CTRL_SIZE, LOOPS, MONITOR_NAMES, initial_monitors
from .grid import Grid
from .settings import ENSEMBLE_STORE_EVERY, PADDOT_ESTIMATES, SimSettings, SimulationError
from .monitors import compute_monitors
from .scheme import (
    N_SIGNALS,
    SIGNALS,
    STATUS_BARRIER,
    STATUS_NONFINITE,
    STATUS_OK,
    STATUS_STIFF,
    ControllerStiffnessError,
    advance_blocks,
    check_stability,
    initial_previous_level,
    model_acceleration,
)
from .trajectory import STOP_BARRIER, STOP_COMPLETED, STOP_NONFINITE, STOP_STIFF, Trajectory, recorded_gains

__all__ = ["Disturbance", "DistributedLoad", "simulate", "simulate_ensemble", "Ensemble",
           "SimulationError", "PADDOT_ESTIMATES", "DEFAULT_T_END", "DEFAULT_X0", "DEFAULT_UB0",
           "paper_initial_deflection", "paper_disturbance", "DEFAULT_LOOP", "LOOP_SCHEMES"]

DEFAULT_X0 = 0.0
DEFAULT_UB0 = 0.0
#: the settings' defaults under their former names (each written once, in :class:`sim.settings.SimSettings`)
DEFAULT_T_END = SimSettings.t_end
DEFAULT_LOOP = SimSettings.loop
#: what each loop's controller integrator is, recorded in every result
LOOP_SCHEMES = {
    "continuous": "controller states (ub, x) by ROS2 (linearly implicit Rosenbrock, L-stable, order 2) with "
                  "the plant's measurements extrapolated linearly to t^{k+1}",
    "sampled": "controller states (ub, x) by Adams-Bashforth 2 at the sampling step dt (explicit, order 2), "
               "refused beyond its stability limit",
    "sampled_unchecked": "controller states (ub, x) by Adams-Bashforth 2 at the sampling step dt (explicit, "
                         "order 2), NOT checked against its stability limit",
}
#: steps per compiled call; the progress callback is called between chunks
CHUNK = 20000
#: runs advanced side by side in one block of an ensemble (a block's levels fit in the L1 cache)
ENSEMBLE_BLOCK = 32
#: status of the padding slots of the last block (never advanced)
STATUS_PADDING = 3

Progress = Callable[[float], None]


@dataclass(frozen=True)
class Disturbance:
    """A tip disturbance d(t) of (3) with its bound D of Assumption 1 (|d(t)| <= D).

    ``func`` maps a time (or an array of times) to d; the bound is checked on every
    time level before the run starts.
    """

    func: Callable[[Any], Any]
    bound: float
    description: str = ""

    def __post_init__(self) -> None:
        if not (math.isfinite(self.bound) and self.bound >= 0):
            raise SimulationError(f"disturbance bound D = {self.bound!r} must be a finite number >= 0")

    @classmethod
    def none(cls) -> Disturbance:
        """d(t) = 0."""
        return cls(lambda t: np.zeros_like(np.asarray(t, dtype=float)), 0.0, "0")

    def sample(self, t: NDArray[Any]) -> NDArray[np.float64]:
        """d on the time levels ``t``, checked against the bound."""
        try:
            values = np.asarray(self.func(t), dtype=np.float64)
            if values.shape != t.shape:
                values = np.broadcast_to(values, t.shape).astype(np.float64)
        except (TypeError, ValueError):
            values = np.array([float(self.func(float(tk))) for tk in t])
        if not np.all(np.isfinite(values)):
            bad = int(np.argmin(np.isfinite(values)))
            raise SimulationError(f"disturbance d(t) is not finite at t = {t[bad]:g}")
        worst = int(np.argmax(np.abs(values)))
        if abs(values[worst]) > self.bound * (1 + 1e-12) + 1e-300:
            raise SimulationError(f"disturbance |d({t[worst]:g})| = {abs(values[worst]):.6g} exceeds its "
                                  f"stated bound D = {self.bound:g} (Assumption 1)")
        return values

    def to_dict(self) -> dict[str, Any]:
        return {"description": self.description or repr(self.func), "bound": self.bound}


def paper_disturbance(bound: float = 0.1) -> Disturbance:
    """Section IV: d(t) = 0.1 sin(2t), with the bound D (0.1 by default)."""
    return Disturbance(lambda t: 0.1 * np.sin(2.0 * np.asarray(t, dtype=float)), bound,
                       "0.1*sin(2*t)")


def paper_initial_deflection(z: Any) -> Any:
    """Section IV: p(z,0) = 0.1 z."""
    return 0.1 * np.asarray(z, dtype=float)


@dataclass(frozen=True)
class DistributedLoad:
    """A load f(z,t) = sum_k shapes[k](z) * signals[k](t) on the right of (1).

    Not part of the paper's model; it exists for manufactured-solution tests.
    """

    shapes: tuple[Callable[[Any], Any], ...]
    signals: tuple[Callable[[Any], Any], ...]

    def arrays(self, grid: Grid, t: NDArray[Any]) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        space = np.array([grid.sample(f, "load shape") for f in self.shapes], dtype=np.float64)
        time = np.array([np.broadcast_to(np.asarray(g(t), dtype=float), t.shape) for g in self.signals])
        return space.reshape(len(self.shapes), grid.n + 1), time.reshape(len(self.signals), t.size)


@dataclass(frozen=True)
class _Setup:
    plant: Plant
    gains: Gains
    grid: Grid
    settings: SimSettings
    n_steps: int
    dt: float
    t_end: float
    plant_arr: NDArray[np.float64]
    consts: ControllerConstants
    pddot_mode: int
    src_space: NDArray[np.float64]
    src_time: NDArray[np.float64]
    stability_limit: float
    store_every: int
    loop: int
    base_parameters: dict[str, Any] = field(default_factory=dict)


def _prepare(plant: Plant, gains: Gains, settings: SimSettings, *, free: bool,
             source: DistributedLoad | None) -> _Setup:
    pf, gf = plant.as_floats(), gains.as_floats()
    grid = Grid(pf["s"], settings.dz)
    dt = settings.dt
    limit = check_stability(grid, pf["m"], pf["T"], pf["M"], dt)
    n_steps = settings.n_steps
    if n_steps < 1:
        raise SimulationError(f"t_end = {settings.t_end:g} is shorter than one step dt = {dt:g}")
    wx = gf["omega_x"] if settings.omega_x is None else float(settings.omega_x)
    consts = ControllerConstants(kappa=gf["kappa"], k1=gf["k1"], k2=gf["k2"], k3=gf["k3"], k4=gf["k4"],
                                 uM=gf["uM"], B=gf["B"], omega_x=wx, T=pf["T"], M=pf["M"])
    t_levels = np.arange(n_steps + 1) * dt
    if source is None:
        src_space = np.zeros((0, grid.n + 1))
        src_time = np.zeros((0, n_steps + 1))
    else:
        src_space, src_time = source.arrays(grid, t_levels)
    plant_arr = np.array([pf["m"], pf["c"], pf["T"], pf["M"], grid.dz, dt])
    gains_dict = recorded_gains(gains, settings.omega_x)
    base = {
        "plant": plant.to_dict(),
        "gains": gains_dict,
        "omega_x": wx,
        "t_end": n_steps * dt,
        "dt": dt,
        "dz": grid.dz,
        "cells": grid.n,
        "store_every": settings.store_every,
        "free": bool(free),
        "controller_uses_d": bool(settings.controller_uses_d),
        "pddot_estimate": settings.pddot_estimate,
        "distributed_load": source is not None,
        "loop": settings.loop,
        "scheme": "leapfrog (central in z and t, central damping), lumped tip mass with half cell; "
                  + ("no controller" if free else LOOP_SCHEMES[settings.loop]) + "; second order",
        "stability_limit_dt": limit,
    }
    return _Setup(plant, gains, grid, settings, n_steps, dt, n_steps * dt, plant_arr, consts,
                  PADDOT_ESTIMATES[settings.pddot_estimate], src_space, src_time, limit, settings.store_every,
                  LOOPS[settings.loop], base)


def _initial_state(setup: _Setup, plant: Plant, *, free: bool, p0: Any, pdot0: Any, x0: float, ub0: float,
                   d0: float) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    grid = setup.grid
    p = grid.sample(paper_initial_deflection if p0 is None else p0, "p0 = p(z,0)")
    v = grid.sample((lambda z: np.zeros_like(z)) if pdot0 is None else pdot0, "pdot0 = p_t(z,0)")
    scale = max(1.0, float(np.max(np.abs(p))))
    if abs(p[0]) > 1e-12 * scale:
        raise SimulationError(f"p(0,0) = {p[0]:g}: the initial deflection must vanish at the clamped "
                              "end z = 0 (boundary condition (2))")
    if abs(v[0]) > 1e-12 * max(1.0, float(np.max(np.abs(v)))):
        raise SimulationError(f"p_t(0,0) = {v[0]:g}: the initial velocity must vanish at the clamped end "
                              "z = 0 (boundary condition (2))")
    p[0] = 0.0
    v[0] = 0.0
    B = setup.consts.B
    if not free and not abs(p[-1]) < B:
        raise SimulationError(f"|p(s,0)| = {abs(p[-1]):g} is not below B = {B:g}: the barrier function "
                              "(10) and the control law (12), (16) are undefined outside |p(s,t)| < B")
    for name, value in (("x0", x0), ("ub0", ub0)):
        if not math.isfinite(value):
            raise SimulationError(f"{name} = {value!r} must be finite")
    m, c, T, M, dz, dt = setup.plant_arr
    u0 = 0.0 if free else saturation(ub0, setup.consts.uM)
    f0 = None
    if setup.src_space.shape[0]:
        f0 = setup.src_space.T @ setup.src_time[:, 0]
    a0 = model_acceleration(p, v, u0 + d0, f0, m, c, T, M, dz)
    p_prev = initial_previous_level(p, v, a0, dt)
    ctrl = np.zeros(CTRL_SIZE)
    if not free:
        ctrl[0] = ub0
        ctrl[1] = x0
    return p_prev, p, ctrl


def _stop(status: int, event_level: int, dt: float, t_end: float) -> tuple[str, float]:
    if status == STATUS_BARRIER:
        return STOP_BARRIER, event_level * dt
    if status == STATUS_NONFINITE:
        return STOP_NONFINITE, event_level * dt
    if status == STATUS_STIFF:
        return STOP_STIFF, event_level * dt
    return STOP_COMPLETED, t_end


def step_monitors(mon: NDArray[np.float64]) -> dict[str, float | None]:
    """The kernel's per-level monitors (:data:`sim.controller.MONITOR_NAMES`) as a JSON-ready dict.

    Adds ``saturated_fraction`` = saturated levels / levels; extremes of a run without levels
    (or of the free string's controller) are None.
    """
    out: dict[str, float | None] = {}
    for name, slot in MONITOR_NAMES.items():
        value = float(mon[slot])
        out[name] = value if math.isfinite(value) else None
    levels = float(mon[MONITOR_NAMES["levels"]])
    out["saturated_fraction"] = float(mon[MONITOR_NAMES["saturated_levels"]]) / levels if levels else 0.0
    return out


def _trajectory(setup: _Setup, params: dict[str, Any], p_out, v_out, sig_out, step_out, count: int,
                status: int, event_level: int, tip_now: float, mon: NDArray[np.float64],
                u_mean: NDArray[np.float64]) -> Trajectory:

    reason, stop_time = _stop(status, event_level, setup.dt, setup.t_end)
    signals = {name: sig_out[:count, j].copy() for j, name in enumerate(SIGNALS)}
    return Trajectory(t=step_out[:count] * setup.dt, z=setup.grid.z, p=p_out[:count].copy(),
                      pdot=v_out[:count].copy(), signals=signals, parameters=params,
                      stop_reason=reason, stop_time=float(stop_time), grid=setup.grid,
                      stop_value=abs(float(tip_now)) if status == STATUS_BARRIER else float("nan"),
                      u_mean=u_mean[:count].copy(), step_monitors=step_monitors(mon), plant=setup.plant,
                      gains=setup.gains, settings=setup.settings)


def _refusal(setup: _Setup, traj: Trajectory) -> ControllerStiffnessError:
    mon = traj.step_monitors
    limit = float(mon["explicit_limit_dt"] or 0.0)
    rate = float(mon["explicit_limit_rate"] or float("nan"))
    return ControllerStiffnessError(
        f"dt = {setup.dt:g} s is beyond the stability limit of the sampled loop's explicit controller step "
        f"(Adams-Bashforth 2 for ub, x) at t = {traj.stop_time:.6g} s: the closed loop's stiffest controller rate "
        f"there is |lambda| = {rate:.4g} 1/s, which needs dt < {limit:.4g} s (about 1/|lambda| on the negative "
        f"real axis); choose --dt below {limit:.3g}, or --loop continuous (the L-stable controller integrator)",
        dt=setup.dt, limit=limit, rate=rate, time=traj.stop_time)


def _describe_initial(p0: Any, pdot0: Any) -> dict[str, str]:
    def desc(obj: Any, default: str) -> str:
        if obj is None:
            return default
        if callable(obj):
            return getattr(obj, "__name__", repr(obj))
        return "array on the grid"
    return {"p0": desc(p0, "0.1*z"), "pdot0": desc(pdot0, "0")}


def simulate(plant: Plant, gains: Gains, *, settings: SimSettings | None = None, free: bool = False,
             p0: Any = None, pdot0: Any = None, disturbance: Disturbance | None = None,
             x0: float = DEFAULT_X0, ub0: float = DEFAULT_UB0, source: DistributedLoad | None = None,
             progress: Progress | None = None, omega_x: float | None = None, t_end: float | None = None,
             dt: float | None = None, dz: float | None = None, store_every: int | None = None,
             controller_uses_d: bool | None = None, pddot_estimate: str | None = None,
             loop: str | None = None) -> Trajectory:
    """Simulate the string (1)-(3) with input (4) under the control law, or free (u = 0).

    The one place where the loop's controller integrator is chosen (``loop``); the string
    scheme is the same for every loop.

    Parameters
    ----------
    plant, gains
        :class:`stabcheck.model.params.Plant` and :class:`stabcheck.model.params.Gains` (e.g. the ``paper``
        preset of Section IV).
    settings
        :class:`sim.settings.SimSettings` (default ``SimSettings()``: every default there); the
        keywords ``omega_x``, ``t_end``, ``dt``, ``dz``, ``store_every``, ``controller_uses_d``,
        ``pddot_estimate`` and ``loop`` change single fields of it (None keeps the field).
    free
        u = 0 (the paper's Figures 2 and 4) instead of the control law.
    p0, pdot0
        p(z,0) and p_t(z,0): callables of z or arrays on the grid; default 0.1 z and 0.
        p(0,0) must be 0 (2); with control, |p(s,0)| < B is required.
    disturbance
        :class:`Disturbance`; default d(t) = 0.1 sin(2t) with bound ``plant.D``.
        Use ``Disturbance.none()`` for d = 0.
    omega_x, x0, ub0
        Nussbaum gain omega_x (25) (default ``gains.omega_x``), x(0) (default 0) and ub(0)
        (default 0): not given in the paper.
    t_end, dt, dz
        horizon [s] (default 20), time step (1e-4) and grid spacing (0.05, must divide s).
        dt must be below the stability limit, else :class:`sim.scheme.StabilityError`.
    store_every
        store every k-th time level (default 10); the last level reached is always stored.
    controller_uses_d
        whether the model-based p_tt'(s,t) estimate may use the true d(t) (default False).
    pddot_estimate
        ``"model"`` (default) or ``"difference"``: how the controller obtains p_tt'(s,t) for (20).
    source
        optional distributed load f(z,t) (:class:`DistributedLoad`), for manufactured solutions.
    progress
        called with the completed fraction (0..1] between compiled chunks.
    loop
        ``"continuous"`` (default): the controller states (ub, x) by the L-stable ROS2 step, for
        what the continuous-time closed loop does; ``"sampled"``: the digital implementation at
        this dt (explicit AB2), refused with :class:`sim.scheme.ControllerStiffnessError` (giving
        the dt it needs) where its step is unstable; ``"sampled_unchecked"``: the same without the
        refusal (only to show what an unstable explicit step reports).  See :mod:`sim.controller`.

    Returns a :class:`sim.trajectory.Trajectory`; a run that leaves the barrier's domain
    (|p(s,t)| >= B) or produces non-finite values stops there and says so in ``stop_reason``.
    Its ``step_monitors`` are accumulated at every level, whatever ``store_every``.
    """
    chosen = (settings or SimSettings()).with_(
        omega_x=omega_x, t_end=t_end, dt=dt, dz=dz, store_every=store_every, controller_uses_d=controller_uses_d,
        pddot_estimate=pddot_estimate, loop=loop)
    setup = _prepare(plant, gains, chosen, free=free, source=source)
    disturbance = paper_disturbance(float(plant.D)) if disturbance is None else disturbance
    t_levels = np.arange(setup.n_steps + 1) * setup.dt
    d_arr = disturbance.sample(t_levels)
    p_prev, p_curr, ctrl = _initial_state(setup, plant, free=free, p0=p0, pdot0=pdot0, x0=float(x0),
                                          ub0=float(ub0), d0=float(d_arr[0]))
    params = dict(setup.base_parameters)
    params.update({"x0": float(x0), "ub0": float(ub0),
                   "disturbance": disturbance.to_dict() | {"within_plant_D": disturbance.bound <= float(plant.D)},
                   "initial_condition": _describe_initial(p0, pdot0)})
    traj = _run_blocks(setup, p_prev[None], p_curr[None], ctrl[None], d_arr[None], [params], free=free,
                       progress=progress)[0]
    if traj.stop_reason == STOP_STIFF:
        raise _refusal(setup, traj)
    return traj


@dataclass(frozen=True, eq=False)
class Ensemble:
    """Many runs of one design: ``trajectories[j]`` started from the j-th initial condition."""

    trajectories: tuple[Trajectory, ...]

    def __len__(self) -> int:
        return len(self.trajectories)

    def __getitem__(self, j: int) -> Trajectory:
        return self.trajectories[j]

    def monitors(self) -> list[Any]:
        """:func:`sim.monitors.compute_monitors` of every run."""

        return [compute_monitors(tr) for tr in self.trajectories]


def simulate_ensemble(plant: Plant, gains: Gains, *, p0s: Sequence[Any] | NDArray[np.float64],
                      settings: SimSettings | None = None,
                      pdot0s: Sequence[Any] | NDArray[np.float64] | None = None,
                      disturbances: Disturbance | Sequence[Disturbance] | None = None,
                      x0s: float | Sequence[float] = DEFAULT_X0, ub0s: float | Sequence[float] = DEFAULT_UB0,
                      free: bool = False, progress: Progress | None = None, omega_x: float | None = None,
                      t_end: float | None = None, dt: float | None = None, dz: float | None = None,
                      store_every: int | None = None, controller_uses_d: bool | None = None,
                      pddot_estimate: str | None = None, loop: str | None = None) -> Ensemble:
    """Advance many initial conditions of one design at once (compiled, threads over runs).

    Parameters
    ----------
    p0s
        the initial deflections, one per run: callables or grid arrays, or a (K, n+1) array.
    pdot0s, disturbances, x0s, ub0s
        initial velocities, :class:`Disturbance` objects, x(0) and ub(0): one value for all runs
        or one per run (defaults as :func:`simulate`).
    settings, free, omega_x, t_end, dt, dz, controller_uses_d, pddot_estimate, progress, loop
        as :func:`simulate`; a sampled run beyond its explicit step's limit stops there with
        ``stop_reason`` ``"explicit_step_refused"`` (a single run raises instead).
    store_every
        store every k-th level (without ``settings``, default :data:`sim.settings.ENSEMBLE_STORE_EVERY`
        = 1000, every 0.1 s at dt = 1e-4, to bound memory).

    Returns an :class:`Ensemble`; run j equals :func:`simulate` with the same arguments
    (the same compiled step) and stops on its own when it leaves the barrier's domain or
    blows up.
    """

    chosen = (settings or SimSettings(store_every=ENSEMBLE_STORE_EVERY)).with_(
        omega_x=omega_x, t_end=t_end, dt=dt, dz=dz, store_every=store_every, controller_uses_d=controller_uses_d,
        pddot_estimate=pddot_estimate, loop=loop)
    setup = _prepare(plant, gains, chosen, free=free, source=None)
    runs = len(p0s)
    if runs < 1:
        raise SimulationError("simulate_ensemble needs at least one initial condition")

    def per_run(value: Any, name: str) -> list[Any]:
        if value is None or isinstance(value, (int, float, Disturbance)) or callable(value):
            return [value] * runs
        seq = list(value)
        if len(seq) != runs:
            raise SimulationError(f"{name}: expected {runs} values (one per initial condition), got {len(seq)}")
        return seq

    pdots = per_run(pdot0s, "pdot0s")
    dists = per_run(disturbances, "disturbances")
    x0_list = per_run(x0s, "x0s")
    ub0_list = per_run(ub0s, "ub0s")
    t_levels = np.arange(setup.n_steps + 1) * setup.dt
    n = setup.grid.n
    d_arr = np.zeros((runs, setup.n_steps + 1))
    p_prev = np.zeros((runs, n + 1))
    p_curr = np.zeros((runs, n + 1))
    ctrl = np.zeros((runs, CTRL_SIZE))
    params_list = []
    default_dist = paper_disturbance(float(plant.D))
    for j in range(runs):
        dist = default_dist if dists[j] is None else dists[j]
        d_arr[j] = dist.sample(t_levels)
        p_prev[j], p_curr[j], ctrl[j] = _initial_state(setup, plant, free=free, p0=p0s[j], pdot0=pdots[j],
                                                       x0=float(x0_list[j]), ub0=float(ub0_list[j]),
                                                       d0=float(d_arr[j, 0]))
        params = dict(setup.base_parameters)
        params.update({"x0": float(x0_list[j]), "ub0": float(ub0_list[j]),
                       "disturbance": dist.to_dict() | {"within_plant_D": dist.bound <= float(plant.D)},
                       "initial_condition": _describe_initial(p0s[j], pdots[j]), "ensemble_index": j})
        params_list.append(params)
    return Ensemble(tuple(_run_blocks(setup, p_prev, p_curr, ctrl, d_arr, params_list, free=free,
                                      progress=progress)))


def _run_blocks(setup: _Setup, p_prev: NDArray[np.float64], p_curr: NDArray[np.float64], ctrl: NDArray[np.float64],
                d_arr: NDArray[np.float64], params_list: Sequence[dict[str, Any]], *, free: bool,
                progress: Progress | None) -> list[Trajectory]:
    """Run R initial states ((R, n+1) levels p^{-1}, p^0, (R, CTRL_SIZE) controller states, (R, levels)
    disturbances) through the one kernel :func:`sim.scheme.advance_block`: blocks of
    :data:`ENSEMBLE_BLOCK` runs side by side (the string update vectorises over them), threads over
    blocks (:func:`sim.scheme.advance_blocks`) when there are several; the last block is padded with
    runs that never start.  Returns one trajectory per run; a run that stops stays stopped."""
    runs = p_prev.shape[0]
    n = setup.grid.n
    n_rec = setup.n_steps // setup.store_every + 2
    per = min(ENSEMBLE_BLOCK, runs)
    blocks = -(-runs // per)
    slots = blocks * per
    p_out = np.zeros((slots, n_rec, n + 1))
    v_out = np.zeros((slots, n_rec, n + 1))
    sig_out = np.zeros((slots, n_rec, N_SIGNALS))
    step_out = np.zeros((slots, n_rec), dtype=np.int64)
    counters = np.tile(np.array([0, -1, -1], dtype=np.int64), (slots, 1))
    status = np.full(slots, STATUS_PADDING, dtype=np.int64)
    status[:runs] = STATUS_OK
    stop_value = np.full(slots, np.nan)
    levels = np.zeros((blocks, 3, n + 1, per))
    ctrl_b = np.zeros((slots, CTRL_SIZE))
    mon = np.tile(initial_monitors(), (slots, 1))
    u_mean = np.zeros((slots, n_rec))
    ctrl_b[:runs] = ctrl
    d_b = np.zeros((slots, d_arr.shape[1]))
    d_b[:runs] = d_arr
    pp = np.zeros((slots, n + 1))
    pc = np.zeros((slots, n + 1))
    pp[:runs], pc[:runs] = p_prev, p_curr
    levels[:, 0] = pp.reshape(blocks, per, n + 1).transpose(0, 2, 1)
    levels[:, 1] = pc.reshape(blocks, per, n + 1).transpose(0, 2, 1)
    velocities = np.zeros((blocks, 2, n + 1, per))
    records = np.zeros((blocks, 2, per, N_SIGNALS))
    rot = np.tile(np.array([0, 1, 2, 0], dtype=np.int64), (blocks, 1))

    def blocked(arr: NDArray[Any]) -> NDArray[Any]:
        return arr.reshape((blocks, per) + arr.shape[1:])

    total_levels = setup.n_steps + 1
    k = 0
    chunk = max(CHUNK, total_levels // 20) if blocks > 1 else CHUNK
    while k < total_levels:
        k_stop = min(total_levels, k + chunk)
        advance_blocks(levels, velocities, records, rot, blocked(ctrl_b), blocked(status), k, k_stop,
                       k_stop == total_levels, setup.plant_arr, setup.consts.as_array(), free, setup.pddot_mode,
                       setup.settings.controller_uses_d, blocked(d_b), setup.store_every, blocked(p_out),
                       blocked(v_out), blocked(sig_out), blocked(step_out), blocked(counters), blocked(stop_value),
                       setup.loop, blocked(mon), blocked(u_mean), setup.src_space, setup.src_time)
        k = k_stop
        if progress is not None:
            progress(k / total_levels)
        if np.all(status[:runs] != STATUS_OK):
            break
    return [_trajectory(setup, params_list[j], p_out[j], v_out[j], sig_out[j], step_out[j], int(counters[j, 0]),
                        int(status[j]), int(counters[j, 1]), float(stop_value[j]), mon[j], u_mean[j])
            for j in range(runs)]

