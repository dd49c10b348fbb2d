"""Condition specs: a theorem's scalar gain conditions read from a declarative TOML file.

A spec lists the unknowns (always > 0, optionally bounded), the parameters
with their domains and presets (exact rationals), constants such as pi given
by rational bounds, named definitions, and the conditions, each with its
equation number, strictness and source text; modes (printed, corrected, ...)
are variants of one file.  The format is documented in ``docs/specs.md``.

Expressions are parsed with :mod:`ast` against a whitelist (numbers, names,
``+ - * /``, integer powers ``**`` or ``^``, ``abs``, ``max``, ``min``;
``sqrt`` only in *choices*, see below) and never evaluated by Python.  Every
value is an exact :class:`fractions.Fraction`.

Checks made when a spec is read, each a named :class:`SpecError` with the line:

* :class:`UnknownSymbolError` -- a name that is no parameter, unknown, constant,
  definition or choice;
* :class:`UnsafeExpressionError` -- anything outside the whitelist;
* :class:`MissingStrictnessError` -- a condition without ``>``/``>=``;
* :class:`VanishingDivisionError` -- a denominator (or the base of a negative
  power) that a sign analysis on the declared domains cannot show to be
  nonzero; the analysis is conservative: it knows the sign of every unknown
  (> 0), of every parameter (its domain) and follows ``+ - * /``, powers,
  ``abs``, ``max`` and ``min``, so ``T - m`` is rejected even where T > m in
  practice (declare the difference as a parameter of its own, or rewrite);
* :class:`DirectionError` -- a constant used without a declared bound, or with a
  bound that does not keep the set sound: with ``use = "lower"`` every
  condition must be nondecreasing in the constant (a monotonicity analysis on
  the same sign information), so that meeting it at the lower bound implies
  meeting it at the true value;
* :class:`SpecStructureError` -- anything else (a cycle of definitions, a missing
  table, a preset value outside its domain, ...).

Choices are numbers a proof may pick freely (e.g. a Young weight nu > 0): any
positive value keeps the conditions valid, so they are computed in floating
point (``sqrt`` allowed) and rounded to the nearest rational with denominator
at most ``CHOICE_DENOMINATOR``; from then on they are exact.
"""

from __future__ import annotations

import ast
import difflib
import itertools
import random
import re
import tomllib
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass, field
from fractions import Fraction
from functools import cached_property
from pathlib import Path
from typing import Any

import sympy as sp

from stabcheck.model.conditions import BY_NAME, CONDITION_NAMES, ConditionSet, ConditionValues, Values
from stabcheck.model.params import (
    AUX_FIELDS,
    GAIN_FIELDS,
    PLANT_FIELDS,
    Gains,
    ParameterError,
    Plant,
    rational_entry,
    to_fraction,
)

#: choices are rounded to a rational with at most this denominator
CHOICE_DENOMINATOR = 10 ** 6
#: largest |exponent| of an integer power (keeps the polynomial degrees of the SMT encoding small)
MAX_EXPONENT = 16
DOMAINS = ("positive", "nonnegative", "real")
RELATIONS = (">", ">=", "<", "<=")
FUNCTIONS = ("abs", "max", "min")
CHOICE_FUNCTIONS = FUNCTIONS + ("sqrt",)
SPEC_DIR = Path(__file__).resolve().parent.parent / "specs"


# --- errors ----------------------------------------------------------------------------

class SpecError(ValueError):
    """A spec file is malformed; ``line`` is the 1-based line of the offending entry (or None)."""

    kind = "spec error"

    def __init__(self, message: str, file: str = "<spec>", line: int | None = None) -> None:
        self.message, self.file, self.line = message, file, line
        where = f"{file}:{line}" if line is not None else file
        super().__init__(f"{where}: {self.kind}: {message}")


class UnknownSymbolError(SpecError):
    kind = "unknown symbol"


class UnsafeExpressionError(SpecError):
    kind = "unsafe expression"


class MissingStrictnessError(SpecError):
    kind = "missing strictness"


class VanishingDivisionError(SpecError):
    kind = "division that can vanish"


class DirectionError(SpecError):
    kind = "constant direction"


class SpecStructureError(SpecError):
    kind = "bad spec"


# --- expressions -----------------------------------------------------------------------

@dataclass(frozen=True)
class Num:
    value: Fraction


@dataclass(frozen=True)
class Sym:
    name: str


@dataclass(frozen=True)
class Neg:
    arg: Node


@dataclass(frozen=True)
class Bin:
    op: str          # one of + - * /
    left: Node
    right: Node


@dataclass(frozen=True)
class Pow:
    base: Node
    exponent: int


@dataclass(frozen=True)
class Call:
    fn: str          # abs, max, min (sqrt only in choices)
    args: tuple[Node, ...]


Node = Num | Sym | Neg | Bin | Pow | Call
_BINOPS = {ast.Add: "+", ast.Sub: "-", ast.Mult: "*", ast.Div: "/"}
_COMPARE = {ast.Gt: ">", ast.GtE: ">=", ast.Lt: "<", ast.LtE: "<="}


def _reject(what: str, err: Callable[..., SpecError]) -> SpecError:
    return err(f"{what} is not allowed; expressions use numbers, names, + - * /, integer powers "
               f"(** or ^), {', '.join(FUNCTIONS)}")


def _convert(node: ast.AST, err: Callable[..., SpecError], functions: tuple[str, ...]) -> Node:
    if isinstance(node, ast.Constant):
        if isinstance(node.value, bool) or not isinstance(node.value, int | float):
            raise _reject(f"the literal {node.value!r}", err)
        return Num(to_fraction("literal", node.value))
    if isinstance(node, ast.Name):
        return Sym(node.id)
    if isinstance(node, ast.UnaryOp) and isinstance(node.op, ast.USub | ast.UAdd):
        inner = _convert(node.operand, err, functions)
        return Neg(inner) if isinstance(node.op, ast.USub) else inner
    if isinstance(node, ast.BinOp) and type(node.op) in _BINOPS:
        return Bin(_BINOPS[type(node.op)], _convert(node.left, err, functions),
                   _convert(node.right, err, functions))
    if isinstance(node, ast.BinOp) and isinstance(node.op, ast.Pow):
        exponent = _convert(node.right, err, functions)
        value = _fold_number(exponent)
        if value is None or value.denominator != 1:
            raise err(f"the exponent {unparse(exponent)} must be an integer literal "
                      "(no fractional powers: the arithmetic is exact)")
        if abs(value) > MAX_EXPONENT:
            raise err(f"the exponent {value} exceeds {MAX_EXPONENT} in absolute value")
        return Pow(_convert(node.left, err, functions), int(value))
    if isinstance(node, ast.Call):
        name = node.func.id if isinstance(node.func, ast.Name) else None
        if name not in functions or node.keywords:
            shown = name or ast.unparse(node.func)
            extra = " (sqrt is allowed only in [choices]: the conditions are exact)" if name == "sqrt" else ""
            raise err(f"the call {shown}(...) is not allowed: functions are {', '.join(functions)}{extra}")
        args = tuple(_convert(a, err, functions) for a in node.args)
        if name in ("abs", "sqrt") and len(args) != 1:
            raise err(f"{name} takes one argument, got {len(args)}")
        if name in ("max", "min") and len(args) < 2:
            raise err(f"{name} takes at least two arguments, got {len(args)}")
        return Call(name, args)
    raise _reject(f"{type(node).__name__} ({ast.unparse(node)!r})", err)


