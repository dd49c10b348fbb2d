"""Case ids and slices of the draw: any slice equals the same rows of the full draw, bit for bit."""

from __future__ import annotations

from hypothesis import given
from hypothesis import strategies as st

from stabcheck.campaign.cases import draw_vectors_slice, drawn_cases, map_point, perturbation_factors
from stabcheck.campaign.engine import batches
from stabcheck.campaign.spec import parse_spec
from stabcheck.validation.draw import draw_cases, draw_vectors

from campaign_helpers import tiny_spec


@given(seed=st.integers(0, 2 ** 32), start=st.integers(0, 40), length=st.integers(0, 8))
def test_a_slice_of_the_draw_is_the_same_rows_of_the_whole_draw(seed: int, start: int, length: int) -> None:
    whole = draw_vectors(start + length + 1, seed)
    assert draw_vectors_slice(seed, start, start + length) == whole[start:start + length]


def test_drawn_cases_are_the_draws_cases() -> None:
    spec = tiny_spec(draw={"count": 12, "seed": 5, "margin": 0.1, "velocity_scale": 0.3})
    expected = draw_cases(12, 5, margin=0.1, velocity_scale=0.3)
    assert drawn_cases(spec, [11, 0, 4]) == [expected[11], expected[0], expected[4]]


@given(indices=st.lists(st.integers(0, 500), unique=True).map(sorted), size=st.integers(1, 20))
def test_batches_cover_the_indices_once_in_runs_of_consecutive_cases(indices: list[int], size: int) -> None:
    cut = batches(indices, size)
    assert [i for b in cut for i in b] == indices
    assert all(0 < len(b) <= size and b == list(range(b[0], b[-1] + 1)) for b in cut)


@given(index=st.integers(0, 10 ** 6))
def test_perturbation_factors_stay_in_their_spread(index: int) -> None:
    spec = parse_spec({"kind": "perturbation", "perturbation": {"spread": {"k1": 0.1, "T": 0.02}}})
    f = perturbation_factors(spec, index)
    assert set(f) == {"k1", "T"} and abs(f["k1"] - 1) <= 0.1 and abs(f["T"] - 1) <= 0.02
    assert perturbation_factors(spec, index) == f


def test_map_points_are_row_major_over_the_grid() -> None:
    spec = parse_spec({"kind": "gain-map", "map": {"x": "k1", "x_range": "1:3:3", "y": "k2", "y_range": "5:6:2"}})
    assert spec.count == 6
    points = [map_point(spec, i) for i in range(6)]
    assert [dict(p.values) for p in points][:4] == [{"k1": 1.0, "k2": 5.0}, {"k1": 2.0, "k2": 5.0},
                                                    {"k1": 3.0, "k2": 5.0}, {"k1": 1.0, "k2": 6.0}]
    assert [(p.row, p.column) for p in points] == [(r, c) for r in range(2) for c in range(3)]
