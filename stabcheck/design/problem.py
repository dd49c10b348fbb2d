"""What a design must meet and what it optimises: requirements, the simulation plan, the objective.

Every number here is stated in the output.  The defaults are sized so that a search
finishes in minutes on two cores: a horizon of a few seconds, the paper's initial state
plus a few drawn ones, the paper's grid (dz = 0.05, dt = 1e-4, second order in both).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field
from typing import Any

from stabcheck.model.conditions import MODES
from stabcheck.validation.simulation import RunSettings

__all__ = ["Requirements", "SimulationPlan", "Objective", "OBJECTIVE_TERMS", "parse_objective"]

#: objective terms, each a number to minimise, normalised to be of order one:
#: settling time / t_end, peak |p(s,t)| / B, -sigma (the certified decay rate (54), 1/s),
#: the mean input energy int u^2 dt / (uM^2 t_end)
OBJECTIVE_TERMS = ("settling", "peak", "decay-rate", "energy")


def _require_positive(obj: Any, names: tuple[str, ...]) -> None:
    """Each named field of ``obj`` is a finite number > 0 (a ValueError naming the first that is not)."""
    for name in names:
        value = getattr(obj, name)
        if not (math.isfinite(value) and value > 0):
            raise ValueError(f"{type(obj).__name__}.{name} = {value!r} must be a positive number")


@dataclass(frozen=True)
class Requirements:
    """The constraints a working design meets (all of them).

    * ``certificate_margin``: the chosen mode's conditions hold at an exact rational point whose
      smallest normalised slack (:func:`stabcheck.model.conditions.check_point`) is at least this;
    * ``barrier_margin``: max |p(s,t)| <= (1 - barrier_margin) B on every run;
    * ``settle_tolerance``, ``settle_time``: |p(s,t)| <= settle_tolerance B for all stored t in
      [settle_time, t_end] on every run;
    * ``max_saturated_fraction``: |u| >= 0.99 uM on at most this fraction of the time levels;
    * ``max_abs_x``, ``max_abs_ub``: |x(t)| <= max_abs_x and |ub(t)| <= max_abs_ub uM (bounded
      controller states on the horizon);
    * every run completes, is finite, resolves x's phase and the loop's growing rates by dt
      (:attr:`sim.monitors.Monitors.resolved`), and its verdicts are the same at dt/2 with the
      trajectories within ``convergence_rtol`` of their sizes;
    * ``bound61_at_start`` (off by default): the right-hand side R(0) of (61) at the paper's initial
      state and the certified point is below B, i.e. the theorem itself guarantees |p| < B.
    """

    certificate_margin: float = 0.01
    barrier_margin: float = 0.1
    settle_tolerance: float = 0.1
    settle_time: float = 3.0
    max_saturated_fraction: float = 0.2
    max_abs_x: float = 100.0
    max_abs_ub: float = 10.0
    convergence_rtol: float = 0.02
    bound61_at_start: bool = False

    def __post_init__(self) -> None:
        checks = (("certificate_margin", 0.0, 1.0), ("barrier_margin", 0.0, 1.0), ("settle_tolerance", 0.0, 1.0),
                  ("max_saturated_fraction", 0.0, 1.0), ("convergence_rtol", 0.0, 1.0))
        for name, lo, hi in checks:
            value = getattr(self, name)
            if not (math.isfinite(value) and lo <= value < hi) or (name == "settle_tolerance" and value == 0):
                raise ValueError(f"Requirements.{name} = {value!r} must lie in [{lo:g}, {hi:g})"
                                 + (" and be > 0" if name == "settle_tolerance" else ""))
        _require_positive(self, ("settle_time", "max_abs_x", "max_abs_ub"))

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


@dataclass(frozen=True)
class SimulationPlan:
    """How each candidate is simulated: horizon, grid, ensemble.

    The ensemble is the paper's initial state (p(z,0) = 0.1 z, p_t = 0, d = 0.1 sin 2t) and
    ``drawn`` states of :func:`stabcheck.validation.draw.draw_cases` (seed ``seed``) with
    max |p(z,0)| below ``amplitude_fraction`` B, initial velocity up to 0.1 m/s times
    ``velocity_fraction``, x(0) = ub(0) = 0, a drawn disturbance |d| <= D.  The loop is the
    continuous one (ROS2 for the controller states); the string is leapfrog, second order
    in dt and dz.
    """

    t_end: float = 5.0
    dt: float = RunSettings.dt
    dz: float = RunSettings.dz
    store_every: int = RunSettings.store_every
    drawn: int = 4
    amplitude_fraction: float = 0.5
    velocity_fraction: float = 1.0
    seed: int = 0
    include_paper_case: bool = True

    def __post_init__(self) -> None:
        try:
            self.settings()  # t_end, dt, dz and store_every checked as the simulator checks them
        except ValueError as exc:
            raise ValueError(str(exc).replace("RunSettings.", "SimulationPlan.")) from None
        if int(self.drawn) != self.drawn or self.drawn < 0:
            raise ValueError(f"SimulationPlan.drawn = {self.drawn!r} must be an integer >= 0")
        if not self.include_paper_case and self.drawn == 0:
            raise ValueError("SimulationPlan: the ensemble is empty (no paper case, no drawn states)")
        if not 0.0 < self.amplitude_fraction <= 1.0:
            raise ValueError(f"SimulationPlan.amplitude_fraction = {self.amplitude_fraction!r} must lie in (0, 1]")
        if not 0.0 <= self.velocity_fraction <= 1.0:
            raise ValueError(f"SimulationPlan.velocity_fraction = {self.velocity_fraction!r} must lie in [0, 1]")
        if int(self.seed) != self.seed or self.seed < 0:
            raise ValueError(f"SimulationPlan.seed = {self.seed!r} must be an integer >= 0")

    @property
    def size(self) -> int:
        return int(self.include_paper_case) + int(self.drawn)

    def settings(self, refined: bool = False) -> RunSettings:
        """The simulator's settings of each candidate's runs (``refined``: dt halved, the stored instants kept)."""
        base = RunSettings(t_end=self.t_end, dt=self.dt, dz=self.dz, store_every=self.store_every)
        return base.with_(dt=self.dt / 2, store_every=2 * self.store_every) if refined else base

    def to_dict(self) -> dict[str, Any]:
        out = asdict(self)
        out["loop"] = "continuous"
        out["ensemble_size"] = self.size
        return out


@dataclass(frozen=True)
class Objective:
    """A weighted sum of :data:`OBJECTIVE_TERMS` (each normalised), minimised."""

    weights: tuple[tuple[str, float], ...] = field(default=(("settling", 1.0),))

    def __post_init__(self) -> None:
        if not self.weights:
            raise ValueError("Objective: at least one term")
        for name, w in self.weights:
            if name not in OBJECTIVE_TERMS:
                raise ValueError(f"--objective: {name!r} is not an objective; choose from {', '.join(OBJECTIVE_TERMS)}")
            if not (math.isfinite(w) and w > 0):
                raise ValueError(f"--objective {name}={w!r}: a weight must be a positive number")

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(n for n, _ in self.weights)

    def value(self, terms: dict[str, float]) -> float:
        return float(sum(w * terms[n] for n, w in self.weights))

    def describe(self) -> str:
        if len(self.weights) == 1:
            return self.weights[0][0]
        return " + ".join(f"{w:g} {n}" for n, w in self.weights)

    def to_dict(self) -> dict[str, Any]:
        return {"terms": {n: w for n, w in self.weights}, "minimised": self.describe(),
                "normalisation": {"settling": "worst settling time / t_end", "peak": "worst max |p(s,t)| / B",
                                  "decay-rate": "-sigma, the certified optimum of (54) [1/s]",
                                  "energy": "mean over the ensemble of int u^2 dt / (uM^2 t_end)"}}


def parse_objective(text: str) -> Objective:
    """``settling`` or ``settling=1,energy=0.5`` -> an :class:`Objective` (a named error otherwise)."""
    parts = [p.strip() for p in text.split(",")]
    if not text.strip() or any(not p for p in parts):
        raise ValueError(f"--objective {text!r}: expected NAME or NAME=WEIGHT,... with NAME in "
                         f"{', '.join(OBJECTIVE_TERMS)}")
    weights = []
    for part in parts:
        name, sep, w = part.partition("=")
        try:
            weight = float(w) if sep else 1.0
        except ValueError:
            raise ValueError(f"--objective {part!r}: the weight must be a number") from None
        weights.append((name.strip(), weight))
    if len({n for n, _ in weights}) != len(weights):
        raise ValueError(f"--objective {text!r}: a term is named twice")
    return Objective(tuple(weights))


def check_mode(mode: str) -> str:
    if mode not in MODES:
        raise ValueError(f"--mode {mode!r}: choose one of {', '.join(MODES)}")
    return mode
