"""``python -m stabcheck simulate`` and ``converge``."""

from __future__ import annotations

import json

import numpy as np

from sim.monitors import JSON_KEYS
from stabcheck.cli import main


def run_json(capsys, *argv: str) -> tuple[int, dict]:
    code = main(list(argv) + ["--json", "--quiet"])
    out = capsys.readouterr().out
    return code, json.loads(out)


def test_simulate_json_has_the_monitor_keys(capsys) -> None:
    code, out = run_json(capsys, "simulate", "--gains", "paper", "--t-end", "1")
    assert tuple(out)[:len(JSON_KEYS)] == JSON_KEYS
    assert out["t_end_reached"] is True and out["first_breach_time"] is None
    assert out["parameters"]["t_end"] == 1.0
    assert code == 1          # the controller states run away already in the first second


def test_simulate_free_run_is_ok(capsys) -> None:
    code, out = run_json(capsys, "simulate", "--free", "--t-end", "5")
    assert code == 0 and out["verdict_code"] == "ok" and out["max_abs_u"] == 0.0


def test_simulate_options_reach_the_run(capsys, tmp_path) -> None:
    path = tmp_path / "r.npz"
    code, out = run_json(capsys, "simulate", "--t-end", "0.5", "--omega-x", "1e-6", "--x0", "0.5", "--ub0", "0.1",
                         "--dt", "5e-5", "--dz", "0.1", "--set", "k1=2", "--pddot", "difference", "--no-disturbance",
                         "--save", str(path))
    par = out["parameters"]
    assert (par["omega_x"], par["x0"], par["ub0"], par["dt"], par["dz"]) == (1e-6, 0.5, 0.1, 5e-5, 0.1)
    assert par["gains"]["k1"]["float"] == 2.0 and par["pddot_estimate"] == "difference"
    assert par["disturbance"]["bound"] == 0.0
    with np.load(path) as data:
        assert data["p"].shape == (data["t"].size, 11)
        assert data["ub"][0] == 0.1


def test_simulate_refuses_unstable_step(capsys) -> None:
    code = main(["simulate", "--dt", "0.01", "--quiet"])
    err = capsys.readouterr().err
    assert code == 2 and "stability limit" in err and "0.00709" in err


def test_simulate_rejects_bad_initial_state(capsys) -> None:
    code = main(["simulate", "--set", "B=0.1", "--quiet"])
    assert code == 2 and "not below B" in capsys.readouterr().err


def test_simulate_plots(capsys, tmp_path) -> None:
    code, out = run_json(capsys, "simulate", "--t-end", "1", "--plots", str(tmp_path / "figs"))
    names = sorted(p.split("/")[-1] for p in out["plots"])
    assert names == sorted(["fig2_deflection_free.png", "fig3_deflection_controlled.png", "fig4_boundary_free.png",
                            "fig5_boundary_controlled.png", "fig6_command_ub.png", "fig7_input_u.png",
                            "nussbaum_N.png", "nussbaum_x.png"])
    assert all((tmp_path / "figs" / n).stat().st_size > 1000 for n in names)


def test_simulate_table_output(capsys) -> None:
    code = main(["simulate", "--free", "--t-end", "1", "--quiet"])
    out = capsys.readouterr().out
    assert code == 0 and "verdict: free string" in out and "max |p(s,t)|" in out


def test_simulate_p0_slope(capsys) -> None:
    code, out = run_json(capsys, "simulate", "--t-end", "0.2", "--p0-slope", "0.05", "--omega-x", "1e-12")
    assert out["parameters"]["initial_condition"]["p0"] == "0.05*z"
    assert out["max_abs_boundary_deflection"] == 0.05 or out["max_abs_boundary_deflection"] >= 0.05


def test_simulate_says_which_loop_and_whether_converged(capsys) -> None:
    code, out = run_json(capsys, "simulate", "--t-end", "1", "--set", "uM=50", "--p0-slope", "0.04",
                         "--omega-x", "1e-6", "--dt", "2.5e-5")
    assert out["loop"] == "continuous" and out["parameters"]["loop"] == "continuous"
    assert out["converged"] is True and out["convergence"]["half_dt"] == 1.25e-5
    assert out["convergence"]["compared_until"] == 1.0
    assert out["convergence"]["differences"]["u"] < 1e-2 * out["convergence"]["scales"]["u"]
    assert out["phase_resolved"] is True and out["max_phase_step"] < 0.1
    assert code == 0


def test_simulate_paper_loop_goes_to_the_fast_nussbaum_method(capsys) -> None:
    """No dt resolves x's phase in the paper's loop: the continuous loop is run by sim.fast, at (dt, dz) and
    (dt/2, dz/2), and the verdict says so; the tip converges, the phase-dependent signals are not compared."""
    code, out = run_json(capsys, "simulate", "--t-end", "1")
    assert out["loop"] == "continuous" and out["method"].startswith("multirate fast-Nussbaum")
    assert out["ros2_max_phase_step"] > 1e6
    assert out["convergence"]["compared"] == "(dt, dz) against (dt/2, dz/2)"
    assert out["convergence"]["differences"]["tip"] < 1e-2 and out["converged"] is True
    assert out["convergence"]["stop_reasons"] == ["completed", "completed"]


def test_simulate_table_never_shows_a_breach_time_without_convergence(capsys) -> None:
    plant_opts = ["--set", "D=0.5", "--omega-x", "1e-12", "--p0-slope", "0.001", "--t-end", "3", "--quiet"]
    # d = 0.1 sin 2t stays within D = 0.5: the loop settles; the row still says whether it converged
    main(["simulate"] + plant_opts)
    text = capsys.readouterr().out
    row = next(line for line in text.splitlines() if "first breach of B" in line)
    assert "converged under refinement:" in row and "convergence:" in text


def test_simulate_sampled_loop_is_refused_with_the_dt_it_needs(capsys) -> None:
    code = main(["simulate", "--loop", "sampled", "--t-end", "1", "--quiet"])
    err = capsys.readouterr().err
    assert code == 2 and "--loop continuous" in err and "choose --dt below" in err


def test_simulate_sampled_loop_where_stable(capsys) -> None:
    code, out = run_json(capsys, "simulate", "--loop", "sampled", "--t-end", "1", "--omega-x", "1e-6",
                         "--p0-slope", "0.001")
    assert out["loop"] == "sampled" and out["converged"] is None
    assert "digital implementation" in out["convergence"]
