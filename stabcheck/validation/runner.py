"""Running the checks: one run, one case with refinement of its violations, many cases in ensembles.

* :func:`validate_trajectory`: every check of :data:`~stabcheck.validation.checks.TRAJECTORY_CHECKS`
  on one run, the vacuity of (56) and (61), the initial state; violation candidates stay
  undecided (nothing is refined here).
* :func:`validate_case`: simulate a case, validate, and refine every violation candidate
  on the ladder h/2, h/4 (:mod:`stabcheck.validation.refine`), or against the simulator's
  continuous-time method where it has one.  With ``refine=False`` candidates stay undecided.
* :func:`validate_many`: many cases of one design, simulated in ensembles
  (:func:`~stabcheck.validation.simulation.simulate_cases`), unrefined.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import replace
from typing import Any

import numpy as np

from stabcheck.model.params import Design
from stabcheck.validation.bounds import bound56_report, bound61_report
from stabcheck.validation.cases import Case
from stabcheck.validation.checks import BY_NAME, TRAJECTORY_CHECKS
from stabcheck.validation.evidence import gather
from stabcheck.validation.point import PointChoice
from stabcheck.validation.refine import compare, decide
from stabcheck.validation.result import ValidationResult, initial_state
from stabcheck.validation.simulation import (
    DEFAULT_BATCH,
    Run,
    RunSettings,
    continuous_time_reference,
    convergence_evidence,
    simulate_case,
    simulate_cases,
)
from stabcheck.validation.verdicts import UNDECIDED, Check, Margins, judge, not_applicable, with_verdict, withheld

__all__ = ["validate_trajectory", "validate_case", "validate_many", "REFINEMENT_LEVELS"]

#: refined levels beyond the base run (h/2, h/4): three margins give an observed order
REFINEMENT_LEVELS = 2


def validate_trajectory(run: Run, design: Design, choice: PointChoice, case: Case | None = None
                        ) -> ValidationResult:
    """Every check on one run (see the module docstring); ``case`` adds the initial state's description."""
    ev = gather(run, design, choice)
    checks: list[Check] = []
    margins: dict[str, Margins] = {}
    for spec in TRAJECTORY_CHECKS:
        if spec.needs_constants and not choice.valid:
            checks.append(not_applicable(spec.name, spec.statement, choice.reason or "no valid auxiliary point",
                                         equations=spec.equations, kind=spec.kind, strict=spec.strict))
            continue
        margin_series = spec.margins(ev)
        margins[spec.name] = margin_series
        checks.append(judge(spec.name, spec.statement, margin_series, strict=spec.strict,
                            needs_constants=spec.needs_constants, equations=spec.equations, kind=spec.kind))
    b61, b56 = bound61_report(ev), bound56_report(ev)
    notes = [r.sentence() for r in (b61, b56) if r is not None]
    resolution = run.resolution
    if not resolution.resolved:
        checks = [c if BY_NAME[c.name].pointwise else withheld(c, resolution.short()) for c in checks]
        notes.insert(0, resolution.sentence())
    if not run.completed:
        notes.append(f"the run stopped at t = {run.stop_time:.6g} s ({run.stop_reason}); the checks cover the stored "
                     "instants before the stop")
    series: dict[str, Any] = {"t": ev.t, "max_abs_p": ev.max_abs_p, "abs_tip": ev.abs_tip, "abs_u": ev.abs_u}
    ly = ev.lyapunov
    if ly is not None:
        series.update({"H": ly.H, "Ha": ly.L.Ha, "Hb": ly.L.Hb, "Hc": ly.L.Hc, "rhs55": ly.rhs55, "rhs56": ly.rhs56,
                       "rho": ly.rho, "bound61": ly.R, "bound60": np.sqrt(np.maximum(ly.c61 * ly.H, 0.0)),
                       "barrier_guarantee": ly.guarantee})
    st = run.settings
    info = {"stop_reason": run.stop_reason, "stop_time": run.stop_time, "t_end": st.t_end, "dt": st.dt,
            "dz": st.dz, "store_every": st.store_every, "omega_x": run.omega_x,
            "x0": float(run.signals["x"][0]) if run.t.size else None,
            "ub0": float(run.signals["ub"][0]) if run.t.size else None,
            "controller_uses_d": st.controller_uses_d, "pddot_estimate": st.pddot_estimate,
            "stored_instants": int(run.t.size),
            "disturbance": None if case is None else {"description": case.disturbance.describe(),
                                                      "bound": float(design.plant.D)}}
    return ValidationResult(design, choice, tuple(checks), b61, b56, info, series, margins,
                            initial=None if case is None else initial_state(run, design, case),
                            case=None if case is None else case.to_dict(), notes=tuple(notes))


def _label(k: int) -> str:
    return "h" if k == 0 else f"h/{2 ** k}"


