"""The task functions: one batch of cases in, one table of rows out (what a worker runs).

:func:`prepare` resolves, once and on the client, what every batch shares (the design,
the condition set and, where the design is fixed, the certified auxiliary point) into a
:class:`Work`; :func:`run_batch` computes the rows of a batch of case indices from it.
The same function runs in-process, in a worker process, on a remote cluster: the results
are those of :func:`stabcheck.validation.runner.validate_many` for the same cases (one
ensemble call per :data:`ENSEMBLE` cases of a batch, the simulator's single-run kernel;
how cases are grouped into ensembles does not change a result), bit for bit.

Rows (one per case; the columns of :func:`columns`, the same for every batch of a kind):

* every kind: ``case_index``, ``case_id``, ``status`` (holds | violated | undecided |
  refused), ``error`` (the simulator's refusal, "" otherwise), ``stop_reason``,
  ``stop_time`` [s], ``breach_time`` [s] (the first stored instant with |p(s,t)| >= B:
  the stop time of a run stopped by ``left_barrier_domain``, NaN otherwise),
  ``constants_valid``, ``seconds`` and ``cpu_seconds`` (the batch's wall and process CPU
  time over its size: on a shared machine the CPU time is the cost, the wall time the
  load), ``worker``;
* per check of :data:`~stabcheck.validation.checks.CHECK_NAMES` (:func:`slug` gives the
  column stem): ``check.<slug>.verdict``, ``.candidate`` (a violation beyond the error
  estimate on this unrefined run), ``.margin``, ``.relative_margin``,
  ``.error_estimate``, ``.worst_time``;
* validation: the case vector ``v.<name>`` and the case as JSON ``case``;
* perturbation: ``param.<name>`` (the perturbed values), ``feasible`` (the certified
  verdict of the conditions at that design);
* gain-map: ``row``, ``column``, ``param.<x>``, ``param.<y>``, ``feasible``;
* falsification: ``seed``, ``evaluations``, ``worst_margin``, ``worst_check``, the worst
  case's vector ``v.<name>``, and its checks after refinement.
"""

from __future__ import annotations

import json
import math
import os
import socket
import time
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import pandas as pd

from sim.trajectory import STOP_BARRIER
from stabcheck.campaign.cases import (
    case_id,
    drawn_cases,
    initial_case,
    map_point,
    perturbed_design,
    point_design,
)
from stabcheck.campaign.spec import CampaignSpec
from stabcheck.model.params import Design
from stabcheck.validation.cases import VECTOR_NAMES, Case
from stabcheck.validation.checks import CHECK_NAMES
from stabcheck.validation.falsify import falsify
from stabcheck.validation.point import PointChoice, choose_point, resolve_conditions
from stabcheck.validation.result import ValidationResult
from stabcheck.validation.runner import validate_many
from stabcheck.validation.simulation import DEFAULT_BATCH, REFUSALS

__all__ = ["Work", "prepare", "run_batch", "columns", "slug", "result_row", "REFUSED", "CHECK_FIELDS"]

#: cases simulated side by side within a batch (validate_many's default ensemble): a batch of any
#: size holds at most this many trajectories at once (a 20 s case peaks at about 20 MB)
ENSEMBLE = DEFAULT_BATCH
#: the status of a case the simulator refused (a bad initial state, an unstable step)
REFUSED = "refused"
#: per check: column suffix -> dtype
CHECK_FIELDS = {"verdict": "str", "candidate": "bool", "margin": "float", "relative_margin": "float",
                "error_estimate": "float", "worst_time": "float"}


def slug(check_name: str) -> str:
    """A check name as a column stem: '(56) barrier' -> '56_barrier', 'ub bounded' -> 'ub_bounded'."""
    return "_".join(check_name.replace("(", "").replace(")", "").split())


