"""The validate command: verdicts and exit status, JSON keys, vacuity, initial states, search and replay."""

from __future__ import annotations

import json
import shlex

import pytest

from stabcheck.cli import main

EXIT = {"holds": 0, "violated": 1, "undecided": 3}
#: every entry zero but d's level (0), a sine weight and its frequency: p(z,0) = 0, p_t(z,0) = 0, d = 0
QUIET_CASE = "0,0,0,0,0,0,0,0,0,0,0,1,2,0,0,1,0,0,0,0,1,0,0,0"


def run_json(capsys, argv: list[str]) -> tuple[int, dict]:
    code = main(argv)
    out = capsys.readouterr().out
    return code, json.loads(out)


def test_infeasible_mode_has_no_lyapunov_constants_and_says_why(capsys):
    code, data = run_json(capsys, ["validate", "--gains", "paper", "--t-end", "2", "--json", "--quiet",
                                   "--no-convergence"])
    assert data["mode"] == "paper"
    assert data["point"] is None and data["constants"] is None and data["bound61"] is None
    assert data["bound56"] is None
    assert "INFEASIBLE" in data["no_constants_reason"] and "no zeta, beta" in data["no_constants_reason"]
    by_name = {c["name"]: c for c in data["checks"]}
    for name in ("(54)", "(55)", "(56)", "(61)", "(36) lower"):
        assert by_name[name]["verdict"] == "not applicable" and by_name[name]["margin"] is None
    for name in ("constraint", "saturation", "ub bounded", "x bounded"):
        assert by_name[name]["verdict"] in ("holds", "violated", "undecided")
        assert {"name", "margin", "error_estimate", "worst_time", "verdict", "reason"} <= set(by_name[name])
    assert code == EXIT[data["status"]]
    assert data["passed"] == (data["status"] == "holds")
    assert set(data["failed"]) == {n for n, c in by_name.items() if c["verdict"] == "violated"}
    assert set(data["undecided"]) == {n for n, c in by_name.items() if c["verdict"] == "undecided"}


def test_text_output_says_no_valid_constants(capsys):
    main(["validate", "--gains", "paper", "--t-end", "1", "--quiet", "--no-refine"])
    out = capsys.readouterr().out
    assert "NO VALID LYAPUNOV CONSTANTS" in out and "sigma=" not in out
    assert "initial state: Section IV: p(z,0) = 0.1 z; max |p(z,0)| = 0.1 m" in out


def test_help_documents_the_exit_statuses(capsys):
    assert main(["validate", "--help"]) == 0
    out = " ".join(capsys.readouterr().out.split())
    assert "0 every check that applies holds, 1 a check is violated, 3 none is violated but some check is " \
           "undecided, 2 bad input" in out


def test_every_check_holds_on_the_resting_string_exit_0(capsys):
    """p = 0, p_t = 0, d = 0: every margin is exactly 0 or positive with an exact zero error: holds, exit 0."""
    code, data = run_json(capsys, ["validate", "--gains", "paper", "--mode", "sharpened", "--replay", QUIET_CASE,
                                   "--t-end", "1", "--json", "--quiet"])
    assert data["status"] == "holds" and code == 0 and data["passed"] is True
    assert all(c["verdict"] == "holds" for c in data["checks"])
    assert data["failed"] == [] and data["undecided"] == []


def test_feasible_mode_reports_bounds_and_their_vacuity(capsys):
    code, data = run_json(capsys, ["validate", "--gains", "paper", "--mode", "sharpened", "--t-end", "1",
                                   "--json", "--quiet", "--no-refine"])
    assert data["constants"]["sigma"] > 0 and data["point"]["zeta"]["float"] > 0
    b = data["bound61"]
    assert set(b) >= {"t0", "min", "max", "ultimate", "B", "vacuous", "vacuous_at_t0", "vacuous_fraction"}
    assert b["min"] <= b["t0"] <= b["max"] and b["B"] == 0.12
    # R(0)^2 = 2s/(zeta sigma1 T) (H(0) + rho0/sigma) with H(0) ~ 2e5 from the controller's v3 at t = 0
    assert 900 < b["t0"] < 930 and b["vacuous_at_t0"] is True and b["vacuous"] is True
    assert data["bound56"]["vacuous"] is True and isinstance(data["bound56"]["rho_exceeds_rho0"], bool)
    names = [c["name"] for c in data["checks"]]
    assert {"(54)", "(55)", "(56)", "(61)", "constraint", "saturation"} <= set(names)
    assert code == EXIT[data["status"]]
    # unrefined, a candidate is never a confirmed violation
    assert data["failed"] == []
    main(["validate", "--gains", "paper", "--mode", "sharpened", "--t-end", "1", "--quiet", "--no-refine"])
    assert "(61) is VACUOUS on this run" in capsys.readouterr().out


