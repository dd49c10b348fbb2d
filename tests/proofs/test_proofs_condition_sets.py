"""The checker's own objects (stabcheck.model.conditions) are certified by the audit, and changes are caught.

The audit reads the checker's ConditionSet and Condition objects at run time; these tests
change them (monkeypatching the objects the audit reads, as a source change would) and ask
whether the audit reports an unsound change as an error with a counterexample -- and a
sound one (stricter conditions, weaker bounds) as verified.
"""

from __future__ import annotations

import dataclasses
import math
import os
import shutil
import subprocess
import sys
from collections.abc import Callable
from fractions import Fraction
from pathlib import Path
from typing import Any

import pytest
import sympy as sp
from hypothesis import given
from hypothesis import strategies as st

from proofs.core import ProofStep, Status
from proofs.steps import checker as binding
from stabcheck.model import conditions
from stabcheck.model.conditions import CONDITION_SETS, CORRECTED, PAPER, PI_LOWER, SHARPENED
from stabcheck.model.params import Plant

ROOT = Path(__file__).resolve().parents[2]
rationals = st.fractions(min_value=Fraction(1, 20), max_value=20, max_denominator=50)


@st.composite
def plants(draw: st.DrawFn) -> Plant:
    return Plant(s=draw(rationals), c=draw(rationals), m=draw(rationals), T=draw(rationals), M=2, D="0.1")


# --- changes to the checker's objects ---------------------------------------------------

def _set(name: str, **changes: Any) -> Callable[[pytest.MonkeyPatch], None]:
    def apply(mp: pytest.MonkeyPatch) -> None:
        sets = dict(conditions.CONDITION_SETS)
        sets[name] = dataclasses.replace(sets[name], **changes)
        mp.setattr(conditions, "CONDITION_SETS", sets)
    return apply


def _condition(name: str, **changes: Any) -> Callable[[pytest.MonkeyPatch], None]:
    def apply(mp: pytest.MonkeyPatch) -> None:
        conds = tuple(dataclasses.replace(c, **changes) if c.name == name else c for c in conditions.CONDITIONS)
        mp.setattr(conditions, "CONDITIONS", conds)
    return apply


def _paper_omega(factor: Fraction) -> Callable[[Plant], Fraction]:
    return lambda p: factor * p.m * max(p.s ** 2, Fraction(1)) / min(p.m, p.T)


#: unsound changes, each with the row that must report it
UNSOUND = {
    "sharpened y = 1/4 (4 y^2 C = K/4 < K)": (_set("sharpened", young42=Fraction(1, 4)),
                                            "checker sharpened: C, y in (48)-(49)"),
    "corrected C = s": (_set("corrected", poincare=lambda p: p.s), "checker corrected: C, y in (48)-(49)"),
    "Lemma 3 relaxed to varpi < 2": (_condition("lemma3", raw=lambda v: min(v.omega * v.beta,
                                                                            2 * v.zeta - v.omega * v.beta)),
                                     "checker lemma3"),
    "Lemma 3 one-sided, relaxed to varpi < 2": (_condition("lemma3", raw=lambda v: 2 * v.zeta - v.omega * v.beta),
                                                "checker lemma3"),
    "corrected omega / 10": (_set("corrected", varpi_coefficient=_paper_omega(Fraction(1, 10))),
                             "checker corrected: omega in varpi"),
    "(44) with zeta T/4": (_condition("(44)", raw=lambda v: v.k3 - v.zeta * v.T / 4), "checker (44)"),
    "(47) not strict": (_condition("(47)", strict=False), "checker (47)"),
    "(50) with k2 - 1/4": (_condition("(50)", raw=lambda v: v.k2 - Fraction(1, 4)), "checker (50)"),
    "rho0 = D": (lambda mp: mp.setattr(conditions, "rho0", lambda v: v.D), "checker (51)"),
}

#: sound changes: stricter conditions or weaker (still valid) bounds
SOUND = {
    "sharpened y = 1 (4 y^2 C = 4K)": _set("sharpened", young42=Fraction(1)),
    "corrected C = 2 s^2": _set("corrected", poincare=lambda p: 2 * p.s ** 2),
    "Lemma 3 one-sided (the checker's planned form)": _condition("lemma3", raw=lambda v: v.zeta - v.omega * v.beta),
    "Lemma 3 tightened to varpi < 1/2": _condition("lemma3", raw=lambda v: v.zeta - 2 * v.omega * v.beta),
    "corrected omega * 2": _set("corrected", varpi_coefficient=_paper_omega(Fraction(2))),
    "(44) with zeta T": _condition("(44)", raw=lambda v: v.k3 - v.zeta * v.T),
    "(45) strict": _condition("(45)", strict=True),
    "rho0 = 2 D^2": lambda mp: mp.setattr(conditions, "rho0", lambda v: 2 * v.D ** 2),
}


