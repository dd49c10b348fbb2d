"""Vacuity as a verdict: whether the theorem's bounds (56) and (61) constrain anything on a run.

An inequality can hold and say nothing.  For each run at a valid auxiliary point:

* (61): R(t) = sqrt((2s/(zeta sigma1 T)) [H(0) + rho(t)/sigma]) bounds |p(z,t)| everywhere on
  the string.  Where R(t) >= B it allows at the tip no less than the output constraint
  |p(s,t)| < B already ensures, and along the string deflections at least the constraint's
  size: it is called *vacuous* there.  Reported at t = 0 and over the run (the fraction of
  stored instants, whether it is vacuous at every one), with R's range, B, and the
  ultimate value sqrt(K rho0) the theorem's statement suggests for t -> oo.
* (56): through (10) and (36) it guarantees |p(s,t)| <= B sqrt(1 - exp(-2 rhs56(t)/sigma1)) < B.
  It is vacuous where the guaranteed gap to B is below the round-off tolerance
  (ROUNDOFF B: the guarantee is B to twelve digits).  And rho(t) = rho0 + sigma J(t) is
  compared with the constant rho0 the theorem treats it as: its largest value and ratio.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from stabcheck.validation.evidence import Evidence
from stabcheck.validation.verdicts import ROUNDOFF

__all__ = ["Bound61Report", "Bound56Report", "bound61_report", "bound56_report"]


def _json(data: dict[str, Any]) -> dict[str, Any]:
    return {k: (None if isinstance(v, float) and not math.isfinite(v) else v) for k, v in data.items()}


def _first_time(t: np.ndarray, mask: np.ndarray) -> float | None:
    return float(t[int(np.argmax(mask))]) if mask.any() else None


@dataclass(frozen=True)
class Bound61Report:
    """R(t) of (61) against B on one run (JSON ``bound61``; t0, min, max and ultimate as before)."""

    t0: float
    min: float
    max: float
    ultimate: float
    B: float
    vacuous: bool
    vacuous_at_t0: bool
    vacuous_fraction: float
    first_informative_time: float | None

    def to_dict(self) -> dict[str, Any]:
        return _json(asdict(self))

    def sentence(self) -> str:
        """What the bound says on this run, plainly."""
        head = (f"R(0) = {self.t0:.6g} m, over the run {self.min:.6g} .. {self.max:.6g} m, against B = {self.B:g} m")
        if self.vacuous:
            return (f"(61) is VACUOUS on this run: {head}; R(t) >= B at every stored instant, so the theorem's "
                    "bound constrains nothing here")
        if self.vacuous_at_t0:
            return (f"(61) is vacuous at t = 0 and informative (R(t) < B) from t = {self.first_informative_time:.6g} s "
                    f"on {100 * (1 - self.vacuous_fraction):.1f}% of the stored instants: {head}")
        return f"(61) is informative from t = 0 ({100 * (1 - self.vacuous_fraction):.1f}% of the instants): {head}"


@dataclass(frozen=True)
class Bound56Report:
    """The tip bound that (56) guarantees, and rho(t) against the constant rho0 (JSON ``bound56``)."""

    B: float
    tip_bound_t0: float
    gap_t0: float
    gap_min: float
    vacuous: bool
    vacuous_at_t0: bool
    vacuous_fraction: float
    first_vacuous_time: float | None
    rho0: float
    rho_min: float
    rho_max: float
    rho_max_over_rho0: float
    rho_exceeds_rho0: bool
    H_bound_max: float

    def to_dict(self) -> dict[str, Any]:
        return _json(asdict(self))

    def sentence(self) -> str:
        rho = (f"rho(t) of (56) ranges over {self.rho_min:.3g} .. {self.rho_max:.3g} against the constant "
               f"rho0 = {self.rho0:g} the theorem treats it as (at most {self.rho_max_over_rho0:.3g} rho0)")
        if self.vacuous:
            return (f"(56) is VACUOUS on this run: the tip bound it guarantees is B to round-off at every stored "
                    f"instant; {rho}")
        if self.first_vacuous_time is not None:
            return (f"(56) guarantees |p(s,0)| <= {self.tip_bound_t0:.6g} m (gap {self.gap_t0:.3g} m to "
                    f"B = {self.B:g}) "
                    f"at t = 0, but from t = {self.first_vacuous_time:.6g} s on its guarantee is B to round-off "
                    f"(vacuous on {100 * self.vacuous_fraction:.1f}% of the instants); {rho}")
        return (f"(56) keeps |p(s,t)| at least {self.gap_min:.3g} m below B = {self.B:g} throughout (gap "
                f"{self.gap_t0:.3g} m at t = 0); {rho}")


def bound61_report(ev: Evidence) -> Bound61Report | None:
    """:class:`Bound61Report` of a run at a valid point (None without constants)."""
    ly = ev.lyapunov
    if ly is None:
        return None
    R = ly.R
    vac = R >= ev.B
    return Bound61Report(float(R[0]), float(R.min()), float(R.max()), ly.ultimate, ev.B, bool(vac.all()),
                         bool(vac[0]), float(vac.mean()), _first_time(ev.t, ~vac))


def bound56_report(ev: Evidence) -> Bound56Report | None:
    """:class:`Bound56Report` of a run at a valid point (None without constants)."""
    ly = ev.lyapunov
    if ly is None:
        return None
    gap = ev.B - ly.guarantee
    vac = gap <= ROUNDOFF * ev.B
    rho = ly.rho
    exceeds = bool(np.any(rho - ly.sigma * ly.J_err > ly.rho0))
    return Bound56Report(ev.B, float(ly.guarantee[0]), float(gap[0]), float(gap.min()), bool(vac.all()),
                         bool(vac[0]), float(vac.mean()), _first_time(ev.t, vac), ly.rho0, float(rho.min()),
                         float(rho.max()), float(rho.max() / ly.rho0) if ly.rho0 > 0 else float("inf"), exceeds,
                         float(ly.rhs56.max()))
