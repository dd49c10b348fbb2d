"""Parameters of the string, the controller and the Lyapunov proof.

Three frozen dataclasses hold every number the paper uses:

* :class:`Plant` -- the string with its tip mass, model (1)-(3), and the
  disturbance bound D of Assumption 1;
* :class:`Gains` -- the design gains of the control law (12), (16), (18),
  (23), (25), the saturation level uM of (4) and the output constraint B;
* :class:`Auxiliary` -- the parameters zeta, beta, chi1..chi4 that only the
  proof uses (Lyapunov weights (31) and Young weights (41)-(43)).

Every value is stored as an exact :class:`fractions.Fraction`, so the exact
checker never sees a rounding error; ``as_floats()`` gives the float view the
numerical code uses.  Decimal inputs ("1.5", 0.12) are converted through their
decimal representation, so ``0.12`` is stored as ``3/25``.

Validation happens on construction: an out-of-range value raises
:class:`ParameterError` naming the field and its allowed range.
"""

from __future__ import annotations

import dataclasses
import math
import tomllib
from collections.abc import Mapping
from dataclasses import dataclass, fields
from fractions import Fraction
from pathlib import Path
from typing import Any

Number = int | float | Fraction | str


class ParameterError(ValueError):
    """A parameter is missing, unknown, malformed or out of its allowed range."""


#: Largest magnitude of an exponent accepted in a decimal string ("1e100000" is refused before
#: Python builds a 100000-digit integer).
_MAX_EXPONENT = 400


def to_fraction(name: str, value: Any) -> Fraction:
    """Convert ``value`` to an exact Fraction, or raise ParameterError naming ``name``.

    Floats go through ``repr`` so that 0.12 becomes 3/25 (the decimal the user
    typed), not the nearest binary double.  Strings accept "3", "0.12", "3/25",
    "1e-3".  NaN, infinities, booleans and numbers beyond the float range
    (``"1e100000"``) are rejected.
    """
    if isinstance(value, bool):
        raise ParameterError(f"{name}: expected a number, got a boolean {value!r}")
    if isinstance(value, Fraction):
        return value
    if isinstance(value, int):
        return Fraction(value)
    if isinstance(value, float):
        if not math.isfinite(value):
            raise ParameterError(f"{name}: must be a finite number, got {value!r}")
        return Fraction(repr(value))
    if isinstance(value, str):
        text = value.strip()
        mantissa, _, exponent = text.lower().partition("e")
        if exponent.lstrip("+-").isdigit() and abs(int(exponent)) > _MAX_EXPONENT:
            raise ParameterError(f"{name}: {value!r} is beyond the range of a float")
        try:
            result = Fraction(text)
        except (ValueError, ZeroDivisionError):
            try:
                number = float(text)
            except ValueError:
                raise ParameterError(f"{name}: {value!r} is not a number") from None
            if not math.isfinite(number):
                raise ParameterError(f"{name}: must be a finite number, got {value!r}") from None
            result = Fraction(repr(number))
        return result
    raise ParameterError(f"{name}: expected a number, got {type(value).__name__} {value!r}")


#: Every plant and gain parameter lies in [SMALLEST, LARGEST] (or is 0 where 0 is allowed): finite,
#: and far enough from the float limits that the products the conditions and the simulator form
#: (squares, quotients of a few parameters) neither overflow nor underflow.
SMALLEST = Fraction(1, 10 ** 9)
LARGEST = Fraction(10 ** 9)


@dataclass(frozen=True)
class _Range:
    """x > 0 (or >= 0 when zero is allowed) and, unless x = 0, lower_magnitude <= x <= upper."""

    lower: Fraction
    lower_open: bool
    lower_magnitude: Fraction | None = None
    upper: Fraction | None = None

    def contains(self, x: Fraction) -> bool:
        if not (x > self.lower if self.lower_open else x >= self.lower):
            return False
        if x == 0:
            return True
        if self.lower_magnitude is not None and x < self.lower_magnitude:
            return False
        return self.upper is None or x <= self.upper

    def describe(self) -> str:
        sign = f"{'>' if self.lower_open else '>='} {self.lower}"
        if self.upper is None and self.lower_magnitude is None:
            return sign
        low = "" if self.lower_magnitude is None else f"{float(self.lower_magnitude):g}"
        high = "" if self.upper is None else f"{float(self.upper):g}"
        zero = "0, or " if not self.lower_open else ""
        return f"{sign} ({zero}between {low or '0'} and {high or 'oo'})"


