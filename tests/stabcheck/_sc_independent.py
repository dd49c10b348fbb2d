"""Independent re-implementation of the printed conditions, and hypothesis strategies.

Nothing here imports the evaluation code of :mod:`stabcheck.model.conditions`: the
conditions (44)-(50) and Lemma 3 are written out again from EQUATIONS.md with
the three mode changes of the module docstring (Poincare constant C, Young
factor y in (42), coefficient omega of varpi = omega beta / zeta), so a test
comparing the two catches a transcription error in either.
"""

from __future__ import annotations

import math
from fractions import Fraction as Fr

from hypothesis import strategies as st

from stabcheck.model.params import PAPER_GAINS, PAPER_PLANT, Auxiliary, Gains, Plant

PI_LO = Fr(314159265358979, 100000000000000)


def mode_coefficients(mode: str, plant: Plant) -> tuple[Fr, Fr, Fr]:
    """(C, y, omega) of a mode, written out from the docstring of stabcheck.model.conditions."""
    s, m, T = plant.s, plant.m, plant.T
    if mode == "paper":
        return s, Fr(1), m * max(s, Fr(1)) / min(m, T)
    if mode == "corrected":
        return s * s, Fr(1), m * max(s * s, Fr(1)) / min(m, T)
    if mode == "sharpened":
        C = 4 * s * s / (PI_LO * PI_LO)
        nu = Fr(math.sqrt(float(T) / (float(m) * float(C)))).limit_denominator(10 ** 6)
        return C, Fr(1, 2), max(m * nu * C / T, 1 / nu)
    raise ValueError(mode)


def printed(mode: str, plant: Plant, gains: Gains, aux: Auxiliary) -> dict[str, tuple[Fr, bool]]:
    """name -> (raw value, strict) of every condition, straight from the printed formulas."""
    C, y, omega = mode_coefficients(mode, plant)
    c, m, T = plant.c, plant.m, plant.T
    k1, k2, k3 = gains.k1, gains.k2, gains.k3
    z, b = aux.zeta, aux.beta
    x1, x2, x3, x4 = aux.chi1, aux.chi2, aux.chi3, aux.chi4
    a = abs(b * T - 1)
    return {
        "(44)": (k3 - z * T / 2, False),
        "(45)": (z * T / 2 - z * T * k1 / (2 * x2), False),
        "(46)": (z * T / 2 - k1 * z * T * x1 / 2 - a * x4 / 2, False),
        "(47)": (k1 + z * T * k1 ** 2 / 2 - z * T * k1 * x2 / 2 - k1 * z * T / (2 * x1) - a / (2 * x4), True),
        "(48)": (b * T - b * x3 * c * y * C, True),
        "(49)": (c * z - b * m - b * c * y / x3, True),
        "(50)": (k2 - Fr(1, 2), True),
        "(51)": (Fr(1), True),
        # 0 < varpi < 1 with varpi = omega beta / zeta; varpi > 0 holds for every positive point
        "lemma3": (1 - omega * b / z, True),
    }


def printed_ok(mode: str, plant: Plant, gains: Gains, aux: Auxiliary) -> bool:
    return all((v > 0) if strict else (v >= 0) for v, strict in printed(mode, plant, gains, aux).values())


# --- strategies -----------------------------------------------------------------------

def decimal(lo: float, hi: float, places: int = 3) -> st.SearchStrategy[Fr]:
    """A rational with ``places`` decimals in [lo, hi] (what a user would type)."""
    q = 10 ** places
    return st.integers(int(round(lo * q)), int(round(hi * q))).map(lambda n: Fr(n, q))


MODES3 = st.sampled_from(["paper", "corrected", "sharpened"])


@st.composite
def plants(draw: st.DrawFn) -> Plant:
    return Plant(s=draw(decimal(0.2, 4)), c=draw(decimal(0.05, 2)), m=draw(decimal(0.02, 2)),
                 T=draw(decimal(0.5, 20)), M=draw(decimal(0.2, 5)), D=PAPER_PLANT.D)


@st.composite
def gains(draw: st.DrawFn) -> Gains:
    return PAPER_GAINS.replace(k1=draw(decimal(0.05, 20)), k2=draw(decimal(0.3, 5)),
                               k3=draw(decimal(0.1, 20)), k4=draw(decimal(0.1, 20)))


#: relative offsets from the k1 feasibility limit 2R (both sides, down to 1e-9)
NEAR = st.sampled_from([Fr(-1, 10), Fr(-1, 10 ** 3), Fr(-1, 10 ** 6), Fr(-1, 10 ** 9), Fr(0),
                        Fr(1, 10 ** 9), Fr(1, 10 ** 6), Fr(1, 10 ** 3)])


@st.composite
def designs(draw: st.DrawFn, near_boundary: bool | None = None) -> tuple[str, Plant, Gains]:
    """(mode, plant, gains); about half of them with k1 close to the limit 2R of the mode."""
    from stabcheck.model.conditions import condition_set
    from stabcheck.search.reduction import k1_limit

    mode, plant, g = draw(MODES3), draw(plants()), draw(gains())
    if near_boundary is None:
        near_boundary = draw(st.booleans())
    if near_boundary:
        k1 = k1_limit(condition_set(mode), plant) * (1 + draw(NEAR))
        g = g.replace(k1=k1, k3=max(g.k3, 1 / k1 + 1))  # k3 large enough that (44) does not bind
    return mode, plant, g


@st.composite
def aux_points(draw: st.DrawFn) -> Auxiliary:
    """A positive rational point, log-uniform over about six decades for each parameter."""
    vals = {}
    for name in ("zeta", "beta", "chi1", "chi2", "chi3", "chi4"):
        e = draw(st.integers(-4, 2))
        mant = draw(st.integers(1, 999))
        vals[name] = Fr(mant, 100) * Fr(10) ** e
    return Auxiliary(**vals)
