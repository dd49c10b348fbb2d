"""The command line: exit statuses, error messages on stderr (nothing on stdout), JSON contract."""

from __future__ import annotations

import json
from fractions import Fraction as Fr

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from stabcheck.cli import main
from stabcheck.model.params import ParameterError, load_toml, resolve_design

CONTRACT = {"mode": str, "verdict": str, "min_slack": float, "slacks": dict, "point": dict,
            "constants": (dict, type(None)), "infeasible_subset": list}


def run(capsys, *argv):
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def error(capsys, *argv):
    code, out, err = run(capsys, *argv)
    assert code == 2, (code, out, err)
    assert out == "", "nothing may be printed to stdout on error"
    assert "error" in err
    return err


@pytest.mark.parametrize("assignment,field,allowed", [
    ("k1=-1", "k1", "> 0"), ("k1=nan", "k1", "> 0"), ("c=-0.1", "c", ">= 0"), ("c=NaN", "c", ">= 0"),
    ("T=-5", "T", "> 0"), ("s=0", "s", "> 0"), ("D=-1e-3", "D", ">= 0"), ("k3=inf", "k3", "> 0"),
    ("k2=-inf", "k2", "> 0"), ("M=nan", "M", "> 0"),
])
def test_bad_values_name_the_field_and_range(capsys, assignment, field, allowed):
    err = error(capsys, "--gains", "paper", "--set", assignment)
    assert field in err and allowed in err, err


@pytest.mark.parametrize("assignment", ["zeta=nan", "chi3=-1"])
def test_bad_auxiliary_values(capsys, assignment):
    name = assignment.split("=")[0]
    point = {"zeta": "0.1", "beta": "0.05", "chi1": "0.3", "chi2": "2", "chi3": "5", "chi4": "0.5"}
    del point[name]
    argv = ["--gains", "paper"] + [a for k, v in point.items() for a in ("--set", f"{k}={v}")] + ["--set", assignment]
    err = error(capsys, *argv)
    assert name in err and "> 0" in err, err


def test_a_name_set_twice_is_an_error(capsys):
    err = error(capsys, "--gains", "paper", "--set", "k1=1", "--set", "k1=2")
    assert "--set k1 is given twice" in err, err


def test_unknown_and_malformed_set(capsys):
    err = error(capsys, "--set", "foo=1")
    assert "unknown parameter 'foo'" in err and "k1" in err
    for bad in ("k1", "=3", "k1=", " = "):
        assert "NAME=VALUE" in error(capsys, "--set", bad)
    assert "'abc' is not a number" in error(capsys, "--set", "k1=abc")


def test_unknown_mode_and_objective(capsys):
    assert "invalid choice: 'bogus'" in error(capsys, "--mode", "bogus")
    assert "invalid choice: 'fastest'" in error(capsys, "--objective", "fastest")