def columns(kind: str) -> dict[str, str]:
    """The columns of a kind's rows with their dtypes (str, float, int, bool), in order."""
    cols: dict[str, str] = {"case_index": "int", "case_id": "str", "status": "str", "error": "str",
                            "stop_reason": "str", "stop_time": "float", "breach_time": "float",
                            "constants_valid": "bool"}
    if kind == "validation":
        cols.update({f"v.{n}": "float" for n in VECTOR_NAMES})
        cols["case"] = "str"
    elif kind == "perturbation":
        cols["feasible"] = "bool"
    elif kind == "gain-map":
        cols.update({"row": "int", "column": "int", "feasible": "bool"})
    elif kind == "falsification":
        cols.update({"seed": "int", "evaluations": "int", "worst_margin": "float", "worst_check": "str"})
        cols.update({f"v.{n}": "float" for n in VECTOR_NAMES})
    for name in CHECK_NAMES:
        cols.update({f"check.{slug(name)}.{k}": t for k, t in CHECK_FIELDS.items()})
    cols.update({"seconds": "float", "cpu_seconds": "float", "worker": "str"})
    return cols


@dataclass(frozen=True)
class Work:
    """What every batch of a campaign shares, resolved once (see the module docstring)."""

    spec: CampaignSpec
    identity: str
    design: Design
    choice: PointChoice | None
    parameters: tuple[str, ...] = ()

    @property
    def kind(self) -> str:
        return self.spec.kind


def prepare(spec: CampaignSpec, design: Design | None = None) -> Work:
    """Resolve the design (unless given) and, for kinds with one design, the auxiliary point (``choose_point``)."""
    design = spec.resolved_design() if design is None else design
    choice = None
    if spec.kind in ("validation", "falsification"):
        choice = choose_point(design, resolve_conditions(spec.design.mode), None, spec.design.objective)
    params: tuple[str, ...] = ()
    if spec.perturbation is not None:
        params = tuple(name for name, _ in spec.perturbation.spread)
    elif spec.map is not None:
        params = (spec.map.x,) + (() if spec.map.y is None else (spec.map.y,))
    return Work(spec, spec.identity_hash(design), design, choice, params)


def _num(x: Any) -> float:
    return math.nan if x is None else float(x)


def result_row(result: ValidationResult) -> dict[str, Any]:
    """The columns of one validation result: status, stop, breach time and every check."""
    run = result.run
    row: dict[str, Any] = {"status": result.status, "error": "", "stop_reason": run["stop_reason"],
                           "stop_time": float(run["stop_time"]),
                           "breach_time": float(run["stop_time"]) if run["stop_reason"] == STOP_BARRIER else math.nan,
                           "constants_valid": bool(result.choice.valid)}
    for c in result.checks:
        s = slug(c.name)
        row.update({f"check.{s}.verdict": c.verdict, f"check.{s}.candidate": bool(c.candidate),
                    f"check.{s}.margin": float(c.margin),
                    f"check.{s}.relative_margin": float(c.relative_margin),
                    f"check.{s}.error_estimate": float(c.error_estimate),
                    f"check.{s}.worst_time": _num(c.worst_time)})
    return row


def _refused(exc: Exception) -> dict[str, Any]:
    return {"status": REFUSED, "error": f"{type(exc).__name__}: {exc}", "constants_valid": False}


def _validate(design: Design, choice: PointChoice, cases: Sequence[Case], spec: CampaignSpec
              ) -> list[dict[str, Any]]:
    """validate_many on ensembles of at most ENSEMBLE cases, each turned into rows at once (so a
    worker holds one ensemble's trajectories, whatever the batch); an ensemble the simulator
    refuses is run case by case."""
    rows: list[dict[str, Any]] = []
    for start in range(0, len(cases), ENSEMBLE):
        chunk = list(cases[start:start + ENSEMBLE])
        try:
            rows += [result_row(r) for r in validate_many(design, choice, chunk, spec.simulation, batch=len(chunk))]
        except REFUSALS:
            for case in chunk:
                try:
                    rows.append(result_row(validate_many(design, choice, [case], spec.simulation, batch=1)[0]))
                except REFUSALS as exc:
                    rows.append(_refused(exc))
    return rows