def _parse_tree(text: str, err: Callable[..., SpecError]) -> ast.AST:
    if not isinstance(text, str) or not text.strip():
        raise SpecStructureError("an expression must be a non-empty string")
    try:
        return ast.parse(text.replace("^", "**").strip(), mode="eval").body
    except SyntaxError as exc:
        raise err(f"cannot parse {text!r}: {exc.msg}") from None


def parse_expression(text: str, err: Callable[..., SpecError] = UnsafeExpressionError,
                     functions: tuple[str, ...] = FUNCTIONS) -> Node:
    """Parse one expression of the whitelisted grammar (``^`` is read as a power)."""
    tree = _parse_tree(text, err)
    if isinstance(tree, ast.Compare):
        raise err(f"{text!r} is a comparison; only a condition may contain one")
    return _convert(tree, err, functions)


def parse_condition(text: str, err: Callable[..., SpecError] = UnsafeExpressionError
                    ) -> tuple[Node, str | None]:
    """``A > B`` (or >=, <, <=) -> (A - B or B - A, relation); a bare expression -> (it, None)."""
    tree = _parse_tree(text, err)
    if isinstance(tree, ast.Compare):
        if len(tree.ops) != 1:
            raise err(f"{text!r} chains comparisons; write one comparison per condition "
                      "(for 0 < x < 1 with x > 0 on the domain, write 1 - x > 0)")
        op = type(tree.ops[0])
        if op not in _COMPARE:
            raise err(f"{text!r}: the relation must be one of {', '.join(RELATIONS)}")
        left = _convert(tree.left, err, FUNCTIONS)
        right = _convert(tree.comparators[0], err, FUNCTIONS)
        rel = _COMPARE[op]
        return _difference(left, right) if rel in (">", ">=") else _difference(right, left), \
            (">" if rel in (">", "<") else ">=")
    return _convert(tree, err, FUNCTIONS), None


def _difference(a: Node, b: Node) -> Node:
    return a if b == Num(Fraction(0)) else Bin("-", a, b)


_PRECEDENCE = {"+": 1, "-": 1, "*": 2, "/": 2}


def unparse(node: Node, parent: int = 0) -> str:
    """The expression as text in the spec grammar."""
    if isinstance(node, Num):
        v = node.value
        text = str(v.numerator) if v.denominator == 1 else f"{v.numerator}/{v.denominator}"
        return f"({text})" if parent and (v < 0 or v.denominator != 1) else text
    if isinstance(node, Sym):
        return node.name
    if isinstance(node, Neg):
        return f"-{unparse(node.arg, 3)}" if parent < 3 else f"(-{unparse(node.arg, 3)})"
    if isinstance(node, Bin):
        p = _PRECEDENCE[node.op]
        text = f"{unparse(node.left, p)} {node.op} {unparse(node.right, p + 1)}"
        return f"({text})" if p < parent else text
    if isinstance(node, Pow):
        return f"{unparse(node.base, 4)}^{node.exponent}"
    return f"{node.fn}({', '.join(unparse(a) for a in node.args)})"


def symbols(node: Node) -> set[str]:
    """The names an expression mentions."""
    if isinstance(node, Sym):
        return {node.name}
    if isinstance(node, Num):
        return set()
    return set().union(*(symbols(c) for c in children(node)))


def children(node: Node) -> tuple[Node, ...]:
    if isinstance(node, Neg):
        return (node.arg,)
    if isinstance(node, Bin):
        return (node.left, node.right)
    if isinstance(node, Pow):
        return (node.base,)
    if isinstance(node, Call):
        return node.args
    return ()


#: the functions in exact (or float) arithmetic; sqrt, in choices only, in floating point
NUMERIC_FUNCTIONS: dict[str, Callable[..., Any]] = {"abs": abs, "max": max, "min": min, "sqrt": lambda x: x ** 0.5}
#: the same functions on sympy expressions
SYMPY_FUNCTIONS: dict[str, Callable[..., Any]] = {"abs": sp.Abs, "max": sp.Max, "min": sp.Min, "sqrt": sp.sqrt}


def evaluate(node: Node, value: Callable[[str], Any], number: Callable[[Fraction], Any] | None = None,
             functions: Mapping[str, Callable[..., Any]] = NUMERIC_FUNCTIONS) -> Any:
    """The value of ``node`` with ``value(name)`` for each name (exact with Fractions).

    ``number`` converts each literal (default: the Fraction itself) and ``functions`` gives the
    meaning of abs, max, min and sqrt (default :data:`NUMERIC_FUNCTIONS`); with
    :data:`SYMPY_FUNCTIONS` and sympy symbols the value is a sympy expression.
    """
    if isinstance(node, Num):
        return node.value if number is None else number(node.value)
    if isinstance(node, Sym):
        return value(node.name)
    if isinstance(node, Neg):
        return -evaluate(node.arg, value, number, functions)
    if isinstance(node, Bin):
        a, b = evaluate(node.left, value, number, functions), evaluate(node.right, value, number, functions)
        if node.op == "+":
            return a + b
        if node.op == "-":
            return a - b
        if node.op == "*":
            return a * b
        return a / b
    if isinstance(node, Pow):
        return evaluate(node.base, value, number, functions) ** node.exponent
    return functions[node.fn](*(evaluate(a, value, number, functions) for a in node.args))


def _fold_number(node: Node) -> Fraction | None:
    try:
        return Fraction(evaluate(node, _no_symbol))
    except (LookupError, ZeroDivisionError):
        return None


def _no_symbol(name: str) -> Any:
    raise LookupError(name)


def substitute(node: Node, replace: Callable[[str], Node | None]) -> Node:
    """``node`` with each name replaced by ``replace(name)`` (kept where that is None)."""
    if isinstance(node, Num):
        return node
    if isinstance(node, Sym):
        new = replace(node.name)
        return node if new is None else new
    if isinstance(node, Neg):
        return Neg(substitute(node.arg, replace))
    if isinstance(node, Bin):
        return Bin(node.op, substitute(node.left, replace), substitute(node.right, replace))
    if isinstance(node, Pow):
        return Pow(substitute(node.base, replace), node.exponent)
    return Call(node.fn, tuple(substitute(a, replace) for a in node.args))


def fold(node: Node) -> Node:
    """Evaluate every subexpression without names exactly (a zero denominator raises ZeroDivisionError)."""
    if isinstance(node, Num | Sym):
        return node
    if isinstance(node, Neg):
        inner = fold(node.arg)
        return Num(-inner.value) if isinstance(inner, Num) else Neg(inner)
    if isinstance(node, Bin):
        a, b = fold(node.left), fold(node.right)
        if isinstance(a, Num) and isinstance(b, Num):
            return Num(evaluate(Bin(node.op, a, b), _no_symbol))
        return Bin(node.op, a, b)
    if isinstance(node, Pow):
        base = fold(node.base)
        return Num(base.value ** node.exponent) if isinstance(base, Num) else Pow(base, node.exponent)
    args = tuple(fold(a) for a in node.args)
    if all(isinstance(a, Num) for a in args):
        return Num(evaluate(Call(node.fn, args), _no_symbol))
    return Call(node.fn, args)


# --- sign and monotonicity analysis ----------------------------------------------------

