"""``python -m stabcheck design``: named errors before any work; a found design re-certifies from its
TOML and its simulation verdicts reproduce."""

from __future__ import annotations

import contextlib
import io
import json
from fractions import Fraction
from pathlib import Path

import pytest

from stabcheck.cli import main
from stabcheck.design.evaluate import DesignProblem, evaluate_batch
from stabcheck.design.problem import Objective, Requirements, SimulationPlan
from stabcheck.design.space import SearchSpace
from stabcheck.model.conditions import check_point, condition_set
from stabcheck.model.params import Auxiliary, load_toml
from stabcheck.search.optimum import certified_optimum

#: a certified design (sharpened) whose loop meets the loose requirements below on a short horizon
START = ["--set", "k1=0.0747141", "--set", "k2=29.0721", "--set", "k3=0.713404", "--set", "k4=4.98328",
         "--set", "omega_x=6.54855e-08"]
LOOSE = ["--t-end", "1.5", "--settle-time", "1.0", "--settle-tol", "0.5", "--max-saturation", "0.99",
         "--max-ub", "100", "--ensemble", "1"]


def run(capsys: pytest.CaptureFixture[str], *argv: str) -> tuple[int, str, str]:
    capsys.readouterr()
    code = main(list(argv))
    captured = capsys.readouterr()
    return code, captured.out, captured.err


@pytest.mark.parametrize(("extra", "named"), [
    (["--free", "k1,kappa1"], "--free: 'kappa1' is not a free gain"),
    (["--free", "k1,B"], "uM and B are part of the problem"),
    (["--free", "k1", "--bounds", "k1=3:1"], "--bounds 'k1=3:1': need 0 < LO < HI"),
    (["--free", "k1", "--bounds", "k1=1e-30:1"], "must lie within k1's allowed range"),
    (["--free", "k1", "--bounds", "k2=1:3"], "'k2' is not among the --free gains"),
    (["--free", "k1", "--bounds", "k1:1:3"], "expected NAME=LO:HI"),
    (["--free", "k1", "--objective", "speed"], "'speed' is not an objective"),
    (["--free", "k1", "--settle-time", "9"], "must be shorter than the horizon"),
    (["--free", "k1", "--max-saturation", "1.5"], "max_saturated_fraction"),
    (["--free", "k1", "--budget", "1"], "--budget 1"),
    (["--free", "k1", "--dz", "0.03"], "dz = 0.03 does not divide s"),
    (["--free", "k1", "--dt", "0.01"], "stability limit"),
    (["--free", "k1", "--draw-seed", "-1"], "seed"),
])
def test_bad_input_is_exit_2_with_a_named_error_and_nothing_written(capsys, tmp_path, extra, named) -> None:
    out = tmp_path / "d.toml"
    code, stdout, err = run(capsys, "design", "--gains", "paper", "--out", str(out), "--quiet", *extra)
    assert code == 2, err
    assert named in err and err.startswith("stabcheck: error: ") and "Traceback" not in err
    assert stdout == "" and not out.exists()


def test_bad_out_path_is_refused_first(capsys, tmp_path) -> None:
    code, _, err = run(capsys, "design", "--gains", "paper", "--free", "k1", "--out", str(tmp_path / "d.txt"))
    assert code == 2 and "--out" in err and ".toml" in err


@pytest.fixture(scope="module")
def found(tmp_path_factory):
    folder = tmp_path_factory.mktemp("design")
    out = folder / "d.toml"
    buffer = io.StringIO()
    with contextlib.redirect_stdout(buffer):
        code = main(["design", "--gains", "paper", *START, "--free", "k1,k3", "--out", str(out), "--budget", "3",
                     "--json", "--quiet", "--plots", str(folder / "figs"), *LOOSE])
    return code, out, json.loads(buffer.getvalue())


def test_found_design_recertifies_exactly_from_its_toml(found, capsys) -> None:
    code, out, data = found
    assert code == 0 and out.exists() and data["found"] and data["out"] == str(out)
    code, stdout, _ = run(capsys, "--gains", str(out), "--mode", "sharpened", "--json")
    assert code == 0
    check = json.loads(stdout)
    assert check["verdict"] == "feasible" and check["point_checks_exactly"]
    # the gains file holds exactly the gains the search certified
    plant, gains, aux = load_toml(out)
    assert aux is None
    for name, value in data["best"]["gains"].items():
        assert getattr(gains, name) == Fraction(repr(value))
    # and the certificate's exact point re-checks at those gains with the margin the search reported
    point = data["best"]["certificate"]["point"]
    aux_point = Auxiliary(**{k: Fraction(v["exact"]) for k, v in point.items()})
    pc = check_point(condition_set("sharpened"), plant, gains, aux_point)
    assert pc.ok and pc.min_slack == Fraction(data["best"]["certificate"]["min_slack"]["exact"])
    assert pc.min_slack >= Fraction("0.01")


