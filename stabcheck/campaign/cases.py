"""Case ids and the case behind each id: any slice of a campaign, computed from the spec alone.

A campaign's cases are numbered 0, 1, ..., count - 1; the *case id* is
``"<identity hash>:<index>"`` (:func:`case_id`), so an id names one case of one campaign
identity (:meth:`~stabcheck.campaign.spec.CampaignSpec.identity`) and nothing else.
What an index stands for, per kind:

* ``validation``: the index-th case of the reproducible draw
  (:func:`stabcheck.validation.draw.draw_cases` with the spec's seed, margin and velocity
  scale);
* ``perturbation``: the index-th perturbed design (each parameter of ``spread`` multiplied
  by 1 + spread * (2 u - 1), u uniform on [0, 1) from PCG64 seeded with
  ``SeedSequence([seed, 1])``) with the paper's initial state, or with the index-th drawn
  case;
* ``gain-map``: the index-th point of the grid in row-major order (the y value slowest);
* ``falsification``: the index-th search, with seed ``seed + index``.

:func:`draw_vectors_slice` returns rows ``start..stop-1`` of
:func:`~stabcheck.validation.draw.draw_vectors` without drawing the rows before them: each
row consumes a fixed number of generator outputs (3 per entry), so the generator is
advanced (``PCG64.advance``) past the earlier rows.  That a slice equals the same rows of
the full draw, bit for bit, is a test (tests/campaign/test_cases.py); a worker can then
build any batch of a 10^6-case campaign in microseconds.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from stabcheck.campaign.spec import CampaignSpec
from stabcheck.model.params import Design
from stabcheck.search.scan import design_with
from stabcheck.validation.cases import Case, paper_case
from stabcheck.validation.draw import draw_vectors

__all__ = ["case_id", "draw_vectors_slice", "drawn_cases", "MapPoint", "map_point", "point_design",
           "perturbed_design", "perturbation_factors", "initial_case"]


def case_id(identity: str, index: int) -> str:
    """The id of case ``index`` of the campaign of identity hash ``identity``."""
    return f"{identity}:{index}"


def draw_vectors_slice(seed: int, start: int, stop: int) -> list[tuple[float, ...]]:
    """Rows ``start`` to ``stop - 1`` of ``draw_vectors(stop, seed)`` (defaults), drawn from row ``start`` on."""
    if not 0 <= start <= stop:
        raise ValueError(f"a slice of a draw needs 0 <= start <= stop, got {start}, {stop}")
    return [] if stop == start else draw_vectors(stop - start, seed, start=start)


def drawn_cases(spec: CampaignSpec, indices: Sequence[int]) -> list[Case]:
    """The drawn cases of ``indices`` (ascending or not; each drawn from its own offset)."""
    out = []
    for i in indices:
        (vector,) = draw_vectors_slice(spec.draw.seed, i, i + 1)
        out.append(Case.from_vector(vector, margin=spec.draw.margin, velocity_scale=spec.draw.velocity_scale))
    return out


def perturbation_factors(spec: CampaignSpec, index: int) -> dict[str, float]:
    """The multipliers 1 + spread (2u - 1) of member ``index`` (module docstring)."""
    if spec.perturbation is None:
        raise ValueError("not a perturbation campaign")
    names = [name for name, _ in spec.perturbation.spread]
    bitgen = np.random.PCG64(np.random.SeedSequence([spec.draw.seed, 1]))
    bitgen.advance(index * len(names))
    u = np.random.Generator(bitgen).random(len(names))
    return {name: 1.0 + w * (2.0 * float(x) - 1.0)
            for (name, w), x in zip(spec.perturbation.spread, u, strict=True)}


def perturbed_design(spec: CampaignSpec, nominal: Design, index: int) -> tuple[Design, dict[str, float]]:
    """Member ``index``: the nominal design with each spread parameter multiplied by its factor."""
    factors = perturbation_factors(spec, index)
    values = {}
    for name, factor in factors.items():
        base = getattr(nominal.plant, name, None)
        if base is None:
            base = getattr(nominal.gains, name)
        values[name] = float(base) * factor
    plant, gains = design_with(nominal.plant, nominal.gains, values)
    return Design(plant, gains, f"{nominal.source} perturbed"), values


@dataclass(frozen=True)
class MapPoint:
    """One point of a gain map: its grid position and parameter values."""

    index: int
    row: int
    column: int
    values: tuple[tuple[str, float], ...]


def map_point(spec: CampaignSpec, index: int) -> MapPoint:
    """Point ``index`` of the map (row-major: the x value fastest)."""
    if spec.map is None:
        raise ValueError("not a gain-map campaign")
    xs, ys = spec.map.axes()
    row, column = divmod(index, len(xs))
    values: list[tuple[str, float]] = [(spec.map.x, xs[column])]
    if ys is not None and spec.map.y is not None:
        values.append((spec.map.y, ys[row]))
    return MapPoint(index, row, column, tuple(values))


def point_design(nominal: Design, point: MapPoint) -> Design:
    plant, gains = design_with(nominal.plant, nominal.gains, dict(point.values))
    return Design(plant, gains, nominal.source)


def initial_case(spec: CampaignSpec, choice: str, index: int, design: Design) -> Case:
    """Section IV's initial state (``paper``) or the index-th drawn case (``drawn``)."""
    if choice == "paper":
        return paper_case(float(design.plant.s))
    return drawn_cases(spec, [index])[0]
