"""The validate command: infeasible-mode output, exit status, JSON keys, search and replay."""

from __future__ import annotations

import json
import shlex

import pytest

from stabcheck.cli import main


def run_json(capsys, argv: list[str]) -> tuple[int, dict]:
    code = main(argv)
    out = capsys.readouterr().out
    return code, json.loads(out)


def test_infeasible_mode_has_no_lyapunov_constants_and_says_why(capsys):
    code, data = run_json(capsys, ["validate", "--gains", "paper", "--t-end", "2", "--json", "--quiet"])
    assert data["mode"] == "paper"
    assert data["point"] is None and data["constants"] is None and data["bound61"] is None
    assert "INFEASIBLE" in data["no_constants_reason"] and "no zeta, beta" in data["no_constants_reason"]
    by_name = {c["name"]: c for c in data["checks"]}
    for name in ("(54)", "(55)", "(56)", "(61)", "(36) lower"):
        assert by_name[name]["verdict"] == "not applicable" and by_name[name]["margin"] is None
    for name in ("constraint", "saturation", "ub bounded", "x bounded"):
        assert by_name[name]["verdict"] != "not applicable"
        assert {"name", "margin", "worst_time", "verdict"} <= set(by_name[name])
    assert code == (1 if data["failed"] else 0)


def test_text_output_says_no_valid_constants(capsys):
    main(["validate", "--gains", "paper", "--t-end", "1", "--quiet", "--no-refine"])
    out = capsys.readouterr().out
    assert "NO VALID LYAPUNOV CONSTANTS" in out and "sigma=" not in out


def test_feasible_mode_reports_bound61_and_constants(capsys):
    code, data = run_json(capsys, ["validate", "--gains", "paper", "--mode", "sharpened", "--t-end", "2",
                                   "--json", "--quiet", "--no-refine"])
    assert data["constants"]["sigma"] > 0 and data["point"]["zeta"]["float"] > 0
    assert set(data["bound61"]) >= {"t0", "min", "max"}
    assert data["bound61"]["min"] <= data["bound61"]["t0"] <= data["bound61"]["max"]
    names = [c["name"] for c in data["checks"]]
    assert {"(54)", "(55)", "(56)", "(61)", "constraint", "saturation"} <= set(names)
    assert code in (0, 1) and (code == 1) == bool(data["failed"])


def test_bad_input_exit_2(capsys):
    assert main(["validate", "--gains", "paper", "--dt", "0.1", "--quiet"]) == 2
    assert main(["validate", "--gains", "paper", "--point", "zeta=1", "--quiet"]) == 2
    assert main(["validate", "--gains", "paper", "--replay", "1,2,3", "--quiet"]) == 2
    capsys.readouterr()


def test_search_replay_reproduces_the_worst_margin(capsys):
    code, data = run_json(capsys, ["validate", "--gains", "paper", "--mode", "sharpened", "--search", "4",
                                   "--optimiser", "random", "--t-end", "1", "--json", "--quiet"])
    worst = data["worst_case"]
    assert worst["evaluations"] == 4 and len(worst["history"]) == 4
    assert worst["margin"] == min(m for m in worst["history"] if m is not None)
    argv = shlex.split(worst["replay"])
    assert argv[:4] == ["python", "-m", "stabcheck", "validate"]
    _, replay = run_json(capsys, argv[3:] + ["--json", "--quiet", "--no-refine"])
    check = next(c for c in replay["checks"] if c["name"] == worst["check"])
    assert check["relative_margin"] == pytest.approx(worst["margin"], rel=1e-12, abs=1e-15)
    assert check["margin"] == pytest.approx(worst["absolute_margin"], rel=1e-12, abs=1e-15)


def test_examples_summary_and_plots(capsys, tmp_path):
    code, data = run_json(capsys, ["validate", "--gains", "paper", "--mode", "sharpened", "--examples", "3",
                                   "--t-end", "1", "--json", "--quiet", "--no-refine"])
    assert data["examples"] == 3 and data["profile"] == "ci"
    by_name = {c["name"]: c for c in data["checks"]}
    assert by_name["(36) lower"]["holds"] == 3 and by_name["saturation"]["violated"] == 0
    assert all(c["holds"] + c["violated"] == c["applicable"] for c in data["checks"])
    assert code == (0 if all(c["violated"] == 0 for c in data["checks"]) else 1)
    main(["validate", "--gains", "paper", "--mode", "sharpened", "--t-end", "1", "--quiet", "--no-refine",
          "--plot", str(tmp_path)])
    capsys.readouterr()
    from stabcheck.report.validation_figures import FIGURES

    for name in FIGURES:
        assert (tmp_path / name).stat().st_size > 1000