Signs = frozenset[int]   # the possible signs of a value: a subset of {-1, 0, 1}
ANY: Signs = frozenset({-1, 0, 1})
POS: Signs = frozenset({1})
NONNEG: Signs = frozenset({0, 1})
DOMAIN_SIGNS: dict[str, Signs] = {"positive": POS, "nonnegative": NONNEG, "real": ANY}


def _sign_of(x: Fraction) -> int:
    return (x > 0) - (x < 0)


def sign_set(node: Node, sign_of_name: Callable[[str], Signs]) -> Signs:
    """The signs ``node`` can take on the domain (a sound over-approximation)."""
    if isinstance(node, Num):
        return frozenset({_sign_of(node.value)})
    if isinstance(node, Sym):
        return sign_of_name(node.name)
    if isinstance(node, Neg):
        return frozenset(-s for s in sign_set(node.arg, sign_of_name))
    if isinstance(node, Bin):
        a, b = sign_set(node.left, sign_of_name), sign_set(node.right, sign_of_name)
        if node.op == "-":
            b = frozenset(-s for s in b)
        if node.op in "+-":
            return _sum_signs(a, b)
        return frozenset(x * y for x in a for y in b)   # * and / (the divisor excludes 0)
    if isinstance(node, Pow):
        base = sign_set(node.base, sign_of_name)
        if node.exponent == 0:
            return POS
        if node.exponent % 2 == 0:
            return frozenset(abs(s) for s in base)
        return base
    args = [sign_set(a, sign_of_name) for a in node.args]
    if node.fn == "abs":
        return frozenset(abs(s) for s in args[0])
    if node.fn == "sqrt":
        return frozenset(s for s in args[0] if s >= 0)
    pick = max if node.fn == "max" else min
    return frozenset(pick(combo) for combo in itertools.product(*args))


def _sum_signs(a: Signs, b: Signs) -> Signs:
    if a <= NONNEG and b <= NONNEG:
        return POS if (a == POS or b == POS) else (a | b)
    na, nb = frozenset(-s for s in a), frozenset(-s for s in b)
    if na <= NONNEG and nb <= NONNEG:
        return frozenset(-s for s in _sum_signs(na, nb))
    return ANY


def vanishing_divisors(node: Node, sign_of_name: Callable[[str], Signs]) -> list[Node]:
    """Every denominator (or base of a negative power) in ``node`` that may be 0 on the domain."""
    found: list[Node] = []

    def walk(n: Node) -> None:
        for c in children(n):
            walk(c)
        if isinstance(n, Bin) and n.op == "/" and 0 in sign_set(n.right, sign_of_name):
            found.append(n.right)
        if isinstance(n, Pow) and n.exponent < 0 and 0 in sign_set(n.base, sign_of_name):
            found.append(n.base)

    walk(node)
    return found


def monotonicity(node: Node, name: str, sign_of_name: Callable[[str], Signs]) -> int | None:
    """+1 if ``node`` is nondecreasing in ``name`` on the domain, -1 nonincreasing, 0 independent,
    None if the analysis cannot tell (a sound, conservative rule set)."""
    if name not in symbols(node):
        return 0
    if isinstance(node, Sym):
        return 1
    if isinstance(node, Neg):
        m = monotonicity(node.arg, name, sign_of_name)
        return None if m is None else -m
    if isinstance(node, Bin):
        a = monotonicity(node.left, name, sign_of_name)
        b = monotonicity(node.right, name, sign_of_name)
        if a is None or b is None:
            return None
        if node.op in "+-":
            return _combine(a, b if node.op == "+" else -b)
        sa = sign_set(node.left, sign_of_name)
        sb = sign_set(node.right, sign_of_name)
        if node.op == "/":  # a * (1/b): 1/x is decreasing on each half line, and the sign of b is fixed
            if not (sb <= POS or sb <= frozenset({-1})):
                return None
            b = -b
        return _product_monotonicity(a, sa, b, sb)
    if isinstance(node, Pow):
        m = monotonicity(node.base, name, sign_of_name)
        base = sign_set(node.base, sign_of_name)
        if m is None:
            return None
        n = node.exponent
        if base <= POS or (base <= NONNEG and n > 0):
            return m * (1 if n > 0 else -1)
        if base <= frozenset({-1}) or (base <= frozenset({-1, 0}) and n > 0):
            return m * (1 if n > 0 else -1) * (1 if (n - 1) % 2 == 0 else -1)
        return None
    assert isinstance(node, Call)
    ms = [monotonicity(a, name, sign_of_name) for a in node.args]
    if any(m is None for m in ms):
        return None
    if node.fn == "abs":
        s = sign_set(node.args[0], sign_of_name)
        if s <= NONNEG:
            return ms[0]
        if s <= frozenset({-1, 0}):
            return None if ms[0] is None else -ms[0]
        return None
    out: int | None = 0
    for m in ms:
        out = _combine(out, m)
        if out is None:
            return None
    return out


def _combine(a: int | None, b: int | None) -> int | None:
    if a is None or b is None:
        return None
    if a == 0 or b == 0 or a == b:
        return a or b
    return None


def _scaled_monotonicity(d: int, signs: Signs) -> int | None:
    """The monotonicity of f' g, f of monotonicity ``d`` and g of these signs (0 where d = 0; None: unknown)."""
    if not d:
        return 0
    if signs <= NONNEG:
        return d
    if signs <= frozenset({-1, 0}):
        return -d
    return None


def _product_monotonicity(a: int, sa: Signs, b: int, sb: Signs) -> int | None:
    # d(fg) = f' g + f g'
    first, second = _scaled_monotonicity(a, sb), _scaled_monotonicity(b, sa)
    if first is None or second is None:
        return None
    return _combine(first, second)


# --- line numbers in the TOML text -----------------------------------------------------

_HEADER = re.compile(r"^\s*(\[\[?)\s*([^\]]+?)\s*\]\]?\s*(#.*)?$")
_KEY = re.compile(r"""^\s*("[^"]*"|'[^']*'|[A-Za-z0-9_\-]+)\s*=""")
_INLINE_KEY = re.compile(r"""[{,]\s*("[^"]*"|'[^']*'|[A-Za-z0-9_\-]+)\s*=""")


def _unquote(key: str) -> str:
    return key[1:-1] if key[:1] in "\"'" else key


class _Lines:
    """Where each table, array element and key of a TOML text starts (best effort, for messages)."""

    def __init__(self, text: str) -> None:
        self.where: dict[tuple[Any, ...], int] = {}
        counts: dict[tuple[str, ...], int] = {}
        path: tuple[Any, ...] = ()
        for number, line in enumerate(text.splitlines(), start=1):
            header = _HEADER.match(line)
            if header and "=" not in line.split("]")[0]:
                parts = tuple(_unquote(p.strip()) for p in header.group(2).split("."))
                if header.group(1) == "[[":
                    index = counts.get(parts, 0)
                    counts[parts] = index + 1
                    path = parts + (index,)
                else:
                    path = parts
                self.where.setdefault(path, number)
                continue
            key = _KEY.match(line)
            if key:
                k = _unquote(key.group(1))
                self.where.setdefault(path + (k,), number)
                rest = line[key.end():]
                for inner in _INLINE_KEY.finditer(rest):
                    self.where.setdefault(path + (k, _unquote(inner.group(1))), number)

    def line(self, *path: Any) -> int | None:
        while path:
            if path in self.where:
                return self.where[path]
            path = path[:-1]
        return None


# --- the spec objects ------------------------------------------------------------------

