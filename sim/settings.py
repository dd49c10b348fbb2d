"""The simulator's settings: one frozen dataclass holding every default once.

What the paper leaves unstated is a setting with a documented default, recorded in every
result (:attr:`sim.trajectory.Trajectory.settings`):

* ``t_end`` = 20 s, ``dt`` = 1e-4 s and ``dz`` = 0.05 m: Section IV's horizon, step and grid;
* ``store_every`` = 10: every 10th time level is stored (the last level reached always is);
  ensembles default to :data:`ENSEMBLE_STORE_EVERY` to bound their memory;
* ``omega_x`` = None: the gains' omega_x of (25) (the paper preset's documented default 1);
* ``controller_uses_d`` = False: the model-based estimate of p_tt'(s,t) in (20) does not know
  d (True lets it use the true d(t), which no real controller has);
* ``pddot_estimate`` = ``"model"``: p_tt'(s,t) in (20) from the semi-discrete model without d;
  ``"difference"``: the causal difference of p_t'(s,t) (:mod:`sim.scheme`);
* ``loop`` = ``"continuous"``: the controller states by the L-stable ROS2 step, an approximation
  of the continuous-time closed loop; ``"sampled"``: the digital implementation at dt (explicit
  AB2), refused where that step is unstable; ``"sampled_unchecked"``: the same without the
  refusal (:mod:`sim.controller`).
"""

from __future__ import annotations

import math
import numbers
from dataclasses import dataclass, fields, replace
from typing import Any

from .controller import LOOPS

__all__ = ["SimSettings", "SimulationError", "ENSEMBLE_STORE_EVERY", "PADDOT_ESTIMATES"]

#: the p_tt'(s,t) estimates of (20) (:mod:`sim.scheme`: MODEL = 0, DIFFERENCE = 1)
PADDOT_ESTIMATES = {"model": 0, "difference": 1}
#: the default ``store_every`` of an ensemble (every 0.1 s at dt = 1e-4)
ENSEMBLE_STORE_EVERY = 1000


class SimulationError(ValueError):
    """The simulator refuses the input (named parameter, allowed range)."""


@dataclass(frozen=True)
class SimSettings:
    """Every option of a simulation that is not the plant, the gains or the initial state.

    Checked on construction (a bad value is a :class:`SimulationError` naming the field and the
    allowed range).  ``omega_x`` None means the gains' omega_x.
    """

    t_end: float = 20.0
    dt: float = 1e-4
    dz: float = 0.05
    store_every: int = 10
    omega_x: float | None = None
    controller_uses_d: bool = False
    pddot_estimate: str = "model"
    loop: str = "continuous"

    #: the loops this class accepts (a subclass may accept fewer)
    allowed_loops = tuple(LOOPS)

    def __post_init__(self) -> None:
        name = type(self).__name__
        if self.loop not in self.allowed_loops:
            raise SimulationError(f"{name}.loop = {self.loop!r}: choose one of {', '.join(self.allowed_loops)}")
        for field in ("t_end", "dt", "dz"):
            value = getattr(self, field)
            if not (isinstance(value, numbers.Real) and not isinstance(value, bool) and math.isfinite(value)
                    and float(value) > 0):
                raise SimulationError(f"{name}.{field} = {value!r} must be a positive number")
            object.__setattr__(self, field, float(value))
        every = self.store_every
        if (isinstance(every, bool) or not isinstance(every, numbers.Real) or not math.isfinite(every)
                or int(every) != every or every < 1):
            raise SimulationError(f"{name}.store_every = {self.store_every!r} must be a positive integer")
        object.__setattr__(self, "store_every", int(self.store_every))
        wx = self.omega_x
        if wx is not None:
            if not (isinstance(wx, numbers.Real) and not isinstance(wx, bool) and math.isfinite(wx) and wx > 0):
                raise SimulationError(f"{name}.omega_x = {wx!r} must be a positive number (25)")
            object.__setattr__(self, "omega_x", float(wx))
        if self.pddot_estimate not in PADDOT_ESTIMATES:
            raise SimulationError(f"{name}.pddot_estimate = {self.pddot_estimate!r}: choose one of "
                                  f"{', '.join(PADDOT_ESTIMATES)}")

    @property
    def spacing(self) -> float:
        """The interval between stored instants [s]."""
        return self.dt * self.store_every

    @property
    def n_steps(self) -> int:
        """The number of time steps, round(t_end / dt)."""
        return int(round(self.t_end / self.dt))

    def level(self, k: int) -> Any:
        """Refinement level k: dt and dz divided by 2^k, ``store_every`` times 2^k (same stored instants)."""
        if k < 0:
            raise ValueError(f"a refinement level is >= 0, got {k}")
        f = 2 ** k
        return replace(self, dt=self.dt / f, dz=self.dz / f, store_every=self.store_every * f)

    def refined(self) -> Any:
        """Level 1: dt and dz halved (the stored instants kept)."""
        return self.level(1)

    def with_(self, **changes: Any) -> Any:
        """A copy with the given fields changed; a change given as None keeps the field (checked again)."""
        given = {k: v for k, v in changes.items() if v is not None}
        unknown = set(given) - {f.name for f in fields(self)}
        if unknown:
            raise SimulationError(f"unknown simulator setting(s): {', '.join(sorted(unknown))}")
        return replace(self, **given) if given else self

    def simulator_kwargs(self) -> dict[str, Any]:
        """The settings as keyword arguments of :func:`sim.simulate`."""
        return {f.name: getattr(self, f.name) for f in fields(self)}

    def to_dict(self) -> dict[str, Any]:
        return dict(self.simulator_kwargs())

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> Any:
        """The settings of :meth:`to_dict` (keys that are not settings are ignored)."""
        names = {f.name for f in fields(cls)}
        return cls(**{k: v for k, v in data.items() if k in names})
