"""Bad specs are named errors that point at the offending line; good ones parse to exact conditions."""

from __future__ import annotations

from fractions import Fraction

import pytest

from stabcheck.model.spec import (
    DirectionError,
    MissingStrictnessError,
    SpecStructureError,
    UnknownSymbolError,
    UnsafeExpressionError,
    VanishingDivisionError,
    parse_spec,
    unparse,
)

BASE = """\
[spec]
name = "toy"

[parameters]
a = "positive"
b = "real"

[presets.one]
a = "2"
b = "-1/3"

[unknowns]
x = { upper = "10" }
y = {}

[constants]
pi = { lower = "3.14", upper = "3.15", use = "lower" }

[definitions]
g = "x*y/a"

[[conditions]]
name = "c1"
equation = "(1)"
expr = "g - 1 > 0"
source = "g > 1"

[[conditions]]
name = "c2"
equation = "(2)"
expr = "pi*x - y >= 0"
source = "pi x >= y"
"""


def line_of(text: str, needle: str) -> int:
    return next(i for i, line in enumerate(text.splitlines(), start=1) if needle in line)


def test_the_base_spec_parses_and_evaluates_exactly() -> None:
    spec = parse_spec(BASE, "toy.toml")
    inst = spec.mode().instantiate(spec.parameter_values())
    assert unparse(inst.conditions["c1"]) == "x * y / 2 - 1"
    check = inst.check({"x": Fraction(3), "y": Fraction(1)})
    assert check.raw == {"c1": Fraction(1, 2), "c2": Fraction(314, 100) * 3 - 1}
    assert check.ok


@pytest.mark.parametrize("old, new, error, needle", [
    ('expr = "g - 1 > 0"', 'expr = "g - z > 0"', UnknownSymbolError, 'expr = "g - z > 0"'),
    ('g = "x*y/a"', 'g = "x*yy/a"', UnknownSymbolError, 'g = "x*yy/a"'),
    ('expr = "g - 1 > 0"', 'expr = "__import__(\'os\').getcwd() > 0"', UnsafeExpressionError, "__import__"),
    ('expr = "g - 1 > 0"', 'expr = "x.real > 0"', UnsafeExpressionError, "x.real"),
    ('expr = "g - 1 > 0"', 'expr = "(lambda: 1)() > 0"', UnsafeExpressionError, "lambda"),
    ('expr = "g - 1 > 0"', 'expr = "x**y > 0"', UnsafeExpressionError, "x**y"),
    ('expr = "g - 1 > 0"', 'expr = "sqrt(x) > 0"', UnsafeExpressionError, "sqrt(x)"),
    ('expr = "g - 1 > 0"', 'expr = "0 < x < 1"', UnsafeExpressionError, "0 < x < 1"),
    ('expr = "g - 1 > 0"', 'expr = "g - 1"', MissingStrictnessError, 'expr = "g - 1"'),
    ('g = "x*y/a"', 'g = "x*y/(a - x)"', VanishingDivisionError, 'g = "x*y/(a - x)"'),
    ('g = "x*y/a"', 'g = "x/b"', VanishingDivisionError, 'g = "x/b"'),
    ('expr = "pi*x - y >= 0"', 'expr = "y - pi*x >= 0"', DirectionError, 'pi = { lower'),
    ('expr = "pi*x - y >= 0"', 'expr = "abs(pi - y) >= 0"', DirectionError, 'pi = { lower'),
    ('g = "x*y/a"', 'g = "h"\nh = "g"', SpecStructureError, 'g = "h"'),
    ('b = "-1/3"', 'b = "-1/3"\nc = "1"', UnknownSymbolError, 'c = "1"'),
])
def test_bad_specs_are_named_errors_with_the_line(old: str, new: str, error: type, needle: str) -> None:
    assert old in BASE
    text = BASE.replace(old, new, 1)
    with pytest.raises(error) as info:
        parse_spec(text, "toy.toml")
    assert info.value.line == line_of(text, needle), str(info.value)
    assert str(info.value).startswith(f"toy.toml:{info.value.line}: {error.kind}:")


def test_a_direction_that_the_conditions_support_is_accepted_and_uses_that_bound() -> None:
    text = BASE.replace('expr = "pi*x - y >= 0"', 'expr = "y - pi*x >= 0"').replace('use = "lower"', 'use = "upper"')
    spec = parse_spec(text)
    assert spec.mode().constants == {"pi": Fraction(315, 100)}


def test_relations_less_than_are_turned_around_and_a_contradicting_relation_is_refused() -> None:
    text = BASE.replace('expr = "g - 1 > 0"', 'expr = "1 - g < 0"')
    inst = parse_spec(text).mode().instantiate({"a": 2, "b": 0})
    assert inst.check({"x": 3, "y": 1}).raw["c1"] == Fraction(1, 2)
    bad = BASE.replace('expr = "g - 1 > 0"', 'expr = "g - 1 > 0"\nrelation = ">="')
    with pytest.raises(MissingStrictnessError):
        parse_spec(bad)


def test_parameters_outside_their_domain_and_points_outside_the_bounds_are_refused() -> None:
    spec = parse_spec(BASE)
    with pytest.raises(ValueError, match="out of range"):
        spec.mode().instantiate({"a": 0, "b": 1})
    inst = spec.mode().instantiate({"a": 1, "b": 1})
    with pytest.raises(ValueError, match="outside its domain"):
        inst.check({"x": 11, "y": 1})
    with pytest.raises(ValueError, match="unknown parameter"):
        spec.parameter_values("one", {"q": 1})
