"""Every design gets a certified verdict: over wide log-uniform plants and gains, in every mode,
the command line exits 0 or 1 (never 2), with the elimination's verdict and a certificate that a
fractions-only script (the one in docs/checker.md) re-checks; no command that needs no solver
imports cvxpy."""

from __future__ import annotations

import json
import re
import subprocess
import sys
from fractions import Fraction as Fr
from pathlib import Path

import pytest
from _sc_independent import printed_ok
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st

from stabcheck.cli import main
from stabcheck.model.conditions import condition_set
from stabcheck.model.params import PAPER_GAINS, PAPER_PLANT, Auxiliary, Plant
from stabcheck.search.reduction import decide, k1_limit

ROOT = Path(__file__).resolve().parents[2]


def log_uniform(lo: float, hi: float) -> st.SearchStrategy[Fr]:
    """A 4-significant-digit decimal, log-uniform in [lo, hi] (what a user would type)."""
    return st.floats(0, 1).map(lambda u: Fr(f"{lo * (hi / lo) ** u:.4g}"))


@st.composite
def wide_designs(draw: st.DrawFn) -> dict[str, Fr]:
    """s 1e-2..1e2, c 1e-3..1e3, m 1e-3..1e3, T 1e-3..1e4, M 1e-2..1e2; gains over six decades,
    k1 half of the time within 1e-6 of its limit 2R (the feasibility boundary)."""
    values = {"s": draw(log_uniform(1e-2, 1e2)), "c": draw(log_uniform(1e-3, 1e3)),
              "m": draw(log_uniform(1e-3, 1e3)), "T": draw(log_uniform(1e-3, 1e4)),
              "M": draw(log_uniform(1e-2, 1e2)), "k1": draw(log_uniform(1e-3, 1e3)),
              "k2": draw(log_uniform(0.3, 1e2)), "k3": draw(log_uniform(1e-3, 1e3)),
              "k4": draw(log_uniform(1e-3, 1e3))}
    return values


def _argv(values: dict[str, Fr], mode: str, *extra: str) -> list[str]:
    argv = ["--gains", "paper", "--mode", mode, "--json", *extra]
    for name, value in values.items():
        argv += ["--set", f"{name}={value.numerator}/{value.denominator}"]
    return argv


def _design(values: dict[str, Fr]) -> tuple[Plant, object]:
    plant = PAPER_PLANT.replace(**{k: v for k, v in values.items() if k in ("s", "c", "m", "T", "M")})
    gains = PAPER_GAINS.replace(**{k: v for k, v in values.items() if k.startswith("k")})
    return plant, gains


HARD = {"s": Fr("0.01"), "c": Fr("0.001"), "m": Fr(1000), "T": Fr(10000), "M": Fr("0.01"),
        "k1": Fr("0.001"), "k2": Fr("0.51"), "k3": Fr(1000), "k4": Fr("0.001")}


@settings(max_examples=max(10, settings.default.max_examples), deadline=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])
@given(wide_designs(), st.sampled_from(["paper", "corrected", "sharpened"]), st.booleans())
@example(HARD, "sharpened", False)
@example(HARD, "paper", True)
def test_every_design_gets_a_certified_verdict(capsys, values, mode, near):
    cs = condition_set(mode)
    plant, gains = _design(values)
    if near:   # k1 within 1e-6 of the limit 2R, k3 large: right at the feasibility boundary
        values = dict(values, k1=Fr(f"{float(k1_limit(cs, plant)) * (1 - 1e-6):.12g}"), k3=Fr(1000))
        plant, gains = _design(values)
    code = main(_argv(values, mode))
    out, err = capsys.readouterr()
    assert code in (0, 1), err
    data = json.loads(out)
    expected = decide(cs, plant, gains).feasible
    assert (code == 0) == expected and data["verdict"] == ("feasible" if expected else "infeasible")
    if expected:
        aux = Auxiliary(**{k: Fr(e["exact"]) for k, e in data["point"].items()})
        assert printed_ok(mode, plant, gains, aux)
        # and the optimised objectives certify too (exit 0, a finite certified value)
        for objective in ("decay-rate", "bound"):
            code = main(_argv(values, mode, "--objective", objective))
            out, err = capsys.readouterr()
            assert code == 0, err
            result = json.loads(out)
            assert result["objective_value"] > 0 and result["optimum"]["relative_gap"] < 1e-6


