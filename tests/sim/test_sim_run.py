"""simulate(): input checks, stopping rules, the Trajectory and its .npz, monitors, ensembles."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st

import sim
from sim.controller import LOOP_SAMPLED, LOOPS, MONITOR_NAMES
from sim.monitors import JSON_KEYS, compute_monitors
from sim.run import _initial_state, _prepare
from sim.settings import SimSettings
from sim.scheme import SIGNALS, run_numpy_reference
from sim.trajectory import Trajectory
from stabcheck.model.params import PAPER_GAINS, PAPER_PLANT

CI = settings(max_examples=15, deadline=None, derandomize=True)
EXTRA_ARRAYS = ("pdot", "v1", "v2", "v3", "gamma1", "gamma2", "dgamma2_dy2", "eta", "N", "xdot", "epsbar", "d")


# ---------------------------------------------------------------- input checks
def test_rejects_nonzero_deflection_at_the_clamp() -> None:
    with pytest.raises(sim.SimulationError, match=r"p\(0,0\)"):
        sim.simulate(PAPER_PLANT, PAPER_GAINS, p0=lambda z: 0.05 + 0.01 * z, t_end=0.01)


def test_rejects_initial_tip_outside_the_barrier() -> None:
    with pytest.raises(sim.SimulationError, match=r"\|p\(s,0\)\| = 0.12 is not below B"):
        sim.simulate(PAPER_PLANT, PAPER_GAINS, p0=lambda z: 0.12 * z, t_end=0.01)
    # the free string has no barrier
    assert sim.simulate(PAPER_PLANT, PAPER_GAINS, free=True, p0=lambda z: 0.12 * z, t_end=0.01).completed


def test_rejects_disturbance_above_its_bound() -> None:
    with pytest.raises(sim.SimulationError, match="exceeds its stated bound D = 0.05"):
        sim.simulate(PAPER_PLANT, PAPER_GAINS, disturbance=sim.Disturbance(lambda t: 0.1 * np.sin(2 * t), 0.05),
                     t_end=1.0)


def test_rejects_grid_that_does_not_divide_the_string() -> None:
    with pytest.raises(sim.GridError, match="does not divide"):
        sim.simulate(PAPER_PLANT, PAPER_GAINS, dz=0.03, t_end=0.01)


def test_rejects_array_of_wrong_length() -> None:
    with pytest.raises(ValueError, match="needs 21 values"):
        sim.simulate(PAPER_PLANT, PAPER_GAINS, p0=np.zeros(20), t_end=0.01)


def test_array_initial_condition_equals_callable() -> None:
    z = sim.Grid(1.0, 0.05).z
    a = sim.simulate(PAPER_PLANT, PAPER_GAINS, p0=0.05 * z**2, t_end=0.5)
    b = sim.simulate(PAPER_PLANT, PAPER_GAINS, p0=lambda z: 0.05 * z**2, t_end=0.5)
    np.testing.assert_array_equal(a.p, b.p)


def test_non_vectorised_callables_are_accepted() -> None:
    tr = sim.simulate(PAPER_PLANT, PAPER_GAINS, free=True, p0=lambda z: 0.1 * math.sin(z),
                      disturbance=sim.Disturbance(lambda t: 0.1 * math.sin(2 * t), 0.1), t_end=0.1)
    assert tr.completed


# ---------------------------------------------------------------- results and parameters
def test_defaults_are_the_paper_and_are_recorded() -> None:
    tr = sim.simulate(PAPER_PLANT, PAPER_GAINS, t_end=0.05)
    par = tr.parameters
    assert par["dt"] == 1e-4 and par["dz"] == 0.05 and par["x0"] == 0.0 and par["ub0"] == 0.0
    assert par["omega_x"] == float(PAPER_GAINS.omega_x)
    assert par["pddot_estimate"] == "model" and par["controller_uses_d"] is False
    assert par["disturbance"] == {"description": "0.1*sin(2*t)", "bound": 0.1, "within_plant_D": True}
    assert par["initial_condition"] == {"p0": "0.1*z", "pdot0": "0"}
    assert par["plant"]["M"]["float"] == 2.0 and par["gains"]["B"]["exact"] == "3/25"
    np.testing.assert_allclose(tr.p[0], 0.1 * tr.z)
    assert tr.pdot[0] == pytest.approx(np.zeros(21))
    assert sim.DEFAULT_T_END == 20.0


def test_store_every_keeps_the_last_level() -> None:
    tr = sim.simulate(PAPER_PLANT, PAPER_GAINS, free=True, t_end=0.0105, store_every=20)
    np.testing.assert_allclose(tr.t, [0, 0.002, 0.004, 0.006, 0.008, 0.010, 0.0105], atol=1e-12)
    full = sim.simulate(PAPER_PLANT, PAPER_GAINS, free=True, t_end=0.0105, store_every=1)
    np.testing.assert_array_equal(tr.p, full.p[[0, 20, 40, 60, 80, 100, 105]])


def test_trajectory_npz_round_trip(tmp_path) -> None:
    tr = sim.simulate(PAPER_PLANT, PAPER_GAINS, t_end=0.2, store_every=50)
    path = tr.save_npz(tmp_path / "run.npz")
    with np.load(path) as data:
        for name in ("t", "z", "p", "u", "ub", "x") + EXTRA_ARRAYS:
            assert name in data.files, name
        assert data["p"].shape == (data["t"].size, data["z"].size)
        assert data["pdot"].shape == data["p"].shape
        meta = json.loads(str(data["metadata"]))
        assert meta["parameters"]["gains"]["k1"]["float"] == 3.0
    back = Trajectory.load_npz(path)
    np.testing.assert_array_equal(back.p, tr.p)
    np.testing.assert_array_equal(back.gamma2, tr.gamma2)
    assert back.parameters == json.loads(json.dumps(tr.parameters))
    assert back.stop_reason == tr.stop_reason


def test_extra_arrays_are_consistent_with_the_law() -> None:
    tr = sim.simulate(PAPER_PLANT, PAPER_GAINS, t_end=0.3, store_every=1)
    B = 0.12
    np.testing.assert_allclose(tr.v1, tr.p_s)
    np.testing.assert_allclose(tr.gamma1, -3 * tr.v1 - (B**2 - tr.v1**2) * tr.slope)
    np.testing.assert_allclose(tr.v2, tr.pdot_s - tr.gamma1)
    np.testing.assert_allclose(tr.v3, tr.u - tr.gamma2)
    np.testing.assert_allclose(tr.N, tr.x**2 * np.cos(tr.x))
    np.testing.assert_allclose(tr.xdot, 1.0 * 2.0 * tr.v3 * tr.epsbar)
    np.testing.assert_allclose(tr.u, 0.25 * np.tanh(tr.ub / 0.25))
    np.testing.assert_allclose(tr.d, 0.1 * np.sin(2 * tr.t), atol=1e-15)
    np.testing.assert_allclose(tr.pdot[:, -1], tr.pdot_s)
    # every level stored: u^l acts over [t^l - dt/2, t^l + dt/2], so the mean over [t^{k-1}, t^k] is
    # (u^{k-1} + u^k)/2
    np.testing.assert_allclose(tr.u_mean, np.concatenate([tr.u[:1], 0.5 * (tr.u[1:] + tr.u[:-1])]), rtol=1e-14)
    assert tr.parameters["loop"] == "continuous"


def test_sampled_loop_is_adams_bashforth_2_of_the_recorded_rates() -> None:
    """In the sampled loop x follows its own rate (25) by AB2 (Euler on the first step)."""
    tr = sim.simulate(PAPER_PLANT, PAPER_GAINS, t_end=0.3, store_every=1, loop="sampled", omega_x=1e-6,
                      p0=lambda z: 0.001 * z)
    assert tr.parameters["loop"] == "sampled" and "Adams-Bashforth" in tr.parameters["scheme"]
    for state, rate in (("x", "xdot"), ("ub", "ubdot")):
        values, rates = tr.signals[state], tr.signals[rate]
        ab2 = values[0] + np.concatenate([[0.0], 1e-4 * rates[:1],
                                          1e-4 * (1.5 * rates[1:-1] - 0.5 * rates[:-2])]).cumsum()
        np.testing.assert_allclose(values, ab2, rtol=1e-9, atol=1e-9 * np.abs(values).max())


def test_grid_quadratures() -> None:
    g = sim.Grid(1.0, 0.05)
    assert g.integral(g.z**2) == pytest.approx(1 / 3 + 0.05**2 / 6, rel=1e-14)   # trapezoid rule, exactly
    assert g.integral(np.ones(21)) == pytest.approx(1.0)
    assert g.integral_of_squared_gradient(0.1 * g.z) == pytest.approx(0.01)
    e1 = abs(g.boundary_slope(np.sin(g.z)) - math.cos(1.0))
    g2 = sim.Grid(1.0, 0.025)
    e2 = abs(g2.boundary_slope(np.sin(g2.z)) - math.cos(1.0))
    assert e1 < 5e-4 and 3.8 < e1 / e2 < 4.2          # second order, error dz^2/3 |f'''(s)|
    two = np.stack([g.z, 2 * g.z])
    np.testing.assert_allclose(g.integral(two), [0.5, 1.0])


# ---------------------------------------------------------------- stopping rules
def test_leaving_the_barrier_stops_the_run_with_a_verdict() -> None:
    """A strong disturbance (0.5 sin 2t) pushes the tip out of |p(s,t)| < B at t = 2.6815 s
    (the same to 1e-4 s at dt/2 and dz/2: measured 2.6815, 2.6815, 2.68145)."""
    plant = PAPER_PLANT.replace(D="0.5")
    strong = sim.Disturbance(lambda t: 0.5 * np.sin(2 * t), 0.5, "0.5*sin(2*t)")
    tr = sim.simulate(plant, PAPER_GAINS, omega_x=1e-12, p0=lambda z: 0.001 * z, disturbance=strong)
    mon = compute_monitors(tr)
    assert tr.stop_reason == "left_barrier_domain" and mon.verdict_code == "constraint_violated"
    assert tr.stop_time == pytest.approx(2.6815, abs=2e-4) and tr.stop_value >= 0.12
    assert mon.first_breach_time == tr.stop_time and not mon.t_end_reached
    assert mon.verdict.startswith("CONSTRAINT VIOLATED") and "2.6815" in mon.verdict
    assert mon.finite and np.all(np.abs(tr.p_s) < 0.12) and tr.t[-1] == pytest.approx(tr.stop_time - 1e-4)
    assert mon.max_abs_boundary_deflection == tr.stop_value


def test_paper_closed_loop_misbehaves() -> None:
    """The paper's run (defaults): the input saturates, the controller states run away."""
    tr = sim.simulate(PAPER_PLANT, PAPER_GAINS)
    mon = compute_monitors(tr)
    assert mon.verdict_code in ("constraint_violated", "misbehaves")
    assert mon.saturated_fraction > 0.99 and mon.max_abs_ub > 1e20 and mon.max_abs_u <= 0.25
    assert "saturated" in mon.verdict and "runaway" in mon.verdict


