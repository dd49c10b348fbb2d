"""Helpers of the validation tests: synthetic runs built from given arrays."""

from __future__ import annotations

import numpy as np
from sim import Grid, Trajectory
from sim.scheme import SIGNALS
from stabcheck.validation.simulation import Run, RunSettings


def synthetic_run(t: np.ndarray, z: np.ndarray, p: np.ndarray, pdot: np.ndarray, signals: dict[str, np.ndarray],
                  *, s: float, dz: float, omega_x: float = 1.0, stop_reason: str = "completed",
                  stop_time: float | None = None, stop_value: float = float("nan")) -> Run:
    """A :class:`Run` of a :class:`sim.Trajectory` built from given arrays (missing signals are zero)."""
    full = {name: np.zeros_like(t) for name in SIGNALS}
    full.update(signals)
    full["p_s"] = p[:, -1]
    traj = Trajectory(t=t, z=z, p=p, pdot=pdot, signals=full, parameters={}, stop_reason=stop_reason,
                      stop_time=float(t[-1]) if stop_time is None else stop_time, grid=Grid(s, dz),
                      stop_value=stop_value)
    h = float(t[1] - t[0])
    return Run(traj, RunSettings(t_end=float(t[-1]) if t[-1] > 0 else 1.0, dt=h, dz=dz, store_every=1,
                                 omega_x=omega_x), omega_x)
