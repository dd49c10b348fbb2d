"""A solver failure costs the margin or the cross-check, never the verdict: with every convex
program made to fail, check still exits 0/1 with the elimination's verdict and an exact point,
says what was lost, and a sweep keeps every sample."""

from __future__ import annotations

import json

import numpy as np
import pytest

from stabcheck.cli import main
from stabcheck.model.conditions import condition_set
from stabcheck.model.params import PAPER_GAINS, PAPER_PLANT, Design
from stabcheck.search import programs
from stabcheck.search.certify import certify
from stabcheck.search.programs import SolverError
from stabcheck.search.reduction import decide
from stabcheck.search.sweep import sweep_1d, sweep_2d


@pytest.fixture
def broken_solver(monkeypatch):
    def fail(*args, **kwargs):
        raise SolverError("solver status 'InsufficientProgress' (simulated failure)")
    monkeypatch.setattr(programs.FeasibilityProgram, "solve", fail)
    monkeypatch.setattr(programs.RateProgram, "solve", fail)


@pytest.mark.parametrize("mode,k1,expected", [("paper", "3", "infeasible"), ("paper", "1.5", "feasible"),
                                              ("sharpened", "3", "feasible")])
def test_check_keeps_its_verdict(broken_solver, capsys, mode, k1, expected):
    code = main(["--gains", "paper", "--mode", mode, "--set", f"k1={k1}", "--json"])
    data = json.loads(capsys.readouterr().out)
    assert code == (0 if expected == "feasible" else 1)
    assert data["verdict"] == expected
    assert data["solver_min_slack"] is None and data["solver"]["status"] == "failed"
    assert any("solver failure" in note for note in data["notes"])
    if expected == "feasible":
        assert data["point_checks_exactly"] and data["point_source"] == "the elimination's witness"
    else:
        assert data["infeasible_subset"] == ["(45)", "(46)", "(47)", "lemma3"]


def test_optimum_without_the_solver(broken_solver):
    result = certify(Design(PAPER_PLANT, PAPER_GAINS), "sharpened", "decay-rate", with_iis=False,
                     with_remedy=False)
    assert result.feasible and result.optimum is not None and result.optimum.relative_gap < 1e-9
    assert result.outer_search["solver_value"] is None
    assert any("cross-check" in note for note in result.notes)


def test_text_output_says_what_was_lost(broken_solver, capsys):
    code = main(["--gains", "paper", "--mode", "sharpened"])
    out = capsys.readouterr().out
    assert code == 0 and "FEASIBLE" in out and "unavailable" in out and "simulated failure" in out


def test_sweeps_keep_every_sample(broken_solver):
    values = np.linspace(0.5, 4, 15)
    sweep = sweep_1d(PAPER_PLANT, PAPER_GAINS, "k1", values, "paper")
    assert len(sweep.samples) == 15 and len(sweep.failures) == 15
    assert [s.feasible for s in sweep.samples] == [
        decide(condition_set("paper"), PAPER_PLANT, PAPER_GAINS.replace(k1=repr(float(v)))).feasible
        for v in values]
    assert sweep.boundary and abs(sweep.boundary[0] - 2) < 1e-6
    assert json.dumps(sweep.to_dict(), allow_nan=False)
    grid = sweep_2d(PAPER_PLANT, PAPER_GAINS, ("k1", "T"), (np.linspace(0.5, 4, 6), np.linspace(2, 8, 3)), "paper")
    assert grid.feasible.shape == (3, 6) and len(grid.failures) == 18
    assert json.dumps(grid.to_dict(), allow_nan=False)
