"""Issue item 4(e): the convergence study reports what it observes, for the free string and the closed loop."""

from __future__ import annotations

import json

import numpy as np
import pytest

import sim
from sim.converge import convergence_study
from stabcheck.cli import main
from stabcheck.model.params import PAPER_GAINS, PAPER_PLANT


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


def test_paper_closed_loop_does_not_converge_and_misbehaves_at_every_resolution() -> None:
    """The paper's gains with the documented defaults: a result, not an assumption.

    Measured (base dt = 1e-4, dz = 0.05): in all five runs the input is saturated more
    than 99% of the time and |ub| exceeds 1e27; four of the five leave |p(s,t)| < B
    (at 3.6-7.9 s) and the fifth stays inside until 20 s.  The trajectories do not
    converge: x changes by ~1e7 per step, so which run breaches B, and when, is decided
    by round-off (the closed loop is chaotic), not by the resolution.
    """
    report = convergence_study(PAPER_PLANT, PAPER_GAINS, t_end=20.0)
    assert not report.converged
    assert "NOT CONVERGED" in report.summary
    runs = list(report.time.runs) + list(report.space.runs[1:])
    assert len(runs) == 5
    assert set(report.verdict_codes) <= {"constraint_violated", "misbehaves"}
    assert sum(run["stop_reason"] == "left_barrier_domain" for run in runs) >= 3
    for run in runs:
        assert run["saturated_fraction"] > 0.99 and run["max_abs_ub"] > 1e20
    json.dumps(report.to_dict(), allow_nan=False)


def test_paper_closed_loop_statistics_survive_refinement() -> None:
    """Perturbing p(z,0) by 1e-9 (relative) changes single runs completely, but at every one of the
    five resolutions most perturbed runs leave the barrier and none is "ok".

    Measured with 40 runs each: 82%, 80%, 80% (dt, dt/2, dt/4) and 90%, 80% (dz/2, dz/4) leave
    |p(s,t)| < B within 20 s; saturated at least 99.4% of the time in every run.
    """
    report = convergence_study(PAPER_PLANT, PAPER_GAINS, t_end=20.0, perturbations=8)
    assert len(report.perturbations) == 5
    for stats in report.perturbations:
        assert stats.runs == 8 and stats.ok_fraction == 0.0
        assert stats.left_barrier_fraction >= 0.5
        assert stats.saturated_fraction_min > 0.99
    assert "perturbed ensemble" in report.summary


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


def test_closed_loop_converges_to_the_method_of_lines_solution_at_second_order() -> None:
    """Time coupling of string, controller and auxiliary states, against the same semi-discrete
    closed loop integrated by DOP853 (rtol 1e-10).  Tame loop: omega_x = 1e-6, p(z,0) = 0.001 z.

    Measured over 5 s (dt = 2e-4, 1e-4, 5e-5): u differs by 8.9e-6, 2.2e-6, 5.6e-7; x by
    1.4e-7, 3.6e-8, 9.0e-9; p(s,t) by 3.0e-9, 7.5e-10, 1.9e-10.
    """
    from sim.reference import method_of_lines
    from sim.verification import observed_orders

    times = np.arange(0, 5.0 + 1e-9, 0.01)
    ref = method_of_lines(PAPER_PLANT, PAPER_GAINS, p0=lambda z: 0.001 * np.asarray(z), omega_x=1e-6,
                          disturbance=lambda t: 0.1 * np.sin(2 * t), times=times)
    diffs: dict[str, list[float]] = {k: [] for k in ("p_s", "u", "ub", "x")}
    for dt in (2e-4, 1e-4, 5e-5):
        tr = sim.simulate(PAPER_PLANT, PAPER_GAINS, p0=lambda z: 0.001 * z, omega_x=1e-6, t_end=5.0, dt=dt,
                          store_every=int(round(0.01 / dt)))
        for k in diffs:
            diffs[k].append(float(np.abs(tr.signals[k] - ref[k]).max()))
    assert diffs["u"][1] < 5e-6 and diffs["p_s"][1] < 2e-9
    for k, values in diffs.items():
        assert all(1.9 < q < 2.1 for q in observed_orders(values)), (k, values)


def test_stopped_runs_are_compared_on_the_common_sampling_grid_only() -> None:
    """A run that stops stores its last good level off the 0.01 s grid; it must not be compared."""
    from sim.converge import _on_grid

    tr = sim.simulate(PAPER_PLANT, PAPER_GAINS, t_end=20.0, store_every=100)
    assert tr.stop_reason == "left_barrier_domain"
    mask = _on_grid(tr.t, 0.01)
    assert not mask[-1] and mask[:-1].all()
    report = convergence_study(PAPER_PLANT, PAPER_GAINS, t_end=20.0, levels=2)
    for ladder in (report.time, report.space):
        for until in ladder.compared_until:
            assert abs(until / 0.01 - round(until / 0.01)) < 1e-6
