"""docs/specs.md works as written: its example spec, commands, printed results, error and Python snippet."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from stabcheck.cli import main
from stabcheck.model.spec import UnknownSymbolError, load_spec

DOC = (Path(__file__).resolve().parents[2] / "docs" / "specs.md").read_text()


def block(marker: str, language: str = "") -> str:
    """The first fenced block after ``<!-- marker -->``."""
    after = DOC.split(f"<!-- {marker} -->", 1)[1]
    match = re.search(rf"```{language}\n(.*?)```", after, re.S)
    assert match, marker
    return match.group(1)


@pytest.fixture
def guide(tmp_path: Path) -> Path:
    path = tmp_path / "guide.toml"
    path.write_text(block("spec-example: guide.toml", "toml"))
    return path


def output_of(capsys: pytest.CaptureFixture[str], *argv: str) -> tuple[int, str]:
    code = main(list(argv))
    return code, capsys.readouterr().out


@pytest.mark.parametrize("preset, marker, status", [("nominal", "spec-output: nominal", 0),
                                                    ("weak", "spec-output: weak", 1)])
def test_the_documented_results_are_what_the_example_prints(guide: Path, capsys: pytest.CaptureFixture[str],
                                                            preset: str, marker: str, status: int) -> None:
    code, out = output_of(capsys, "--spec", str(guide), "--preset", preset)
    assert code == status
    for line in block(marker).strip().splitlines():
        assert line in out.splitlines(), line


def test_every_documented_command_runs(guide: Path, capsys: pytest.CaptureFixture[str],
                                       monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.chdir(guide.parent)
    commands = [line.split("#")[0].split() for line in DOC.split("Decide it:", 1)[1].split("```")[1].splitlines()
                if line.startswith("python -m stabcheck")]
    assert len(commands) == 4
    for argv in commands:
        code, _ = output_of(capsys, *argv[3:])
        assert code in (0, 1), argv


def test_the_documented_error_message(guide: Path) -> None:
    documented = re.search(r"`(guide\.toml:\d+: unknown symbol: [^`]*)`", DOC)
    assert documented
    guide.write_text(guide.read_text().replace('expr = "rate > 0"', 'expr = "ratee > 0"'))
    with pytest.raises(UnknownSymbolError) as info:
        load_spec(guide)
    assert str(info.value) == documented.group(1)


def test_the_python_snippet_runs(guide: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.chdir(guide.parent)
    snippet = DOC.split("## From Python", 1)[1].split("```python\n", 1)[1].split("```", 1)[0]
    namespace: dict[str, object] = {}
    exec(compile(snippet, "docs/specs.md", "exec"), namespace)
    assert namespace["decision"].verdict == "infeasible"          # type: ignore[attr-defined]
    assert namespace["subset"].names == ("(C1)",)                 # type: ignore[attr-defined]
