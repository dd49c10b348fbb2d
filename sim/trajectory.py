"""The :class:`Trajectory` result of a simulation and its ``.npz`` round-trip."""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from stabcheck.files import atomic_write
from stabcheck.model.params import GAIN_FIELDS, PLANT_FIELDS, Gains, Plant

from .grid import Grid
from .scheme import SIGNALS
from .settings import SimSettings

__all__ = ["Trajectory", "NPZ_SIGNALS", "STOP_COMPLETED", "STOP_BARRIER", "STOP_NONFINITE", "STOP_STIFF"]

STOP_COMPLETED = "completed"
STOP_BARRIER = "left_barrier_domain"
STOP_NONFINITE = "non_finite"
#: the sampled loop's explicit controller step was beyond its limit (ensemble runs; single runs raise)
STOP_STIFF = "explicit_step_refused"

#: Signals saved to ``.npz`` under their own names (all of :data:`sim.scheme.SIGNALS`).
NPZ_SIGNALS = SIGNALS


@dataclass(frozen=True, eq=False)
class Trajectory:
    """One simulated run: the stored instants, the field and every boundary/controller signal.

    Arrays (first axis: the stored instants ``t``, every ``store_every``-th time level,
    plus the last level reached):

    ``t`` (K,)
        times [s].
    ``z`` (n+1,)
        grid nodes [m], z[0] = 0 clamped, z[-1] = s the tip.
    ``p``, ``pdot`` (K, n+1)
        deflection p(z,t) and velocity p_t(z,t) (central difference of the scheme's levels).
    ``signals`` : dict name -> (K,) array, the names of :data:`sim.scheme.SIGNALS`:

        * ``p_s`` = p(s,t) = y1 (7), ``pdot_s`` = p_t(s,t) = y2, ``slope`` = p'(s,t),
          ``slope_dot`` = p_t'(s,t), ``slope_ddot`` = the controller's estimate of
          p_tt'(s,t) used in (20), ``d`` = d(t) the disturbance applied at the tip (3);
        * ``ub`` (18) the command, ``x`` the Nussbaum state (25), ``u`` = uo(ub) (4) the
          applied input;
        * ``v1``, ``v2``, ``v3`` (7)-(9), ``gamma1`` (12), ``gamma2`` (16),
          ``dgamma2_dy1``, ``dgamma2_dy2``, ``dgamma2_dw``, ``dgamma2_dwd`` (partial
          derivatives of gamma2 in y1, y2, p'(s,t), p_t'(s,t)), ``mu`` (20), ``eta`` (21),
          ``epsbar`` (23), ``N`` = N(x) (24), ``eps`` = N(x) epsbar (22), ``ubdot`` (18),
          ``xdot`` (25).

        In the free case (u = 0) the controller is off and all controller signals are 0.
        Every signal is also an attribute: ``traj.u``, ``traj.gamma2``, ...
    ``plant``, ``gains``, ``settings``
        the :class:`stabcheck.model.params.Plant`, :class:`stabcheck.model.params.Gains` and
        :class:`sim.settings.SimSettings` the run was made with (objects; ``omega`` is the
        omega_x it used, the settings' or else the gains').
    ``parameters`` : dict
        the same and everything else the run depends on, JSON-ready (what ``.npz`` files
        record): plant, gains, omega_x, x0, ub0, t_end, dt, dz, store_every, free,
        controller_uses_d, pddot_estimate, the disturbance and its bound (with
        ``within_plant_D``: whether that bound is at most the plant's D of Assumption 1, which
        the proof's constants use), the initial condition, the scheme and its stability limit.
    ``stop_reason``, ``stop_time``
        ``"completed"`` (``stop_time`` = t_end), ``"left_barrier_domain"`` (|p(s,t)| >= B
        at ``stop_time``; the control law is undefined there, so the run stops) or
        ``"non_finite"`` (a non-finite value appeared at ``stop_time``).  The stored
        arrays end at the last good instant before the stop and are always finite.
    ``stop_value``
        |p(s,t)| at ``stop_time`` for a run that left the barrier's domain (else NaN).
    ``u_mean`` (K,)
        the exact mean of the applied (piecewise constant) input over each stored interval:
        row r averages u over the levels after row r-1's, up to and including row r's.  With
        ``store_every = 1`` it equals ``u``.  In ``.npz`` files it is the array ``u`` (and the
        sampled value uo(ub(t)) of ``signals["u"]`` is ``u_sample``).
    ``step_monitors``
        reductions accumulated at every time level of the run, whatever was stored
        (:data:`sim.controller.MONITOR_NAMES`, plus ``saturated_fraction``): the monitors'
        source of truth.
    """

    t: NDArray[np.float64]
    z: NDArray[np.float64]
    p: NDArray[np.float64]
    pdot: NDArray[np.float64]
    signals: dict[str, NDArray[np.float64]]
    parameters: dict[str, Any]
    stop_reason: str
    stop_time: float
    grid: Grid = field(repr=False)
    stop_value: float = float("nan")
    u_mean: NDArray[np.float64] | None = None
    step_monitors: dict[str, Any] = field(default_factory=dict)
    plant: Plant | None = None
    gains: Gains | None = None
    settings: SimSettings | None = None

    def __getattr__(self, name: str) -> NDArray[np.float64]:
        signals = self.__dict__.get("signals")
        if signals is not None and name in signals:
            return signals[name]
        raise AttributeError(f"Trajectory has no attribute or signal {name!r}")

    @property
    def boundary_deflection(self) -> NDArray[np.float64]:
        """p(s,t) at the stored instants."""
        return self.signals["p_s"]

    @property
    def free(self) -> bool:
        return bool(self.parameters["free"])

    @property
    def made_with(self) -> tuple[Plant, Gains, SimSettings]:
        """(plant, gains, settings) of a simulated run; a trajectory built by hand records none."""
        if self.plant is None or self.gains is None or self.settings is None:
            raise AttributeError("this trajectory was not made by the simulator: it records no plant, gains or "
                                 "settings")
        return self.plant, self.gains, self.settings

    @property
    def omega(self) -> float:
        """The omega_x (25) the run used: the settings', else the gains'."""
        return float(self.parameters["omega_x"])

    @property
    def completed(self) -> bool:
        """True when the run reached its horizon t_end."""
        return self.stop_reason == STOP_COMPLETED

    def to_dict(self, include_arrays: bool = False) -> dict[str, Any]:
        """JSON-ready: parameters, stop reason and time, sizes; the arrays as lists on request."""
        out: dict[str, Any] = {
            "parameters": self.parameters,
            "stop_reason": self.stop_reason,
            "stop_time": self.stop_time,
            "stop_value": self.stop_value if math.isfinite(self.stop_value) else None,
            "stored_instants": int(self.t.size),
            "nodes": int(self.z.size),
            "step_monitors": self.step_monitors,
        }
        if include_arrays:
            out["arrays"] = {name: arr.tolist() for name, arr in self._arrays().items()}
        return out

    def _arrays(self) -> dict[str, NDArray[np.float64]]:
        arrays = {"t": self.t, "z": self.z, "p": self.p, "pdot": self.pdot}
        arrays.update(self.signals)
        return arrays

    def save_npz(self, path: str | Path) -> Path:
        """Save to a compressed ``.npz``: ``t``, ``z``, ``p`` (len(t) x len(z)), ``pdot``, every
        signal under its name (``ub``, ``x``, ``v1``, ..., ``d``), ``u`` = the interval mean of the
        applied input (``u_mean``), ``u_sample`` = uo(ub) at the stored instants, and ``metadata``,
        a JSON string with the parameters (including the ``loop``), the stop reason and time and
        the step monitors."""
        path = Path(path)
        meta = {"parameters": self.parameters, "stop_reason": self.stop_reason,
                "stop_time": self.stop_time, "stop_value": self.stop_value if math.isfinite(self.stop_value) else None,
                "signals": list(self.signals), "step_monitors": self.step_monitors,
                "loop": self.parameters.get("loop")}
        arrays: dict[str, Any] = dict(self._arrays())
        if "u" in self.signals:
            arrays["u_sample"] = self.signals["u"]
            arrays["u"] = self.signals["u"] if self.u_mean is None else self.u_mean
        arrays["metadata"] = np.array(json.dumps(meta))
        target = path if path.suffix == ".npz" else path.with_suffix(path.suffix + ".npz")
        return atomic_write(target, lambda tmp: np.savez_compressed(tmp, **arrays))

    @classmethod
    def load_npz(cls, path: str | Path) -> Trajectory:
        """Read a file written by :meth:`save_npz`."""
        with np.load(path, allow_pickle=False) as data:
            meta = json.loads(str(data["metadata"]))
            signals = {name: np.array(data[name]) for name in meta["signals"]}
            u_mean = None
            if "u_sample" in data.files:
                u_mean = np.array(data["u"])
                signals["u"] = np.array(data["u_sample"])
            z = np.array(data["z"])
            params = meta["parameters"]
            plant, gains, settings = _objects(params)
            return cls(t=np.array(data["t"]), z=z, p=np.array(data["p"]), pdot=np.array(data["pdot"]),
                       signals=signals, parameters=params, stop_reason=meta["stop_reason"],
                       stop_time=float(meta["stop_time"]),
                       stop_value=float("nan") if meta.get("stop_value") is None else float(meta["stop_value"]),
                       u_mean=u_mean, step_monitors=meta.get("step_monitors", {}),
                       grid=Grid(float(plant.s), settings.dz), plant=plant, gains=gains, settings=settings)


