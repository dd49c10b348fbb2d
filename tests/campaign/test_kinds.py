"""The other kinds, batch by batch (the engine is kind-agnostic; these run the task function in-process).

Each row is compared with an independent path: a gain map's certified verdict with the
exact batch elimination of ``sweep``; a perturbed member with ``validate_many`` on the
perturbed design; a search with ``falsify`` called directly with the same seed.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from stabcheck.campaign.cases import perturbation_factors
from stabcheck.campaign.spec import parse_spec
from stabcheck.campaign.tasks import columns, prepare, run_batch
from stabcheck.model.params import Design
from stabcheck.search.scan import design_with
from stabcheck.search.sweep import sweep_1d
from stabcheck.validation.cases import paper_case
from stabcheck.validation.falsify import falsify
from stabcheck.validation.point import choose_point, resolve_conditions
from stabcheck.validation.runner import validate_many

SIM = {"t_end": 0.05, "dz": 0.1}


def test_gain_map_rows_carry_the_certified_verdict_and_a_run() -> None:
    spec = parse_spec({"kind": "gain-map", "design": {"mode": "sharpened"}, "simulation": SIM,
                       "map": {"x": "k1", "x_range": "0.5:6:3"}})
    work = prepare(spec)
    table = run_batch(work, [0, 1, 2])
    xs = [0.5, 3.25, 6.0]
    sweep = sweep_1d(work.design.plant, work.design.gains, "k1", xs, "sharpened", margins=False)
    assert table["feasible"].tolist() == [s.feasible for s in sweep.samples]
    assert table["param.k1"].tolist() == xs
    assert table["constants_valid"].tolist() == table["feasible"].tolist()
    assert (table["stop_time"] > 0).all()
    assert list(table.columns)[:len(columns("gain-map"))] == list(columns("gain-map"))


def test_perturbed_members_are_the_nominal_design_scaled_and_validated_as_in_process() -> None:
    spec = parse_spec({"kind": "perturbation", "design": {"mode": "sharpened"}, "simulation": SIM,
                       "draw": {"count": 4, "seed": 2}, "perturbation": {"spread": {"k1": 0.2, "T": 0.05}}})
    work = prepare(spec)
    table = run_batch(work, [3])
    f = perturbation_factors(spec, 3)
    k1 = float(work.design.gains.k1) * f["k1"]
    T = float(work.design.plant.T) * f["T"]
    assert table["param.k1"].iloc[0] == k1 and table["param.T"].iloc[0] == T
    plant, gains = design_with(work.design.plant, work.design.gains, {"k1": k1, "T": T})
    design = Design(plant, gains)
    choice = choose_point(design, resolve_conditions("sharpened"))
    (expected,) = validate_many(design, choice, [paper_case(float(plant.s))], spec.simulation)
    assert table["feasible"].iloc[0] == choice.valid
    assert table["status"].iloc[0] == expected.status
    assert table["check.constraint.margin"].iloc[0] == expected.check("constraint").margin


@pytest.mark.parametrize("seed_offset", [0, 1])
def test_a_search_row_is_the_search_with_that_seed(seed_offset: int) -> None:
    spec = parse_spec({"kind": "falsification", "design": {"mode": "sharpened"}, "simulation": SIM,
                       "draw": {"count": 2, "seed": 10},
                       "falsification": {"budget": 4, "optimiser": "random", "targets": ["(54)"]}})
    work = prepare(spec)
    assert work.choice is not None
    row = run_batch(work, [seed_offset]).iloc[0]
    found = falsify(work.design, work.choice, spec.simulation, 4, optimiser="random", seed=10 + seed_offset,
                    targets=("(54)",), convergence=False)
    assert row["seed"] == 10 + seed_offset and row["evaluations"] == len(found.evaluations)
    assert row["worst_margin"] == found.worst.margin and row["worst_check"] == found.worst.check
    assert np.array_equal(row[[c for c in row.index if c.startswith("v.")]].to_numpy(dtype=float),
                          np.array(found.worst.vector))
    assert math.isfinite(row["check.54.margin"])