def test_non_finite_values_stop_the_run() -> None:
    # omega_x beyond the Gains range, through the simulator's own override: x jumps to ~1e161 in
    # one step, N(x) overflows next
    tr = sim.simulate(PAPER_PLANT, PAPER_GAINS, omega_x=1e150, t_end=1.0, store_every=1)
    mon = compute_monitors(tr)
    assert tr.stop_reason == "non_finite" and mon.verdict_code == "non_finite"
    assert mon.verdict.startswith("BLOW-UP") and not mon.t_end_reached
    for arr in [tr.p, tr.pdot] + list(tr.signals.values()):
        assert np.all(np.isfinite(arr))
    assert tr.t.size >= 1 and tr.t[-1] < tr.stop_time


def test_monitor_json_keys_and_values() -> None:
    tr = sim.simulate(PAPER_PLANT, PAPER_GAINS, free=True, t_end=5.0)
    out = compute_monitors(tr).to_dict()
    assert tuple(out)[:len(JSON_KEYS)] == JSON_KEYS
    json.dumps(out, allow_nan=False)
    assert out["first_breach_time"] is None and out["finite"] and out["t_end_reached"]
    assert out["max_abs_u"] == 0.0 and out["verdict"].startswith("free string")
    assert out["max_abs_boundary_deflection"] == pytest.approx(np.abs(tr.p_s).max())