@dataclass(frozen=True)
class ParameterDecl:
    """A known number of the problem (plant or gain), with its domain."""

    name: str
    domain: str
    doc: str = ""


@dataclass(frozen=True)
class UnknownDecl:
    """A searched number: always > 0, optionally ``lower <= x <= upper``."""

    name: str
    lower: Fraction | None = None
    upper: Fraction | None = None
    doc: str = ""


@dataclass(frozen=True)
class ConstantDecl:
    """A real constant known by rational bounds: lower < value < upper."""

    name: str
    lower: Fraction
    upper: Fraction
    doc: str = ""


@dataclass(frozen=True)
class SpecCondition:
    """One condition ``raw > 0`` (strict) or ``raw >= 0``, with its provenance."""

    name: str
    equation: str
    strict: bool
    expr: Node                 # raw, in terms of parameters, unknowns, constants, definitions
    text: str                  # as written in the spec
    source: str                # the paper's wording
    scale: Node | None = None  # optional positive normaliser of the slack
    line: int | None = None

    @property
    def relation(self) -> str:
        return ">" if self.strict else ">="

    def to_dict(self) -> dict[str, Any]:
        return {"name": self.name, "equation": self.equation, "relation": self.relation,
                "expression": unparse(self.expr), "source": self.source, "line": self.line}


@dataclass(frozen=True)
class SpecPointCheck(ConditionValues):
    """Every condition of a spec evaluated exactly at one rational point (its unknowns and parameters)."""

    point: dict[str, Fraction]

    def to_dict(self) -> dict[str, Any]:
        return {"point": {k: rational_entry(v) for k, v in self.point.items()},
                "raw": {k: rational_entry(v) for k, v in self.raw.items()},
                "slacks": {k: rational_entry(v) for k, v in self.slacks.items()},
                "holds": dict(self.holds), "ok": self.ok}


@dataclass(frozen=True, eq=False)
class SpecConditionSet:
    """One mode of a spec: the conditions with every definition, constant bound and choice resolved."""

    spec: str
    name: str
    summary: str
    changes: tuple[str, ...]
    parameters: tuple[ParameterDecl, ...]
    unknowns: tuple[UnknownDecl, ...]
    constants: dict[str, Fraction]          # the bound used for each constant this mode needs
    constant_use: dict[str, str]            # "lower" | "upper"
    definitions: tuple[tuple[str, Node], ...]   # in dependency order
    choices: tuple[tuple[str, Node], ...]
    conditions: tuple[SpecCondition, ...]
    order: tuple[str, ...] = ()             # definitions and choices, dependencies first
    file: str = "<spec>"

    @property
    def condition_names(self) -> tuple[str, ...]:
        return tuple(c.name for c in self.conditions)

    @property
    def unknown_names(self) -> tuple[str, ...]:
        return tuple(u.name for u in self.unknowns)

    def condition(self, name: str) -> SpecCondition:
        for c in self.conditions:
            if c.name == name:
                return c
        raise KeyError(f"no condition {name!r} in {self.spec}:{self.name}; "
                       f"conditions: {', '.join(self.condition_names)}")

    def instantiate(self, parameters: Mapping[str, Any]) -> SpecInstance:
        """The conditions at given parameter values: every name except the unknowns folded exactly."""
        values: dict[str, Fraction] = {}
        for p in self.parameters:
            if p.name not in parameters:
                raise ParameterError(f"{self.spec}: parameter {p.name!r} has no value "
                                     "(give it in a preset or with --set)")
            x = to_fraction(p.name, parameters[p.name])
            if not _in_domain(x, p.domain):
                raise ParameterError(f"{p.name} = {x} ({float(x):g}) is out of range: "
                                     f"{p.doc or p.name} must be {p.domain}")
            values[p.name] = x
        extra = set(parameters) - set(values)
        if extra:
            raise ParameterError(f"{self.spec}: unknown parameters {sorted(extra)}; "
                                 f"known: {', '.join(p.name for p in self.parameters)}")
        numbers, exprs = self.resolve({**values, **self.constants})
        unknown = set(self.unknown_names)

        def known(n: str) -> Node | None:
            return Num(numbers[n]) if n in numbers else exprs.get(n)

        conditions = {}
        for c in self.conditions:
            conditions[c.name] = fold(substitute(c.expr, known))
            assert symbols(conditions[c.name]) <= unknown, (c.name, symbols(conditions[c.name]))
        scales = {c.name: fold(substitute(c.scale, known))
                  for c in self.conditions if c.scale is not None}
        return SpecInstance(self, values, numbers, conditions, scales)

    @cached_property
    def paper_family(self) -> bool:
        """True iff this mode is conditions (44)-(51) and Lemma 3 of the paper with its own (C, y, omega).

        Decided symbolically (sympy): the nine conditions, with the same names and
        strictness, equal the hand-coded table of :mod:`stabcheck.model.conditions`
        with C, y, omega as symbols; C and omega depend on the plant only, y on
        nothing.  Lemma 3 is accepted in either exact form, ``zeta - omega beta``
        or ``min(omega beta, zeta - omega beta)``: omega beta > 0 on the domain, so
        both are > 0 at the same points.
        """
        defs = dict(self.definitions)
        if set(self.condition_names) != set(CONDITION_NAMES) or set(self.unknown_names) != set(AUX_FIELDS):
            return False
        if not {"C", "y", "omega"} <= set(defs):
            return False
        plant_names = set(PLANT_FIELDS) | set(self.constants) | {n for n, _ in self.choices}
        for name in ("C", "omega"):
            if not _closure_symbols(Sym(name), defs) <= plant_names:
                return False
        if _closure_symbols(Sym("y"), defs) - set(self.constants):
            return False
        names = PLANT_FIELDS + GAIN_FIELDS + AUX_FIELDS
        table = {n: sp.Symbol(n, positive=True) for n in names + ("C", "y", "omega")}
        hand = Values(**{n: table[n] for n in names}, C=table["C"], y=table["y"], omega=table["omega"])
        for c in self.conditions:
            reference = BY_NAME[c.name]
            if c.strict != reference.strict:
                return False
            ours = _inline(c.expr, defs, keep={"C", "y", "omega"})
            try:
                theirs = sp.sympify(reference.raw(hand))
            except TypeError:  # the hand-coded form branches (Python min/max) on its arguments
                if not _agree_at_rational_points(ours, reference.raw, c.name == "lemma3"):
                    return False
                continue
            mine = _to_sympy(ours, table)
            forms = [mine] + ([sp.Min(table["omega"] * table["beta"], mine)] if c.name == "lemma3" else [])
            if not any(sp.simplify(theirs - f) == 0 for f in forms):
                return False
        return True

    def paper_condition_set(self) -> ConditionSet | None:
        """This mode as the package's :class:`ConditionSet` (None unless :attr:`paper_family`)."""
        if not self.paper_family:
            return None

        def coefficient(name: str) -> Callable[[Plant], Fraction]:
            def at(plant: Plant) -> Fraction:
                numbers = {**plant.as_fractions(), **self.constants}
                return self._plant_number(name, numbers)
            return at

        y = self._plant_number("y", dict(self.constants))
        return ConditionSet(name=self.name, summary=f"{self.spec} spec, mode {self.name}: {self.summary}",
                            poincare=coefficient("C"), young42=y, varpi_coefficient=coefficient("omega"),
                            changes=self.changes)

    def resolve(self, numbers: Mapping[str, Fraction]) -> tuple[dict[str, Fraction], dict[str, Node]]:
        """Definitions and choices from known numbers, in dependency order: (numbers, expressions).

        A definition that still contains names (unknowns, or names absent from
        ``numbers``) is returned folded in ``expressions``; one that reduces to a
        number joins ``numbers``.  A choice is computed once its names are numbers.
        """
        numbers = dict(numbers)
        exprs: dict[str, Node] = {}
        defs, choices = dict(self.definitions), dict(self.choices)

        def known(n: str) -> Node | None:
            return Num(numbers[n]) if n in numbers else exprs.get(n)

        for name in self.order:
            if name in choices:
                if symbols(choices[name]) <= set(numbers):
                    numbers[name] = _choice_value(name, choices[name], numbers)
                continue
            node = fold(substitute(defs[name], known))
            exprs[name] = node
            if isinstance(node, Num):
                numbers[name] = node.value
        return numbers, exprs

    def _plant_number(self, name: str, numbers: dict[str, Fraction]) -> Fraction:
        resolved, _ = self.resolve(numbers)
        if name not in resolved:
            raise SpecStructureError(f"{name} does not reduce to a number from the plant alone", self.file)
        return resolved[name]

    def to_dict(self) -> dict[str, Any]:
        return {"spec": self.spec, "mode": self.name, "summary": self.summary, "changes": list(self.changes),
                "unknowns": [u.name for u in self.unknowns],
                "constants": {k: {"use": self.constant_use[k], **rational_entry(v)}
                              for k, v in self.constants.items()},
                "conditions": [c.to_dict() for c in self.conditions]}