def _validation_rows(work: Work, indices: Sequence[int]) -> list[dict[str, Any]]:
    assert work.choice is not None
    cases = drawn_cases(work.spec, indices)
    rows = _validate(work.design, work.choice, cases, work.spec)
    for row, case in zip(rows, cases, strict=True):
        row.update({f"v.{n}": float(x) for n, x in zip(VECTOR_NAMES, case.to_vector(), strict=True)})
        row["case"] = json.dumps(case.to_dict(), sort_keys=True)
    return rows


def _design_rows(work: Work, indices: Sequence[int]) -> list[dict[str, Any]]:
    """perturbation and gain-map: one design per case, its certified verdict and one validated run."""
    spec = work.spec
    cset = resolve_conditions(spec.design.mode)
    rows = []
    for i in indices:
        extra: dict[str, Any]
        if spec.kind == "perturbation":
            assert spec.perturbation is not None
            design, values = perturbed_design(spec, work.design, i)
            which = spec.perturbation.case
            extra = {f"param.{k}": v for k, v in values.items()}
        else:
            assert spec.map is not None
            point = map_point(spec, i)
            design = point_design(work.design, point)
            which = spec.map.case
            extra = {"row": point.row, "column": point.column, **{f"param.{k}": v for k, v in point.values}}
        choice = choose_point(design, cset, None, spec.design.objective)
        row = _validate(design, choice, [initial_case(spec, which, i, design)], spec)[0]
        row.update(extra)
        row["feasible"] = bool(choice.valid)
        rows.append(row)
    return rows


def _falsification_rows(work: Work, indices: Sequence[int]) -> list[dict[str, Any]]:
    spec, choice = work.spec, work.choice
    assert spec.falsification is not None and choice is not None
    f = spec.falsification
    rows = []
    for i in indices:
        seed = spec.draw.seed + i
        try:
            found = falsify(work.design, choice, spec.simulation, f.budget, optimiser=f.optimiser, seed=seed,
                            margin=spec.draw.margin, velocity_scale=spec.draw.velocity_scale,
                            targets=f.targets or None, convergence=False)
        except REFUSALS as exc:
            rows.append({**_refused(exc), "seed": seed})
            continue
        row = result_row(found.validation)
        row.update({"seed": seed, "evaluations": len(found.evaluations), "worst_margin": float(found.worst.margin),
                    "worst_check": found.worst.check,
                    **{f"v.{n}": float(x) for n, x in zip(VECTOR_NAMES, found.worst.vector, strict=True)}})
        rows.append(row)
    return rows


def frame(kind: str, rows: list[dict[str, Any]]) -> pd.DataFrame:
    """Rows as a table with exactly the columns and dtypes of :func:`columns` (missing values: NaN, "", False)."""
    cols = columns(kind)
    df = pd.DataFrame(rows).reindex(columns=list(cols) + sorted({k for r in rows for k in r} - set(cols)))
    for name, dtype in cols.items():
        if dtype == "float":
            df[name] = df[name].astype("float64")
        elif dtype == "int":
            df[name] = df[name].fillna(-1).astype("int64")
        elif dtype == "bool":
            df[name] = df[name].astype("boolean").fillna(False).astype("bool")
        else:
            col = df[name].astype(object)
            df[name] = col.where(col.notna(), "").astype(str)
    for name in df.columns:
        if name.startswith("param."):
            df[name] = df[name].astype("float64")
    return df


def run_batch(work: Work, indices: Sequence[int]) -> pd.DataFrame:
    """The rows of the cases ``indices`` (module docstring), as a table ready for the store."""
    start, cpu = time.perf_counter(), time.process_time()
    if work.kind == "validation":
        rows = _validation_rows(work, indices)
    elif work.kind in ("perturbation", "gain-map"):
        rows = _design_rows(work, indices)
    else:
        rows = _falsification_rows(work, indices)
    seconds = (time.perf_counter() - start) / max(1, len(indices))
    cpu_seconds = (time.process_time() - cpu) / max(1, len(indices))
    worker = f"{socket.gethostname()}:{os.getpid()}"
    for i, row in zip(indices, rows, strict=True):
        row.update({"case_index": int(i), "case_id": case_id(work.identity, int(i)), "seconds": seconds,
                    "cpu_seconds": cpu_seconds, "worker": worker})
    return frame(work.kind, rows)