def _rows() -> dict[str, ProofStep]:
    return {r.step: r for r in binding.steps()}


def test_the_checker_rows_verify_unchanged(audit: dict[str, ProofStep]) -> None:
    rows = _rows()
    assert len(rows) == 13
    for name, row in rows.items():
        assert row.status is Status.VERIFIED, (name, row.evidence)
        assert audit[name].status is Status.VERIFIED


@pytest.mark.parametrize("change", sorted(UNSOUND))
def test_an_unsound_change_is_an_error_with_a_counterexample(change: str, monkeypatch: pytest.MonkeyPatch) -> None:
    apply, expected_row = UNSOUND[change]
    apply(monkeypatch)
    rows = _rows()
    row = rows[expected_row]
    assert row.status is Status.ERROR, (change, row.evidence)
    assert row.findings.refuted
    assert "ounterexample" in row.evidence or " at " in row.evidence
    others = [n for n, r in rows.items() if n != expected_row and r.status is not Status.VERIFIED]
    assert others == [], others


@pytest.mark.parametrize("change", sorted(SOUND))
def test_a_sound_change_is_not_an_error(change: str, monkeypatch: pytest.MonkeyPatch) -> None:
    SOUND[change](monkeypatch)
    for name, row in _rows().items():
        assert row.status is Status.VERIFIED, (change, name, row.evidence)


def test_an_unsound_change_makes_the_command_exit_1(monkeypatch: pytest.MonkeyPatch,
                                                    capsys: pytest.CaptureFixture[str]) -> None:
    """The exit status and the message, with the real checker rows under the y = 1/4 change."""
    import proofs.audit
    from proofs.__main__ import main
    UNSOUND["sharpened y = 1/4 (4 y^2 C = K/4 < K)"][0](monkeypatch)
    rows = tuple(binding.steps())
    monkeypatch.setattr(proofs.audit, "run_audit", lambda: rows)
    assert main([]) == 1
    assert "checker sharpened: C, y in (48)-(49): error" in capsys.readouterr().err


#: the three changes of the issue, as edits of the source of stabcheck/model/conditions.py
SOURCE_EDITS = {
    "y = 1/4 in SHARPENED": ("    young42=Fraction(1, 2),\n    varpi_coefficient=_sharpened_omega,",
                             "    young42=Fraction(1, 4),\n    varpi_coefficient=_sharpened_omega,"),
}


@pytest.mark.slow
@pytest.mark.parametrize("edit", sorted(SOURCE_EDITS))
def test_a_source_edit_makes_python_m_proofs_exit_nonzero(edit: str, tmp_path: Path) -> None:
    """A patched copy of the package, run as a user runs it: ``python -m proofs`` exits 1 naming the row."""
    for top in ("stabcheck", "sim", "proofs"):
        shutil.copytree(ROOT / top, tmp_path / top, ignore=shutil.ignore_patterns("__pycache__"))
    target = tmp_path / "stabcheck" / "model" / "conditions.py"
    old, new = SOURCE_EDITS[edit]
    text = target.read_text()
    if old not in text:
        pytest.skip("the source of conditions.py changed; update the edit")
    target.write_text(text.replace(old, new))
    out = subprocess.run([sys.executable, "-m", "proofs"], capture_output=True, text=True, cwd=tmp_path,
                         env={**os.environ, "PYTHONPATH": str(tmp_path), "MPLBACKEND": "Agg"})
    assert out.returncode == 1, out.stderr
    assert "checker sharpened: C, y in (48)-(49): error" in out.stderr


# --- the constants themselves, exactly, on random plants ------------------------------------

def _at_least_sharp(y2C: Fraction, s: Fraction) -> bool:
    """4 y^2 C >= 4 s^2/pi^2, decided exactly (sympy compares with pi)."""
    return bool(sp.Rational(y2C) * sp.pi ** 2 >= sp.Rational(s) ** 2)


@given(plants())
def test_poincare_constants_are_valid(plant: Plant) -> None:
    """(42) holds for every field iff 4 y^2 C >= 4 s^2/pi^2: true for corrected and sharpened at every s,
    for the printed constants exactly when s <= pi^2 (and the checker warns beyond)."""
    for cs in (CORRECTED, SHARPENED):
        assert _at_least_sharp(cs.young42 ** 2 * cs.poincare(plant), plant.s), cs.name
    paper = _at_least_sharp(PAPER.young42 ** 2 * PAPER.poincare(plant), plant.s)
    assert paper == (plant.s <= sp.pi ** 2)
    if not paper:
        assert conditions.mode_warnings("paper", plant)
    assert sp.Rational(PI_LOWER) < sp.pi


