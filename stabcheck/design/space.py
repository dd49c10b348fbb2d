"""The search space of the gain co-design: named gains, each on a log scale within its bounds.

Only the controller's gains are free (kappa (18), kappa1 (12), kappa2, kappa3 (16),
kappa4 (23), omega_x (25)); the plant, the saturation level uM (4), the constraint B
and the family of initial states are the user's problem and stay fixed.  A candidate
is a point u of the unit cube [0, 1]^d, and gain i is

    g_i = lo_i * (hi_i / lo_i) ** u_i,

rounded to :data:`SIGNIFICANT_DIGITS` significant decimal digits, so that the design
certified and simulated is exactly the one written to the TOML file (a short decimal
is stored exactly as the rational the checker reads back).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from fractions import Fraction
from typing import Any

import numpy as np
from numpy.typing import NDArray

from stabcheck.model.params import LARGEST, NUSSBAUM_RATE, SMALLEST, Gains, ParameterError

__all__ = ["FREE_GAINS", "SIGNIFICANT_DIGITS", "DEFAULT_SPREAD", "DEFAULT_OMEGA_X_BOUNDS", "SearchSpace",
           "parse_free", "parse_bounds", "round_gain"]

#: the gains the search may move (uM and B belong to the problem, not to the controller)
FREE_GAINS = ("kappa", "k1", "k2", "k3", "k4", "omega_x")
#: candidates are rounded to this many significant digits before they are certified
SIGNIFICANT_DIGITS = 6
#: default box of a gain: its base value divided and multiplied by this factor
DEFAULT_SPREAD = 100.0
#: default box of omega_x, which the paper does not state: from nearly off to fast adaptation
DEFAULT_OMEGA_X_BOUNDS = (1e-8, 1e2)


def round_gain(value: float, digits: int = SIGNIFICANT_DIGITS) -> float:
    """``value`` rounded to ``digits`` significant decimal digits (a float whose repr is short)."""
    if not (math.isfinite(value) and value > 0):
        raise ValueError(f"a gain must be a positive finite number, got {value!r}")
    return float(f"{value:.{digits - 1}e}")


def _allowed(name: str) -> tuple[float, float]:
    if name == "omega_x":
        assert NUSSBAUM_RATE.lower_magnitude is not None and NUSSBAUM_RATE.upper is not None
        return float(NUSSBAUM_RATE.lower_magnitude), float(NUSSBAUM_RATE.upper)
    return float(SMALLEST), float(LARGEST)


@dataclass(frozen=True)
class SearchSpace:
    """Free gains with their log-scaled bounds ``(lo, hi)``, 0 < lo < hi, within each gain's range."""

    names: tuple[str, ...]
    bounds: tuple[tuple[float, float], ...]

    def __post_init__(self) -> None:
        if not self.names:
            raise ParameterError(f"--free: name at least one gain of {', '.join(FREE_GAINS)}")
        if len(self.bounds) != len(self.names):
            raise ParameterError("SearchSpace: one (lo, hi) pair per free gain")
        for name in self.names:
            if name not in FREE_GAINS:
                raise ParameterError(f"--free: {name!r} is not a free gain; choose from {', '.join(FREE_GAINS)}")
        if len(set(self.names)) != len(self.names):
            raise ParameterError("--free: a gain is named twice")
        for name, (lo, hi) in zip(self.names, self.bounds, strict=True):
            low, high = _allowed(name)
            if not (math.isfinite(lo) and math.isfinite(hi) and 0 < lo < hi):
                raise ParameterError(f"--bounds {name}={lo!r}:{hi!r}: need 0 < LO < HI (the search is on a log "
                                     "scale)")
            if lo < low or hi > high:
                raise ParameterError(f"--bounds {name}={lo:g}:{hi:g}: must lie within {name}'s allowed range "
                                     f"[{low:g}, {high:g}]")
            if round_gain(lo) >= round_gain(hi):
                raise ParameterError(f"--bounds {name}={lo!r}:{hi!r}: LO and HI agree to "
                                     f"{SIGNIFICANT_DIGITS} significant digits; widen the box")

    @classmethod
    def around(cls, gains: Gains, names: Sequence[str], overrides: Mapping[str, tuple[float, float]] | None = None
               ) -> SearchSpace:
        """The default box of each free gain (its base value / and x :data:`DEFAULT_SPREAD`; omega_x
        :data:`DEFAULT_OMEGA_X_BOUNDS`), replaced by ``overrides`` where given."""
        overrides = dict(overrides or {})
        for name in overrides:
            if name not in names:
                raise ParameterError(f"--bounds {name}: {name!r} is not among the --free gains "
                                     f"({', '.join(names)})")
        out = []
        for name in names:
            if name not in FREE_GAINS:
                raise ParameterError(f"--free: {name!r} is not a free gain; choose from {', '.join(FREE_GAINS)}")
            if name in overrides:
                out.append(overrides[name])
            elif name == "omega_x":
                out.append(DEFAULT_OMEGA_X_BOUNDS)
            else:
                base = float(getattr(gains, name))
                low, high = _allowed(name)
                out.append((max(low, base / DEFAULT_SPREAD), min(high, base * DEFAULT_SPREAD)))
        return cls(tuple(names), tuple(out))

    @property
    def dimension(self) -> int:
        return len(self.names)

    def values(self, unit: Sequence[float] | NDArray[np.float64]) -> dict[str, float]:
        """The rounded gains at the point ``unit`` of [0, 1]^d (clipped into the cube)."""
        u = np.clip(np.asarray(unit, dtype=float), 0.0, 1.0)
        out = {}
        for name, (lo, hi), ui in zip(self.names, self.bounds, u, strict=True):
            value = round_gain(lo * (hi / lo) ** float(ui))
            out[name] = min(max(value, round_gain(lo)), round_gain(hi))
        return out

    def unit(self, values: Mapping[str, float]) -> NDArray[np.float64]:
        """The point of [0, 1]^d of the given gains (clipped into the box)."""
        return np.array([min(max(math.log(values[n] / lo) / math.log(hi / lo), 0.0), 1.0)
                         for n, (lo, hi) in zip(self.names, self.bounds, strict=True)])

    def gains(self, base: Gains, values: Mapping[str, float]) -> Gains:
        """``base`` with the free gains set to the exact rationals of ``values`` (decimal strings)."""
        return base.replace(**{k: Fraction(repr(float(v))) for k, v in values.items()})

    def contains(self, values: Mapping[str, float]) -> bool:
        return all(lo <= values[n] <= hi for n, (lo, hi) in zip(self.names, self.bounds, strict=True))

    def to_dict(self) -> dict[str, Any]:
        return {"free": list(self.names), "scale": "log", "significant_digits": SIGNIFICANT_DIGITS,
                "bounds": {n: [lo, hi] for n, (lo, hi) in zip(self.names, self.bounds, strict=True)}}


