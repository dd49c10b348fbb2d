"""The gain conditions (44)-(51) and Lemma 3's 0 < varpi < 1, as data.

A :class:`ConditionSet` fixes the three places where the modes differ: the
Poincare constant C used for ``int p^2 <= C int p'^2`` in (33) and (42), the
Young factor y of the cross term in (42), and the coefficient omega of
``varpi = omega * beta / zeta`` in (33).  Everything else -- the conditions, the
constants of Lemma 3, the convex search, the exact check -- is written once in
terms of these coefficients.

Modes
-----
``paper``
    The conditions as printed, with alpha in (42) read as beta: C = s, y = 1,
    omega = m max(s, 1) / min(m, T).
``corrected``
    Sound for every length s.  Lemma 2 bounds p^2(z) pointwise by
    s int p'^2, so integrated over [0, s] it gives ``int p^2 <= s^2 int p'^2``,
    not ``s int p'^2`` as (33) and (42) use.  The printed constant is valid only
    when s <= pi^2/4 (the sharp constant is 4 s^2 / pi^2).  Corrected:
    C = s^2, y = 1, omega = m max(s^2, 1) / min(m, T).
``sharpened``
    Tighter but still valid (each step machine-checked in ``proofs``): the sharp
    Poincare-Wirtinger constant C = 4 s^2 / pi^2 (with a rational lower bound
    for pi, so C is a rational upper bound of the sharp constant), the Young
    inequality with its factor 1/2 in (42) (y = 1/2), and in (33) a Young weight
    nu ~ sqrt(T / (m C)) chosen to balance the two terms, giving
    omega = max(m nu C / T, 1 / nu).

Margins: one definition in every mode
-------------------------------------
Each condition is ``raw(v) > 0`` (strict) or ``raw(v) >= 0``, with ``raw``
written on the one side that can fail: Lemma 3's 0 < varpi < 1 is the single
condition zeta - omega beta > 0 (varpi > 0 holds for every zeta, beta > 0, so
it is no margin at all).  The normalised slack is ``raw / scale``, ``scale`` a
positive constant built from the plant and gains only (never from the searched
parameters, so normalising keeps the search convex and never changes a
verdict), with zeta_bar = 2 kappa3 / T the largest zeta that (44) allows:

============  =======================================================  ==================
condition     raw (> 0 strict, >= 0 otherwise)                          scale
============  =======================================================  ==================
(44)          kappa3 - zeta T/2                                         kappa3
(45)          zeta T/2 - zeta T kappa1/(2 chi2)                         kappa3
(46)          zeta T/2 - kappa1 zeta T chi1/2 - |beta T - 1| chi4/2     kappa3
(47)          tau1                                                      kappa1
(48)          tau2 = beta T - beta chi3 c y C                           T zeta_bar
(49)          tau3 = c zeta - beta m - beta c y / chi3                  c zeta_bar (m zeta_bar if c = 0)
(50)          tau4 = kappa2 - 1/2                                       kappa2
(51)          1 (rho0 = D^2 is finite)                                  1
lemma3        zeta - omega beta  (varpi = omega beta/zeta < 1)          zeta_bar
============  =======================================================  ==================

(44)-(46) are divided by kappa3 because their leading term zeta T/2 is at most
kappa3 under (44); (48), (49) and Lemma 3 are homogeneous of degree one in
(zeta, beta).  A normalised slack of 1 is the best (44)-(47), (50) and Lemma 3
can do; any value > 0 (>= 0 for the non-strict ones) satisfies the condition.
The same table holds in every mode: only C, y and omega differ.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from fractions import Fraction
from typing import Any

from stabcheck.model.params import Auxiliary, Gains, Plant

#: A rational lower bound of pi (pi = 3.14159265358979...), so that
#: 4 s^2 / PI_LOWER^2 is a rational upper bound of the sharp constant 4 s^2 / pi^2.
PI_LOWER = Fraction(314159265358979, 100000000000000)


@dataclass(frozen=True)
class Values:
    """Plant, gains and auxiliary values in one arithmetic (Fraction or float)."""

    s: Any
    c: Any
    m: Any
    T: Any
    M: Any
    D: Any
    kappa: Any
    k1: Any
    k2: Any
    k3: Any
    k4: Any
    uM: Any
    B: Any
    omega_x: Any
    zeta: Any
    beta: Any
    chi1: Any
    chi2: Any
    chi3: Any
    chi4: Any
    C: Any          # Poincare constant of the mode
    y: Any          # Young factor in (42)
    omega: Any      # varpi = omega beta / zeta

    @property
    def zeta_bar(self) -> Any:
        """The largest zeta condition (44) allows: 2 kappa3 / T."""
        return 2 * self.k3 / self.T


@dataclass(frozen=True)
class ConditionSet:
    """The mode-dependent coefficients of conditions (44)-(51) and Lemma 3."""

    name: str
    summary: str
    poincare: Callable[[Plant], Fraction]
    young42: Fraction
    varpi_coefficient: Callable[[Plant], Fraction]
    changes: tuple[str, ...]

    @property
    def mode(self) -> str:
        """The mode's name (what JSON output and the command line call it)."""
        return self.name

    def coefficients(self, plant: Plant) -> tuple[Fraction, Fraction, Fraction]:
        """(C, y, omega) of this mode at ``plant``, exact (cached: sweeps ask for them often)."""
        return _coefficients(self, plant)

    def values(self, plant: Plant, gains: Gains, aux: Auxiliary | None = None,
               exact: bool = True) -> Values:
        """Bundle the numbers (exact Fractions, or floats with ``exact=False``)."""
        numbers: dict[str, Any] = {**plant.as_fractions(), **gains.as_fractions()}
        if aux is not None:
            numbers.update(aux.as_fractions())
        else:
            numbers.update({k: None for k in ("zeta", "beta", "chi1", "chi2", "chi3", "chi4")})
        numbers["C"], numbers["y"], numbers["omega"] = self.coefficients(plant)
        if not exact:
            numbers = {k: (None if v is None else float(v)) for k, v in numbers.items()}
        return Values(**numbers)