def test_monitors_count_sign_changes_and_saturation() -> None:
    """At store_every = 1 the kernel's monitors are the same reductions of the stored levels."""
    tr = sim.simulate(PAPER_PLANT, PAPER_GAINS, t_end=0.5, store_every=1)
    u = tr.u
    mon = compute_monitors(tr)
    signs = np.sign(u[u != 0])
    assert mon.from_every_level and tr.step_monitors["levels"] == u.size
    assert mon.u_sign_changes == int(np.sum(signs[1:] != signs[:-1]))
    assert mon.saturated_fraction == np.mean(np.abs(u) >= 0.99 * 0.25)
    assert mon.max_abs_ub == np.abs(tr.ub).max() and (mon.x_min, mon.x_max) == (tr.x.min(), tr.x.max())
    assert mon.barrier_margin == 0.12 - np.abs(tr.p_s).max()
    assert mon.max_phase_step == pytest.approx(np.abs(tr.xdot).max() * 1e-4, rel=1e-15)
    g = (tr.eta * tr.N - 1.0) * tr.xdot / float(PAPER_GAINS.omega_x)
    assert mon.nussbaum_integral == pytest.approx(np.sum(0.5 * 1e-4 * (g[1:] + g[:-1])), rel=1e-12)


# ---------------------------------------------------------------- compiled vs numpy, ensembles
def _reference(free: bool, t_end: float, **kwargs):
    setup = _prepare(PAPER_PLANT, PAPER_GAINS, SimSettings(omega_x=kwargs.get("omega_x"), t_end=t_end, dt=1e-4,
                                                           dz=0.05, store_every=1), free=free, source=None)
    d = 0.1 * np.sin(2 * np.arange(setup.n_steps + 1) * 1e-4)
    p_prev, p_curr, ctrl = _initial_state(setup, PAPER_PLANT, free=free, p0=kwargs.get("p0"), pdot0=None,
                                          x0=kwargs.get("x0", 0.0), ub0=0.0, d0=0.0)
    return run_numpy_reference(p_prev, p_curr, ctrl, setup.n_steps + 1, setup.plant_arr, setup.consts.as_array(),
                               free, 0, False, d, kwargs.get("loop", LOOP_SAMPLED))


