"""``python -m stabcheck --spec FILE.toml``: the same verdict, certificate and subset as the built-in paper."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from stabcheck.cli import main
from stabcheck.model.spec import builtin_spec

PAPER_SPEC = str(builtin_spec("paper"))


def run(capsys: pytest.CaptureFixture[str], *argv: str) -> tuple[int, str, str]:
    code = main(list(argv))
    out = capsys.readouterr()
    return code, out.out, out.err


def test_paper_spec_reproduces_the_builtin_verdict_certificate_and_subset(capsys: pytest.CaptureFixture[str]
                                                                         ) -> None:
    code, out, _ = run(capsys, "--spec", PAPER_SPEC, "--json")
    spec = json.loads(out)
    code_builtin, out_builtin, _ = run(capsys, "--gains", "paper", "--json")
    builtin = json.loads(out_builtin)
    assert code == code_builtin == 1
    assert spec["verdict"] == builtin["verdict"] == "infeasible"
    assert spec["decided_by"] == ["elimination", "z3", "cvc5"]
    assert spec["builtin"]["certificate"] == builtin["certificate"]
    assert spec["elimination"] == builtin["certificate"]["elimination"] if "elimination" in builtin["certificate"] \
        else spec["elimination"]["reason"] == builtin["certificate"]["reason"]
    assert set(spec["infeasible_subset"]) == set(builtin["infeasible_subset"]) == {"(45)", "(46)", "(47)", "lemma3"}
    assert spec["infeasible_subset_certificate"]["irreducible"] is True


def test_paper_spec_text_says_who_decided(capsys: pytest.CaptureFixture[str]) -> None:
    code, out, _ = run(capsys, "--spec", PAPER_SPEC, "--solver", "smt")
    assert code == 1
    assert out.rstrip().endswith("decided by: elimination, z3, cvc5")
    assert "infeasible subset (irreducible): (45), (46), (47), lemma3" in out


def test_sharpened_mode_is_feasible_with_an_exact_point(capsys: pytest.CaptureFixture[str]) -> None:
    code, out, _ = run(capsys, "--spec", "paper", "--mode", "sharpened", "--solver", "smt", "--json")
    payload = json.loads(out)
    assert code == 0 and payload["verdict"] == "feasible" and payload["point"]["ok"]
    assert payload["decided_by"][-1] == "elimination"


def test_the_second_spec_is_decided_by_the_smt_path(capsys: pytest.CaptureFixture[str]) -> None:
    code, out, _ = run(capsys, "--spec", "beyond43", "--json")
    payload = json.loads(out)
    assert code == 1 and payload["verdict"] == "infeasible"
    assert payload["decided_by"] == ["z3", "cvc5"] and payload["elimination"] is None
    code, _, err = run(capsys, "--spec", "beyond43", "--solver", "convex")
    assert code == 2 and "--solver smt" in err


def test_set_overrides_a_parameter_and_a_full_point_is_checked_exactly(capsys: pytest.CaptureFixture[str]) -> None:
    code, out, _ = run(capsys, "--spec", "paper", "--set", "k1=1.5", "--solver", "smt", "--json")
    assert code == 0 and json.loads(out)["verdict"] == "feasible"
    point = ["--set", "zeta=1/8", "--set", "beta=103/512", "--set", "chi1=21/64", "--set", "chi2=25/8",
             "--set", "chi3=2", "--set", "chi4=1"]
    code, out, _ = run(capsys, "--spec", "paper", "--mode", "sharpened", *point)
    assert code == 0 and "FEASIBLE at this point" in out
    code, out, _ = run(capsys, "--spec", "paper", *point)
    assert code == 1 and "FAILS" in out


def test_bad_input_is_exit_status_2(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    assert run(capsys, "--spec", "paper", "--mode", "bogus")[0] == 2
    assert run(capsys, "--gains", "paper", "--mode", "bogus")[0] == 2
    assert run(capsys, "--spec", "paper", "--gains", "x.toml")[0] == 2
    bad = tmp_path / "bad.toml"
    bad.write_text(Path(PAPER_SPEC).read_text().replace('expr = "tau1 > 0"', 'expr = "tau1"'))
    code, _, err = run(capsys, "--spec", str(bad))
    assert code == 2 and "missing strictness" in err and "bad.toml:" in err


def test_smtlib_export(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    code, _, _ = run(capsys, "--spec", "paper", "--solver", "smt", "--smt2-out", str(tmp_path))
    assert code == 1
    scripts = sorted(tmp_path.glob("*.smt2"))
    assert [p.name for p in scripts] == ["paper-paper-case1.smt2", "paper-paper-case2.smt2"]
    assert all("(check-sat)" in p.read_text() for p in scripts)