@pytest.mark.slow
def test_the_issues_command_reports_61_vacuous(capsys):
    """The issue's acceptance command, full horizon."""
    code, data = run_json(capsys, ["validate", "--gains", "paper", "--mode", "sharpened", "--json", "--quiet",
                                   "--no-convergence"])
    assert data["bound61"]["vacuous"] is True and data["bound61"]["B"] == 0.12
    assert data["bound61"]["t0"] > 900
    by_name = {c["name"]: c for c in data["checks"]}
    for c in by_name.values():
        if c["verdict"] == "holds":
            assert c["margin"] > c["error_estimate"] or c["margin"] == c["error_estimate"] == 0
    # dt does not resolve the paper loop's Nussbaum phase: the run is not the continuous-time loop, so the
    # constraint is withheld, neither dismissed nor confirmed
    assert by_name["constraint"]["verdict"] == "undecided"
    assert by_name["constraint"]["reason"].startswith("withheld")
    assert code == EXIT[data["status"]]


def test_bad_input_exit_2(capsys):
    assert main(["validate", "--gains", "paper", "--dt", "0.1", "--quiet"]) == 2
    assert main(["validate", "--gains", "paper", "--point", "zeta=1", "--quiet"]) == 2
    assert main(["validate", "--gains", "paper", "--replay", "1,2,3", "--quiet"]) == 2
    assert main(["validate", "--gains", "paper", "--p0-scale", "-1", "--quiet"]) == 2
    capsys.readouterr()


def test_an_initial_state_outside_the_barrier_is_refused_as_simulate_refuses_it(capsys):
    assert main(["validate", "--gains", "paper", "--set", "B=0.05", "--t-end", "1", "--quiet"]) == 2
    refused = capsys.readouterr().err
    assert main(["simulate", "--gains", "paper", "--set", "B=0.05", "--t-end", "1", "--quiet"]) == 2
    assert refused == capsys.readouterr().err
    assert "|p(s,0)| = 0.1 is not below B = 0.05" in refused


def test_rescaling_is_explicit_printed_and_stored(capsys):
    code, data = run_json(capsys, ["validate", "--gains", "paper", "--set", "B=0.05", "--p0-scale", "0.4",
                                   "--t-end", "0.5", "--json", "--quiet", "--no-refine"])
    init = data["initial_state"]
    assert init["deflection_factor"] == 0.4 and init["max_abs_p0"] == pytest.approx(0.04, rel=1e-12)
    assert init["tip_p0"] == pytest.approx(0.04, rel=1e-12) and init["B"] == 0.05
    assert data["case"]["deflection_factor"] == 0.4
    assert "--p0-scale 0.4" in data["replay"]
    main(["validate", "--gains", "paper", "--set", "B=0.05", "--p0-scale", "0.4", "--t-end", "0.5", "--quiet",
          "--no-refine"])
    assert "x 0.4 (rescaled by --p0-scale); max |p(z,0)| = 0.04 m" in capsys.readouterr().out


def test_search_replay_reproduces_the_worst_margin(capsys):
    code, data = run_json(capsys, ["validate", "--gains", "paper", "--mode", "sharpened", "--search", "4",
                                   "--optimiser", "random", "--t-end", "1", "--json", "--quiet", "--no-convergence"])
    worst = data["worst_case"]
    assert worst["evaluations"] == 4 and len(worst["history"]) == 4
    assert worst["margin"] == min(m for m in worst["history"] if m is not None)
    assert code == EXIT[data["status"]]
    argv = shlex.split(worst["replay"])
    assert argv[:4] == ["python", "-m", "stabcheck", "validate"]
    _, replay = run_json(capsys, argv[3:] + ["--json", "--quiet", "--no-refine"])
    check = next(c for c in replay["checks"] if c["name"] == worst["check"])
    assert check["relative_margin"] == pytest.approx(worst["margin"], rel=1e-12, abs=1e-15)
    assert check["margin"] == pytest.approx(worst["absolute_margin"], rel=1e-12, abs=1e-15)


def test_examples_summary_and_plots(capsys, tmp_path):
    code, data = run_json(capsys, ["validate", "--gains", "paper", "--mode", "sharpened", "--examples", "3",
                                   "--t-end", "1", "--json", "--quiet", "--no-refine"])
    assert data["examples"] == 3 and data["profile"] == "ci" and data["seed"] == 0
    by_name = {c["name"]: c for c in data["checks"]}
    assert by_name["(36) lower"]["holds"] == 3 and by_name["saturation"]["candidates"] == 0
    assert all(c["holds"] + c["undecided"] + c["candidates"] == c["applicable"] for c in data["checks"])
    assert all(c["violated"] == 0 for c in data["checks"])          # nothing refined, nothing confirmed
    assert code == EXIT[data["status"]]
    _, again = run_json(capsys, ["validate", "--gains", "paper", "--mode", "sharpened", "--examples", "3",
                                 "--t-end", "1", "--json", "--quiet", "--no-refine", "--seed", "0"])
    assert again == data
    main(["validate", "--gains", "paper", "--mode", "sharpened", "--t-end", "1", "--quiet", "--no-refine",
          "--plot", str(tmp_path)])
    capsys.readouterr()
    from stabcheck.report.validation_figures import FIGURES

    for name in FIGURES:
        assert (tmp_path / name).stat().st_size > 1000