def test_toml_errors(capsys, tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text("[gains\nk1 = 1\n")
    assert "not valid TOML" in error(capsys, "--gains", str(bad))
    top = tmp_path / "top.toml"
    top.write_text("color = 'red'\n[gains]\nk1 = 1.5\n")
    assert "unknown top-level keys ['color']" in error(capsys, "--gains", str(top))
    inner = tmp_path / "inner.toml"
    inner.write_text("[gains]\nk1 = 1.5\nkappa9 = 2\n")
    assert "unknown names in [gains]: ['kappa9']" in error(capsys, "--gains", str(inner))
    err = error(capsys, "--gains", str(tmp_path / "missing.toml"))
    assert "no such file" in err and "missing.toml" in err
    neg = tmp_path / "neg.toml"
    neg.write_text("[plant]\nm = -0.1\n")
    err = error(capsys, "--gains", str(neg))
    assert "m = " in err and "> 0" in err
    nan = tmp_path / "nan.toml"
    nan.write_text("[gains]\nk4 = nan\n")
    err = error(capsys, "--gains", str(nan))
    assert "k4" in err and "> 0" in err, err
    part = tmp_path / "part.toml"
    part.write_text("[auxiliary]\nzeta = 0.1\n")
    assert "[auxiliary] is missing" in error(capsys, "--gains", str(part))
    assert "neither a preset" in error(capsys, "--gains", "nopreset")


def test_toml_round_trip(tmp_path):
    f = tmp_path / "g.toml"
    f.write_text("[plant]\ns = 2\n[gains]\nk1 = 0.75\n")
    plant, gains, aux = load_toml(f)
    assert plant.s == 2 and gains.k1 == Fr(3, 4) and aux is None and gains.k3 == Fr(13, 2)
    design, over = resolve_design(str(f), {"k1": "0.4"})
    assert design.gains.k1 == Fr(2, 5) and over == {}
    with pytest.raises(ParameterError, match="unknown parameter"):
        resolve_design("paper", {"kappa1": 1})


def _check_contract(data):
    for key, kind in CONTRACT.items():
        assert key in data, key
        assert isinstance(data[key], kind), (key, type(data[key]))
    assert set(data["point"]) == {"zeta", "beta", "chi1", "chi2", "chi3", "chi4"}
    for entry in data["point"].values():
        num, den = map(int, entry["exact"].split("/"))
        assert den > 0 and isinstance(entry["float"], float)
        assert abs(num / den - entry["float"]) <= 1e-12 * abs(entry["float"])
    assert set(data["slacks"]) == {"(44)", "(45)", "(46)", "(47)", "(48)", "(49)", "(50)", "(51)", "lemma3"}
    assert all(isinstance(x, float) for x in data["slacks"].values())
    assert data["min_slack"] == min(data["slacks"].values())


def test_json_contract_infeasible(capsys):
    code, out, err = run(capsys, "--gains", "paper", "--json")
    assert code == 1
    data = json.loads(out)
    _check_contract(data)
    assert data["mode"] == "paper" and data["verdict"] == "infeasible"
    assert data["infeasible_subset"] == ["(45)", "(46)", "(47)", "lemma3"]
    assert data["constants"] is None
    assert data["min_slack"] < 0


@pytest.mark.parametrize("objective", ["feasibility", "decay-rate", "bound"])
def test_json_contract_feasible(capsys, objective):
    code, out, err = run(capsys, "--gains", "paper", "--mode", "sharpened", "--objective", objective, "--json")
    assert code == 0
    data = json.loads(out)
    _check_contract(data)
    assert data["mode"] == "sharpened" and data["verdict"] == "feasible"
    assert data["infeasible_subset"] == []
    consts = data["constants"]
    for key in ("varpi", "sigma1", "sigma2", "sigma3", "sigma", "rho0"):
        assert isinstance(consts[key], float), key
    assert 0 < consts["varpi"] < 1 and consts["sigma1"] == pytest.approx(1 - consts["varpi"])
    assert consts["sigma"] == pytest.approx(consts["sigma3"] / consts["sigma2"])
    assert consts["rho0"] == pytest.approx(0.01)
    # >= conditions may be tight at an optimum (exactly 0 passes); strict ones must be > 0
    assert data["min_slack"] >= 0
    strict = {"(47)", "(48)", "(49)", "(50)", "(51)", "lemma3"}
    assert all(data["slacks"][n] > 0 for n in strict)


def test_given_point(capsys):
    base = ["--gains", "paper", "--set", "k1=1.5"]
    point = ["--set", "zeta=1/10", "--set", "beta=1/20", "--set", "chi1=1/3", "--set", "chi2=3/2",
             "--set", "chi3=5", "--set", "chi4=1/2"]
    code, out, err = run(capsys, *base, *point, "--json")
    data = json.loads(out)
    _check_contract(data)
    assert code == (0 if data["verdict"] == "feasible" else 1)
    assert data["point"]["zeta"]["exact"] == "1/10"


def test_help_and_examples(capsys):
    code, out, err = run(capsys, "--help")
    assert code == 0 and "check" in out
    code, out, err = run(capsys, "check", "--help")
    assert code == 0
    assert "examples:" in out and "python -m stabcheck --gains paper" in out and "exit status" in out


def test_text_output_and_exit_codes(capsys):
    code, out, err = run(capsys, "--gains", "paper")
    assert code == 1 and "INFEASIBLE" in out and "(45), (46), (47), lemma3" in out
    code, out, err = run(capsys, "--gains", "paper", "--set", "k1=1.999")
    assert code == 0 and "FEASIBLE" in out
    code, out, err = run(capsys, "--gains", "paper", "--set", "s=3")
    assert "WARNING: s = 3 > pi^2/4" in out


@pytest.mark.parametrize("assignments,subset", [
    (["c=0"], ["(49)"]),                      # tau3 = -beta m - ... < 0
    (["k2=0.5"], ["(50)"]),                   # tau4 = 0 is not > 0
    (["D=0"], ["(45)", "(46)", "(47)", "lemma3"]),
])
def test_infeasible_edge_designs(capsys, assignments, subset):
    argv = ["--gains", "paper", "--json"]
    for a in assignments:
        argv += ["--set", a]
    code, out, err = run(capsys, *argv)
    assert code == 1, err
    data = json.loads(out)
    _check_contract(data)
    assert data["verdict"] == "infeasible" and data["infeasible_subset"] == subset


def test_remedy_k2():
    from stabcheck.model.conditions import condition_set
    from stabcheck.model.params import PAPER_GAINS, PAPER_PLANT
    from stabcheck.search.certify import remedy
    fix = remedy(condition_set("paper"), PAPER_PLANT, PAPER_GAINS.replace(k1="1.5", k2="0.5"), ("(50)",))
    assert fix is not None and fix.gain == "k2"
    lo = min(a for a, _ in fix.feasible_intervals)
    assert abs(lo - 0.5) < 1e-5


@settings(max_examples=max(6, settings.default.max_examples // 10),
          suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])
@given(mode=st.sampled_from(["paper", "corrected", "sharpened"]),
       k1=st.integers(50, 5000).map(lambda n: Fr(n, 1000)), s=st.integers(200, 4000).map(lambda n: Fr(n, 1000)))
def test_cli_verdict_equals_the_elimination(capsys, mode, k1, s):
    from stabcheck.model.conditions import condition_set
    from stabcheck.model.params import PAPER_GAINS, PAPER_PLANT
    from stabcheck.search.reduction import decide
    code, out, err = run(capsys, "--gains", "paper", "--mode", mode, "--set", f"k1={k1}", "--set", f"s={s}",
                         "--json")
    data = json.loads(out)
    expected = decide(condition_set(mode), PAPER_PLANT.replace(s=s), PAPER_GAINS.replace(k1=k1)).feasible
    assert (code, data["verdict"]) == ((0, "feasible") if expected else (1, "infeasible"))
    assert data["point"]["zeta"]["exact"] and (data["infeasible_subset"] == []) == expected


def test_objective_on_infeasible_design_exits_1(capsys):
    code, out, err = run(capsys, "--gains", "paper", "--objective", "decay-rate", "--json")
    assert code == 1 and json.loads(out)["verdict"] == "infeasible"