def recheck_script() -> str:
    text = (ROOT / "docs" / "checker.md").read_text()
    match = re.search(r"```python\n(# recheck\.py.*?)```", text, re.S)
    assert match, "docs/checker.md must hold the re-check script (a python block starting '# recheck.py')"
    return match.group(1)


def _recheck(tmp_path: Path, data: dict) -> str:
    script = tmp_path / "recheck.py"
    script.write_text(recheck_script())
    cert = tmp_path / "cert.json"
    cert.write_text(json.dumps(data))
    run = subprocess.run([sys.executable, str(script), str(cert)], capture_output=True, text=True, check=True)
    return run.stdout.strip()


def _json(capsys, *argv: str) -> dict:
    main(list(argv))
    out, _ = capsys.readouterr()
    return json.loads(out)


def test_docs_script_rechecks_certificates(capsys, tmp_path):
    """The fractions-only script of docs/checker.md accepts a feasible and an infeasible certificate
    and rejects each one tampered with."""
    script = recheck_script()
    assert "import" in script and all(name in ("json", "sys", "fractions")
                                      for name in re.findall(r"^(?:from|import) (\w+)", script, re.M))
    assert len([line for line in script.splitlines() if line.strip()]) <= 25
    feasible = _json(capsys, "--gains", "paper", "--mode", "sharpened", "--json")
    assert _recheck(tmp_path, feasible) == "feasible: re-checked"
    infeasible = _json(capsys, "--gains", "paper", "--json")
    assert _recheck(tmp_path, infeasible) == "infeasible: re-checked"
    tampered = json.loads(json.dumps(feasible))
    tampered["point"]["beta"]["exact"] = "1/1"
    assert _recheck(tmp_path, tampered) == "feasible: REJECTED"
    tampered = json.loads(json.dumps(infeasible))
    tampered["design"]["gains"]["k1"]["exact"] = "3/2"      # feasible at k1 = 1.5: the claim is false
    assert _recheck(tmp_path, tampered) == "infeasible: REJECTED"
    tampered = json.loads(json.dumps(feasible))
    tampered["mode_constants"]["omega"]["exact"] = "1/100"  # constants that are not the mode's
    assert _recheck(tmp_path, tampered) == "feasible: REJECTED"
    for objective in ("decay-rate", "bound"):
        data = _json(capsys, "--gains", "paper", "--mode", "sharpened", "--objective", objective, "--json")
        assert _recheck(tmp_path, data) == "feasible: re-checked"
    for setting in ("k2=0.5", "c=0", "s=3"):
        data = _json(capsys, "--gains", "paper", "--mode", "corrected", "--set", setting, "--json")
        assert _recheck(tmp_path, data) == f"{data['verdict']}: re-checked"


@pytest.mark.parametrize("argv", [["--help"], ["check", "--help"], ["sweep", "--help"],
                                  ["sweep", "--gains", "paper", "--param", "k1", "--range", "0.1:10:50",
                                   "--no-margins", "--json", "--quiet"]])
def test_no_solver_import_where_none_is_needed(argv):
    """--help and a verdicts-only sweep start without importing cvxpy (or clarabel)."""
    code = ("import sys; from stabcheck.cli import main\n"
            "try:\n    main(sys.argv[1:])\nexcept SystemExit:\n    pass\n"
            "print('cvxpy' in sys.modules, 'clarabel' in sys.modules, file=sys.stderr)")
    run = subprocess.run([sys.executable, "-c", code, *argv], capture_output=True, text=True, cwd=ROOT,
                         env={"PYTHONPATH": str(ROOT), "MPLBACKEND": "Agg", "PATH": "/usr/bin:/bin"})
    assert run.stderr.strip().splitlines()[-1] == "False False", run.stderr
