"""simulate and converge check every run option, count and the run's size before any work."""

from __future__ import annotations

import math
import time
from pathlib import Path

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from stabcheck.cli import main
from stabcheck.cli.limits import COUNTS, RANGES, estimate, SECONDS_PER_FAST_STEP


def error_of(capsys: pytest.CaptureFixture[str], *argv: str) -> str:
    capsys.readouterr()
    start = time.monotonic()
    code = main(list(argv))
    captured = capsys.readouterr()
    assert code == 2 and captured.out == "", captured
    lines = captured.err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("stabcheck: error: ") and "Traceback" not in captured.err
    # refused before any simulation: nothing as slow as a run (generous, a compile takes longer)
    assert time.monotonic() - start < 30
    return lines[0]


@pytest.mark.parametrize(("argv", "named"), [
    (["simulate", "--t-end", "1e6"], "--t-end = 1000000.0 is outside the allowed range (0, 10000]"),
    (["simulate", "--dt", "1e-9", "--t-end", "20"], "GiB of memory, above --max-memory 8"),
    (["simulate", "--omega-x", "1e308"], "--omega-x = 1e+308 is outside the allowed range"),
    (["simulate", "--x0", "nan"], "--x0 = nan"),
    (["simulate", "--store-every", "0"], "--store-every = 0 is outside the allowed range 1..1000000000"),
    (["simulate", "--t-end", "0.05", "--dt", "0.001", "--store-every", "1000"], "exceeds the run's 50 steps"),
    (["simulate", "--save", "trajectory.txt"], "--save: 'trajectory.txt' must end in .npz"),
    (["simulate", "--max-memory", "-1"], "--max-memory = -1.0 must be a positive number"),
    (["converge", "--levels", "30"], "--levels = 30 is outside the allowed range 2..6"),
    (["converge", "--perturb", "100000"], "--perturb = 100000 is outside the allowed range 0..1000"),
    (["converge", "--perturb", "-1"], "--perturb = -1"),
    (["converge", "--rtol", "-1"], "--rtol = -1.0 must lie in (0, 1)"),
    (["converge", "--rtol", "nan"], "--rtol = nan"),
    (["converge", "--t-end", "1e-4"], "fewer than 4 sample intervals"),
    (["converge", "--sample-interval", "100", "--t-end", "0.1"], "fewer than 4 sample intervals"),
    (["converge", "--sample-interval", "0.00015", "--t-end", "0.1"], "must be a multiple of --dt"),
    (["converge", "--dt", "1e-6", "--levels", "6", "--max-memory", "1000"], "above --max-hours 2"),
])
def test_bad_run_options_are_refused_by_name(capsys: pytest.CaptureFixture[str], argv: list[str],
                                             named: str) -> None:
    assert named in error_of(capsys, *argv)


def test_plots_into_a_file_is_refused_before_the_run(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    afile = tmp_path / "afile"
    afile.write_text("x")
    assert "is a file; give a folder" in error_of(capsys, "simulate", "--plots", str(afile))


def test_a_raised_cap_lets_the_run_through(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    # 0.02 s at the default steps is tiny; a cap of 1e-9 h refuses it, the default does not
    assert "above --max-hours" in error_of(capsys, "simulate", "--t-end", "0.02", "--max-hours", "1e-9")
    code = main(["simulate", "--t-end", "0.02", "--quiet", "--save", str(tmp_path / "sub" / "run.npz")])
    assert code in (0, 1) and (tmp_path / "sub" / "run.npz").is_file()


@settings(max_examples=60, deadline=None)
@given(t_end=st.floats(1e-3, 1e4), dt=st.floats(1e-9, 1e-1), dz=st.floats(1e-4, 1.0),
       every=st.integers(1, 10**6), halvings=st.integers(0, 4))
def test_estimate_is_monotone_in_resolution(t_end: float, dt: float, dz: float, every: int, halvings: int) -> None:
    """Halving dt or dz never makes a run cheaper; more stored levels never use less memory."""
    base = estimate(t_end=t_end, dt=dt, dz=dz, s=1.0, store_every=every)
    finer = estimate(t_end=t_end, dt=dt / 2**halvings, dz=dz / 2**halvings, s=1.0, store_every=every)
    denser = estimate(t_end=t_end, dt=dt, dz=dz, s=1.0, store_every=max(1, every // 2))
    assert finer.memory_bytes >= base.memory_bytes and finer.seconds >= base.seconds
    assert denser.memory_bytes >= base.memory_bytes
    # a run stores at least its field at t = 0: two arrays of s/dz + 1 nodes
    assert base.memory_bytes >= 16 * (1.0 / dz + 1)


def test_every_range_is_finite() -> None:
    assert all(math.isfinite(lo) and math.isfinite(hi) and lo < hi for lo, hi, _ in RANGES.values())
    assert all(lo < hi for lo, hi in COUNTS.values())


def test_the_continuous_loop_budget_counts_the_fast_method_runs(capsys: pytest.CaptureFixture[str]) -> None:
    """Where dt does not resolve the controller, simulate --loop continuous runs the fast-Nussbaum method at
    (dt, dz) and (dt/2, dz/2): a cap above the ROS2 runs alone but below those is refused before any work."""
    ros2_only = estimate(t_end=20.0, dt=1e-4, dz=0.05, s=1.0, store_every=10, runs=((1.0, 1.0), (0.5, 1.0)))
    full = estimate(t_end=20.0, dt=1e-4, dz=0.05, s=1.0, store_every=10, runs=((1.0, 1.0), (0.5, 1.0)),
                    fast_runs=((1.0, 1.0), (0.5, 0.5)))
    assert full.seconds >= ros2_only.seconds + 6e5 * SECONDS_PER_FAST_STEP and full.runs == 4
    cap = (ros2_only.seconds + full.seconds) / 2 / 3600
    assert "above --max-hours" in error_of(capsys, "simulate", "--loop", "continuous", "--max-hours", f"{cap:.6g}")
