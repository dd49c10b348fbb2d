"""What a store holds, summarised: progress, verdict counts per check, margin and breach-time distributions.

:func:`store_status` is cheap (reads the case indices only) and says how far a campaign
is; :func:`summarise` reads the whole table and returns a :class:`CampaignSummary`:

* ``statuses``: cases per overall status (holds, violated, undecided, refused);
* per check (:class:`CheckCounts`): how many cases hold, are undecided, are violation
  *candidates* (below minus the error estimate on the unrefined run: a campaign does not
  refine; ``validate --replay`` on the case id's case does), do not apply; the smallest
  relative margin with its case, and the 1 %, 5 %, 50 % quantiles of the relative margin;
* ``breach``: how many runs reached |p(s,t)| >= B and the quantiles of the breach time
  (the first stored instant at the constraint), with the fraction breached by t_end;
* ``cpu_seconds_per_case``: the mean of the rows' ``cpu_seconds`` (the batch's process CPU
  time over its size, on the worker), the number a campaign's cost is extrapolated from;
  ``wall_seconds_per_case`` the same for the wall time (which includes the machine's load).

Nothing here plots or prints: :mod:`stabcheck.report.campaign_figures` draws the
distributions, :mod:`stabcheck.cli.campaign` renders the tables.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import pandas as pd

from stabcheck.campaign.store import Store
from stabcheck.campaign.tasks import REFUSED, slug
from stabcheck.validation.checks import CHECK_NAMES
from stabcheck.validation.verdicts import HOLDS, NOT_APPLICABLE, UNDECIDED, VIOLATED, CheckTally, finite_or_none

__all__ = ["StoreStatus", "CheckCounts", "BreachSummary", "CampaignSummary", "store_status", "summarise",
           "QUANTILES"]

#: the quantiles of the relative margins reported per check
QUANTILES = (0.01, 0.05, 0.5)


@dataclass(frozen=True)
class StoreStatus:
    """How far a campaign is: stored and missing cases, failed batches, the runs so far, the lock."""

    kind: str
    identity: str
    total: int
    stored: int
    failed_batches: int
    runs: int
    package_version: str
    running: dict[str, Any] | None
    spec: dict[str, Any] = field(repr=False, default_factory=dict)

    @property
    def missing(self) -> int:
        return self.total - self.stored

    @property
    def complete(self) -> bool:
        return self.stored == self.total

    def to_dict(self) -> dict[str, Any]:
        return {"kind": self.kind, "identity": self.identity, "total": self.total, "stored": self.stored,
                "missing": self.missing, "complete": self.complete, "failed_batches": self.failed_batches,
                "runs": self.runs, "package_version": self.package_version, "running": self.running,
                "spec": self.spec}


def store_status(store: Store) -> StoreStatus:
    m = store.manifest
    stored = int(np.count_nonzero(store.completed() < int(m["count"])))
    return StoreStatus(m["kind"], m["identity_hash"], int(m["count"]), stored, len(store.failures()),
                       len(m.get("runs", [])), str(m.get("package_version")), store.locked_by(), m["spec"])


@dataclass(frozen=True)
class CheckCounts(CheckTally):
    """One check over the stored cases (module docstring)."""

    not_applicable: int
    worst_relative_margin: float | None
    worst_case_id: str | None
    quantiles: tuple[float | None, ...]

    def to_dict(self) -> dict[str, Any]:
        out = dict(self.__dict__)
        out["quantiles"] = {f"q{q:g}": v for q, v in zip(QUANTILES, self.quantiles, strict=True)}
        return out


@dataclass(frozen=True)
class BreachSummary:
    """Runs that reached the constraint |p(s,t)| >= B, and when."""

    runs: int
    breached: int
    earliest: float | None
    median: float | None
    latest: float | None

    @property
    def fraction(self) -> float:
        return self.breached / self.runs if self.runs else 0.0

    def to_dict(self) -> dict[str, Any]:
        return {**self.__dict__, "fraction": self.fraction}


@dataclass(frozen=True)
class CampaignSummary:
    """A store's results summarised (module docstring); ``table`` is the stored rows."""

    status: StoreStatus
    statuses: dict[str, int]
    stop_reasons: dict[str, int]
    checks: tuple[CheckCounts, ...]
    breach: BreachSummary
    cpu_seconds_per_case: float | None
    extra: dict[str, Any]
    wall_seconds_per_case: float | None = None
    table: pd.DataFrame = field(repr=False, default_factory=pd.DataFrame)

    def to_dict(self) -> dict[str, Any]:
        return {"status": self.status.to_dict(), "statuses": dict(self.statuses),
                "stop_reasons": dict(self.stop_reasons), "checks": [c.to_dict() for c in self.checks],
                "breach": self.breach.to_dict(), "cpu_seconds_per_case": self.cpu_seconds_per_case,
                "wall_seconds_per_case": self.wall_seconds_per_case,
                **self.extra}


