"""What the continuous-time closed loop does, by whichever converged method applies, with its evidence.

:func:`continuous_loop` runs the loop with the controller states (18), (25) by the L-stable
ROS2 step (:func:`sim.simulate` with ``loop="continuous"``).  Where dt resolves the
controller's fast dynamics (max |x'| dt and max dt Re(lambda) below
:data:`sim.controller.RESOLVED_STEP`) that run is the continuous-time loop, and it is repeated
at dt/2 (:func:`sim.converge.half_step_check`) to say whether it is converged.  Where dt does
not resolve x's phase (the paper's loop: x' = -2.4e11/s at t = 0), no ordinary step is the
continuous-time loop, and the run is made by the multirate fast-Nussbaum method
(:func:`sim.fast.simulate_fast`, docs/continuous-loop.md) at (dt, dz) and at (dt/2, dz/2).

The verdict of a fast-Nussbaum run is converged when both runs stop for the same reason at
times within ``rtol`` of each other and their tips agree to ``rtol`` B over the common window;
the input, |x| and the level S/R are compared too and reported (after a hand-over to a resolved
mode they depend on x's unresolvable phase, so they are evidence, not part of the verdict).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from stabcheck.model.params import Gains, Plant

from .converge import half_step_check
from .fast import FastRun, compare_runs, simulate_fast
from .monitors import Monitors, compute_monitors
from .run import simulate
from .settings import SimSettings
from .trajectory import Trajectory

__all__ = ["ContinuousRun", "continuous_loop", "METHOD_ROS2", "METHOD_FAST"]

METHOD_ROS2 = "ROS2 (L-stable, order 2) for ub and x; dt resolves the controller"
METHOD_FAST = "multirate fast-Nussbaum method (sim.fast): dt cannot resolve x's phase"
#: options of :func:`sim.simulate` that :func:`sim.fast.simulate_fast` also takes
FAST_OPTIONS = ("t_end", "p0", "pdot0", "disturbance", "omega_x", "x0", "ub0", "store_every", "controller_uses_d")


@dataclass(frozen=True)
class ContinuousRun:
    """The continuous-time loop's run, its monitors, the method used and whether it is converged."""

    trajectory: Trajectory
    monitors: Monitors
    method: str
    converged: bool
    convergence: dict[str, Any] = field(default_factory=dict)
    ros2_monitors: Monitors | None = None

    def to_dict(self) -> dict[str, Any]:
        out = {"loop": "continuous", "method": self.method, "converged": self.converged,
               "convergence": self.convergence}
        if self.ros2_monitors is not None and self.method == METHOD_FAST:
            out["ros2_max_phase_step"] = self.ros2_monitors.max_phase_step
        return out


def _fast_verdict(coarse: FastRun, fine: FastRun, rtol: float) -> tuple[bool, dict[str, Any]]:
    diffs = compare_runs(coarse, fine)
    tc, tf = coarse.trajectory, fine.trajectory
    same_stop = tc.stop_reason == tf.stop_reason
    stop_gap = abs(tc.stop_time - tf.stop_time)
    stop_ok = same_stop and stop_gap <= rtol * max(tc.stop_time, tc.made_with[2].dt)
    converged = bool(stop_ok and diffs["tip"] <= rtol and coarse.checks.averaging_assumptions_hold
                     and fine.checks.averaging_assumptions_hold)
    problems = []
    if not same_stop:
        problems.append(f"the runs stop for different reasons ({tc.stop_reason}, {tf.stop_reason})")
    elif not stop_ok:
        problems.append(f"stop times {tc.stop_time:.6g} s and {tf.stop_time:.6g} s differ by more than "
                        f"rtol = {rtol:g}")
    if diffs["tip"] > rtol:
        problems.append(f"the tips differ by {diffs['tip']:.3g} B")
    for run, label in ((coarse, "dt"), (fine, "dt/2")):
        if not run.checks.averaging_assumptions_hold:
            problems.append(f"the averaging's assumptions fail in the run at {label}")
    return converged, {"compared": "(dt, dz) against (dt/2, dz/2)", "rtol": rtol,
                       "stop_times": [tc.stop_time, tf.stop_time], "stop_reasons": [tc.stop_reason, tf.stop_reason],
                       "differences": diffs, "problems": problems,
                       "phase_dependent": "u, |x| and S/R after a hand-over depend on x's unresolvable phase: "
                                          "reported, not part of the verdict",
                       "checks": coarse.checks.to_dict()}


def continuous_loop(plant: Plant, gains: Gains, *, dt: float = SimSettings.dt, dz: float = SimSettings.dz,
                    rtol: float = 1e-2, pddot_estimate: str = "model", **options: Any) -> ContinuousRun:
    """The continuous-time closed loop by ROS2 where dt resolves it, else by the fast-Nussbaum method.

    ``options`` are those of :func:`sim.simulate` (``t_end``, ``p0``, ``disturbance``, ``omega_x``, ``x0``,
    ``ub0``, ``store_every``, ``controller_uses_d``, ...).
    """
    traj = simulate(plant, gains, dt=dt, dz=dz, loop="continuous", pddot_estimate=pddot_estimate, **options)
    mon = compute_monitors(traj)
    if mon.resolved:
        check = half_step_check(plant, gains, traj, dz=dz, loop="continuous", pddot_estimate=pddot_estimate,
                                **options)
        return ContinuousRun(traj, mon, METHOD_ROS2, bool(check.converged), check.to_dict())
    if pddot_estimate != "model":
        # no converged method for this regime with a differenced p_tt'(s,t): the ROS2 run, not converged
        return ContinuousRun(traj, mon, METHOD_ROS2, False, {
            "problems": [f"dt does not resolve x's phase (max |x'| dt = {mon.max_phase_step:.3g} rad) and the "
                         "fast-Nussbaum method estimates p_tt'(s,t) from the model only: no converged method "
                         "for this run"]})
    fast_options = {k: v for k, v in options.items() if k in FAST_OPTIONS}
    coarse = simulate_fast(plant, gains, dt=dt, dz=dz, **fast_options)
    fine_options = {**fast_options, "store_every": 2 * int(fast_options.get("store_every", 10))}
    fine = simulate_fast(plant, gains, dt=dt / 2, dz=dz / 2, **fine_options)
    converged, evidence = _fast_verdict(coarse, fine, rtol)
    evidence["ros2_run"] = {"max_phase_step": mon.max_phase_step, "max_growth_step": mon.max_growth_step}
    return ContinuousRun(coarse.trajectory, compute_monitors(coarse.trajectory), METHOD_FAST, converged, evidence,
                         mon)
