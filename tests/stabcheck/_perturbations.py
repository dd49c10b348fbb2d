"""Small exact perturbations of a certified auxiliary point, for the tests that no nearby point beats it."""

from __future__ import annotations

from collections.abc import Iterable, Iterator
from fractions import Fraction as Fr

import numpy as np

from stabcheck.model.conditions import ConditionSet, check_point
from stabcheck.model.params import AUX_FIELDS, Auxiliary, Gains, Plant


def feasible_perturbations(cs: ConditionSet, plant: Plant, gains: Gains, aux: Auxiliary, rng: np.random.Generator,
                           scales: Iterable[float], per_scale: int) -> Iterator[tuple[float, Auxiliary]]:
    """(scale, point): ``per_scale`` draws per relative scale of ``aux`` times exp(N(0, scale)) in each
    coordinate, rounded to exact rationals, of which those that meet every condition exactly."""
    for scale in scales:
        for _ in range(per_scale):
            factors = np.exp(rng.normal(0.0, scale, len(AUX_FIELDS)))
            point = Auxiliary(**{k: getattr(aux, k) * Fr(float(f)) for k, f in zip(AUX_FIELDS, factors, strict=True)})
            if check_point(cs, plant, gains, point).ok:
                yield scale, point
