"""Many drawn cases summarised: per check, how many hold, are undecided, or violate; the worst refined.

:func:`summarise_examples` validates the cases of a reproducible draw
(:mod:`stabcheck.validation.draw`) in ensembles, unrefined, then refines the worst
violation candidate of each check (once per case) with
:func:`~stabcheck.validation.runner.validate_case`.  Per check:

* ``holds``, ``undecided``, ``candidates``: how many cases hold, are undecided without a
  violation candidate, and have a violation candidate (margin below minus its error
  estimate on the base run); the three add up to ``applicable``;
* ``violated``: how many of the refined cases have the violation confirmed;
* ``verdict``: holds if every case holds, violated if a refined case's violation is
  confirmed, undecided otherwise; ``worst_example_verdict`` the refined worst case's.

:class:`ExamplesSummary` is what ``validate --examples --json`` prints (``to_dict``).
"""

from __future__ import annotations

import json
import math
import shlex
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

from stabcheck.model.params import Design
from stabcheck.validation.cases import Case
from stabcheck.validation.checks import CHECK_NAMES
from stabcheck.validation.point import PointChoice
from stabcheck.validation.result import ValidationResult
from stabcheck.validation.runner import validate_case, validate_many
from stabcheck.validation.simulation import RunSettings
from stabcheck.validation.verdicts import HOLDS, NOT_APPLICABLE, UNDECIDED, VIOLATED, Check, CheckTally, finite_or_none

__all__ = ["CheckSummary", "ExamplesSummary", "summarise_examples"]


@dataclass(frozen=True)
class CheckSummary(CheckTally):
    """One check over the drawn cases (see the module docstring)."""

    worst_margin: float | None
    worst_relative_margin: float | None
    worst_time: float | None
    worst_example: int | None
    verdict: str
    worst_example_verdict: str | None = None

    def to_dict(self) -> dict[str, Any]:
        out = dict(self.__dict__)
        if out["worst_example_verdict"] is None:
            out.pop("worst_example_verdict")
        return out


@dataclass(frozen=True)
class ExamplesSummary:
    """The summary of ``validate --examples`` (see the module docstring)."""

    choice: PointChoice
    seed: int
    profile: str
    checks: tuple[CheckSummary, ...]
    passed_examples: int
    examples: int
    replays: dict[str, str]
    results: tuple[ValidationResult, ...] = field(repr=False, default=())
    refined: dict[int, ValidationResult] = field(repr=False, default_factory=dict)

    @property
    def status(self) -> str:
        verdicts = {c.verdict for c in self.checks if c.applicable}
        return VIOLATED if VIOLATED in verdicts else UNDECIDED if UNDECIDED in verdicts else HOLDS

    def to_dict(self) -> dict[str, Any]:
        ch = self.choice
        return {"mode": ch.mode, "status": self.status, "point": None if ch.aux is None else ch.aux.to_dict(),
                "constants_valid": ch.valid, "no_constants_reason": ch.reason,
                "constants": None if ch.constants is None else ch.constants.to_dict(),
                "examples": self.examples, "profile": self.profile, "seed": self.seed,
                "draw": "numpy PCG64 seeded with 'seed' (stabcheck.validation.draw): the same cases for the same "
                        "seed and count wherever it runs",
                "checks": [c.to_dict() for c in self.checks], "passed_examples": self.passed_examples,
                "replays": dict(self.replays)}


def _summarise(name: str, results: Sequence[ValidationResult]) -> tuple[CheckSummary, int | None]:
    checks = [r.check(name) for r in results]
    applicable = [(k, c) for k, c in enumerate(checks) if c.verdict != NOT_APPLICABLE]
    if not applicable:
        return CheckSummary(name, 0, 0, 0, 0, 0, None, None, None, None, NOT_APPLICABLE), None
    holds = sum(1 for _, c in applicable if c.verdict == HOLDS)
    cands = [(k, c) for k, c in applicable if c.candidate]

    def key(kc: tuple[int, Check]) -> float:
        rel = kc[1].relative_margin
        return rel if math.isfinite(rel) else -math.inf
    k_worst, worst = min(cands or applicable, key=key)
    verdict = HOLDS if holds == len(applicable) else UNDECIDED
    entry = CheckSummary(name, len(applicable), holds, len(applicable) - holds - len(cands), len(cands), 0,
                         finite_or_none(worst.margin), finite_or_none(worst.relative_margin), worst.worst_time,
                         k_worst, verdict)
    return entry, (k_worst if cands else None)


def summarise_examples(design: Design, choice: PointChoice, cases: Sequence[Case], settings: RunSettings, *,
                       seed: int, profile: str = "ci", refine: bool = True, replay_prefix: str = "",
                       progress: Callable[[int, int], None] | None = None) -> ExamplesSummary:
    """Validate ``cases`` (unrefined, in ensembles), refine each check's worst candidate, summarise."""
    results = validate_many(design, choice, cases, settings, progress=progress)
    entries: list[CheckSummary] = []
    to_refine: dict[str, int] = {}
    for name in CHECK_NAMES:
        entry, k = _summarise(name, results)
        entries.append(entry)
        if k is not None:
            to_refine[name] = k
    refined: dict[int, ValidationResult] = {}
    if refine:
        for k in sorted(set(to_refine.values())):
            refined[k] = validate_case(design, choice, cases[k], settings, refine=True, convergence=False)
        for i, entry in enumerate(entries):
            k = to_refine.get(entry.name)
            if k is None:
                continue
            verdict = refined[k].check(entry.name).verdict
            entries[i] = CheckSummary(**{**entry.__dict__, "worst_example_verdict": verdict,
                                         "violated": int(verdict == VIOLATED),
                                         "verdict": VIOLATED if verdict == VIOLATED else UNDECIDED})
    worst = sorted({e.worst_example for e in entries if e.worst_example is not None})
    replays = {str(k): f"{replay_prefix} --replay {shlex.quote(json.dumps(results[k].case))}".strip()
               for k in worst}
    return ExamplesSummary(choice, seed, profile, tuple(entries), sum(1 for r in results if r.passed),
                           len(results), replays, tuple(results), refined)