POSITIVE = _Range(Fraction(0), True)
NONNEGATIVE = _Range(Fraction(0), False)
#: the range of a physical parameter or gain
BOUNDED_POSITIVE = _Range(Fraction(0), True, SMALLEST, LARGEST)
BOUNDED_NONNEGATIVE = _Range(Fraction(0), False, SMALLEST, LARGEST)
#: omega_x: the report studies values down to 1e-12
NUSSBAUM_RATE = _Range(Fraction(0), True, Fraction(1, 10 ** 15), LARGEST)


def _float_text(value: Fraction) -> str:
    """``float(value)`` for a message, without overflowing."""
    try:
        return f"{float(value):g}"
    except OverflowError:
        return "beyond the float range"


def _field(doc: str, allowed: _Range = POSITIVE) -> Any:
    return dataclasses.field(metadata={"doc": doc, "range": allowed})


def _field_fraction(f: dataclasses.Field, value: Any) -> Fraction:  # type: ignore[type-arg]
    """``to_fraction`` for a dataclass field; a non-number (NaN, inf, text) is reported with
    the field's allowed range, like an out-of-range number."""
    try:
        return to_fraction(f.name, value)
    except ParameterError as exc:
        raise ParameterError(f"{exc}; {f.metadata['doc']} must be a finite number "
                             f"{f.metadata['range'].describe()}") from None


class _Validated:
    """Mixin: convert every field to Fraction and check its range."""

    def __post_init__(self) -> None:
        for f in fields(self):  # type: ignore[arg-type]
            value = _field_fraction(f, getattr(self, f.name))
            allowed: _Range = f.metadata["range"]
            if not allowed.contains(value):
                shown = f"{value} ({_float_text(value)})" if len(str(value)) <= 40 else f"~{_float_text(value)}"
                raise ParameterError(
                    f"{f.name} = {shown} is out of range: "
                    f"{f.metadata['doc']} must be {allowed.describe()}"
                )
            object.__setattr__(self, f.name, value)

    def as_floats(self) -> dict[str, float]:
        """The parameters as a name -> float mapping (for numerical code)."""
        return {f.name: float(getattr(self, f.name)) for f in fields(self)}  # type: ignore[arg-type]

    def as_fractions(self) -> dict[str, Fraction]:
        """The parameters as a name -> Fraction mapping."""
        return {f.name: getattr(self, f.name) for f in fields(self)}  # type: ignore[arg-type]

    def to_dict(self) -> dict[str, dict[str, str | float]]:
        """JSON-ready: each parameter as an exact rational string and a float."""
        return {name: rational_entry(v) for name, v in self.as_fractions().items()}

    def replace(self, **changes: Number) -> Any:
        """A copy with some fields changed (validated again)."""
        return dataclasses.replace(self, **changes)  # type: ignore[type-var]


def rational_entry(value: Fraction) -> dict[str, str | float]:
    """``{"exact": "p/q", "float": x}`` for JSON output."""
    return {"exact": f"{value.numerator}/{value.denominator}", "float": float(value)}


@dataclass(frozen=True)
class Plant(_Validated):
    """The string with tip mass, model (1)-(3), and Assumption 1's bound D."""

    s: Fraction = _field("string length s [m]", BOUNDED_POSITIVE)
    c: Fraction = _field("viscous damping c [N s/m^2]", BOUNDED_NONNEGATIVE)
    m: Fraction = _field("mass per unit length m [kg/m]", BOUNDED_POSITIVE)
    T: Fraction = _field("tension T [N]", BOUNDED_POSITIVE)
    M: Fraction = _field("tip mass M [kg]", BOUNDED_POSITIVE)
    D: Fraction = _field("disturbance bound D in |d(t)| <= D [N]", BOUNDED_NONNEGATIVE)


@dataclass(frozen=True)
class Gains(_Validated):
    """Design gains: kappa (18), k1 (12), k2, k3 (16), k4 (23), uM (4), B, omega_x (25)."""

    kappa: Fraction = _field("auxiliary-system gain kappa in (18)", BOUNDED_POSITIVE)
    k1: Fraction = _field("gain kappa1 in (12)", BOUNDED_POSITIVE)
    k2: Fraction = _field("gain kappa2 in (16)", BOUNDED_POSITIVE)
    k3: Fraction = _field("gain kappa3 in (16)", BOUNDED_POSITIVE)
    k4: Fraction = _field("gain kappa4 in (23)", BOUNDED_POSITIVE)
    uM: Fraction = _field("saturation level uM in (4)", BOUNDED_POSITIVE)
    B: Fraction = _field("output constraint B in |p(s,t)| < B", BOUNDED_POSITIVE)
    omega_x: Fraction = _field("Nussbaum adaptation gain omega_x in (25)", NUSSBAUM_RATE)


