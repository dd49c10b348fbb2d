"""The command line's one error boundary: named errors and exit 2 for bad input, nothing half-written."""

from __future__ import annotations

import io
import json
from pathlib import Path

import pytest
from hypothesis import given
from hypothesis import strategies as st

from stabcheck.cli import check, main
from stabcheck.cli.progress import Progress
from stabcheck.files import OutputError, atomic_write_text, check_output_dir, check_output_file, staged_tree


def run(capsys: pytest.CaptureFixture[str], *argv: str) -> tuple[int, str, str]:
    capsys.readouterr()
    code = main(list(argv))
    captured = capsys.readouterr()
    return code, captured.out, captured.err


def one_line_error(err: str) -> str:
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("stabcheck: error: "), err
    assert "Traceback" not in err
    return lines[0]


@pytest.mark.parametrize(("argv", "named"), [
    (["--set", "k1=1e308"], "k1 = ~1e+308 is out of range"),
    (["--set", "k1=1e308", "--json"], "k1"),
    (["--set", "k1=1e-320"], "k1 = ~"),
    (["--set", "k1=1e100000"], "k1: '1e100000' is beyond the range of a float"),
    (["--set", "m=1e-300"], "m = ~1e-300 is out of range"),
    (["--set", "D=1e308", "--mode", "sharpened"], "D = ~1e+308"),
    (["--set", "s=1e300", "--mode", "corrected"], "s = ~1e+300"),
    (["--set", "k1=1", "--set", "k1=2"], "--set k1 is given twice"),
    (["--gains", ""], "--gains: '' is neither a preset"),
    (["bogus"], "unknown command 'bogus'"),
])
def test_bad_values_are_named_errors(capsys: pytest.CaptureFixture[str], argv: list[str], named: str) -> None:
    code, out, err = run(capsys, *argv)
    assert code == 2 and out == ""
    assert named in one_line_error(err)


def test_the_bounds_are_stated(capsys: pytest.CaptureFixture[str]) -> None:
    _, _, err = run(capsys, "--set", "T=1e12")
    assert "between 1e-09 and 1e+09" in one_line_error(err)


@pytest.mark.parametrize(("content", "name", "named"), [
    (b"", "empty.toml", "empty.toml is empty"),
    (b'[gains]\nk1 = "1.5"\n', "string.toml", "k1 must be a number, got a string"),
    (b"[gains]\nk1 = true\n", "bool.toml", "k1 must be a number, got bool"),
    (b"\xff\xfe\x00\x01", "binary.toml", "binary.toml is not a text file"),
    (b"[gains]\nk1 = 1.5\n", "gains.txt", "must be named *.toml"),
    (b"[gains\n", "broken.toml", "broken.toml is not valid TOML"),
    (b"[gains]\nk1 = 1e400\n", "inf.toml", "k1"),
    (b"[plant]\nT = 0\n", "zero.toml", "zero.toml: T = 0"),
    (b"[sensors]\nx = 1\n", "table.toml", "unknown top-level keys ['sensors']"),
])
def test_strict_gains_files(capsys: pytest.CaptureFixture[str], tmp_path: Path, content: bytes, name: str,
                            named: str) -> None:
    path = tmp_path / name
    path.write_bytes(content)
    code, _, err = run(capsys, "--gains", str(path))
    assert code == 2
    assert named in one_line_error(err)