def _reaches(result: ValidationResult, check: Check, spacing: float) -> bool:
    series = result.margins.get(check.name)
    return series is not None and series.t.size > 0 and check.worst_time is not None \
        and float(series.t[-1]) >= check.worst_time - 1e-6 * spacing


def refine_result(result: ValidationResult, refined: Sequence[ValidationResult], settings: RunSettings,
                  reference: ValidationResult | None = None) -> ValidationResult:
    """Re-judge the violation candidates of ``result`` with the refined levels (or a continuous-time reference)."""
    new_checks: list[Check] = []
    comparisons: dict[str, Any] = {}
    finest = refined[-1] if refined else None
    for c in result.checks:
        if not c.candidate or c.worst_time is None:
            new_checks.append(c)
            continue
        spec = BY_NAME[c.name]
        levels = [(_label(0), result.margins.get(c.name))]
        levels += [(_label(k + 1), r.margins.get(c.name)) for k, r in enumerate(refined)]
        ref = None if reference is None else ("continuous-time", reference.margins[c.name])
        comp = compare(c.name, c.worst_time, levels, settings.spacing, strict=spec.strict, reference=ref)
        comparisons[c.name] = comp.to_dict()
        best = reference if reference is not None else finest
        new_checks.append(decide(c, comp, None if best is None else best.check(c.name)))
    info = {"method": "continuous-time reference" if reference is not None else
            "dt and dz halved together, stored instants kept (h, h/2, h/4)",
            "settings": [settings.level(k + 1).to_dict() for k in range(len(refined))],
            "levels": [{"level": _label(k + 1), "stop_reason": r.run["stop_reason"], "stop_time": r.run["stop_time"]}
                       for k, r in enumerate(refined)],
            "margins": {name: comp["margins"][1:] for name, comp in comparisons.items()},
            "stop_reason": refined[0].run["stop_reason"] if refined else None,
            "stop_time": refined[0].run["stop_time"] if refined else None,
            "checks": comparisons}
    notes = list(result.notes)
    for k, r in enumerate(refined):
        if r.run["stop_reason"] != result.run["stop_reason"] or \
                abs(r.run["stop_time"] - result.run["stop_time"]) > settings.spacing:
            notes.append(f"the run at {_label(k + 1)} stops at t = {r.run['stop_time']:.6g} s "
                         f"({r.run['stop_reason']}), "
                         f"the base run at t = {result.run['stop_time']:.6g} s ({result.run['stop_reason']}): the "
                         "trajectory is not converged in time step and grid")
    return replace(result, checks=tuple(new_checks), refinement=info, notes=tuple(notes))


def validate_case(design: Design, choice: PointChoice, case: Case, settings: RunSettings, refine: bool = True,
                  convergence: bool = True, levels: int = REFINEMENT_LEVELS) -> ValidationResult:
    """Simulate ``case``, make every check, and refine every violation candidate (module docstring).

    With ``convergence`` a refined run also gets the simulator's convergence study of the case
    (``refinement["convergence"]``): the verdict is the refinement's, the study is evidence.
    """
    result = validate_trajectory(simulate_case(design, case, settings), design, choice, case)
    candidates = [c for c in result.checks if c.candidate]
    if not candidates:
        return result
    if not refine:
        return replace(result, checks=tuple(
            with_verdict(c, UNDECIDED, c.reason.replace("not yet confirmed by refinement",
                                                        "not refined (refinement switched off)"))
            if c.candidate else c for c in result.checks))
    ref_run = continuous_time_reference(design, case, settings)
    if ref_run is not None:
        reference = validate_trajectory(ref_run, design, choice, case)
        result = refine_result(result, [], settings, reference)
    else:
        refined: list[ValidationResult] = []
        for k in range(1, levels + 1):
            # a level is needed only while some candidate is still reached by the previous one
            if refined and not any(_reaches(refined[-1], c, settings.spacing) for c in candidates):
                break
            refined.append(validate_trajectory(simulate_case(design, case, settings.level(k)), design, choice, case))
        result = refine_result(result, refined, settings)
    if convergence:
        result = replace(result, refinement={**(result.refinement or {}),
                                             "convergence": convergence_evidence(design, case, settings)})
    return result


def validate_many(design: Design, choice: PointChoice, cases: Sequence[Case], settings: RunSettings,
                  batch: int = DEFAULT_BATCH, progress: Callable[[int, int], None] | None = None
                  ) -> list[ValidationResult]:
    """Every check on many cases of one design (unrefined), simulated in ensembles of ``batch``."""
    results: list[ValidationResult] = []
    for start in range(0, len(cases), batch):
        chunk = list(cases[start:start + batch])
        for case, run in zip(chunk, simulate_cases(design, chunk, settings), strict=True):
            results.append(validate_trajectory(run, design, choice, case))
        if progress is not None:
            progress(len(results), len(cases))
    return results