@pytest.mark.parametrize(("free", "loop"), [(True, "continuous"), (False, "continuous"), (False, "sampled")])
def test_compiled_kernel_equals_numpy_loop(free: bool, loop: str) -> None:
    """Two implementations of the scheme (the numpy loop runs no compiled code): free string for
    1 s; a tame closed loop (omega_x = 1e-6, p(z,0) = 0.001 z, far from the barrier) for 1 s, in
    both loops."""
    kwargs = {} if free else {"omega_x": 1e-6, "p0": lambda z: 0.001 * z}
    ref = _reference(free, 1.0, loop=LOOPS[loop], **kwargs)
    tr = sim.simulate(PAPER_PLANT, PAPER_GAINS, free=free, t_end=1.0, store_every=1, loop=loop, **kwargs)
    for name, slot in MONITOR_NAMES.items():
        want = ref["mon"][slot]
        have = tr.step_monitors[name]
        if math.isfinite(want):
            assert have == pytest.approx(want, rel=1e-6, abs=1e-12), name
        else:
            assert have is None, name
    # round-off differences (operation order) grow like k^2 in the leapfrog: measured 6e-11 after 1e4 steps
    np.testing.assert_allclose(tr.p, ref["p"], rtol=0, atol=1e-8 * np.abs(ref["p"]).max())
    for j, name in enumerate(SIGNALS):
        want = ref["signals"][:, j]
        np.testing.assert_allclose(tr.signals[name], want, rtol=0, atol=1e-6 * (1e-300 + np.abs(want).max()),
                                   err_msg=name)