@dataclass(frozen=True)
class Auxiliary(_Validated):
    """Proof-only parameters: Lyapunov weights zeta, beta (31), Young weights chi1..chi4 (41)-(43)."""

    zeta: Fraction = _field("Lyapunov weight zeta in (31)")
    beta: Fraction = _field("Lyapunov weight beta in (31)")
    chi1: Fraction = _field("Young weight chi1 in (41)")
    chi2: Fraction = _field("Young weight chi2 in (41)")
    chi3: Fraction = _field("Young weight chi3 in (42)")
    chi4: Fraction = _field("Young weight chi4 in (43)")


PLANT_FIELDS = tuple(f.name for f in fields(Plant))
GAIN_FIELDS = tuple(f.name for f in fields(Gains))
AUX_FIELDS = tuple(f.name for f in fields(Auxiliary))

#: omega_x is not given in the paper; this default is documented and recorded.
DEFAULT_OMEGA_X = Fraction(1)

#: Section IV of the paper.  D = 0.1 from d(t) = 0.1 sin(2t); omega_x is not
#: stated in the paper and defaults to 1.
F = Fraction
PAPER_PLANT = Plant(s=F(1), c=F("0.5"), m=F("0.1"), T=F(5), M=F(2), D=F("0.1"))
PAPER_GAINS = Gains(kappa=F(8), k1=F(3), k2=F(1), k3=F("6.5"), k4=F("6.5"), uM=F("0.25"), B=F("0.12"),
                    omega_x=DEFAULT_OMEGA_X)

PRESETS: dict[str, tuple[Plant, Gains]] = {"paper": (PAPER_PLANT, PAPER_GAINS)}


@dataclass(frozen=True)
class Design:
    """A plant with its gains: everything the checker's verdict depends on."""

    plant: Plant
    gains: Gains
    source: str = "paper"

    def to_dict(self) -> dict[str, Any]:
        return {"source": self.source, "plant": self.plant.to_dict(), "gains": self.gains.to_dict()}


def parse_assignment(text: str) -> tuple[str, str]:
    """Split ``NAME=VALUE`` (the ``--set`` syntax)."""
    if "=" not in text:
        raise ParameterError(f"--set expects NAME=VALUE, got {text!r}")
    name, value = text.split("=", 1)
    name = name.strip()
    if not name or not value.strip():
        raise ParameterError(f"--set expects NAME=VALUE, got {text!r}")
    return name, value.strip()


def _split_overrides(overrides: Mapping[str, Number], allow_aux: bool) -> tuple[dict, dict, dict]:
    plant, gains, aux = {}, {}, {}
    for name, value in overrides.items():
        if name in PLANT_FIELDS:
            plant[name] = value
        elif name in GAIN_FIELDS:
            gains[name] = value
        elif allow_aux and name in AUX_FIELDS:
            aux[name] = value
        else:
            known = PLANT_FIELDS + GAIN_FIELDS + (AUX_FIELDS if allow_aux else ())
            raise ParameterError(f"unknown parameter {name!r}; known names: {', '.join(known)}")
    return plant, gains, aux


def _table_values(source: str, table: str, data: Any, allowed: tuple[str, ...]) -> dict[str, Any]:
    """The ``[table]`` of a gains file: a table of known names with numbers as values."""
    if not isinstance(data, dict):
        raise ParameterError(f"{source}: [{table}] must be a table of NAME = number")
    bad = sorted(set(data) - set(allowed))
    if bad:
        raise ParameterError(f"{source}: unknown names in [{table}]: {bad}; "
                             f"allowed: {', '.join(allowed)}")
    for name, value in data.items():
        if isinstance(value, bool) or not isinstance(value, int | float):
            kind = "a string" if isinstance(value, str) else type(value).__name__
            raise ParameterError(f"{source}: [{table}] {name} must be a number, got {kind} {value!r}"
                                 + (" (write it without quotes)" if isinstance(value, str) else ""))
    return dict(data)


