"""Finite-difference simulator of the paper's closed loop (1)-(4), (12), (16), (18), (20)-(25).

Public API::

    from sim import simulate, simulate_ensemble, SimSettings, Disturbance, Trajectory, Grid
    from sim.monitors import compute_monitors
    from sim.converge import convergence_study

See ``docs/simulator.md`` for the scheme, its order, its stability limit and the
verification results.
"""

from pathlib import Path as _Path

from . import _cache_guard

_cache_guard.refresh(_Path(__file__).resolve().parent)

from .grid import Grid, GridError  # noqa: E402
from .run import (  # noqa: E402
                  DEFAULT_T_END,
                  DEFAULT_UB0,
                  DEFAULT_X0,
                  DistributedLoad,
                  Disturbance,
                  Ensemble,
                  SimulationError,
                  paper_disturbance,
                  paper_initial_deflection,
                  simulate,
                  simulate_ensemble,
)
from .scheme import ControllerStiffnessError, StabilityError, stability_limit  # noqa: E402
from .settings import SimSettings  # noqa: E402
from .trajectory import Trajectory  # noqa: E402

__all__ = ["simulate", "simulate_ensemble", "SimSettings", "Disturbance", "DistributedLoad", "Ensemble", "Trajectory",
           "Grid", "GridError", "SimulationError", "StabilityError", "ControllerStiffnessError", "stability_limit",
           "paper_disturbance", "paper_initial_deflection", "DEFAULT_T_END", "DEFAULT_X0", "DEFAULT_UB0"]
