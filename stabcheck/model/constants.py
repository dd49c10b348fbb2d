"""Lemma 3's constants and the bound (61), as functions of a :class:`Values` bundle.

Each function works in the arithmetic of its argument: exact with Fractions,
floating point with floats.  Square roots (only in (61)) are returned squared
by ``bound61_squared`` so that exact arithmetic survives; ``bound61`` takes the
float square root.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from fractions import Fraction
from typing import Any

from stabcheck.model.conditions import Values, rho0, tau1, tau2, tau3, tau4, varpi
from stabcheck.model.params import rational_entry


def phi1(v: Values) -> Any:
    """(35): phi1 = 1 - varpi."""
    return 1 - varpi(v)


def phi2(v: Values) -> Any:
    """(35): phi2 = 1 + varpi."""
    return 1 + varpi(v)


def sigma1(v: Values) -> Any:
    """(36): sigma1 = min(phi1, 1)."""
    return min(phi1(v), 1)


def sigma2(v: Values) -> Any:
    """(36): sigma2 = max(phi2, 1)."""
    return max(phi2(v), 1)


def sigma3_terms(v: Values) -> dict[str, Any]:
    """(53): the five rates whose minimum is sigma3."""
    return {
        "2 tau1": 2 * tau1(v),
        "2 tau4/M": 2 * tau4(v) / v.M,
        "2 k4/M": 2 * v.k4 / v.M,
        "2 tau2/(zeta T)": 2 * tau2(v) / (v.zeta * v.T),
        "2 tau3/(zeta m)": 2 * tau3(v) / (v.zeta * v.m),
    }


def sigma3(v: Values) -> Any:
    """(53): sigma3 = min(2 tau1, 2 tau4/M, 2 k4/M, 2 tau2/(zeta T), 2 tau3/(zeta m))."""
    return min(sigma3_terms(v).values())


def sigma(v: Values) -> Any:
    """(54): the decay rate sigma = sigma3 / sigma2."""
    return sigma3(v) / sigma2(v)


def bound61_squared(v: Values, H0: Any, rho: Any) -> Any:
    """(61) squared: p(z,t)^2 <= (2 s / (zeta sigma1 T)) (H(0) + rho / sigma)."""
    return 2 * v.s / (v.zeta * sigma1(v) * v.T) * (H0 + rho / sigma(v))


def bound61(v: Values, H0: float, rho: float) -> float:
    """(61): the right-hand side sqrt(2 s/(zeta sigma1 T) [H(0) + rho/sigma]) as a float."""
    return math.sqrt(float(bound61_squared(v, H0, rho)))


def ultimate_coefficient(v: Values) -> Any:
    """The factor K multiplying rho0 in (61) as t -> oo: K = 2 s / (zeta sigma1 T sigma).

    With rho -> rho0 and the H(0) term left aside, (61) reads |p| <= sqrt(K rho0).
    """
    return 2 * v.s / (v.zeta * sigma1(v) * v.T * sigma(v))


@dataclass(frozen=True)
class LemmaConstants:
    """varpi, phi1, phi2, sigma1, sigma2, sigma3, sigma, rho0 and K at one point."""

    varpi: Any
    phi1: Any
    phi2: Any
    sigma1: Any
    sigma2: Any
    sigma3: Any
    sigma: Any
    rho0: Any
    ultimate_coefficient: Any

    @classmethod
    def at(cls, v: Values) -> LemmaConstants:
        return cls(varpi(v), phi1(v), phi2(v), sigma1(v), sigma2(v), sigma3(v), sigma(v),
                   rho0(v), ultimate_coefficient(v))

    def to_dict(self) -> dict[str, float]:
        """Each constant as a float (``exact_dict`` gives the rational strings)."""
        return {name: float(value) for name, value in self.__dict__.items()}

    def exact_dict(self) -> dict[str, Any]:
        """Each constant as ``{"exact": "p/q", "float": x}`` when it is a Fraction."""
        return {name: rational_entry(value) if isinstance(value, Fraction) else float(value)
                for name, value in self.__dict__.items()}


__all__ = [
    "phi1", "phi2", "sigma1", "sigma2", "sigma3", "sigma3_terms", "sigma", "rho0",
    "bound61", "bound61_squared", "ultimate_coefficient", "LemmaConstants",
    "tau1", "tau2", "tau3", "tau4", "varpi",
]