def test_a_folder_is_not_a_gains_file(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    code, _, err = run(capsys, "--gains", str(tmp_path))
    assert code == 2 and "is a directory" in one_line_error(err)


def test_an_unexpected_failure_is_one_line_and_exit_2(capsys: pytest.CaptureFixture[str],
                                                      monkeypatch: pytest.MonkeyPatch) -> None:
    def broken(args: object) -> int:
        raise RuntimeError("boom\nsecond line")

    monkeypatch.setattr(check, "run", broken)
    code, _, err = run(capsys, "--gains", "paper")
    line = one_line_error(err)
    assert code == 2 and "unexpected RuntimeError: boom second line" in line and "--debug" in line
    code, _, err = run(capsys, "--gains", "paper", "--debug")
    assert code == 2 and "Traceback" in err and "RuntimeError: boom" in err


def test_ctrl_c_is_one_line_and_exit_130(capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch) -> None:
    def interrupted(args: object) -> int:
        raise KeyboardInterrupt

    monkeypatch.setattr(check, "run", interrupted)
    code, _, err = run(capsys, "--gains", "paper")
    assert code == 130 and err.strip() == "stabcheck: interrupted"


def test_report_refuses_an_unwritable_folder_before_any_work(capsys: pytest.CaptureFixture[str],
                                                             tmp_path: Path) -> None:
    a_file = tmp_path / "afile"
    a_file.write_text("x")
    for out in (str(a_file), str(a_file / "sub"), ""):
        code, _, err = run(capsys, "report", "--out", out, "--quick", "--quiet")
        assert code == 2 and "--out" in one_line_error(err)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["afile"]


# --- stabcheck.files ---------------------------------------------------------------------

def test_output_checks(tmp_path: Path) -> None:
    a_file = tmp_path / "f.txt"
    a_file.write_text("x")
    assert check_output_file(tmp_path / "new" / "deeper" / "out.png", "--plot", ".png").name == "out.png"
    for bad, match in ((tmp_path, "is a folder"), ("", "empty path"), (a_file / "x.png", "is a file, not a folder"),
                       (tmp_path / "out.jpg", "must end in .png")):
        with pytest.raises(OutputError, match=match):
            check_output_file(bad, "--plot", ".png")
    assert check_output_dir(tmp_path / "a" / "b", "--out") == tmp_path / "a" / "b"
    with pytest.raises(OutputError, match="is a file"):
        check_output_dir(a_file, "--out")
    assert not (tmp_path / "new").exists() and not (tmp_path / "a").exists()  # checks create nothing


def test_atomic_write_leaves_old_or_new(tmp_path: Path) -> None:
    target = tmp_path / "r.md"
    atomic_write_text(target, "old")

    def failing(tmp: Path) -> None:
        tmp.write_text("half")
        raise RuntimeError("interrupted")

    from stabcheck.files import atomic_write
    with pytest.raises(RuntimeError):
        atomic_write(target, failing)
    assert target.read_text() == "old" and sorted(p.name for p in tmp_path.iterdir()) == ["r.md"]
    atomic_write_text(target, "new")
    assert target.read_text() == "new" and sorted(p.name for p in tmp_path.iterdir()) == ["r.md"]


@given(st.lists(st.sampled_from(["a.md", "b.json", "figures/x.png", "figures/y.png"]), min_size=1, unique=True),
       st.booleans())
def test_staged_tree_is_all_or_nothing(names: list[str], fail: bool) -> None:
    import tempfile

    with tempfile.TemporaryDirectory() as folder:
        out = Path(folder)
        (out / "figures").mkdir()
        (out / "figures" / "old.png").write_text("old")
        (out / "keep.md").write_text("hand-written")
        try:
            with staged_tree(out) as staging:
                for name in names:
                    (staging / name).parent.mkdir(parents=True, exist_ok=True)
                    (staging / name).write_text("new")
                if fail:
                    raise KeyboardInterrupt
        except KeyboardInterrupt:
            pass
        files = sorted(str(p.relative_to(out)) for p in out.rglob("*") if p.is_file())
        if fail:
            assert files == ["figures/old.png", "keep.md"]
        else:
            # written files replace their namesakes; others in the same folders are kept
            assert files == sorted(set(names) | {"keep.md", "figures/old.png"})
        assert not [p for p in out.iterdir() if p.name.startswith(".")]


# --- progress ------------------------------------------------------------------------------

def test_progress_lines_when_not_a_terminal(monkeypatch: pytest.MonkeyPatch) -> None:
    clock = [0.0]
    monkeypatch.setattr("stabcheck.cli.progress.time.monotonic", lambda: clock[0])
    stream = io.StringIO()
    progress = Progress("cases", stream=stream, log_interval=10.0)
    for done in range(1, 101):
        clock[0] = done * 0.5  # 50 s in all
        progress(done, 100)
    lines = stream.getvalue().splitlines()
    assert 5 <= len(lines) <= 6, lines  # one line per 10 s, and the last
    assert lines[-1].startswith("[") and "cases: 100/100 (100.0%)" in lines[-1]
    silent = io.StringIO()
    quiet = Progress("cases", enabled=False, stream=silent)
    quiet(1, 2)
    quiet.fraction(1.0)
    assert silent.getvalue() == ""


def test_json_output_has_no_nan(capsys: pytest.CaptureFixture[str]) -> None:
    code, out, _ = run(capsys, "--gains", "paper", "--json")
    assert code in (0, 1)

    def no_constants(name: str) -> None:
        raise AssertionError(f"JSON constant {name}")

    json.loads(out, parse_constant=no_constants)


@pytest.mark.parametrize("argv", [
    ["sweep", "--param", "k1", "--range", "1:2:3", "--plot", "afile"],
    ["sweep", "--param", "k1", "--range", "1:2:3", "--plot", ""],
    ["sweep", "--param", "k1", "--range", "1:2:3", "--plot", "{file}/x.png"],
    ["validate", "--plot", "{file}"],
])
def test_output_paths_are_checked_before_the_work(capsys: pytest.CaptureFixture[str], tmp_path: Path,
                                                  argv: list[str]) -> None:
    a_file = tmp_path / "afile"
    a_file.write_text("x")
    argv = [a.replace("{file}", str(a_file)) for a in argv]
    code, out, err = run(capsys, *argv)
    assert code == 2 and out == "" and "--plot" in one_line_error(err)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["afile"]


def test_proofs_refuses_an_unwritable_errata_path_before_the_audit(capsys: pytest.CaptureFixture[str],
                                                                   tmp_path: Path,
                                                                   monkeypatch: pytest.MonkeyPatch) -> None:
    import proofs.__main__ as entry

    def never(*args: object) -> None:
        raise AssertionError("the audit ran although its output path is unwritable")

    monkeypatch.setattr(entry.audit, "run_audit", never)
    for bad in (str(tmp_path), str(tmp_path / "errata.txt")):
        assert entry.main(["--errata", bad]) == 2
        assert "--errata" in capsys.readouterr().err


@pytest.mark.parametrize("command", ["check", "sweep", "simulate", "converge", "validate", "design", "report"])
def test_every_command_has_worked_examples_and_json(capsys: pytest.CaptureFixture[str], command: str) -> None:
    """The README's promise: every command has --help with worked examples and --json."""
    capsys.readouterr()
    code = main([command, "--help"])
    text = capsys.readouterr().out
    assert code == 0
    assert "examples:" in text and "python -m stabcheck " in text.split("examples:")[1]
    assert "--json" in text


def test_atomic_write_gives_ordinary_permissions(tmp_path: Path) -> None:
    """A file written atomically is as readable as one written by open(): 0666 less the umask, not 0600."""
    import os

    mask = os.umask(0o022)
    try:
        path = atomic_write_text(tmp_path / "out.md", "x")
    finally:
        os.umask(mask)
    assert (path.stat().st_mode & 0o777) == 0o644