def load_toml(path: str | Path) -> tuple[Plant, Gains, Auxiliary | None]:
    """Read a gains file.

    Format (at least one of ``preset``, ``[plant]``, ``[gains]``; missing values come from the
    preset, default the paper's)::

        preset = "paper"          # optional base, default "paper"
        [plant]
        s = 1.0
        [gains]
        k1 = 1.5
        [auxiliary]               # optional: a point to check instead of searching
        zeta = 0.1
        ...

    Values are TOML numbers (``k1 = "1.5"`` is an error); unknown keys and tables are errors
    naming them; an empty file is an error.
    """
    path = Path(path)
    source = path.name or str(path)
    if path.is_dir():
        raise ParameterError(f"--gains: {str(path)!r} is a directory, not a .toml file")
    try:
        raw = path.read_bytes()
    except FileNotFoundError:
        raise ParameterError(f"--gains: no such file {str(path)!r}") from None
    except OSError as exc:
        raise ParameterError(f"--gains: cannot read {str(path)!r}: {exc.strerror or exc}") from None
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError:
        raise ParameterError(f"--gains: {source} is not a text file (not UTF-8)") from None
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ParameterError(f"--gains: {source} is not valid TOML: {exc}") from None
    if not data:
        raise ParameterError(f"--gains: {source} is empty; it needs a [plant] or [gains] table or a preset "
                             "(see python -m stabcheck check --help)")
    unknown = set(data) - {"preset", "plant", "gains", "auxiliary"}
    if unknown:
        raise ParameterError(f"{source}: unknown top-level keys {sorted(unknown)}; "
                             "allowed: preset, plant, gains, auxiliary")
    preset = data.get("preset", "paper")
    if not isinstance(preset, str) or preset not in PRESETS:
        raise ParameterError(f"{source}: unknown preset {preset!r}; known: {sorted(PRESETS)}")
    values = {table: _table_values(source, table, data[table], allowed)
              for table, allowed in (("plant", PLANT_FIELDS), ("gains", GAIN_FIELDS), ("auxiliary", AUX_FIELDS))
              if table in data}
    base_plant, base_gains = PRESETS[preset]
    try:
        plant = base_plant.replace(**values.get("plant", {}))
        gains = base_gains.replace(**values.get("gains", {}))
    except ParameterError as exc:
        raise ParameterError(f"{source}: {exc}") from None
    aux = None
    if "auxiliary" in values:
        missing = [name for name in AUX_FIELDS if name not in values["auxiliary"]]
        if missing:
            raise ParameterError(f"{source}: [auxiliary] is missing {', '.join(missing)}; "
                                 f"a point needs all of {', '.join(AUX_FIELDS)}")
        try:
            aux = Auxiliary(**values["auxiliary"])
        except ParameterError as exc:
            raise ParameterError(f"{source}: {exc}") from None
    return plant, gains, aux


def resolve_design(gains_spec: str, overrides: Mapping[str, Number] | None = None
                   ) -> tuple[Design, dict[str, Fraction]]:
    """``--gains paper|FILE.toml`` plus ``--set`` overrides -> (Design, auxiliary overrides).

    Auxiliary overrides (``--set zeta=...``) are returned separately; they make
    sense only when a full point is given.
    """
    overrides = dict(overrides or {})
    aux_from_file: Auxiliary | None = None
    if gains_spec in PRESETS:
        plant, gains = PRESETS[gains_spec]
    elif gains_spec.strip() and (gains_spec.endswith(".toml") or Path(gains_spec).is_dir()):
        plant, gains, aux_from_file = load_toml(gains_spec)
    else:
        hint = " (a gains file must be named *.toml)" if gains_spec.strip() and Path(gains_spec).exists() else ""
        raise ParameterError(f"--gains: {gains_spec!r} is neither a preset ({', '.join(PRESETS)}) "
                             f"nor a .toml file{hint}")
    p_over, g_over, a_over = _split_overrides(overrides, allow_aux=True)
    plant = plant.replace(**p_over)
    gains = gains.replace(**g_over)
    aux_values: dict[str, Fraction] = {}
    if aux_from_file is not None:
        aux_values.update(aux_from_file.as_fractions())
    aux_field = {f.name: f for f in fields(Auxiliary)}
    aux_values.update({k: _field_fraction(aux_field[k], v) for k, v in a_over.items()})
    return Design(plant, gains, source=gains_spec), aux_values
