"""The audit covers every step, decides each status by computation, and its outputs are consistent."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from proofs.audit import EQUATIONS, checker_failures
from proofs.core import Findings, ProofStep, Status
from proofs.errata import render, render_audit_doc

ROOT = Path(__file__).resolve().parents[2]

EXPECTED = {
    "(28)": Status.MISPRINT, "(41)": Status.MISPRINT, "(52)": Status.MISPRINT, "(59)": Status.MISPRINT,
    "(33)": Status.ERROR, "(42)": Status.ERROR, "(48)": Status.ERROR,
    "(32)": Status.GAP, "(56)": Status.GAP, "(61)": Status.GAP, "Theorem 1": Status.GAP,
    "Theorem 1: p'' bounded": Status.GAP, "Theorem 1: ub, eps": Status.GAP,
}
CHECKER_ROWS = tuple(f"checker {n}" for n in ("(44)", "(45)", "(46)", "(47)", "(50)", "(51)", "lemma3", "PI_LOWER")) + \
    tuple(f"checker {mode}: {what}" for mode in ("paper", "corrected", "sharpened")
          for what in ("C, y in (48)-(49)", "omega in varpi"))
MUST_VERIFY = ("Lemma 1", "Lemma 2", "Poincare-Wirtinger", "corrected set", "sharpened (33)",
               "sharpened (42)", "reduction", "paper set", "beyond-family (43)", "(30)", "(34)", "(43)", "(49)",
               "(53)", "(54)") + CHECKER_ROWS


def test_every_equation_and_lemma_has_a_step(audit: dict[str, ProofStep]) -> None:
    missing = [e for e in EQUATIONS if e not in audit]
    assert not missing
    for name in ("Lemma 1", "Lemma 2", "Theorem 1", "reduction"):
        assert name in audit


@pytest.mark.parametrize("step,status", sorted(EXPECTED.items()))
def test_flagged_statuses(audit: dict[str, ProofStep], step: str, status: Status) -> None:
    assert audit[step].status is status


def test_everything_else_verified(audit: dict[str, ProofStep]) -> None:
    for name, step in audit.items():
        if name not in EXPECTED:
            assert step.status is Status.VERIFIED, (name, step.evidence)
    for name in MUST_VERIFY:
        assert audit[name].status is Status.VERIFIED


def test_unverified_steps_have_a_corrected_form(audit: dict[str, ProofStep]) -> None:
    for step in audit.values():
        if step.status is not Status.VERIFIED:
            assert step.corrected and step.evidence
        d = step.to_dict()
        assert set(d) == {"step", "status", "claim", "evidence", "corrected", "findings"}
        json.dumps(d)


def test_errors_cite_counterexamples(audit: dict[str, ProofStep]) -> None:
    for step in audit.values():
        if step.status is Status.ERROR:
            assert "ounterexample" in step.evidence, step.step


def test_nothing_undecided_and_no_checker_failure(audit: dict[str, ProofStep]) -> None:
    assert [r.step for r in audit.values() if r.status is Status.UNDECIDED] == []
    assert checker_failures(list(audit.values())) == []


def test_status_is_the_rule_applied_to_the_findings(audit: dict[str, ProofStep]) -> None:
    """Every label comes from the findings: misprint/error need a refutation, gap a refuted inference."""
    for step in audit.values():
        f = step.findings
        assert step.status is f.status()
        if step.status in (Status.MISPRINT, Status.ERROR):
            assert f.refuted and not f.certified and f.symbol_fix is (step.status is Status.MISPRINT)
        if step.status is Status.GAP:
            assert f.inference_refuted and not f.refuted and not f.certified


@pytest.mark.parametrize("certified,refuted,fix,inference,expected", [
    (True, False, False, False, Status.VERIFIED), (True, False, True, False, Status.VERIFIED),
    (False, True, True, False, Status.MISPRINT), (False, True, False, False, Status.ERROR),
    (False, True, False, True, Status.ERROR), (False, True, True, True, Status.MISPRINT),
    (False, False, False, True, Status.GAP), (False, False, True, True, Status.GAP),
    (False, False, False, False, Status.UNDECIDED), (False, False, True, False, Status.UNDECIDED)])
def test_the_rule(certified: bool, refuted: bool, fix: bool, inference: bool, expected: Status) -> None:
    assert Findings(certified, refuted, fix, inference).status() is expected


def test_the_rule_rejects_a_contradiction() -> None:
    with pytest.raises(ValueError):
        Findings(certified=True, refuted=True)
    with pytest.raises(TypeError):
        ProofStep("x", "claim", Status.VERIFIED, "r", "e")  # type: ignore[arg-type]


def test_cli_table(capsys: pytest.CaptureFixture[str]) -> None:
    from proofs.__main__ import main
    assert main([]) == 0
    out = capsys.readouterr().out
    assert "(42)" in out and "error" in out
    assert len([line for line in out.splitlines() if line.startswith("(")]) == len(EQUATIONS)


def test_cli_json(capsys: pytest.CaptureFixture[str]) -> None:
    from proofs.__main__ import main
    assert main(["--json"]) == 0
    rows = json.loads(capsys.readouterr().out)
    assert {r["step"] for r in rows} >= set(EQUATIONS)
    assert all(set(r) == {"step", "status", "claim", "evidence", "corrected", "findings"} for r in rows)


def test_cli_errata_option(tmp_path: Path) -> None:
    from proofs import run_audit
    from proofs.__main__ import main
    target, doc = tmp_path / "errata.md", tmp_path / "audit.md"
    assert main(["--errata", str(target), "--audit-doc", str(doc)]) == 0
    assert target.read_text() == render(run_audit())
    assert doc.read_text() == render_audit_doc(run_audit())


@pytest.mark.slow
def test_entry_point_runs_as_a_module() -> None:
    """``python -m proofs --json`` as a user runs it: exit 0 and valid JSON."""
    out = subprocess.run([sys.executable, "-m", "proofs", "--json"], capture_output=True, text=True, cwd=ROOT)
    assert out.returncode == 0, out.stderr
    assert len(json.loads(out.stdout)) >= len(EQUATIONS)


def test_committed_errata_is_up_to_date(audit: dict[str, ProofStep]) -> None:
    from proofs import run_audit
    committed = (ROOT / "docs" / "errata.md").read_text()
    assert committed == render(run_audit()), "regenerate: python -m proofs --errata docs/errata.md"


def test_committed_audit_doc_is_up_to_date(audit: dict[str, ProofStep]) -> None:
    from proofs import run_audit
    committed = (ROOT / "docs" / "proof-audit.md").read_text()
    assert committed == render_audit_doc(run_audit()), \
        "regenerate: python -m proofs --audit-doc docs/proof-audit.md"


def test_audit_doc_states_the_rule_and_every_row(audit: dict[str, ProofStep]) -> None:
    from proofs.core import RULE
    text = render_audit_doc(list(audit.values()))
    assert RULE in text and RULE in render(list(audit.values()))
    for name in audit:
        assert f"| {name.replace('|', chr(92) + '|')} |" in text, name


def test_cli_exit_status_2_when_a_check_crashes(monkeypatch: pytest.MonkeyPatch,
                                                capsys: pytest.CaptureFixture[str]) -> None:
    import proofs.audit
    from proofs.__main__ import main

    def broken() -> None:
        raise RuntimeError("boom")
    monkeypatch.setattr(proofs.audit, "run_audit", broken)
    assert main([]) == 2
    assert "failed to run" in capsys.readouterr().err


def test_cli_interrupt_ends_with_one_line_and_status_130(monkeypatch: pytest.MonkeyPatch,
                                                         capsys: pytest.CaptureFixture[str]) -> None:
    """Ctrl-C while the audit runs: exit 130, one line on stderr, no traceback."""
    import proofs.audit
    from proofs.__main__ import main

    def interrupted() -> None:
        raise KeyboardInterrupt
    monkeypatch.setattr(proofs.audit, "run_audit", interrupted)
    assert main([]) == 130
    captured = capsys.readouterr()
    assert captured.err.strip() == "proofs: interrupted"
    assert "Traceback" not in captured.err + captured.out
