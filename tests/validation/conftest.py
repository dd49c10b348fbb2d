"""Shared fixtures of the validation tests: synthetic trajectories.

The hypothesis profiles ``ci`` (derandomised, no deadline; the default) and ``thorough``
come from ``tests/conftest.py`` (environment variable HYPOTHESIS_PROFILE); the tests here
set their own example counts.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np
import pytest


def synthetic_trajectory(t: np.ndarray, z: np.ndarray, p: np.ndarray, pdot: np.ndarray,
                         signals: dict[str, np.ndarray], *, s: float, dz: float, omega_x: float = 1.0) -> Any:
    """A :class:`sim.Trajectory` built from given arrays (missing signals are zero)."""
    from sim import Grid, Trajectory
    from sim.scheme import SIGNALS

    full = {name: np.zeros_like(t) for name in SIGNALS}
    full.update(signals)
    full["p_s"] = p[:, -1]
    params = {"omega_x": omega_x, "t_end": float(t[-1]), "dt": float(t[1] - t[0]), "dz": dz, "store_every": 1,
              "x0": 0.0, "ub0": 0.0, "controller_uses_d": False, "pddot_estimate": "model",
              "disturbance": {"description": "synthetic", "bound": 0.0}, "free": False}
    return Trajectory(t=t, z=z, p=p, pdot=pdot, signals=full, parameters=params, stop_reason="completed",
                      stop_time=float(t[-1]), grid=Grid(s, dz))


@pytest.fixture
def make_trajectory() -> Callable[..., Any]:
    return synthetic_trajectory