def _in_domain(x: Fraction, domain: str) -> bool:
    return x > 0 if domain == "positive" else (x >= 0 if domain == "nonnegative" else True)


def _choice_value(name: str, expr: Node, numbers: Mapping[str, Fraction]) -> Fraction:
    """A choice: the float value of ``expr`` rounded to a rational (denominator <= CHOICE_DENOMINATOR)."""
    try:
        value = evaluate(expr, lambda n: float(numbers[n]))
    except KeyError as exc:
        raise SpecStructureError(f"choice {name!r} uses {exc.args[0]!r}, which is not known before "
                                 "the unknowns are (a choice depends on parameters only)") from None
    except (ZeroDivisionError, ValueError, OverflowError) as exc:
        raise SpecStructureError(f"choice {name!r} cannot be computed: {exc}") from None
    if isinstance(value, complex) or not value > 0 or value != value or value == float("inf"):
        raise SpecStructureError(f"choice {name!r} = {value!r} must be a finite positive number")
    return Fraction(value).limit_denominator(CHOICE_DENOMINATOR) or Fraction(1, CHOICE_DENOMINATOR)


def _inline(node: Node, defs: Mapping[str, Node], keep: set[str] | None = None,
            values: Mapping[str, Node] | None = None) -> Node:
    keep = keep or set()
    values = values or {}

    def replace(name: str) -> Node | None:
        if name in values:
            return values[name]
        if name in defs and name not in keep:
            return _inline(defs[name], defs, keep, values)
        return None
    return substitute(node, replace)


def _closure_symbols(node: Node, defs: Mapping[str, Node]) -> set[str]:
    out: set[str] = set()
    for name in symbols(node):
        if name in defs:
            out |= _closure_symbols(defs[name], defs)
        else:
            out.add(name)
    return out


def _agree_at_rational_points(ours: Node, raw: Callable[[Values], Any], lemma3: bool, count: int = 24) -> bool:
    """Exact agreement at ``count`` fixed pseudo-random rational points (for hand-coded forms that branch)."""
    rng = random.Random(20240517)
    names = PLANT_FIELDS + GAIN_FIELDS + AUX_FIELDS + ("C", "y", "omega")
    for _ in range(count):
        point = {n: Fraction(rng.randint(1, 999), rng.randint(1, 999)) for n in names}
        mine = evaluate(ours, point.__getitem__)
        theirs = raw(Values(**point))
        if not (theirs == mine or (lemma3 and theirs == min(point["omega"] * point["beta"], mine))):
            return False
    return True


def _to_sympy(node: Node, table: dict[str, sp.Symbol]) -> sp.Expr:
    """``node`` as a sympy expression, each name a positive symbol (kept in ``table``)."""
    def val(name: str) -> Any:
        return table.setdefault(name, sp.Symbol(name, positive=True))
    return evaluate(node, val, lambda q: sp.Rational(q.numerator, q.denominator), SYMPY_FUNCTIONS)


@dataclass(frozen=True, eq=False)
class SpecInstance:
    """A mode at given parameter values: each condition an expression in the unknowns alone."""

    cset: SpecConditionSet
    parameters: dict[str, Fraction]
    numbers: dict[str, Fraction]          # parameters, constants, choices and number-valued definitions
    conditions: dict[str, Node]           # name -> raw, folded (only unknowns remain)
    scales: dict[str, Node] = field(default_factory=dict)

    def raw(self, point: Mapping[str, Any], subset: Iterable[str] | None = None) -> dict[str, Fraction]:
        """Exact raw value of each condition at ``point`` (a value for every unknown, each > 0)."""
        values = self._point(point)
        names = self.cset.condition_names if subset is None else tuple(subset)
        return {n: evaluate(self.conditions[n], values.__getitem__) for n in names}

    def check(self, point: Mapping[str, Any], subset: Iterable[str] | None = None) -> SpecPointCheck:
        """Every condition (default: all) evaluated exactly at ``point``."""
        values = self._point(point)
        names = self.cset.condition_names if subset is None else tuple(subset)
        raw = {n: evaluate(self.conditions[n], values.__getitem__) for n in names}
        slacks = {n: (raw[n] / evaluate(self.scales[n], values.__getitem__) if n in self.scales else raw[n])
                  for n in names}
        holds = {n: bool(raw[n] > 0) if self.cset.condition(n).strict else bool(raw[n] >= 0) for n in names}
        return SpecPointCheck(raw=raw, slacks=slacks, holds=holds, point=values)

    def _point(self, point: Mapping[str, Any]) -> dict[str, Fraction]:
        values = {}
        for u in self.cset.unknowns:
            if u.name not in point:
                raise ParameterError(f"a point needs a value for every unknown; missing {u.name!r}")
            x = to_fraction(u.name, point[u.name])
            if x <= 0 or (u.lower is not None and x < u.lower) or (u.upper is not None and x > u.upper):
                raise ParameterError(f"{u.name} = {x} is outside its domain (> 0"
                                     f"{'' if u.lower is None else f', >= {u.lower}'}"
                                     f"{'' if u.upper is None else f', <= {u.upper}'})")
            values[u.name] = x
        return values

    def plant_and_gains(self) -> tuple[Plant, Gains] | None:
        """The package's Plant and Gains when the spec's parameters are exactly theirs."""
        if set(self.parameters) != set(PLANT_FIELDS) | set(GAIN_FIELDS):
            return None
        return (Plant(**{k: self.parameters[k] for k in PLANT_FIELDS}),
                Gains(**{k: self.parameters[k] for k in GAIN_FIELDS}))


