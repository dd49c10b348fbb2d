"""The result of validating one run: every check's verdict, the bounds' vacuity, the initial state, the run.

:class:`ValidationResult` is what ``validate --json`` prints (``to_dict``); its keys of
before are kept (``mode``, ``point``, ``point_source``, ``constants_valid``,
``no_constants_reason``, ``constants``, ``checks``, ``bound61``, ``passed``, ``failed``,
``run``, ``case``, ``design``, ``refinement``, ``worst_case``, ``replay``, ``notes``) and
joined by ``status`` (holds / violated / undecided), ``undecided``, ``bound56`` and
``initial_state``.  ``passed`` is true only when every applicable check holds;
``failed`` lists the violated checks (confirmed by refinement).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from stabcheck.model.params import Design
from stabcheck.validation.bounds import Bound56Report, Bound61Report
from stabcheck.validation.point import PointChoice
from stabcheck.validation.simulation import Run
from stabcheck.validation.verdicts import HOLDS, NOT_APPLICABLE, UNDECIDED, VIOLATED, Check, Margins, overall

__all__ = ["InitialState", "ValidationResult", "initial_state"]

Array = NDArray[np.float64]


@dataclass(frozen=True)
class InitialState:
    """The initial state a run started from, as the simulator sampled it (printed and stored)."""

    description: str
    deflection_factor: float
    max_abs_p0: float
    tip_p0: float
    B: float
    max_abs_pdot0: float
    disturbance: str
    disturbance_bound: float
    x0: float
    ub0: float

    def to_dict(self) -> dict[str, Any]:
        return dict(self.__dict__)

    def sentence(self) -> str:
        return (f"initial state: {self.description}; max |p(z,0)| = {self.max_abs_p0:.6g} m, p(s,0) = "
                f"{self.tip_p0:.6g} m (B = {self.B:g} m), max |p_t(z,0)| = {self.max_abs_pdot0:.6g} m/s; "
                f"x(0) = {self.x0:g}, ub(0) = {self.ub0:g}; {self.disturbance} (|d| <= {self.disturbance_bound:g})")


def initial_state(run: Run, design: Design, case: Any) -> InitialState:
    """The :class:`InitialState` of ``run`` (``case`` a :class:`~stabcheck.validation.cases.Case`)."""
    return InitialState(case.describe(), float(case.deflection_factor), float(np.abs(run.p[0]).max()),
                        float(run.p[0, -1]), float(design.gains.B), float(np.abs(run.pdot[0]).max()),
                        case.describe_disturbance(design.plant, run.settings.t_end), float(design.plant.D),
                        float(case.x0),
                        float(case.ub0(design.gains)))


@dataclass(frozen=True)
class ValidationResult:
    """Every check of one run, the point and constants used (or why none), and the bounds' vacuity.

    ``series`` holds the time series the plots draw (not part of :meth:`to_dict` unless
    asked for); ``margins`` each check's :class:`~stabcheck.validation.verdicts.Margins` (what
    the refinement compares).
    """

    design: Design
    choice: PointChoice
    checks: tuple[Check, ...]
    bound61_report: Bound61Report | None
    bound56_report: Bound56Report | None
    run: dict[str, Any]
    series: dict[str, Array] = field(repr=False, default_factory=dict)
    margins: dict[str, Margins] = field(repr=False, default_factory=dict)
    initial: InitialState | None = None
    case: dict[str, Any] | None = None
    refinement: dict[str, Any] | None = None
    worst_case: dict[str, Any] | None = None
    replay: str | None = None
    notes: tuple[str, ...] = ()

    @property
    def mode(self) -> str:
        return self.choice.mode

    @property
    def bound61(self) -> dict[str, Any] | None:
        return None if self.bound61_report is None else self.bound61_report.to_dict()

    @property
    def bound56(self) -> dict[str, Any] | None:
        return None if self.bound56_report is None else self.bound56_report.to_dict()

    @property
    def status(self) -> str:
        """holds (every applicable check holds), violated (some check is), else undecided."""
        return overall(self.checks)

    @property
    def failed(self) -> list[Check]:
        return [c for c in self.checks if c.verdict == VIOLATED]

    @property
    def undecided(self) -> list[Check]:
        return [c for c in self.checks if c.verdict == UNDECIDED]

    @property
    def passed(self) -> bool:
        """Every check that applies holds."""
        return self.status == HOLDS

    def check(self, name: str) -> Check:
        for c in self.checks:
            if c.name == name:
                return c
        raise KeyError(name)

    def search_margin(self, targets: Sequence[str] | None = None,
                      excluded: Sequence[str] = ()) -> tuple[float, str]:
        """The smallest relative margin over the checks the search minimises, and its check.

        ``targets`` restricts the minimum to the named checks (default: every check that
        applies except ``excluded``).
        """
        cands = [(c.relative_margin, c.name) for c in self.checks
                 if c.verdict != NOT_APPLICABLE and not math.isnan(c.relative_margin)
                 and (c.name in targets if targets else c.name not in excluded)]
        return min(cands) if cands else (math.inf, "")

    def to_dict(self, include_series: bool = False) -> dict[str, Any]:
        out: dict[str, Any] = {
            "mode": self.mode,
            "status": self.status,
            "point": None if self.choice.aux is None else self.choice.aux.to_dict(),
            "point_source": self.choice.source,
            "constants_valid": self.choice.valid,
            "no_constants_reason": self.choice.reason,
            "constants": None if self.choice.constants is None else self.choice.constants.to_dict(),
            "checks": [c.to_dict() for c in self.checks],
            "bound61": self.bound61,
            "bound56": self.bound56,
            "passed": self.passed,
            "failed": [c.name for c in self.failed],
            "undecided": [c.name for c in self.undecided],
            "initial_state": None if self.initial is None else self.initial.to_dict(),
            "run": self.run,
            "case": self.case,
            "design": self.design.to_dict(),
            "refinement": self.refinement,
            "worst_case": self.worst_case,
            "replay": self.replay,
            "notes": list(self.notes),
        }
        if include_series:
            out["series"] = {k: [float(x) if math.isfinite(x) else None for x in v]
                             for k, v in self.series.items()}
        return out