@functools.lru_cache(maxsize=4096)
def _coefficients(cset: ConditionSet, plant: Plant) -> tuple[Fraction, Fraction, Fraction]:
    return cset.poincare(plant), cset.young42, cset.varpi_coefficient(plant)


def _paper_omega(p: Plant) -> Fraction:
    return p.m * max(p.s, Fraction(1)) / min(p.m, p.T)


def _corrected_omega(p: Plant) -> Fraction:
    return p.m * max(p.s ** 2, Fraction(1)) / min(p.m, p.T)


def sharp_poincare(p: Plant) -> Fraction:
    """Rational upper bound of 4 s^2/pi^2, the sharp constant in int p^2 <= C int p'^2 (p(0)=0)."""
    return 4 * p.s ** 2 / PI_LOWER ** 2


def sharpened_young_weight(p: Plant) -> Fraction:
    """Young weight nu of (33), a rational near sqrt(T / (m C)) (any nu > 0 is valid)."""
    target = (float(p.T) / (float(p.m) * float(sharp_poincare(p)))) ** 0.5
    return Fraction(target).limit_denominator(10 ** 6)


def _sharpened_omega(p: Plant) -> Fraction:
    nu = sharpened_young_weight(p)
    return max(p.m * nu * sharp_poincare(p) / p.T, 1 / nu)


PAPER = ConditionSet(
    name="paper",
    summary="conditions (44)-(51) and Lemma 3 as printed (alpha in (42) read as beta)",
    poincare=lambda p: p.s,
    young42=Fraction(1),
    varpi_coefficient=_paper_omega,
    changes=("(42): alpha read as beta",),
)

CORRECTED = ConditionSet(
    name="corrected",
    summary="sound for every s: Lemma 2 integrated over [0, s] gives s^2, not s",
    poincare=lambda p: p.s ** 2,
    young42=Fraction(1),
    varpi_coefficient=_corrected_omega,
    changes=(
        "(33): beta m s/2 -> beta m s^2/2, so varpi = beta m max(s^2,1)/(zeta min(m,T))",
        "(42), (48): beta chi3 c s -> beta chi3 c s^2, so tau2 = beta T - beta chi3 c s^2",
    ),
)