@dataclass(frozen=True, eq=False)
class Spec:
    """A parsed spec file: declarations, presets and one :class:`SpecConditionSet` per mode."""

    name: str
    title: str
    source: str
    file: str
    parameters: tuple[ParameterDecl, ...]
    unknowns: tuple[UnknownDecl, ...]
    constants: tuple[ConstantDecl, ...]
    presets: dict[str, dict[str, Fraction]]
    modes: dict[str, SpecConditionSet]
    default_mode: str
    default_preset: str | None

    def mode(self, name: str | None = None) -> SpecConditionSet:
        """The condition set of a mode (default: the spec's default mode)."""
        key = self.default_mode if name is None else name
        if key not in self.modes:
            raise ParameterError(f"{self.file}: unknown mode {key!r}; modes: {', '.join(self.modes)}")
        return self.modes[key]

    def parameter_values(self, preset: str | None = None, overrides: Mapping[str, Any] | None = None
                         ) -> dict[str, Fraction]:
        """A preset's parameter values (default: the spec's default preset) with ``overrides`` applied."""
        key = self.default_preset if preset is None else preset
        if key is None:
            values: dict[str, Fraction] = {}
        elif key not in self.presets:
            raise ParameterError(f"{self.file}: unknown preset {key!r}; presets: "
                                 f"{', '.join(self.presets) or '(none)'}")
        else:
            values = dict(self.presets[key])
        known = {p.name for p in self.parameters}
        for name, value in (overrides or {}).items():
            if name not in known:
                raise ParameterError(f"unknown parameter {name!r}; the spec's parameters: {', '.join(sorted(known))}")
            values[name] = to_fraction(name, value)
        return values

    def to_dict(self) -> dict[str, Any]:
        return {"name": self.name, "title": self.title, "source": self.source,
                "modes": list(self.modes), "default_mode": self.default_mode,
                "presets": list(self.presets), "default_preset": self.default_preset}


# --- reading a spec --------------------------------------------------------------------

TOP_KEYS = {"spec", "parameters", "unknowns", "constants", "presets", "definitions", "choices",
            "conditions", "modes"}
MODE_KEYS = {"summary", "changes", "definitions", "choices", "constants", "conditions", "drop"}
CONDITION_KEYS = {"name", "equation", "expr", "relation", "source", "scale"}


def load_spec(path: str | Path) -> Spec:
    """Read and check a spec file (see the module docstring for the errors it raises)."""
    path = Path(path)
    try:
        text = path.read_text()
    except FileNotFoundError:
        raise SpecStructureError(f"no such spec file {str(path)!r}", str(path)) from None
    return parse_spec(text, path.name)


def builtin_spec(name: str) -> Path:
    """The path of a spec shipped with the package (``paper``, ``beyond43``)."""
    path = SPEC_DIR / f"{name}.toml"
    if not path.exists():
        shipped = sorted(p.stem for p in SPEC_DIR.glob("*.toml"))
        raise SpecStructureError(f"no shipped spec {name!r}; shipped: {', '.join(shipped)}")
    return path


def parse_spec(text: str, file: str = "<spec>") -> Spec:
    """Parse spec text (TOML) into a :class:`Spec`."""
    lines = _Lines(text)
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        match = re.search(r"line (\d+)", str(exc))
        raise SpecStructureError(f"not valid TOML: {exc}", file, int(match.group(1)) if match else None) from None
    return _Reader(data, lines, file).spec()


