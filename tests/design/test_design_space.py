"""The search space: log-scaled coordinates, rounding, and named errors for a bad --free or --bounds."""

from __future__ import annotations

import math
from fractions import Fraction

import pytest
from hypothesis import given
from hypothesis import strategies as st

from stabcheck.design.space import (
    DEFAULT_OMEGA_X_BOUNDS,
    SIGNIFICANT_DIGITS,
    SearchSpace,
    parse_bounds,
    parse_free,
    round_gain,
)
from stabcheck.model.params import PAPER_GAINS, ParameterError

SPACE = SearchSpace.around(PAPER_GAINS, ("k1", "k3", "omega_x"))


@pytest.mark.parametrize(("text", "named"), [
    ("k1,kappa1", "'kappa1' is not a free gain"),
    ("k1,uM", "uM and B are part of the problem"),
    ("k1,k1", "named twice"),
    ("", "comma-separated"),
    ("k1,,k2", "comma-separated"),
])
def test_bad_free_is_a_named_error(text: str, named: str) -> None:
    with pytest.raises(ParameterError, match=named):
        parse_free(text)


@pytest.mark.parametrize(("items", "named"), [
    (["k1=2:1"], "need 0 < LO < HI"),
    (["k1=-1:1"], "need 0 < LO < HI"),
    (["k1=0:1"], "need 0 < LO < HI"),
    (["k1=1"], "expected NAME=LO:HI"),
    (["k1=a:b"], "must be numbers"),
    (["k1=1:nan"], "need 0 < LO < HI"),
    (["kappa1=1:2"], "'kappa1' is not a free gain"),
    (["k1=1:2", "k1=1:3"], "given twice"),
])
def test_bad_bound_is_a_named_error(items: list[str], named: str) -> None:
    with pytest.raises(ParameterError, match=named):
        parse_bounds(items)


def test_bounds_outside_the_range_or_not_free_are_named() -> None:
    with pytest.raises(ParameterError, match=r"k1=1e-12:1: must lie within k1's allowed range"):
        SearchSpace(("k1",), ((1e-12, 1.0),))
    with pytest.raises(ParameterError, match="'k2' is not among the --free gains"):
        SearchSpace.around(PAPER_GAINS, ("k1",), {"k2": (1.0, 2.0)})
    with pytest.raises(ParameterError, match="agree to 6 significant digits"):
        SearchSpace(("k1",), ((1.0, 1.0000001),))


def test_default_box() -> None:
    assert SPACE.bounds[0] == (0.03, 300.0) and SPACE.bounds[1] == (0.065, 650.0)
    assert SPACE.bounds[2] == DEFAULT_OMEGA_X_BOUNDS


@given(st.lists(st.floats(0.0, 1.0), min_size=3, max_size=3))
def test_values_are_rounded_gains_in_the_box_and_exact_decimals(unit: list[float]) -> None:
    values = SPACE.values(unit)
    assert SPACE.contains(values)
    for name, value in values.items():
        assert round_gain(value) == value
        assert len(f"{value:.{SIGNIFICANT_DIGITS - 1}e}".split("e")[0].replace(".", "")) == SIGNIFICANT_DIGITS
        # the rational the checker reads from the TOML float is the one the search certified
        assert SPACE.gains(PAPER_GAINS, values).as_fractions()[name] == Fraction(repr(value))
    back = SPACE.unit(values)
    # log coordinates round-trip to the rounding (6 digits: relative 5e-6 of the value)
    for (lo, hi), u, b in zip(SPACE.bounds, unit, back, strict=True):
        assert abs(u - b) <= 5e-6 / math.log(hi / lo) + 1e-12


def test_corners_map_to_the_bounds() -> None:
    assert SPACE.values([0, 0, 0]) == {"k1": 0.03, "k3": 0.065, "omega_x": 1e-8}
    assert SPACE.values([1, 1, 1]) == {"k1": 300.0, "k3": 650.0, "omega_x": 100.0}
