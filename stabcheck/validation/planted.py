"""Planted problems: objectives on the case vector's box with a known violation region of small measure.

What a falsifier must do is find the few cases where a margin turns negative.  A planted
problem is a stand-in for the simulated margin with the answer known: a relative margin
in (-1, 1) on the box of :data:`~stabcheck.validation.cases.VECTOR_BOUNDS` that is negative
exactly inside a ball (in normalised coordinates u in [0, 1]^24, over some of the
coordinates), with multiplicative ripples outside that add local minima but never change
the sign.  The region's measure (the fraction of the box) is known in closed form, so
random sampling's chance per evaluation is known too:

    margin(u) = tanh(4 (r(u) - radius)) (1 + ripple sin^2(pi frequency sum_i u_i)),
    r(u) = || u[active] - centre ||_2.

:func:`evaluations_to_violation` runs :func:`~stabcheck.validation.falsify.minimise` on a
problem until the first violation (or the budget); the test and the benchmark compare an
optimiser with random sampling in the same run.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from stabcheck.validation.cases import VECTOR_BOUNDS
from stabcheck.validation.falsify import minimise

__all__ = ["PlantedProblem", "PLANTED", "evaluations_to_violation"]

_BOX = np.array(VECTOR_BOUNDS, dtype=np.float64)


@dataclass(frozen=True)
class PlantedProblem:
    """A margin on the case-vector box, negative exactly on a ball of known measure (module docstring)."""

    name: str
    active: tuple[int, ...]
    centre: tuple[float, ...]
    radius: float
    ripple: float = 0.3
    frequency: float = 3.0

    def normalised(self, vector: tuple[float, ...]) -> np.ndarray:
        return (np.asarray(vector, dtype=np.float64) - _BOX[:, 0]) / (_BOX[:, 1] - _BOX[:, 0])

    def distance(self, vector: tuple[float, ...]) -> float:
        u = self.normalised(vector)
        return float(np.linalg.norm(u[list(self.active)] - np.asarray(self.centre)))

    def margin(self, vector: tuple[float, ...]) -> float:
        u = self.normalised(vector)
        wobble = 1.0 + self.ripple * math.sin(math.pi * self.frequency * float(u.sum())) ** 2
        return math.tanh(4.0 * (self.distance(vector) - self.radius)) * wobble

    def violated(self, vector: tuple[float, ...]) -> bool:
        return self.distance(vector) < self.radius

    def batch(self, vectors: list[tuple[float, ...]]) -> list[tuple[float, str]]:
        return [(self.margin(v), self.name) for v in vectors]

    @property
    def measure(self) -> float:
        """The region's fraction of the box.

        The k-ball's volume, halved per coordinate where the centre is on a face."""
        k = len(self.active)
        volume = math.pi ** (k / 2) / math.gamma(k / 2 + 1) * self.radius ** k
        on_face = sum(1 for c in self.centre if c in (0.0, 1.0))
        return volume / 2 ** on_face


#: an interior ball in 3 coordinates, a corner ball in 4, an interior ball in all 24
PLANTED: tuple[PlantedProblem, ...] = (
    PlantedProblem("ball in 3 of 24 coordinates", (0, 22, 23), (0.7, 0.2, 0.6), 0.08),
    PlantedProblem("corner ball in 4 of 24 coordinates", (0, 5, 12, 22), (1.0, 1.0, 0.0, 1.0), 0.15),
    PlantedProblem("ball in all 24 coordinates", tuple(range(24)),
                   tuple(0.25 + 0.5 * ((7 * i) % 11) / 10 for i in range(24)), 0.45),
)


def evaluations_to_violation(problem: PlantedProblem, optimiser: str, budget: int, seed: int) -> int | None:
    """How many evaluations ``optimiser`` needs to find a violation of ``problem`` (None: not within ``budget``)."""
    evaluations = minimise(problem.batch, VECTOR_BOUNDS, budget, optimiser=optimiser, seed=seed, stop_below=0.0)
    for k, e in enumerate(evaluations, start=1):
        if e.margin < 0:
            return k
    return None
