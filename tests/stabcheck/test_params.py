"""Parameters: exact conversion of user input, validation, JSON entries, positive normalisation."""

from __future__ import annotations

from fractions import Fraction as Fr

import pytest
from _sc_independent import MODES3, aux_points, gains, plants
from hypothesis import given
from hypothesis import strategies as st

from stabcheck.model.conditions import CONDITIONS, condition_set
from stabcheck.model.params import (
    PAPER_GAINS,
    PAPER_PLANT,
    Auxiliary,
    Gains,
    ParameterError,
    parse_assignment,
    rational_entry,
    to_fraction,
)


def test_decimal_inputs_are_exact():
    assert to_fraction("x", 0.12) == Fr(3, 25)
    assert to_fraction("x", "0.12") == Fr(3, 25)
    assert to_fraction("x", "3/25") == Fr(3, 25)
    assert to_fraction("x", "1e-3") == Fr(1, 1000)
    assert to_fraction("x", 1e-3) == Fr(1, 1000)
    assert to_fraction("x", " 6.5 ") == Fr(13, 2)
    assert PAPER_GAINS.B == Fr(3, 25) and PAPER_PLANT.c == Fr(1, 2) and PAPER_GAINS.k3 == Fr(13, 2)


@pytest.mark.parametrize("bad", [True, None, [1], float("nan"), float("inf"), "nan", "-inf", "1/0", "", "x"])
def test_non_numbers_rejected(bad):
    with pytest.raises(ParameterError, match="^k1"):
        to_fraction("k1", bad)
    with pytest.raises(ParameterError, match=r"k1.*must be a finite number > 0"):
        PAPER_GAINS.replace(k1=bad)


def test_ranges():
    with pytest.raises(ParameterError, match=r"s = 0 \(0\) is out of range: string length s \[m\] must be > 0"):
        PAPER_PLANT.replace(s=0)
    assert PAPER_PLANT.replace(c=0).c == 0 and PAPER_PLANT.replace(D=0).D == 0
    with pytest.raises(ParameterError, match=r"c = -1/10 .* must be >= 0"):
        PAPER_PLANT.replace(c="-0.1")
    for name in ("zeta", "beta", "chi1", "chi2", "chi3", "chi4"):
        values = dict(zeta=1, beta=1, chi1=1, chi2=1, chi3=1, chi4=1)
        values[name] = 0
        with pytest.raises(ParameterError, match=f"^{name} = 0"):
            Auxiliary(**values)


def test_frozen_and_replace_revalidates():
    with pytest.raises(AttributeError):
        PAPER_GAINS.k1 = 2  # type: ignore[misc]
    g = PAPER_GAINS.replace(k1="1.5")
    assert g.k1 == Fr(3, 2) and PAPER_GAINS.k1 == 3 and isinstance(g, Gains)


def test_rational_entry_and_parse_assignment():
    assert rational_entry(Fr(3)) == {"exact": "3/1", "float": 3.0}
    assert rational_entry(Fr(-1, 3))["exact"] == "-1/3"
    assert parse_assignment(" k1 = 1.5 ") == ("k1", "1.5")
    assert parse_assignment("k1=a=b") == ("k1", "a=b")


@given(st.fractions(min_value=Fr(1, 10 ** 6), max_value=10 ** 6))
def test_fraction_round_trip(x):
    assert to_fraction("x", x) == x
    assert to_fraction("x", str(x)) == x
    assert to_fraction("x", f"{x.numerator}/{x.denominator}") == x


@given(MODES3, plants(), gains(), aux_points(), st.booleans())
def test_every_normalising_scale_is_positive(mode, plant, g, aux, zero_damping):
    """Normalisation never changes a verdict: every scale is > 0 (also with c = 0)."""
    if zero_damping:
        plant = plant.replace(c=0)
    for exact in (True, False):
        v = condition_set(mode).values(plant, g, aux, exact=exact)
        for c in CONDITIONS:
            assert c.scale(v) > 0, c.name
            assert (c.slack(v) > 0) == (c.raw(v) > 0) and (c.slack(v) >= 0) == (c.raw(v) >= 0)