SHARPENED = ConditionSet(
    name="sharpened",
    summary="sharp Poincare constant 4s^2/pi^2, Young with 1/2 in (42), balanced Young weight in (33)",
    poincare=sharp_poincare,
    young42=Fraction(1, 2),
    varpi_coefficient=_sharpened_omega,
    changes=(
        "(33), (42): int p^2 <= (4 s^2/pi^2) int p'^2 (Poincare-Wirtinger, sharp)",
        "(42): beta c |p pdot| <= beta c (chi3 p^2/2 + pdot^2/(2 chi3)), so "
        "tau2 = beta T - beta chi3 c C/2 and tau3 = c zeta - beta m - beta c/(2 chi3)",
        "(33): Young weight nu = sqrt(T/(m C)) gives varpi = (beta/zeta) max(m nu C/T, 1/nu)",
    ),
)

CONDITION_SETS: dict[str, ConditionSet] = {cs.name: cs for cs in (PAPER, CORRECTED, SHARPENED)}
MODES = tuple(CONDITION_SETS)


# --- the quantities of (43)-(51), one definition each --------------------------------

def tau1(v: Values) -> Any:
    """Condition (47): tau1 = k1 + zeta T k1^2/2 - zeta T k1 chi2/2 - k1 zeta T/(2 chi1) - |beta T - 1|/(2 chi4)."""
    zt = v.zeta * v.T
    return (v.k1 + zt * v.k1 ** 2 / 2 - zt * v.k1 * v.chi2 / 2 - v.k1 * zt / (2 * v.chi1)
            - abs(v.beta * v.T - 1) / (2 * v.chi4))


def tau2(v: Values) -> Any:
    """Condition (48): tau2 = beta T - beta chi3 c y C (printed: y = 1, C = s)."""
    return v.beta * v.T - v.beta * v.chi3 * v.c * v.y * v.C


def tau3(v: Values) -> Any:
    """Condition (49): tau3 = c zeta - beta m - beta c y / chi3 (printed: y = 1)."""
    return v.c * v.zeta - v.beta * v.m - v.beta * v.c * v.y / v.chi3


def tau4(v: Values) -> Any:
    """Condition (50): tau4 = k2 - 1/2."""
    return v.k2 - Fraction(1, 2) if isinstance(v.k2, Fraction) else v.k2 - 0.5


def varpi(v: Values) -> Any:
    """Lemma 3, (33): varpi = omega beta / zeta (printed omega = m max(s,1)/min(m,T))."""
    return v.omega * v.beta / v.zeta


def rho0(v: Values) -> Any:
    """(51): rho0 = max d^2 = D^2."""
    return v.D ** 2


@dataclass(frozen=True)
class Condition:
    """One named condition: ``raw(v) > 0`` (strict) or ``raw(v) >= 0``."""

    name: str
    strict: bool
    formula: str
    raw: Callable[[Values], Any]
    scale: Callable[[Values], Any]
    scale_formula: str = ""   # the normalisation of the module docstring's table, as text

    @property
    def relation(self) -> str:
        return ">" if self.strict else ">="

    def slack(self, v: Values) -> Any:
        """Normalised slack: raw / scale (see the module docstring)."""
        return self.raw(v) / self.scale(v)

    def holds(self, v: Values) -> bool:
        value = self.raw(v)
        return bool(value > 0) if self.strict else bool(value >= 0)


def _lemma3_raw(v: Values) -> Any:
    # 0 < varpi < 1 with varpi = omega beta / zeta: varpi > 0 holds for every zeta, beta > 0,
    # so the side that can fail is varpi < 1, i.e. zeta - omega beta > 0 (zeta > 0).
    return v.zeta - v.omega * v.beta


def _scale49(v: Values) -> Any:
    return (v.c if v.c > 0 else v.m) * v.zeta_bar


