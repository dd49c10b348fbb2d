"""Issue item 4(e): the convergence study reports what it observes, for the free string and the closed loop."""

from __future__ import annotations

import json

import numpy as np
import pytest

import sim
from sim.converge import convergence_study
from stabcheck.cli import main
from stabcheck.params import PAPER_GAINS, PAPER_PLANT


def test_free_string_converges_at_second_order_in_dz() -> None:
    report = convergence_study(PAPER_PLANT, PAPER_GAINS, free=True, t_end=10.0)
    assert report.converged and report.verdicts_agree
    diffs = report.space.differences["p_s"]
    # measured: 3.6e-5, 9.1e-6
    assert diffs[0] < 5e-5
    assert 1.9 < report.space.observed_orders()["p_s"][0] < 2.1
    # in dt the differences are at accumulated round-off (<1e-7 of the amplitude)
    assert max(report.time.differences["p_s"]) < 1e-7


def test_tame_closed_loop_converges_at_second_order_in_dt_and_dz() -> None:
    """Far from the barrier (p(z,0) = 0.001 z) with a slow Nussbaum gain (omega_x = 1e-6)."""
    report = convergence_study(PAPER_PLANT, PAPER_GAINS, omega_x=1e-6, p0=lambda z: 0.001 * z, t_end=10.0)
    assert report.converged, report.summary
    for ladder in (report.time, report.space):
        for name in ("p_s", "u", "ub", "x"):
            order = ladder.observed_orders()[name][0]
            assert 1.8 < order < 2.2, (ladder.parameter, name, order)


def test_paper_closed_loop_does_not_converge_but_always_leaves_the_barrier() -> None:
    """The paper's gains with the documented defaults: a result, not an assumption.

    Measured (dt = 1e-4, dz = 0.05 base): every one of the five runs leaves |p(s,t)| < B
    (stop times 3.3-7.4 s), with the input saturated more than 99% of the time and |ub|
    above 1e40; the trajectories themselves do not converge (x changes by ~1e7 per step).
    """
    report = convergence_study(PAPER_PLANT, PAPER_GAINS, t_end=20.0)
    assert not report.converged
    assert report.verdicts_agree and set(report.verdict_codes) == {"constraint_violated"}
    runs = list(report.time.runs) + list(report.space.runs[1:])
    assert len(runs) == 5
    for run in runs:
        assert run["stop_reason"] == "left_barrier_domain" and run["stop_time"] < 10.0
        assert run["saturated_fraction"] > 0.99 and run["max_abs_ub"] > 1e40
    assert "NOT CONVERGED" in report.summary
    json.dumps(report.to_dict(), allow_nan=False)


def test_report_differences_are_what_they_say() -> None:
    report = convergence_study(PAPER_PLANT, PAPER_GAINS, free=True, t_end=1.0, levels=2)
    a = sim.simulate(PAPER_PLANT, PAPER_GAINS, free=True, t_end=1.0, store_every=100)
    b = sim.simulate(PAPER_PLANT, PAPER_GAINS, free=True, t_end=1.0, dz=0.025, store_every=100)
    assert report.space.differences["p_s"][0] == pytest.approx(np.abs(a.p_s - b.p_s).max(), rel=1e-12)
    assert report.space.differences["p_field"][0] == pytest.approx(np.abs(a.p - b.p[:, ::2]).max(), rel=1e-12)


def test_sample_interval_must_be_a_multiple_of_dt() -> None:
    with pytest.raises(ValueError, match="multiple of dt"):
        convergence_study(PAPER_PLANT, PAPER_GAINS, free=True, t_end=1.0, sample_interval=0.00015)


def test_converge_cli(capsys) -> None:
    code = main(["converge", "--free", "--t-end", "2", "--json", "--quiet"])
    out = json.loads(capsys.readouterr().out)
    assert code == 0 and out["converged"] is True
    assert set(out["time_refinement"]["differences"]) == {"p_s", "u", "ub", "x", "p_field"}
    code = main(["converge", "--t-end", "20", "--quiet"])
    text = capsys.readouterr().out
    assert code == 1 and "NOT CONVERGED" in text and "refinement in dz" in text