def recorded_gains(gains: Gains, omega_x: float | None) -> dict[str, Any]:
    """The gains as a run's ``parameters`` record them: a run with its own omega_x records that one
    (as a float, ``exact`` None) and keeps the gains' own under ``design_omega_x``."""
    record: dict[str, Any] = dict(gains.to_dict())
    if omega_x is not None:
        record["design_omega_x"] = record["omega_x"]
        record["omega_x"] = {"exact": None, "float": float(omega_x)}
    return record


def _exact(entry: dict[str, Any]) -> Any:
    """A recorded parameter: its exact rational where recorded, else its float."""
    return entry["exact"] if entry.get("exact") is not None else entry["float"]


def _objects(params: dict[str, Any]) -> tuple[Plant, Gains, SimSettings]:
    """The plant, gains and settings that a trajectory's ``parameters`` record."""
    plant = Plant(**{k: _exact(params["plant"][k]) for k in PLANT_FIELDS})
    recorded = params["gains"]
    overridden = recorded["omega_x"].get("exact") is None
    own = {**recorded, "omega_x": recorded.get("design_omega_x", recorded["omega_x"])}
    gains = Gains(**{k: _exact(own[k]) for k in GAIN_FIELDS})
    settings = SimSettings(t_end=float(params["t_end"]), dt=float(params["dt"]), dz=float(params["dz"]),
                           store_every=int(params["store_every"]),
                           omega_x=float(params["omega_x"]) if overridden else None,
                           controller_uses_d=bool(params["controller_uses_d"]),
                           pddot_estimate=str(params["pddot_estimate"]), loop=str(params.get("loop", "sampled")))
    return plant, gains, settings
