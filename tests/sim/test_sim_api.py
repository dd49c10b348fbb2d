"""The public API: every argument documented, progress reporting, package layout rules."""

from __future__ import annotations

import ast
import inspect
from pathlib import Path

import pytest

import sim
from sim.converge import convergence_study, half_step_check
from sim.monitors import compute_monitors
from stabcheck.model.params import PAPER_GAINS, PAPER_PLANT

SIM_DIR = Path(sim.__file__).resolve().parent


@pytest.mark.parametrize("func", [sim.simulate, sim.simulate_ensemble, convergence_study, half_step_check])
def test_every_public_argument_is_documented(func) -> None:
    doc = inspect.getdoc(func) or ""
    for name in inspect.signature(func).parameters:
        if name in ("plant", "gains", "run_kwargs"):
            continue
        assert name in doc, f"{func.__name__}: argument {name!r} is not documented"


def test_progress_is_reported_up_to_one() -> None:
    seen: list[float] = []
    sim.simulate(PAPER_PLANT, PAPER_GAINS, free=True, t_end=5.0, progress=seen.append)
    assert len(seen) >= 2 and seen == sorted(seen) and seen[-1] == 1.0


def test_only_the_plot_module_imports_matplotlib_and_nothing_prints() -> None:
    for path in SIM_DIR.glob("*.py"):
        tree = ast.parse(path.read_text())
        imports = {alias.name.split(".")[0] for node in ast.walk(tree) if isinstance(node, ast.Import)
                   for alias in node.names}
        imports |= {(node.module or "").split(".")[0] for node in ast.walk(tree) if isinstance(node, ast.ImportFrom)}
        if path.name != "plots.py":
            assert "matplotlib" not in imports, path.name
        if path.name not in ("verification.py", "fast_study.py"):  # their main() is a command-line entry point
            calls = [node for node in ast.walk(tree) if isinstance(node, ast.Call)
                     and isinstance(node.func, ast.Name) and node.func.id == "print"]
            assert not calls, f"{path.name} prints"


def test_monitors_of_an_empty_run_are_defined() -> None:
    """A run that fails at its very first level still yields monitors and a verdict."""
    tr = sim.simulate(PAPER_PLANT, PAPER_GAINS, omega_x=1e300, t_end=0.01)
    mon = compute_monitors(tr)
    assert mon.verdict_code == "non_finite" and not mon.t_end_reached


def test_verification_entry_point_prints_every_study(capsys) -> None:
    from sim import verification

    assert verification.main() == 0
    out = capsys.readouterr().out
    for marker in ("4(a)", "4(b)", "4(c)", "4(d)", "observed orders"):
        assert marker in out
