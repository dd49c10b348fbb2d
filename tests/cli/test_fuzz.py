"""Hypothesis drives the command line's argument lists through ``main()`` in-process.

Whatever the values, names, paths and gains files: the exit status is 0, 1 or 2;
exit 2 comes with exactly one line ``stabcheck: error: ...`` and no traceback;
no output file is left behind by a run that exits 2; any JSON printed is valid
and contains no NaN or infinity.
"""

from __future__ import annotations

import contextlib
import io
import json
import tempfile
from pathlib import Path

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from stabcheck.cli import main

NAMES = ["s", "c", "m", "T", "M", "D", "kappa", "k1", "k2", "k3", "k4", "uM", "B", "omega_x", "zeta", "chi9",
         "", "K1"]
VALUES = ["1", "0", "-1", "0.5", "3/25", "1e308", "1e-320", "1e100000", "nan", "inf", "-inf", "abc", "1/0", "",
          "2.5", "1e-9", "1e9", "0x10", " 7 ", "1_000"]
TOML = [b"", b"[gains]\nk1 = 1.5\n", b'[gains]\nk1 = "1.5"\n', b"[plant]\nT = -1\n", b"\xff\xfe",
        b"preset = 'nope'\n", b"[gains]\nk1 = 1e999\n", b"[auxiliary]\nzeta = 1\n", b"[[gains]]\n",
        b"[gains]\nk2 = 0.4\n", b"[plant]\nc = 0\n"]


@st.composite
def check_arguments(draw: st.DrawFn, folder: Path) -> list[str]:
    argv: list[str] = []
    if draw(st.booleans()):
        argv.append("check")
    source = draw(st.sampled_from(["paper", "file", "missing", "folder", "none"]))
    if source == "file":
        path = folder / draw(st.sampled_from(["g.toml", "g.txt"]))
        path.write_bytes(draw(st.sampled_from(TOML)))
        argv += ["--gains", str(path)]
    elif source == "missing":
        argv += ["--gains", str(folder / "absent.toml")]
    elif source == "folder":
        argv += ["--gains", str(folder)]
    elif source == "paper":
        argv += ["--gains", "paper"]
    for _ in range(draw(st.integers(0, 3))):
        argv += ["--set", f"{draw(st.sampled_from(NAMES))}={draw(st.sampled_from(VALUES))}"]
    if draw(st.booleans()):
        argv += ["--mode", draw(st.sampled_from(["paper", "corrected", "sharpened", "bogus"]))]
    if draw(st.booleans()):
        argv += ["--objective", draw(st.sampled_from(["feasibility", "decay-rate", "bound", "x"]))]
    if draw(st.booleans()):
        argv.append("--json")
    if draw(st.booleans()):
        argv.append(draw(st.sampled_from(["--bogus", "extra", "--quiet"])))
    return argv


def _no_constant(name: str) -> None:
    raise AssertionError(f"JSON output contains {name}")


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.data())
def test_check_command_never_crashes(data: st.DataObject) -> None:
    with tempfile.TemporaryDirectory() as name:
        folder = Path(name)
        argv = data.draw(check_arguments(folder), label="argv")
        before = {p.name for p in folder.iterdir()}
        out, err = io.StringIO(), io.StringIO()
        with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
            code = main(argv)
        assert code in (0, 1, 2), (argv, code)
        assert "Traceback" not in err.getvalue()
        if code == 2:
            lines = err.getvalue().strip().splitlines()
            assert len(lines) == 1 and lines[0].startswith("stabcheck: error: "), (argv, err.getvalue())
            assert {p.name for p in folder.iterdir()} == before
        elif "--json" in argv:
            json.loads(out.getvalue(), parse_constant=_no_constant)
