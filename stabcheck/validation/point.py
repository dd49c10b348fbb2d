"""The auxiliary point (zeta, beta, chi1..chi4) the Lyapunov checks use, or why there is none.

By default the certified optimum of an objective (the decay rate sigma unless asked
otherwise) in the chosen condition set; a given point is checked exactly first.  The
mode is resolved once into its :class:`~stabcheck.model.conditions.ConditionSet`.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from stabcheck.model.conditions import ConditionSet, Values, check_point, condition_set
from stabcheck.model.constants import LemmaConstants
from stabcheck.model.params import AUX_FIELDS, Auxiliary, Design
from stabcheck.search.certify import certify

__all__ = ["PointChoice", "choose_point", "resolve_conditions"]


def resolve_conditions(mode: str | ConditionSet) -> ConditionSet:
    """A condition set from itself or its mode name."""
    return mode if isinstance(mode, ConditionSet) else condition_set(mode)


@dataclass(frozen=True)
class PointChoice:
    """The auxiliary point the Lyapunov checks use, or why there is none.

    ``aux`` is None when the conditions are infeasible at these gains (or a given point
    fails them); ``reason`` then says why, and only the checks that need no constants are
    made.
    """

    conditions: ConditionSet
    aux: Auxiliary | None
    source: str
    reason: str | None = None
    constants: LemmaConstants | None = None

    @property
    def mode(self) -> str:
        return self.conditions.name

    @property
    def valid(self) -> bool:
        return self.aux is not None

    def values(self, design: Design) -> Values:
        """The float bundle of the condition set at this point."""
        return self.conditions.values(design.plant, design.gains, self.aux, exact=False)

    def to_dict(self) -> dict[str, Any]:
        return {"mode": self.mode, "source": self.source, "valid": self.valid, "reason": self.reason,
                "point": None if self.aux is None else self.aux.to_dict(),
                "constants": None if self.constants is None else self.constants.to_dict()}


def choose_point(design: Design, mode: str | ConditionSet, point: Mapping[str, Any] | None = None,
                 objective: str = "decay-rate") -> PointChoice:
    """The certified optimum of ``objective`` in ``mode`` (default) or a given point, checked exactly."""
    cset = resolve_conditions(mode)
    if point:
        missing = [n for n in AUX_FIELDS if n not in point]
        if missing:
            raise ValueError(f"a point needs all of {', '.join(AUX_FIELDS)}; missing {', '.join(missing)}")
        aux = Auxiliary(**{n: point[n] for n in AUX_FIELDS})
        pc = check_point(cset, design.plant, design.gains, aux)
        if not pc.ok:
            return PointChoice(cset, None, "given", reason=(
                f"the given point fails {', '.join(pc.failing())} in mode '{cset.name}' (exact check), so the "
                "Lyapunov constants of Lemma 3 and (53)-(54) are not valid there"))
        consts = LemmaConstants.at(cset.values(design.plant, design.gains, aux, exact=True))
        return PointChoice(cset, aux, "given (checked exactly)", constants=consts)
    result = certify(design, cset.name, objective)
    if not result.feasible:
        subset = ", ".join(result.iis.names) if result.iis is not None else ", ".join(result.point.failing())
        return PointChoice(cset, None, "none", reason=(
            f"conditions (44)-(51) and Lemma 3 are INFEASIBLE in mode '{cset.name}' for these gains "
            f"(certified by exact elimination; infeasible subset: {subset}): no zeta, beta, chi1..chi4 "
            "exist, so H, sigma, rho and the bound (61) are undefined"))
    return PointChoice(cset, result.point.aux, f"certified optimum ({result.objective})",
                       constants=result.constants)
