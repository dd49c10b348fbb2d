"""Finite-difference simulator of the paper's closed loop (1)-(4), (12), (16), (18), (20)-(25).

Public API::

    from sim import simulate, simulate_ensemble, Disturbance, Trajectory, Grid
    from sim.monitors import compute_monitors
    from sim.converge import convergence_study

See ``docs/simulator.md`` for the scheme, its order, its stability limit and the
verification results.
"""

from .grid import Grid, GridError
from .run import (DEFAULT_T_END, DEFAULT_UB0, DEFAULT_X0, Disturbance, DistributedLoad, Ensemble,
                  SimulationError, paper_disturbance, paper_initial_deflection, simulate,
                  simulate_ensemble)
from .scheme import StabilityError, stability_limit
from .trajectory import Trajectory

__all__ = ["simulate", "simulate_ensemble", "Disturbance", "DistributedLoad", "Ensemble", "Trajectory",
           "Grid", "GridError", "SimulationError", "StabilityError", "stability_limit",
           "paper_disturbance", "paper_initial_deflection", "DEFAULT_T_END", "DEFAULT_X0", "DEFAULT_UB0"]