def test_found_design_simulation_verdicts_reproduce(found) -> None:
    code, out, data = found
    assert code == 0
    plant, gains, _ = load_toml(out)
    names = ("k1", "k3")
    values = {n: float(getattr(gains, n)) for n in names}
    problem = DesignProblem(plant, gains, SearchSpace(names, ((1e-3, 10.0), (1e-2, 100.0))),
                            condition_set("sharpened"),
                            Requirements(settle_tolerance=0.5, settle_time=1.0, max_saturated_fraction=0.99,
                                         max_abs_ub=100.0),
                            SimulationPlan(t_end=1.5, drawn=1))
    again = evaluate_batch(problem, [values])[0]
    assert again.working and again.stage == "working"
    assert again.convergence is not None and again.convergence.converged
    assert all(r.resolved and r.completed for r in again.runs)
    assert again.checks and all(c.met for c in again.checks)
    # the same numbers as the search reported (the simulator is deterministic)
    reported = data["best"]["runs"]
    assert [r.label for r in again.runs] == [r["label"] for r in reported]
    for r, d in zip(again.runs, reported, strict=True):
        assert r.max_abs_boundary_deflection == d["max_abs_boundary_deflection"]
        assert r.saturated_fraction == d["saturated_fraction"] and r.settling_time == d["settling_time"]


def test_design_help_has_examples(capsys) -> None:
    code, stdout, _ = run(capsys, "design", "--help")
    assert code == 0 and "examples:" in stdout and "--free" in stdout and "exit status" in stdout


def test_written_toml_is_the_certified_design(found) -> None:
    _, out, _ = found
    text = Path(out).read_text()
    assert text.startswith("# written by: python -m stabcheck design")
    plant, gains, _ = load_toml(out)
    assert float(gains.k2) == 29.0721 and float(gains.omega_x) == 6.54855e-08 and float(gains.uM) == 0.25


def test_a_requirement_proved_unmeetable_is_refused_without_a_search(capsys, tmp_path) -> None:
    out = tmp_path / "d.toml"
    code, stdout, _ = run(capsys, "design", "--gains", "paper", *START, "--free", "k1,k3", "--out", str(out),
                          "--quiet", "--json", "--require-bound61", *LOOSE)
    assert code == 1 and not out.exists()
    data = json.loads(stdout)
    assert data["binding"] == "bound61_at_start" and data["proved_unmeetable_requirement"] == "bound61_at_start"
    assert data["search"]["evaluations"] == 1 and data["search"]["generations"] == 0
    assert data["initial_state"][0]["bound61_vacuous_in_box"]
    assert data["initial_state"][0]["bound61_t0_lower_bound_box"] > data["initial_state"][0]["B"]


def test_the_bound61_requirement_is_checked_on_a_candidate(found) -> None:
    """Without the proof's shortcut, the check itself: R(0) at the certified point is far above B."""
    _, out, data = found
    plant, gains, _ = load_toml(out)
    problem = DesignProblem(plant, gains, SearchSpace(("k1",), ((1e-3, 10.0),)), condition_set("sharpened"),
                            Requirements(settle_tolerance=0.5, settle_time=1.0, max_saturated_fraction=0.99,
                                         max_abs_ub=100.0, bound61_at_start=True),
                            SimulationPlan(t_end=1.5, drawn=1))
    e = evaluate_batch(problem, [{"k1": float(gains.k1)}])[0]
    check = next(c for c in e.checks if c.name == "bound61_at_start")
    assert not check.met and check.value > 10 and not e.working and e.binding == "bound61_at_start"


def test_figures_of_the_design_are_written(found) -> None:
    _, out, data = found
    names = {Path(p).name for p in data["plots"]}
    assert {"fig3_deflection_controlled.png", "fig5_boundary_controlled.png", "fig6_command_ub.png",
            "fig7_input_u.png", "design_tradeoff.png"} <= names
    assert all(Path(p).stat().st_size > 1000 for p in data["plots"])


def test_decay_rate_objective_is_the_certified_optimum(found) -> None:
    _, out, _ = found
    plant, gains, _ = load_toml(out)
    problem = DesignProblem(plant, gains, SearchSpace(("k1",), ((1e-3, 10.0),)), condition_set("sharpened"),
                            Requirements(settle_tolerance=0.5, settle_time=1.0, max_saturated_fraction=0.99,
                                         max_abs_ub=100.0),
                            SimulationPlan(t_end=1.5, drawn=1), Objective((("decay-rate", 1.0),)))
    e = evaluate_batch(problem, [{"k1": float(gains.k1)}], check_convergence=False)[0]
    opt = certified_optimum(condition_set("sharpened"), plant, gains, "decay-rate")
    assert opt is not None and e.objective == -float(opt.value) < 0
