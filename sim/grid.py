"""The spatial grid and the quadratures consistent with the finite-difference scheme.

Nodes z_i = i dz, i = 0..n, with z_0 = 0 (clamped end (2)) and z_n = s (tip mass).
The scheme of :mod:`sim.scheme` is the lumped-mass (finite-volume) discretisation
of (1)-(3): node i carries the mass m dz (interior) or m dz/2 + M (tip), and the
string energy is stored in the n cells [z_{j-1}, z_j].  The quadratures below are
the ones under which that scheme conserves its discrete energy exactly (see
:func:`sim.monitors.energy_balance`), so a Lyapunov functional such as H(t) of
(31) evaluated with them is consistent with the simulation:

* ``integral(f)`` -- int_0^s f dz by the trapezoidal rule (the lumped-mass
  weights dz/2, dz, ..., dz, dz/2): use it for int p_t^2 dz and int p p_t dz;
* ``integral_of_squared_gradient(p)`` -- int_0^s p'^2 dz as sum_j dz g_j^2 with
  the cell slopes g_j = (p_j - p_{j-1}) / dz: the scheme's potential energy is
  (T/2) times it;
* ``boundary_slope(f)`` -- f'(s) by the second-order one-sided difference
  (3 f_n - 4 f_{n-1} + f_{n-2}) / (2 dz), the "sensor" the controller uses for
  p'(s,t), p_t'(s,t) and p_tt'(s,t).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

__all__ = ["Grid", "GridError"]


class GridError(ValueError):
    """The grid cannot be built: dz does not divide s, or too few cells."""


@dataclass(frozen=True)
class Grid:
    """Uniform grid on [0, s] with ``n`` cells of width ``dz`` (n = s/dz must be an integer >= 3)."""

    s: float
    dz: float
    n: int = field(init=False)

    def __post_init__(self) -> None:
        if not (math.isfinite(self.s) and self.s > 0):
            raise GridError(f"s = {self.s!r}: the string length must be a positive number")
        if not (math.isfinite(self.dz) and self.dz > 0):
            raise GridError(f"dz = {self.dz!r}: the grid spacing must be a positive number")
        ratio = self.s / self.dz
        n = int(round(ratio))
        if abs(ratio - n) > 1e-9 * max(1.0, ratio):
            raise GridError(f"dz = {self.dz:g} does not divide s = {self.s:g} into whole cells "
                            f"(s/dz = {ratio:.12g}); choose dz = s/n")
        if n < 3:
            raise GridError(f"dz = {self.dz:g} gives {n} cells; at least 3 are needed")
        object.__setattr__(self, "n", n)
        object.__setattr__(self, "dz", self.s / n)

    @classmethod
    def with_cells(cls, s: float, n: int) -> Grid:
        """The grid with ``n`` cells on [0, s]."""
        return cls(s, s / n)

    @property
    def z(self) -> NDArray[np.float64]:
        """Node positions z_0 = 0, ..., z_n = s."""
        return np.linspace(0.0, self.s, self.n + 1)

    @property
    def weights(self) -> NDArray[np.float64]:
        """Trapezoidal (lumped-mass) quadrature weights: dz/2, dz, ..., dz, dz/2."""
        wts = np.full(self.n + 1, self.dz)
        wts[0] = wts[-1] = 0.5 * self.dz
        return wts

    def integral(self, f: NDArray[np.float64]) -> Any:
        """int_0^s f dz with the scheme's weights; ``f`` has the grid on its last axis."""
        f = np.asarray(f, dtype=np.float64)
        self._check(f)
        return f @ self.weights

    def gradient(self, f: NDArray[np.float64]) -> NDArray[np.float64]:
        """Cell slopes g_j = (f_j - f_{j-1}) / dz, j = 1..n (last axis shrinks by one)."""
        f = np.asarray(f, dtype=np.float64)
        self._check(f)
        return np.diff(f, axis=-1) / self.dz

    def integral_of_squared_gradient(self, f: NDArray[np.float64]) -> Any:
        """int_0^s f'^2 dz as sum_j dz g_j^2: (T/2) times it is the scheme's potential energy."""
        g = self.gradient(f)
        return (g * g).sum(axis=-1) * self.dz

    def integral_of_gradient_product(self, f: NDArray[np.float64], h: NDArray[np.float64]) -> Any:
        """sum_j dz g_j(f) g_j(h): the leapfrog potential energy uses it with consecutive levels."""
        return (self.gradient(f) * self.gradient(h)).sum(axis=-1) * self.dz

    def boundary_slope(self, f: NDArray[np.float64]) -> Any:
        """f'(s) ~ (3 f_n - 4 f_{n-1} + f_{n-2}) / (2 dz), second order."""
        f = np.asarray(f, dtype=np.float64)
        self._check(f)
        return (3.0 * f[..., -1] - 4.0 * f[..., -2] + f[..., -3]) / (2.0 * self.dz)

    def sample(self, func_or_array: Any, name: str) -> NDArray[np.float64]:
        """Values on the nodes of a callable f(z) (vectorised or not) or of an array of length n+1."""
        z = self.z
        if callable(func_or_array):
            try:
                values = np.asarray(func_or_array(z), dtype=np.float64)
                if values.shape != z.shape:
                    values = np.broadcast_to(values, z.shape).astype(np.float64)
            except (TypeError, ValueError):
                values = np.array([float(func_or_array(zi)) for zi in z])
        else:
            values = np.asarray(func_or_array, dtype=np.float64)
            if values.shape != z.shape:
                raise ValueError(f"{name}: an array on the grid needs {z.size} values "
                                 f"(n = {self.n} cells of dz = {self.dz:g}), got shape {values.shape}")
        if not np.all(np.isfinite(values)):
            raise ValueError(f"{name}: the initial condition contains non-finite values")
        return values.copy()

    def _check(self, f: NDArray[np.float64]) -> None:
        if f.shape[-1] != self.n + 1:
            raise ValueError(f"expected {self.n + 1} values on the last axis, got {f.shape[-1]}")

    def to_dict(self) -> dict[str, float | int]:
        return {"s": self.s, "dz": self.dz, "cells": self.n}
