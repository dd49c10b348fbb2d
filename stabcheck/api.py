"""The documented Python API: the handful of entry points a user scripts against (docs/api.md).

Each returns a result object with ``.to_dict()`` (the same dictionary the command's
``--json`` prints):

* :func:`load_design` -- a :class:`~stabcheck.model.params.Design` from a preset or a TOML file,
  with overrides (``--gains``, ``--set``);
* :func:`check` -- the certified verdict in a mode, optionally optimising an objective
  (``python -m stabcheck``): conditions (44)-(51) and Lemma 3, an exact rational point or an
  exact infeasibility certificate;
* :func:`sweep` -- certified verdicts along one gain or over a map of two, with the boundaries
  (``sweep``);
* :func:`simulate` -- the closed loop (or the free string) by finite differences, with its
  monitors (``simulate``);
* :func:`validate` -- the theorem's inequalities (54)-(61) checked along a simulated
  trajectory, with refinement (``validate``).

``import stabcheck`` loads none of this: the names resolve on first use.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

import sim
from sim.monitors import Monitors, compute_monitors
from sim.trajectory import Trajectory
from stabcheck.model.conditions import ConditionSet
from stabcheck.model.params import Design, ParameterError, resolve_design
from stabcheck.search.certify import CheckResult, certify
from stabcheck.search.sweep import Sweep1D, Sweep2D, sweep_1d, sweep_2d
from stabcheck.validation.cases import Case, paper_case
from stabcheck.validation.point import choose_point
from stabcheck.validation.result import ValidationResult
from stabcheck.validation.runner import validate_case
from stabcheck.validation.simulation import RunSettings

__all__ = ["load_design", "check", "sweep", "simulate", "validate", "Simulation"]


def load_design(gains: str = "paper", **overrides: Any) -> Design:
    """The design of a preset (``"paper"``: Section IV) or a TOML gains file, with overrides.

    ``load_design("paper", k1="3/2")`` is ``--gains paper --set k1=3/2``; values are exact
    (strings such as ``"0.12"`` or ``"3/25"``, ints, Fractions; floats by their decimal repr).
    Auxiliary parameters (zeta, beta, chi1..chi4) are not part of a design: pass them to
    :func:`validate` as ``point``.
    """
    design, aux = resolve_design(gains, overrides)
    if aux:
        raise ParameterError(f"load_design: {', '.join(sorted(aux))} are auxiliary parameters, not part of a "
                             "design (give them to validate(..., point=...))")
    return design


def check(design: Design, mode: str | ConditionSet = "paper", objective: str = "feasibility") -> CheckResult:
    """The certified verdict of conditions (44)-(51) and Lemma 3 (``python -m stabcheck``).

    ``mode``: "paper" (as printed), "corrected" (sound for every s) or "sharpened" (the audit's
    tighter valid set).  ``objective``: "feasibility" (max-min normalised slack), "decay-rate"
    (largest sigma of (54)) or "bound" (smallest K of (61)).  ``result.feasible`` is decided in
    exact arithmetic; ``result.point`` is the exactly checked point.
    """
    return certify(design, mode, objective)


def sweep(design: Design, param: str | tuple[str, str], values: Sequence[float] | tuple[Sequence[float], ...],
          mode: str | ConditionSet = "paper", margins: bool = True) -> Sweep1D | Sweep2D:
    """Certified verdicts along ``param`` (one name) or over the grid of two names (``sweep``).

    ``sweep(d, "k1", np.linspace(0.1, 10, 100))`` gives a :class:`~stabcheck.search.sweep.Sweep1D`
    with every boundary bisected; ``sweep(d, ("k1", "T"), (xs, ys))`` a map
    (:class:`~stabcheck.search.sweep.Sweep2D`).
    """
    if isinstance(param, str):
        return sweep_1d(design.plant, design.gains, param, np.asarray(values, dtype=float), mode, margins=margins)
    if len(param) != 2 or len(values) != 2:
        raise ParameterError("sweep: give one parameter name, or two names with two value sequences")
    first, second = (np.asarray(v, dtype=float) for v in values)
    return sweep_2d(design.plant, design.gains, (param[0], param[1]), (first, second), mode, margins=margins)


@dataclass(frozen=True)
class Simulation:
    """A simulated run and its monitors (``simulate``): ``.trajectory``, ``.monitors``, ``.to_dict()``."""

    trajectory: Trajectory
    monitors: Monitors

    def to_dict(self) -> dict[str, Any]:
        out = self.monitors.to_dict()
        out["parameters"] = self.trajectory.parameters
        return out


def simulate(design: Design, *, free: bool = False, **options: Any) -> Simulation:
    """Simulate the closed loop (4), (12), (16), (18), (20)-(25) on the string (1)-(3) (``simulate``).

    ``options`` are those of :func:`sim.simulate` (``t_end``, ``dt``, ``dz``, ``omega_x``, ``x0``,
    ``ub0``, ``p0``, ``pdot0``, ``disturbance``, ``store_every``, ...); the defaults are the
    paper's Section IV.
    """
    traj = sim.simulate(design.plant, design.gains, free=free, **options)
    return Simulation(traj, compute_monitors(traj))


def validate(design: Design, mode: str | ConditionSet = "sharpened", case: Case | None = None,
             settings: RunSettings | None = None, point: Mapping[str, Any] | None = None,
             objective: str = "decay-rate", refine: bool = True) -> ValidationResult:
    """Check the theorem's inequalities along a simulated trajectory (``validate``).

    ``case`` defaults to the paper's initial state (Section IV), ``settings`` to the simulator's
    defaults, and the auxiliary point to the certified optimum of ``objective`` in ``mode``
    (or ``point``, all of zeta, beta, chi1..chi4).  ``result.status`` is "holds", "violated" or
    "undecided"; each check carries its margin, error estimate and worst instant.
    """
    choice = choose_point(design, mode, dict(point) if point else None, objective)
    run_case = case if case is not None else paper_case(float(design.plant.s))
    return validate_case(design, choice, run_case, settings or RunSettings(), refine=refine)