def parse_free(text: str) -> tuple[str, ...]:
    """``kappa,k1,k2`` -> the names, each checked (a named error for an unknown or repeated one)."""
    names = tuple(part.strip() for part in text.split(","))
    if not text.strip() or any(not n for n in names):
        raise ParameterError(f"--free {text!r}: expected a comma-separated list of {', '.join(FREE_GAINS)}")
    for name in names:
        if name not in FREE_GAINS:
            hint = " (uM and B are part of the problem, not free gains)" if name in ("uM", "B") else ""
            raise ParameterError(f"--free: {name!r} is not a free gain; choose from {', '.join(FREE_GAINS)}{hint}")
    if len(set(names)) != len(names):
        raise ParameterError(f"--free {text!r}: a gain is named twice")
    return names


def parse_bounds(items: Sequence[str]) -> dict[str, tuple[float, float]]:
    """``["k1=0.1:10", ...]`` -> {name: (lo, hi)}; a malformed item is a named error."""
    out: dict[str, tuple[float, float]] = {}
    for item in items:
        name, sep, rest = item.partition("=")
        name = name.strip()
        lo_text, colon, hi_text = rest.partition(":")
        if not sep or not colon or not name:
            raise ParameterError(f"--bounds {item!r}: expected NAME=LO:HI, e.g. k1=0.1:10")
        if name not in FREE_GAINS:
            raise ParameterError(f"--bounds {item!r}: {name!r} is not a free gain; choose from {', '.join(FREE_GAINS)}")
        try:
            lo, hi = float(lo_text), float(hi_text)
        except ValueError:
            raise ParameterError(f"--bounds {item!r}: LO and HI must be numbers") from None
        if not (math.isfinite(lo) and math.isfinite(hi) and 0 < lo < hi):
            raise ParameterError(f"--bounds {item!r}: need 0 < LO < HI (the search is on a log scale)")
        if name in out:
            raise ParameterError(f"--bounds {name}: given twice")
        out[name] = (lo, hi)
    return out
