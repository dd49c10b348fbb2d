"""The design as a gains file, and the paper's gains beside the found design.

:func:`design_toml` writes the TOML that ``python -m stabcheck --gains FILE.toml`` reads
(:func:`stabcheck.model.params.load_toml`): every plant and gain value as a TOML float
whose decimal is the exact rational the design was certified with (checked: a value
without such a decimal is an error, never a silent rounding).
"""

from __future__ import annotations

from fractions import Fraction
from typing import Any

from stabcheck.model.params import GAIN_FIELDS, PLANT_FIELDS, Gains, Plant

from .evaluate import Evaluation, bound61_at_start
from .optimise import DesignResult

__all__ = ["design_toml", "side_by_side", "bound61_at_start"]


def _decimal(name: str, value: Fraction) -> str:
    text = repr(float(value))
    if Fraction(text) != value:
        raise ValueError(f"{name} = {value} has no exact decimal form; the gains file would not reproduce it")
    return text


def design_toml(plant: Plant, gains: Gains, header: list[str] | None = None) -> str:
    """A gains file with [plant] and [gains] (all fields), each value exact; ``header`` as comments."""
    lines = [f"# {h}" for h in (header or [])]
    lines += ['preset = "paper"', "", "[plant]"]
    lines += [f"{n} = {_decimal(n, getattr(plant, n))}" for n in PLANT_FIELDS]
    lines += ["", "[gains]"]
    lines += [f"{n} = {_decimal(n, getattr(gains, n))}" for n in GAIN_FIELDS]
    return "\n".join(lines) + "\n"


def _column(e: Evaluation) -> dict[str, Any]:
    runs = e.runs
    paper_run = next((r for r in runs if r.label == "paper"), None)
    cert = e.certification
    return {
        "gains": dict(e.values),
        "certified": None if cert is None else cert.feasible,
        "certificate_margin": e.certificate_margin,
        "working": e.working,
        "binding": e.binding,
        "max_abs_boundary_deflection": None if not runs else max(r.max_abs_boundary_deflection for r in runs),
        "worst_settling_time": (None if not runs else
                                max((r.settling_time if r.settling_time is not None else float("inf")) for r in runs)),
        "worst_saturated_fraction": None if not runs else max(r.saturated_fraction for r in runs),
        "max_abs_x": None if not runs else max(r.max_abs_x for r in runs),
        "paper_case": None if paper_run is None else paper_run.to_dict(),
    }


def side_by_side(result: DesignResult) -> dict[str, Any]:
    """The base (paper's) gains and the found design (or the nearest miss) in two columns, with the
    exact initial-state statements: what a report section "A design that works" / "Why no design in
    the box works" renders."""
    other = result.best if result.best is not None else result.best_found
    title = "A design that works" if result.found else "Why no design in the box works"
    cols = {"base": _column(result.baseline), "design" if result.found else "nearest_miss": _column(other)}
    for col, e in zip(cols.values(), (result.baseline, other), strict=True):
        if col["worst_settling_time"] == float("inf"):
            col["worst_settling_time"] = None
        col["bound61_t0"] = bound61_at_start(result.problem, e)
    return {"title": title, "columns": cols, "initial_state": [b.to_dict() for b in result.initial_state],
            "proved": result.proved_unmeetable(), "binding": result.binding}
