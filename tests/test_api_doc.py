"""Every example of docs/api.md runs as written, and the API's results agree with the commands'."""

from __future__ import annotations

import json
import re
from pathlib import Path

import pytest

import stabcheck
from stabcheck.cli import main

DOC = Path(__file__).resolve().parents[1] / "docs" / "api.md"
EXAMPLES = re.findall(r"```python\n(.*?)```", DOC.read_text(encoding="utf-8"), flags=re.S)


def test_the_doc_has_examples() -> None:
    assert len(EXAMPLES) >= 5


@pytest.mark.parametrize("index", range(len(EXAMPLES)))
def test_doc_example_runs(index: int) -> None:
    exec(compile(EXAMPLES[index], f"docs/api.md example {index + 1}", "exec"), {})


@pytest.mark.parametrize("mode", ["paper", "sharpened"])
def test_check_equals_the_command(mode: str, capsys: pytest.CaptureFixture[str]) -> None:
    capsys.readouterr()
    code = main(["--gains", "paper", "--set", "k1=1.5", "--mode", mode, "--json"])
    printed = json.loads(capsys.readouterr().out)
    result = stabcheck.check(stabcheck.load_design("paper", k1="1.5"), mode=mode)
    assert code == (0 if result.feasible else 1)
    api = json.loads(json.dumps(result.to_dict(), default=str))
    assert api["verdict"] == printed["verdict"] and api["point"] == printed["point"]


def test_every_public_name_resolves() -> None:
    for name in stabcheck.__all__:
        assert getattr(stabcheck, name) is not None
    with pytest.raises(AttributeError):
        stabcheck.no_such_name  # noqa: B018
