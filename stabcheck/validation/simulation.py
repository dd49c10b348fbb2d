"""The one door to the simulator: every call of :mod:`sim` that the validation makes is in this module.

What the rest of :mod:`stabcheck.validation` sees is a :class:`Run`: the stored
trajectory (``t``, ``z``, ``p``, ``pdot``, ``signals``, the stop reason, time and
value, the grid) together with the :class:`RunSettings` it was made with and the
Nussbaum gain omega_x it used.  Nothing here reads the trajectory's
``parameters`` dictionary: what a check needs to know about the run comes from
the settings and the design that produced it.

Refinement levels (:meth:`RunSettings.level`) halve dt and dz together and double
``store_every``, so that every level stores the same instants: the margins of two
levels are then compared at matched times (the scheme is second order in dt and
dz, so at a fixed ratio dt/dz a margin behaves like m + C h^2).

:func:`continuous_time_reference` is the seam for a converged continuous-time
method of the simulator (for the fast Nussbaum regime): the refinement uses it
where it exists, the dt, dz ladder otherwise.  The simulator provides none yet.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from sim import (
    Disturbance,
    GridError,
    SimSettings,
    SimulationError,
    StabilityError,
    Trajectory,
    simulate,
    simulate_ensemble,
)
from sim.converge import convergence_study
from sim.controller import RESOLVED_STEP
from sim.monitors import GROWTH_FACTOR, controller_steps, resolves
from stabcheck.model.params import Design
from stabcheck.validation.cases import Case

__all__ = ["GROWTH_FACTOR", "REFUSALS", "LOOPS", "Resolution", "RunSettings", "Run", "simulate_case", "simulate_cases",
           "continuous_time_reference", "convergence_evidence", "DEFAULT_BATCH"]

Array = NDArray[np.float64]

#: the errors with which the simulator refuses a run (bad initial state, unstable step, bad grid)
REFUSALS: tuple[type[Exception], ...] = (SimulationError, StabilityError, GridError)
#: runs simulated side by side by :func:`simulate_cases` (one ensemble call)
DEFAULT_BATCH = 16


#: the loops a validation run may use (those of :func:`sim.simulate` that a user can choose)
LOOPS = ("continuous", "sampled")


@dataclass(frozen=True)
class Resolution:
    """Whether a run's dt resolved x's phase (max |x'| dt) and the controller's growing rates (max dt Re(lambda)).

    An unresolved run is not the continuous-time loop: its trajectory is an artefact of dt, and no
    dynamic check on it is evidence for or against the theorem (a pointwise inequality of the
    state still is).
    """

    resolved: bool
    max_phase_step: float
    max_growth_step: float

    def short(self) -> str:
        return (f"withheld: dt does not resolve the controller's fast dynamics on this run (max |x'| dt = "
                f"{self.max_phase_step:.3g} rad), so it is not the continuous-time loop")

    def sentence(self) -> str:
        return (f"dt does not resolve the controller's fast dynamics on this run (max |x'| dt = "
                f"{self.max_phase_step:.3g} rad, max dt Re(lambda) = {self.max_growth_step:.3g}; both must stay "
                f"below {RESOLVED_STEP:g}): the run is not the continuous-time loop, so its dynamic checks are "
                "withheld (undecided); the pointwise ones ((36), (57), (60)) still decide; the fast-Nussbaum "
                "method of docs/continuous-loop.md simulates this regime")


@dataclass(frozen=True)
class RunSettings(SimSettings):
    """The simulator options of a validation run: :class:`sim.settings.SimSettings` (every default
    there) with the loops a user may choose (:data:`LOOPS`).

    ``omega_x`` None means the gains' omega_x.  The stored spacing is ``dt * store_every``.
    """

    allowed_loops = LOOPS

    def omega(self, design: Design) -> float:
        """The omega_x the run uses: this setting, else the gains'."""
        return float(design.gains.omega_x) if self.omega_x is None else float(self.omega_x)


@dataclass(frozen=True, eq=False)
class Run:
    """One simulated case: the stored trajectory, the settings it was made with and its omega_x."""

    trajectory: Trajectory
    settings: RunSettings
    omega_x: float

    @property
    def t(self) -> Array:
        return np.asarray(self.trajectory.t, dtype=np.float64)

    @property
    def z(self) -> Array:
        return np.asarray(self.trajectory.z, dtype=np.float64)

    @property
    def p(self) -> Array:
        return np.asarray(self.trajectory.p, dtype=np.float64)

    @property
    def pdot(self) -> Array:
        return np.asarray(self.trajectory.pdot, dtype=np.float64)

    @property
    def signals(self) -> dict[str, Array]:
        return self.trajectory.signals

    @property
    def grid(self) -> Any:
        return self.trajectory.grid

    @property
    def stop_reason(self) -> str:
        return str(self.trajectory.stop_reason)

    @property
    def stop_time(self) -> float:
        return float(self.trajectory.stop_time)

    @property
    def stop_value(self) -> float:
        return float(self.trajectory.stop_value)

    @property
    def completed(self) -> bool:
        return self.stop_reason == "completed"

    @property
    def resolution(self) -> Resolution:
        """Whether dt resolved the controller's fast dynamics along the run (from the step loop's monitors)."""
        # a trajectory not made by the simulator (no step monitors) makes no claim either way
        phase, growth = controller_steps(self.trajectory.step_monitors)
        return Resolution(resolves(phase) and resolves(growth), phase, growth)

    @property
    def left_barrier(self) -> bool:
        return self.stop_reason == "left_barrier_domain"


def _inputs(design: Design, case: Case, t_end: float) -> dict[str, Any]:
    plant, gains = design.plant, design.gains
    return {"p0": case.initial_deflection(plant, gains), "pdot0": case.initial_velocity(plant),
            "disturbance": Disturbance(case.disturbance_function(plant, t_end), float(plant.D),
                                       case.disturbance.describe()),
            "x0": float(case.x0), "ub0": case.ub0(gains)}


def simulate_case(design: Design, case: Case, settings: RunSettings) -> Run:
    """One closed-loop run of ``case`` (:func:`sim.simulate`); the simulator's refusals propagate."""
    traj = simulate(design.plant, design.gains, settings=settings, **_inputs(design, case, settings.t_end))
    return Run(traj, settings, settings.omega(design))


def simulate_cases(design: Design, cases: Sequence[Case], settings: RunSettings) -> list[Run]:
    """Many cases of one design in one call of :func:`sim.simulate_ensemble` (same step as single runs)."""
    if not cases:
        return []
    inputs = [_inputs(design, c, settings.t_end) for c in cases]
    ens = simulate_ensemble(design.plant, design.gains, p0s=[i["p0"] for i in inputs],
                            pdot0s=[i["pdot0"] for i in inputs], disturbances=[i["disturbance"] for i in inputs],
                            x0s=[i["x0"] for i in inputs], ub0s=[i["ub0"] for i in inputs], settings=settings)
    omega = settings.omega(design)
    return [Run(traj, settings, omega) for traj in ens.trajectories]


def continuous_time_reference(design: Design, case: Case, settings: RunSettings) -> Run | None:
    """A run of the simulator's converged continuous-time method, where it provides one.

    The seam of the refinement (:mod:`stabcheck.validation.refine`): with a reference the
    base run's violation is compared with it at the matched time; without one (today:
    the simulator has no such method, so this returns None) with the dt, dz ladder.
    """
    return None


def convergence_evidence(design: Design, case: Case, settings: RunSettings) -> dict[str, Any]:
    """:func:`sim.converge.convergence_study` of the case (dt and dz ladders of two levels each).

    Evidence beside the verdict: whether the trajectory itself converges under refinement.
    """
    report = convergence_study(design.plant, design.gains, dt=settings.dt, dz=settings.dz, levels=2,
                               t_end=settings.t_end, sample_interval=settings.spacing,
                               omega_x=settings.omega_x, controller_uses_d=settings.controller_uses_d,
                               pddot_estimate=settings.pddot_estimate,
                               **_inputs(design, case, settings.t_end))
    return {"converged": report.converged, "summary": report.summary,
            "verdict_codes": list(report.verdict_codes)}