CONDITIONS: tuple[Condition, ...] = (
    Condition("(44)", False, "k3 - zeta T/2 >= 0",
              lambda v: v.k3 - v.zeta * v.T / 2, lambda v: v.k3, "kappa3"),
    Condition("(45)", False, "zeta T/2 - zeta T k1/(2 chi2) >= 0",
              lambda v: v.zeta * v.T / 2 - v.zeta * v.T * v.k1 / (2 * v.chi2), lambda v: v.k3, "kappa3"),
    Condition("(46)", False, "zeta T/2 - k1 zeta T chi1/2 - |beta T - 1| chi4/2 >= 0",
              lambda v: (v.zeta * v.T / 2 - v.k1 * v.zeta * v.T * v.chi1 / 2
                         - abs(v.beta * v.T - 1) * v.chi4 / 2), lambda v: v.k3, "kappa3"),
    Condition("(47)", True, "tau1 = k1 + zeta T k1^2/2 - zeta T k1 chi2/2 - k1 zeta T/(2 chi1)"
              " - |beta T - 1|/(2 chi4) > 0", tau1, lambda v: v.k1, "kappa1"),
    Condition("(48)", True, "tau2 = beta T - beta chi3 c y C > 0", tau2,
              lambda v: v.T * v.zeta_bar, "T zeta_bar"),
    Condition("(49)", True, "tau3 = c zeta - beta m - beta c y/chi3 > 0", tau3, _scale49,
              "c zeta_bar (m zeta_bar if c = 0)"),
    Condition("(50)", True, "tau4 = k2 - 1/2 > 0", tau4, lambda v: v.k2, "kappa2"),
    Condition("(51)", True, "rho0 = max d^2 = D^2 < +inf",
              lambda v: 1 if isinstance(v.D, float) else Fraction(1), lambda v: 1, "1"),
    Condition("lemma3", True, "zeta - omega beta > 0, i.e. varpi = omega beta/zeta < 1",
              _lemma3_raw, lambda v: v.zeta_bar, "zeta_bar"),
)

CONDITION_NAMES = tuple(c.name for c in CONDITIONS)
BY_NAME: dict[str, Condition] = {c.name: c for c in CONDITIONS}


def condition_set(mode: str) -> ConditionSet:
    """The condition set of a mode, or ValueError listing the modes."""
    try:
        return CONDITION_SETS[mode]
    except KeyError:
        raise ValueError(f"unknown mode {mode!r}; known modes: {', '.join(MODES)}") from None


def mode_warnings(mode: str | ConditionSet, plant: Plant) -> list[str]:
    """What the audit says about the printed conditions at this string length (empty if nothing)."""
    if isinstance(mode, ConditionSet):
        mode = mode.name
    s = float(plant.s)
    if mode == "paper" and s > math.pi ** 2:
        return [f"s = {s:g} > pi^2: the printed (42) is false for this s, so the printed conditions do not "
                "imply the theorem; use --mode corrected"]
    if mode == "paper" and s > math.pi ** 2 / 4:
        return [f"s = {s:g} > pi^2/4: the printed step int p^2 <= s int p'^2 in (33), (42) is false for this s; "
                "the printed conditions stay sufficient (the audit re-proves (42) for s <= pi^2 and varpi "
                "for every s), see python -m proofs"]
    return []


def slacks(v: Values) -> dict[str, Any]:
    """Normalised slack of every condition, by name."""
    return {c.name: c.slack(v) for c in CONDITIONS}


def violated(v: Values) -> list[str]:
    """Names of the conditions that fail at ``v`` (in the arithmetic of ``v``)."""
    return [c.name for c in CONDITIONS if not c.holds(v)]


@dataclass(frozen=True)
class ConditionValues:
    """Conditions evaluated exactly at one rational point: by name, the raw value, the normalised
    slack and whether the condition holds."""

    raw: dict[str, Fraction]
    slacks: dict[str, Fraction]
    holds: dict[str, bool]

    @property
    def ok(self) -> bool:
        return all(self.holds.values())

    @property
    def min_slack(self) -> Fraction:
        return min(self.slacks.values())

    def failing(self) -> list[str]:
        return [n for n, ok in self.holds.items() if not ok]


@dataclass(frozen=True)
class PointCheck(ConditionValues):
    """Every condition of (44)-(51) and Lemma 3 evaluated exactly at one auxiliary point."""

    aux: Auxiliary


def check_point(cset: ConditionSet, plant: Plant, gains: Gains, aux: Auxiliary,
                subset: Iterable[str] | None = None) -> PointCheck:
    """Evaluate the conditions (default: all) exactly at ``aux``."""
    names = set(CONDITION_NAMES if subset is None else subset)
    v = cset.values(plant, gains, aux, exact=True)
    conds = [c for c in CONDITIONS if c.name in names]
    return PointCheck(raw={c.name: c.raw(v) for c in conds}, slacks={c.name: c.slack(v) for c in conds},
                      holds={c.name: c.holds(v) for c in conds}, aux=aux)