def test_ensemble_runs_equal_single_runs() -> None:
    p0s = [lambda z: 0.1 * z, lambda z: 0.05 * np.sin(np.pi * z / 2), 0.001 * sim.Grid(1.0, 0.05).z]
    x0s = [0.0, 1.0, 0.5]
    ens = sim.simulate_ensemble(PAPER_PLANT, PAPER_GAINS, p0s=p0s, x0s=x0s, t_end=2.0, store_every=100,
                                omega_x=1e-6)
    assert len(ens) == 3
    for j in range(3):
        single = sim.simulate(PAPER_PLANT, PAPER_GAINS, p0=p0s[j], x0=x0s[j], t_end=2.0, store_every=100,
                              omega_x=1e-6)
        np.testing.assert_array_equal(ens[j].p, single.p)
        np.testing.assert_array_equal(ens[j].ub, single.ub)
        assert ens[j].stop_reason == single.stop_reason
    assert [m.verdict_code for m in ens.monitors()] == [compute_monitors(s).verdict_code for s in ens.trajectories]


def test_ensemble_stops_runs_independently() -> None:
    ens = sim.simulate_ensemble(PAPER_PLANT, PAPER_GAINS, p0s=[lambda z: 0.1 * z, lambda z: 0.001 * z],
                                omega_x=1e-6, t_end=8.0, store_every=100)
    single = sim.simulate(PAPER_PLANT, PAPER_GAINS, omega_x=1e-6, t_end=8.0, store_every=100)
    assert ens[0].stop_reason == single.stop_reason == "left_barrier_domain"
    assert ens[0].stop_time == single.stop_time
    assert ens[1].completed


# ---------------------------------------------------------------- invariants (hypothesis)
@CI
@example(amplitude=0.0, power=1.0)
@example(amplitude=0.119, power=1.0)
@given(amplitude=st.floats(-0.119, 0.119), power=st.floats(1.0, 4.0))
def test_closed_loop_input_never_exceeds_uM(amplitude: float, power: float) -> None:
    """(57): whatever the command does, |u| <= uM; the stored arrays stay finite."""
    tr = sim.simulate(PAPER_PLANT, PAPER_GAINS, p0=lambda z: amplitude * z**power, t_end=0.5, store_every=5)
    mon = compute_monitors(tr)
    assert mon.max_abs_u <= 0.25
    assert mon.finite


@CI
@given(scale=st.floats(0.0, 0.1), freq=st.floats(0.1, 10.0))
def test_free_string_energy_decays_without_disturbance(scale: float, freq: float) -> None:
    """Damped free string, d = 0: the discrete energy never increases."""
    from sim.monitors import discrete_energy
    tr = sim.simulate(PAPER_PLANT, PAPER_GAINS, free=True, p0=lambda z: scale * np.sin(freq * z),
                      disturbance=sim.Disturbance.none(), t_end=0.5, dt=1e-3, store_every=1)
    _, energy = discrete_energy(tr, PAPER_PLANT)
    assert np.all(np.diff(energy) <= 1e-15 * max(1e-300, energy[0]) + 1e-300)


def test_blocked_ensemble_is_bitwise_equal_to_single_runs_of_the_chaotic_loop() -> None:
    """37 runs = two blocks of 32 with padding; the paper's loop is chaotic, so any difference in the
    order of operations would show."""
    z = sim.Grid(1.0, 0.05).z
    rng = np.random.default_rng(3)
    p0s = rng.uniform(-0.11, 0.11, 37)[:, None] * z[None, :] ** rng.uniform(1, 3, 37)[:, None]
    ens = sim.simulate_ensemble(PAPER_PLANT, PAPER_GAINS, p0s=p0s, t_end=3.0, store_every=50)
    assert {tr.stop_reason for tr in ens.trajectories} == {"completed", "left_barrier_domain"}
    for j in (0, 5, 31, 32, 36):
        single = sim.simulate(PAPER_PLANT, PAPER_GAINS, p0=p0s[j], t_end=3.0, store_every=50)
        assert np.array_equal(ens[j].p, single.p) and np.array_equal(ens[j].t, single.t)
        for name, values in single.signals.items():
            assert np.array_equal(ens[j].signals[name], values), name
        assert (ens[j].stop_reason, ens[j].stop_time) == (single.stop_reason, single.stop_time)
        assert ens[j].stop_value == single.stop_value or (math.isnan(ens[j].stop_value)
                                                          and math.isnan(single.stop_value))
