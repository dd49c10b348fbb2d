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
    """The paper's gains with the documented defaults, continuous loop: a result, not an assumption.

    Measured (base dt = 1e-4, dz = 0.05, 7 runs of the three ladders): in every run the input is
    saturated more than 99.99% of the time, |ub| exceeds 1e57 and x moves by ~2.4e7 rad per step
    (its phase is not resolved: the runs say so); two of the seven leave |p(s,t)| < B (at 8.24 s),
    the others stay inside until 20 s.  Which run breaches B, and when, is not decided by the
    resolution: the trajectories do not converge.
    """
    report = convergence_study(PAPER_PLANT, PAPER_GAINS, t_end=20.0)
    assert not report.converged
    assert "NOT CONVERGED (continuous loop)" in report.summary
    runs = list(report.time.runs) + list(report.space.runs[1:]) + list(report.both.runs[1:])
    assert len(runs) == 7 and report.loop == "continuous"
    assert set(report.verdict_codes) <= {"constraint_violated", "misbehaves"}
    for run in runs:
        assert run["saturated_fraction"] > 0.99 and run["max_abs_ub"] > 1e20
        assert run["phase_resolved"] is False and run["max_phase_step"] > 1e6
    json.dumps(report.to_dict(), allow_nan=False)


@pytest.mark.slow
def test_paper_closed_loop_statistics_survive_refinement() -> None:
    """Perturbing p(z,0) by 1e-9 (relative) changes single runs completely, but at every one of the
    seven resolutions no perturbed run is "ok" and every run is saturated all the time.

    Measured with 8 runs each: 25%, 75%, 50% (dt, dt/2, dt/4), 50%, 50% (dz/2, dz/4) and 88%, 62%
    (both halved, quartered) leave |p(s,t)| < B within 20 s.
    """
    report = convergence_study(PAPER_PLANT, PAPER_GAINS, t_end=20.0, perturbations=8)
    assert len(report.perturbations) == 7
    for stats in report.perturbations:
        assert stats.runs == 8 and stats.ok_fraction == 0.0
        assert stats.saturated_fraction_min > 0.99
    assert min(stats.left_barrier_fraction for stats in report.perturbations) > 0.0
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
    assert out["loop"] == "continuous" and out["joint_refinement"]["parameter"] == "dt,dz"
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

    plant = PAPER_PLANT.replace(D="0.5")
    strong = sim.Disturbance(lambda t: 0.5 * np.sin(2 * t), 0.5, "0.5*sin(2*t)")
    kwargs = {"omega_x": 1e-12, "p0": lambda z: 0.001 * z, "disturbance": strong}
    tr = sim.simulate(plant, PAPER_GAINS, t_end=4.0, store_every=100, **kwargs)
    assert tr.stop_reason == "left_barrier_domain"
    mask = _on_grid(tr.t, 0.01)
    assert not mask[-1] and mask[:-1].all()
    report = convergence_study(plant, PAPER_GAINS, t_end=4.0, levels=2, **kwargs)
    for ladder in report.ladders:
        for until in ladder.compared_until:
            assert abs(until / 0.01 - round(until / 0.01)) < 1e-6 and until < tr.stop_time


def test_sizes_are_taken_over_the_common_window() -> None:
    """A run that grows after the others stopped does not set the size of a relative tolerance."""
    from sim.converge import compare_runs

    rest = {"free": True, "p0": lambda z: 0.0 * z, "store_every": 100}    # the disturbance makes it grow
    a = sim.simulate(PAPER_PLANT, PAPER_GAINS, t_end=2.0, **rest)
    b = sim.simulate(PAPER_PLANT, PAPER_GAINS, t_end=2.0, dz=0.025, **rest)
    short = sim.simulate(PAPER_PLANT, PAPER_GAINS, t_end=0.5, **rest)
    full = compare_runs(a, b, 0.01, 21)
    part = compare_runs(short, b, 0.01, 21)
    window = b.t <= 0.5 + 1e-12
    assert part.compared_until == pytest.approx(0.5) and part.common_samples == 51
    assert part.scales["p_s"] == np.abs(b.p_s[window]).max() < full.scales["p_s"]
    assert part.differences["p_s"] == pytest.approx(np.abs(short.p_s - b.p_s[window]).max(), rel=1e-12)


def test_runs_too_short_to_compare_are_refused_not_called_converged() -> None:
    with pytest.raises(ValueError, match="shorter than 5 sample intervals"):
        convergence_study(PAPER_PLANT, PAPER_GAINS, free=True, t_end=0.03)
    # a closed loop that stops after two sample intervals: not converged, and the report says why
    plant = PAPER_PLANT.replace(D="40")
    kick = sim.Disturbance(lambda t: 40.0 + 0.0 * t, 40.0, "40")
    report = convergence_study(plant, PAPER_GAINS, t_end=1.0, levels=2, omega_x=1e-12, disturbance=kick)
    assert report.time.runs[0]["stop_time"] < 0.05
    assert not report.converged
    assert any("sample intervals" in p and "in common" in p for p in report.time.problems)


def test_joint_ladder_halves_dt_and_dz_together() -> None:
    report = convergence_study(PAPER_PLANT, PAPER_GAINS, free=True, t_end=2.0, levels=3)
    both = report.both
    assert both is not None and both.parameter == "dt,dz"
    assert [(r["dt"], r["dz"]) for r in both.runs] == [(1e-4, 0.05), (5e-5, 0.025), (2.5e-5, 0.0125)]
    # the free string's error is dominated by dz: the joint ladder converges at order 2 as well
    assert 1.9 < both.observed_orders()["p_s"][0] < 2.1
    assert report.converged


def test_half_step_check_compares_the_common_window() -> None:
    from sim.converge import half_step_check

    gains = PAPER_GAINS.replace(uM=50)
    kwargs = {"p0": lambda z: 0.04 * z, "omega_x": 1e-6, "t_end": 0.5}
    tr = sim.simulate(PAPER_PLANT, gains, dt=2.5e-5, store_every=400, **kwargs)
    check = half_step_check(PAPER_PLANT, gains, tr, **kwargs)
    fine = sim.simulate(PAPER_PLANT, gains, dt=1.25e-5, store_every=800, **kwargs)
    assert check.converged and check.compared_until == pytest.approx(0.5)
    assert check.differences["x"] == pytest.approx(np.abs(tr.x - fine.x).max(), rel=1e-12)
    assert fine.u_mean is not None and tr.u_mean is not None
    assert check.differences["u"] == pytest.approx(np.abs(tr.u_mean[1:] - fine.u_mean[1:]).max(), rel=1e-12)
