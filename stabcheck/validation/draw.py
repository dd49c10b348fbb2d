"""Reproducible draws of cases: the same cases for the same seed and count, wherever and however run.

``validate --examples N --seed S`` validates the cases :func:`draw_cases` returns for
(N, S).  The draw is numpy's PCG64 generator seeded with S and nothing else: no
hypothesis (whose derandomised generation mixes in literal constants of the
non-installed modules it finds, so the "same" draw differed between an installed
package, a source checkout and an in-process caller), no example database, no file
written anywhere.  The first N cases of a draw of N + k cases are the N cases of the
draw of N (each case consumes a fixed number of generator outputs).

Each entry of the case vector (:data:`~stabcheck.validation.cases.VECTOR_BOUNDS`) is,
independently, with probability :data:`EDGE_PROBABILITY` an edge value (a bound of its
interval, or 0 where 0 lies inside) and otherwise uniform on its interval: boundary
values are where a bound such as |p(s,0)| < B or |d| <= D is tight, the role hypothesis's
preference for simple values used to play.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from stabcheck.validation.cases import (
    DEFAULT_MARGIN,
    DEFAULT_VELOCITY_SCALE,
    VECTOR_BOUNDS,
    VECTOR_NAMES,
    Case,
)

__all__ = ["EDGE_PROBABILITY", "draw_vectors", "draw_cases", "fresh_seed"]

#: probability that an entry of a drawn vector takes an edge value instead of a uniform one
EDGE_PROBABILITY = 0.2


def _edges(lo: float, hi: float) -> tuple[float, ...]:
    return (lo, hi, 0.0) if lo < 0.0 < hi else (lo, hi)


#: generator outputs per case-vector entry: pick (edge or interior), which edge, the uniform
UNIFORMS_PER_ENTRY = 3


def draw_vectors(count: int, seed: int = 0, *, max_amplitude: float = 1.0, max_velocity: float = 1.0,
                 controller_states: bool = True, start: int = 0) -> list[tuple[float, ...]]:
    """``count`` case vectors from the generator seeded with ``seed`` (see the module docstring).

    ``max_amplitude`` and ``max_velocity`` cap the shape amplitudes; ``controller_states=False``
    fixes x(0) = ub(0) = 0.  Every vector consumes 3 uniforms per entry, so draws are prefixes
    of each other, and ``start`` skips the first ``start`` vectors without drawing them (the
    generator is advanced): ``draw_vectors(n, s, start=k)`` is ``draw_vectors(k + n, s)[k:]``.
    """
    if count < 1:
        raise ValueError(f"a draw needs a positive count, got {count}")
    if int(seed) != seed or seed < 0:
        raise ValueError(f"the seed of a draw is an integer >= 0, got {seed!r}")
    bounds = []
    for name, (lo, hi) in zip(VECTOR_NAMES, VECTOR_BOUNDS, strict=True):
        if name == "p_amplitude":
            hi = min(hi, max_amplitude)
        elif name == "v_amplitude":
            hi = min(hi, max_velocity)
        elif name in ("x0", "ub0") and not controller_states:
            lo = hi = 0.0
        bounds.append((lo, hi))
    if int(start) != start or start < 0:
        raise ValueError(f"the start of a draw is an integer >= 0, got {start!r}")
    bitgen = np.random.PCG64(int(seed))
    bitgen.advance(int(start) * len(bounds) * UNIFORMS_PER_ENTRY)
    u = np.random.Generator(bitgen).random((count, len(bounds), UNIFORMS_PER_ENTRY))
    out = []
    for row in u:
        vec = []
        for (lo, hi), (pick, which, x) in zip(bounds, row, strict=True):
            if pick < EDGE_PROBABILITY:
                edges = _edges(lo, hi)
                vec.append(float(edges[min(int(which * len(edges)), len(edges) - 1)]))
            else:
                vec.append(float(lo + (hi - lo) * x))
        out.append(tuple(vec))
    return out


def draw_cases(count: int, seed: int = 0, *, margin: float = DEFAULT_MARGIN,
               velocity_scale: float = DEFAULT_VELOCITY_SCALE, **kwargs: Any) -> list[Case]:
    """``count`` cases of :func:`draw_vectors` built by :meth:`Case.from_vector`."""
    return [Case.from_vector(v, margin=margin, velocity_scale=velocity_scale)
            for v in draw_vectors(count, seed, **kwargs)]


def fresh_seed() -> int:
    """A seed from the operating system's entropy (for a draw that is new, yet replayable by its seed)."""
    entropy = np.random.SeedSequence().entropy
    return int(entropy) % (2 ** 32)  # type: ignore[arg-type]