@given(plants())
def test_every_omega_is_at_least_the_optimum(plant: Plant) -> None:
    """|Hc| <= (omega beta/zeta) Hb for all fields iff omega >= sqrt(m K/T), K = 4 s^2/pi^2 (exact).

    The printed omega already satisfies this for every s, so the corrected one is conservative.
    """
    for cs in (PAPER, CORRECTED, SHARPENED):
        omega = cs.varpi_coefficient(plant)
        assert sp.Rational(omega ** 2 * plant.T) * sp.pi ** 2 >= 4 * sp.Rational(plant.m * plant.s ** 2), cs.name
    assert CORRECTED.varpi_coefficient(plant) >= PAPER.varpi_coefficient(plant)
    best = math.sqrt(float(plant.m) * 4 * float(plant.s) ** 2 / (math.pi ** 2 * float(plant.T)))
    assert float(SHARPENED.varpi_coefficient(plant)) <= best * (1 + 1e-6) * math.pi / float(PI_LOWER)


def test_min_and_max_of_the_checker_become_sympy_min_max() -> None:
    """The checker's Lemma 3 (today a min) and the paper omega (a max/min) evaluate on symbols."""
    v = binding.symbolic_values()
    raw = binding.evaluate(conditions.BY_NAME["lemma3"].raw, v)
    assert isinstance(raw, sp.Min) or binding.is_zero(raw - (binding.zeta - binding.W * binding.beta))
    omega = binding.evaluate(PAPER.varpi_coefficient, binding.SymbolicPlant())
    assert omega.has(sp.Max) and omega.has(sp.Min)
    assert min(1, 2) == 1 and max([3, 4]) == 4          # the builtins are restored


def test_the_pair_criterion_is_sharp() -> None:
    """Sufficiency by certificate, necessity by the eigenfunction family, for general a, b."""
    assert binding.pair_certificate() == (True, True)
    assert binding.omega_certificate() == (True, True)


def test_checker_constants_match_the_audited_steps() -> None:
    """stabcheck.model.constants' sigma1, sigma2, sigma3, sigma and (61) are (36), (53), (54), (61) as audited."""
    from proofs import symbols as S
    from proofs.steps.reduction import construct_point, reduced_feasible
    from stabcheck.model import constants
    from stabcheck.model.params import PAPER_GAINS, PAPER_PLANT

    cs = SHARPENED
    feasible, best = reduced_feasible(cs, PAPER_PLANT, PAPER_GAINS)
    assert feasible and best is not None
    point = construct_point(cs, PAPER_PLANT, PAPER_GAINS, Fraction(best).limit_denominator(10 ** 6))
    v = cs.values(PAPER_PLANT, PAPER_GAINS, point)
    subs = {S.s: v.s, S.c: v.c, S.m: v.m, S.T: v.T, S.k1: v.k1, S.k2: v.k2, S.k3: v.k3, S.zeta: v.zeta,
            S.beta: v.beta, S.chi1: v.chi1, S.chi2: v.chi2, S.chi3: v.chi3, S.chi4: v.chi4}
    q = {k: Fraction(str(sp.nsimplify(e.subs({S.C: v.C, S.y: v.y}).subs(subs))))
         for k, e in S.condition_quantities(S.C, S.y).items()}
    varpi = v.omega * v.beta / v.zeta
    rates = [2 * q["(47)"], 2 * q["(50)"] / v.M, 2 * v.k4 / v.M, 2 * q["(48)"] / (v.zeta * v.T),
             2 * q["(49)"] / (v.zeta * v.m)]
    assert constants.sigma1(v) == 1 - varpi
    assert constants.sigma2(v) == 1 + varpi
    assert constants.sigma3(v) == min(rates)
    assert constants.sigma(v) == min(rates) / (1 + varpi)
    H0, rho = Fraction(3, 10), Fraction(1, 100)
    expected = 2 * v.s / (v.zeta * (1 - varpi) * v.T) * (H0 + rho / (min(rates) / (1 + varpi)))
    assert constants.bound61_squared(v, H0, rho) == expected


def test_every_mode_is_audited() -> None:
    assert {n.split(":")[0].removeprefix("checker ") for n in _rows() if ":" in n} == set(CONDITION_SETS)
