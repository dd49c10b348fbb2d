"""Shared fixtures of the validation tests: hypothesis profiles and synthetic trajectories.

The hypothesis profile is ``ci`` (derandomised, no deadline) unless the environment
variable HYPOTHESIS_PROFILE names another registered profile (``thorough``).
"""

from __future__ import annotations

import os
from typing import Any
from collections.abc import Callable

import numpy as np
import pytest
from hypothesis import settings

from stabcheck.strategies import register_profiles

register_profiles()
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "ci"))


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