def _check_counts(df: pd.DataFrame, name: str) -> CheckCounts:
    s = slug(name)
    verdict = df[f"check.{s}.verdict"]
    ran = df["status"] != REFUSED
    applicable = ran & (verdict != NOT_APPLICABLE)
    cand = applicable & df[f"check.{s}.candidate"].astype(bool)
    rel = df.loc[applicable, f"check.{s}.relative_margin"].to_numpy(dtype=float)
    finite = rel[np.isfinite(rel)]
    worst_id = None
    worst = None
    if rel.size:
        key = np.where(np.isfinite(rel), rel, -np.inf)
        k = int(np.argmin(key))
        worst = float(key[k])
        worst_id = str(df.loc[applicable, "case_id"].iloc[k])
    qs = tuple(finite_or_none(np.quantile(finite, q)) if finite.size else None for q in QUANTILES)
    return CheckCounts(name, int(applicable.sum()), int((applicable & (verdict == HOLDS)).sum()),
                       int((applicable & (verdict == UNDECIDED) & ~cand).sum()), int(cand.sum()),
                       int((applicable & (verdict == VIOLATED)).sum()), int((ran & ~applicable).sum()),
                       finite_or_none(worst),
                       worst_id, qs)


def _extra(kind: str, df: pd.DataFrame, spec: dict[str, Any]) -> dict[str, Any]:
    if kind == "gain-map" and not df.empty:
        m = spec["map"]
        cells = df[["row", "column", "feasible", "status", "breach_time"]
                   + [c for c in df.columns if c.startswith("param.")]]
        return {"map": {"x": m["x"], "y": m.get("y"),
                        "points": [{k: (None if isinstance(v, float) and not math.isfinite(v) else v)
                                    for k, v in r.items()} for r in cells.to_dict("records")]}}
    if kind == "perturbation" and "feasible" in df:
        return {"feasible_members": int(df["feasible"].sum())}
    if kind == "falsification" and "worst_margin" in df and not df.empty:
        k = int(np.argmin(np.where(np.isfinite(df["worst_margin"]), df["worst_margin"], -np.inf)))
        row = df.iloc[k]
        return {"falsification": {"searches": len(df), "worst_margin": finite_or_none(row["worst_margin"]),
                                  "worst_check": row["worst_check"], "worst_case_id": row["case_id"],
                                  "worst_seed": int(row["seed"])}}
    return {}


def summarise(store: Store) -> CampaignSummary:
    """The summary of everything stored (module docstring)."""
    status = store_status(store)
    df = store.table()
    if df.empty:
        return CampaignSummary(status, {}, {}, (), BreachSummary(0, 0, None, None, None), None, {}, table=df)
    df = df[df["case_index"] < status.total].reset_index(drop=True)
    ran = df[df["status"] != REFUSED]
    breach_t = ran["breach_time"].to_numpy(dtype=float)
    breach_t = breach_t[np.isfinite(breach_t)]
    breach = BreachSummary(len(ran), int(breach_t.size),
                           finite_or_none(breach_t.min()) if breach_t.size else None,
                           finite_or_none(np.median(breach_t)) if breach_t.size else None,
                           finite_or_none(breach_t.max()) if breach_t.size else None)
    seconds = df["seconds"].to_numpy(dtype=float)
    cpu = df["cpu_seconds"].to_numpy(dtype=float) if "cpu_seconds" in df else np.zeros(0)
    return CampaignSummary(
        status, {str(k): int(v) for k, v in df["status"].value_counts().sort_index().items()},
        {str(k): int(v) for k, v in ran["stop_reason"].value_counts().sort_index().items()},
        tuple(_check_counts(df, n) for n in CHECK_NAMES), breach,
        float(cpu.mean()) if cpu.size else None, _extra(status.kind, df, status.spec),
        wall_seconds_per_case=float(seconds.mean()) if seconds.size else None, table=df)