class _Reader:
    def __init__(self, data: dict[str, Any], lines: _Lines, file: str) -> None:
        self.data, self.lines, self.file = data, lines, file

    def err(self, cls: type[SpecError], message: str, *path: Any) -> SpecError:
        return cls(message, self.file, self.lines.line(*path))

    def table(self, value: Any, *path: Any) -> dict[str, Any]:
        if value is None:
            return {}
        if not isinstance(value, dict):
            raise self.err(SpecStructureError, f"[{'.'.join(map(str, path))}] must be a table", *path)
        return value

    def fraction(self, value: Any, what: str, *path: Any) -> Fraction:
        try:
            return to_fraction(what, value)
        except ParameterError as exc:
            raise self.err(SpecStructureError, str(exc), *path) from None

    def spec(self) -> Spec:
        d = self.data
        unknown = set(d) - TOP_KEYS
        if unknown:
            key = sorted(unknown)[0]
            raise self.err(SpecStructureError, f"unknown top-level table {key!r}; allowed: "
                           f"{', '.join(sorted(TOP_KEYS))}", key)
        head = self.table(d.get("spec"), "spec")
        name = str(head.get("name", Path(self.file).stem))
        parameters = self.parameters()
        unknowns = self.unknowns()
        constants = self.constants()
        self.declared = ({p.name: "parameter" for p in parameters} | {u.name: "unknown" for u in unknowns}
                         | {c.name: "constant" for c in constants})
        clash = [n for n in self.declared if n in FUNCTIONS + ("sqrt",)]
        if clash:
            raise self.err(SpecStructureError, f"{clash[0]!r} is a function name", clash[0])
        presets = self.presets(parameters)
        modes_table = self.table(d.get("modes"), "modes") or {"default": {}}
        modes = {mname: self.mode(mname, self.table(mtable, "modes", mname), parameters, unknowns, constants)
                 for mname, mtable in modes_table.items()}
        default_mode = str(head.get("default_mode", next(iter(modes))))
        if default_mode not in modes:
            raise self.err(SpecStructureError, f"default_mode {default_mode!r} is not a mode "
                           f"({', '.join(modes)})", "spec", "default_mode")
        default_preset = head.get("default_preset", next(iter(presets), None))
        if default_preset is not None and default_preset not in presets:
            raise self.err(SpecStructureError, f"default_preset {default_preset!r} is not a preset",
                           "spec", "default_preset")
        return Spec(name, str(head.get("title", name)), str(head.get("source", "")), self.file,
                    parameters, unknowns, constants, presets, modes, default_mode, default_preset)

    def parameters(self) -> tuple[ParameterDecl, ...]:
        out = []
        for name, entry in self.table(self.data.get("parameters"), "parameters").items():
            if isinstance(entry, str):
                entry = {"domain": entry}
            entry = self.table(entry, "parameters", name)
            domain = entry.get("domain", "positive")
            if domain not in DOMAINS:
                raise self.err(SpecStructureError, f"parameter {name!r}: domain must be one of "
                               f"{', '.join(DOMAINS)}, got {domain!r}", "parameters", name)
            out.append(ParameterDecl(name, domain, str(entry.get("doc", ""))))
        return tuple(out)

    def unknowns(self) -> tuple[UnknownDecl, ...]:
        out = []
        table = self.table(self.data.get("unknowns"), "unknowns")
        if not table:
            raise self.err(SpecStructureError, "[unknowns] is missing or empty: a spec searches at least one "
                           "unknown", "unknowns")
        for name, entry in table.items():
            entry = self.table(entry if not isinstance(entry, str) else {"doc": entry}, "unknowns", name)
            bad = set(entry) - {"lower", "upper", "doc"}
            if bad:
                raise self.err(SpecStructureError, f"unknown {name!r}: keys {sorted(bad)}; allowed: lower, "
                               "upper, doc", "unknowns", name)
            lower = self.fraction(entry["lower"], name, "unknowns", name) if "lower" in entry else None
            upper = self.fraction(entry["upper"], name, "unknowns", name) if "upper" in entry else None
            if lower is not None and lower <= 0:
                lower = None  # unknowns are > 0 anyway
            if upper is not None and (upper <= 0 or (lower is not None and upper < lower)):
                raise self.err(SpecStructureError, f"unknown {name!r}: empty range (> 0, lower {lower}, "
                               f"upper {upper})", "unknowns", name)
            out.append(UnknownDecl(name, lower, upper, str(entry.get("doc", ""))))
        return tuple(out)

    def constants(self) -> tuple[ConstantDecl, ...]:
        out = []
        for name, entry in self.table(self.data.get("constants"), "constants").items():
            entry = self.table(entry, "constants", name)
            if "lower" not in entry or "upper" not in entry:
                raise self.err(SpecStructureError, f"constant {name!r} needs rational bounds lower and upper "
                               "(lower < value < upper)", "constants", name)
            lo = self.fraction(entry["lower"], name, "constants", name)
            hi = self.fraction(entry["upper"], name, "constants", name)
            if not lo < hi:
                raise self.err(SpecStructureError, f"constant {name!r}: lower {lo} must be < upper {hi}",
                               "constants", name)
            out.append(ConstantDecl(name, lo, hi, str(entry.get("doc", ""))))
        self.default_use = {n: e.get("use") for n, e in
                            self.table(self.data.get("constants"), "constants").items() if isinstance(e, dict)}
        return tuple(out)

    def presets(self, parameters: tuple[ParameterDecl, ...]) -> dict[str, dict[str, Fraction]]:
        out = {}
        domains = {p.name: p.domain for p in parameters}
        for pname, entry in self.table(self.data.get("presets"), "presets").items():
            entry = self.table(entry, "presets", pname)
            values = {}
            for k, v in entry.items():
                if k not in domains:
                    raise self.err(UnknownSymbolError, f"preset {pname!r} sets {k!r}, which is not a parameter"
                                   f"{_suggest(k, domains)}", "presets", pname, k)
                x = self.fraction(v, k, "presets", pname, k)
                if not _in_domain(x, domains[k]):
                    raise self.err(SpecStructureError, f"preset {pname!r}: {k} = {x} is not {domains[k]}",
                                   "presets", pname, k)
                values[k] = x
            out[pname] = values
        return out

    def expression(self, text: Any, *path: Any, functions: tuple[str, ...] = FUNCTIONS) -> Node:
        if not isinstance(text, str | int | float) or isinstance(text, bool):
            raise self.err(SpecStructureError, f"expected an expression string, got {text!r}", *path)
        line = self.lines.line(*path)
        return parse_expression(str(text), lambda m: UnsafeExpressionError(m, self.file, line), functions)

    def mode(self, mname: str, mtable: dict[str, Any], parameters: tuple[ParameterDecl, ...],
             unknowns: tuple[UnknownDecl, ...], constants: tuple[ConstantDecl, ...]) -> SpecConditionSet:
        bad = set(mtable) - MODE_KEYS
        if bad:
            raise self.err(SpecStructureError, f"mode {mname!r}: unknown keys {sorted(bad)}; allowed: "
                           f"{', '.join(sorted(MODE_KEYS))}", "modes", mname)
        # definitions and choices: the base ones, then the mode's (which replace by name)
        raw_defs: dict[str, tuple[Node, tuple[Any, ...]]] = {}
        for source, base in ((self.data.get("definitions"), ("definitions",)),
                             (mtable.get("definitions"), ("modes", mname, "definitions"))):
            for k, v in self.table(source, *base).items():
                raw_defs[k] = (self.expression(v, *base, k), base + (k,))
        raw_choices: dict[str, tuple[Node, tuple[Any, ...]]] = {}
        for source, base in ((self.data.get("choices"), ("choices",)),
                             (mtable.get("choices"), ("modes", mname, "choices"))):
            for k, v in self.table(source, *base).items():
                raw_choices[k] = (self.expression(v, *base, k, functions=CHOICE_FUNCTIONS), base + (k,))
        for name, (_, path) in list(raw_defs.items()) + list(raw_choices.items()):
            if name in self.declared:
                raise self.err(SpecStructureError, f"{name!r} is already a {self.declared[name]}; a "
                               "definition or choice needs a new name", *path)
            if name in raw_defs and name in raw_choices:
                raise self.err(SpecStructureError, f"{name!r} is both a definition and a choice", *path)
        known = set(self.declared) | set(raw_defs) | set(raw_choices)
        for name, (expr, path) in list(raw_defs.items()) + list(raw_choices.items()):
            self.check_names(expr, known, f"{'definition' if name in raw_defs else 'choice'} {name!r}", path)
        order = self.dependency_order(raw_defs, raw_choices)
        conditions = self.conditions(mname, mtable, known)
        defs = {k: v for k, (v, _) in raw_defs.items()}
        choices = {k: v for k, (v, _) in raw_choices.items()}
        unknown_names = {u.name for u in unknowns}
        for cname, (expr, path) in raw_choices.items():
            if _closure_symbols(expr, defs) & unknown_names:
                raise self.err(SpecStructureError, f"choice {cname!r} depends on an unknown; a choice is a "
                               "number fixed by the parameters", *path)
        # the signs every name can take, for the division and direction checks
        domain = {p.name: DOMAIN_SIGNS[p.domain] for p in parameters}
        signs: dict[str, Signs] = {**domain, **{u.name: POS for u in unknowns}, **{c: POS for c in choices}}
        for c in constants:
            signs[c.name] = frozenset({_sign_of(c.lower)}) if _sign_of(c.lower) == _sign_of(c.upper) else ANY
        for name in order:
            if name in defs:
                signs[name] = sign_set(defs[name], signs.__getitem__)
        checked = [(f"definition {k!r}", v, p) for k, (v, p) in raw_defs.items()]
        checked += [(f"choice {k!r}", v, p) for k, (v, p) in raw_choices.items()]
        checked += [(f"condition {c.name}", c.expr, ("conditions", c.name)) for c in conditions]
        for what, expr, path in checked:
            line_path = path if path[0] != "conditions" else ()
            for bad_div in vanishing_divisors(expr, signs.__getitem__):
                line = self.lines.line(*line_path) if line_path else _condition_line(conditions, path[1])
                raise VanishingDivisionError(
                    f"{what}: the denominator {unparse(bad_div)} can be 0 on the domain (signs it can take: "
                    f"{_describe(sign_set(bad_div, signs.__getitem__))}); the sign analysis knows unknowns > 0 "
                    "and each parameter's domain", self.file, line)
        for cond in conditions:
            if cond.scale is not None and sign_set(cond.scale, signs.__getitem__) != POS:
                raise SpecStructureError(f"condition {cond.name}: scale {unparse(cond.scale)} must be > 0 on "
                                         "the domain", self.file, cond.line)
        used_constants, use = self.directions(mname, mtable, conditions, defs, constants, signs)
        summary = str(mtable.get("summary", ""))
        changes = mtable.get("changes", [])
        if not isinstance(changes, list):
            raise self.err(SpecStructureError, "changes must be a list of strings", "modes", mname, "changes")
        return SpecConditionSet(
            spec=str(self.table(self.data.get("spec"), "spec").get("name", Path(self.file).stem)),
            name=mname, summary=summary, changes=tuple(map(str, changes)), parameters=parameters,
            unknowns=unknowns, constants=used_constants, constant_use=use,
            definitions=tuple((k, defs[k]) for k in order if k in defs),
            choices=tuple((k, choices[k]) for k in order if k in choices),
            conditions=conditions, order=tuple(order), file=self.file)

    def check_names(self, expr: Node, known: set[str], what: str, path: tuple[Any, ...],
                    line: int | None = None) -> None:
        for name in sorted(symbols(expr)):
            if name not in known:
                raise UnknownSymbolError(f"{what} uses {name!r}, which is not declared{_suggest(name, known)}",
                                         self.file, line if line is not None else self.lines.line(*path))

    def dependency_order(self, defs: dict[str, tuple[Node, Any]], choices: dict[str, tuple[Node, Any]]
                         ) -> list[str]:
        graph = {k: symbols(v) & (set(defs) | set(choices)) for k, (v, _) in (defs | choices).items()}
        order: list[str] = []
        state: dict[str, int] = {}

        def visit(n: str, stack: list[str]) -> None:
            if state.get(n) == 2:
                return
            if state.get(n) == 1:
                cycle = stack[stack.index(n):] + [n]
                path = (defs | choices)[n][1]
                raise self.err(SpecStructureError, f"definitions form a cycle: {' -> '.join(cycle)}", *path)
            state[n] = 1
            for dep in sorted(graph[n]):
                visit(dep, stack + [n])
            state[n] = 2
            order.append(n)

        for n in graph:
            visit(n, [])
        return order

    def conditions(self, mname: str, mtable: dict[str, Any], known: set[str]) -> tuple[SpecCondition, ...]:
        base = self.data.get("conditions", [])
        extra = mtable.get("conditions", [])
        for value, path in ((base, ("conditions",)), (extra, ("modes", mname, "conditions"))):
            if not isinstance(value, list):
                raise self.err(SpecStructureError, "conditions must be an array of tables ([[conditions]])", *path)
        out: dict[str, SpecCondition] = {}
        for index, entry in enumerate(base):
            c = self.condition(entry, known, "conditions", index)
            if c.name in out:
                raise SpecStructureError(f"two conditions are named {c.name!r}", self.file, c.line)
            out[c.name] = c
        drop = mtable.get("drop", [])
        for name in drop:
            if name not in out:
                raise self.err(SpecStructureError, f"mode {mname!r} drops {name!r}, which is not a condition",
                               "modes", mname, "drop")
            del out[name]
        for index, entry in enumerate(extra):   # replaces a condition of the same name, or adds one
            c = self.condition(entry, known, "modes", mname, "conditions", index)
            out[c.name] = c
        if not out:
            raise self.err(SpecStructureError, f"mode {mname!r} has no conditions", "modes", mname)
        return tuple(out.values())

    def condition(self, entry: Any, known: set[str], *path: Any) -> SpecCondition:
        entry = self.table(entry, *path)
        line = self.lines.line(*path)
        bad = set(entry) - CONDITION_KEYS
        if bad:
            raise SpecStructureError(f"condition: unknown keys {sorted(bad)}; allowed: "
                                     f"{', '.join(sorted(CONDITION_KEYS))}", self.file, line)
        if "name" not in entry or "expr" not in entry:
            raise SpecStructureError("a condition needs a name and an expr", self.file, line)
        name = str(entry["name"])
        text = str(entry["expr"])
        line = self.lines.line(*path, "expr") or line
        expr, rel = parse_condition(text, lambda m: UnsafeExpressionError(f"condition {name}: {m}", self.file,
                                                                          line))
        given = entry.get("relation")
        if given is not None and given not in RELATIONS:
            raise SpecStructureError(f"condition {name}: relation must be one of {', '.join(RELATIONS)}, "
                                     f"got {given!r}", self.file, line)
        if rel is None:
            if given is None:
                raise MissingStrictnessError(
                    f"condition {name}: {text!r} has no relation; write it as a comparison "
                    "(e.g. 'k3 - zeta*T/2 >= 0') or give relation = '>' or '>='", self.file, line)
            if given in ("<", "<="):
                expr = Neg(expr)
            rel = ">" if given in (">", "<") else ">="
        elif given is not None and (">" if given in (">", "<") else ">=") != rel:
            raise MissingStrictnessError(f"condition {name}: relation {given!r} contradicts the comparison in "
                                         f"{text!r}", self.file, line)
        self.check_names(expr, known, f"condition {name}", path, line)
        scale = None
        if "scale" in entry:
            scale_line = self.lines.line(*path, "scale")
            scale = parse_expression(str(entry["scale"]), lambda m: UnsafeExpressionError(
                f"condition {name}, scale: {m}", self.file, scale_line))
            self.check_names(scale, known, f"condition {name}, scale", path, scale_line)
        if "equation" not in entry:
            raise SpecStructureError(f"condition {name}: give its equation number (equation = \"(44)\"), or "
                                     "\"none\"", self.file, line)
        if "source" not in entry:
            raise SpecStructureError(f"condition {name}: give the source text as printed (source = ...)",
                                     self.file, line)
        return SpecCondition(name, str(entry["equation"]), rel == ">", expr, text, str(entry["source"]),
                             scale, line)

    def directions(self, mname: str, mtable: dict[str, Any], conditions: tuple[SpecCondition, ...],
                   defs: dict[str, Node], constants: tuple[ConstantDecl, ...], signs: dict[str, Signs]
                   ) -> tuple[dict[str, Fraction], dict[str, str]]:
        mode_use = self.table(mtable.get("constants"), "modes", mname, "constants")
        by_name = {c.name: c for c in constants}
        for k in mode_use:
            if k not in by_name:
                raise self.err(UnknownSymbolError, f"mode {mname!r} sets a bound for {k!r}, which is not a "
                               f"constant{_suggest(k, by_name)}", "modes", mname, "constants", k)
        values: dict[str, Fraction] = {}
        use: dict[str, str] = {}
        for const in constants:
            users = [c for c in conditions if const.name in _closure_symbols(c.expr, defs)]
            if not users:
                continue
            chosen = mode_use.get(const.name, self.default_use.get(const.name))
            path = (("modes", mname, "constants", const.name) if const.name in mode_use
                    else ("constants", const.name))
            if chosen not in ("lower", "upper"):
                raise self.err(DirectionError, f"mode {mname!r}: constant {const.name!r} is used by "
                               f"{', '.join(c.name for c in users)} but no bound is chosen; set use = "
                               "\"lower\" or \"upper\" (the one that makes every condition harder)", *path)
            want = 1 if chosen == "lower" else -1
            for c in users:
                m = monotonicity(_inline(c.expr, defs), const.name, signs.__getitem__)
                if m != want and m != 0:
                    verdict = ("cannot show that it is monotone" if m is None else
                               f"it is {'non' if m < 0 else ''}decreasing in {const.name}")
                    raise self.err(DirectionError, f"mode {mname!r}: the {chosen} bound of {const.name!r} does "
                                   f"not keep condition {c.name} sound: {verdict}; the {chosen} bound is sound "
                                   f"only if the condition is {'nondecreasing' if want > 0 else 'nonincreasing'} "
                                   f"in {const.name}", *path)
            values[const.name] = const.lower if chosen == "lower" else const.upper
            use[const.name] = chosen
        return values, use


def _condition_line(conditions: tuple[SpecCondition, ...], name: str) -> int | None:
    return next((c.line for c in conditions if c.name == name), None)


def _describe(signs: Signs) -> str:
    return ", ".join({-1: "< 0", 0: "0", 1: "> 0"}[s] for s in sorted(signs))


def _suggest(name: str, known: Iterable[str]) -> str:
    close = difflib.get_close_matches(name, list(known), n=3)
    return f" (did you mean {', '.join(close)}?)" if close else ""
