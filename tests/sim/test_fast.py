"""The fast Nussbaum regime: the invariant, the cycle means, and the multirate method against brute force."""

from __future__ import annotations

import inspect
import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from sim import simulate
from sim.brute import brute_force
from sim.control import ControllerConstants
from sim.fast import MODES, _data_at, simulate_fast
from sim.fastcycle import (
    CM,
    CYCLE_MEANS,
    CYCLE_OK,
    CYCLE_V3_CAN_VANISH,
    PD,
    PLANT_DATA,
    command_from_level,
    cycle_means,
    g_function,
    gauss_legendre,
    nussbaum_integral,
    rk4_level_step,
    ros2_step,
    sample_phase,
)
from sim.grid import Grid
from sim.run import SimulationError
from sim.trajectory import STOP_BARRIER

CONSTS = ControllerConstants(kappa=8.0, k1=3.0, k2=1.0, k3=6.5, k4=6.5, uM=0.25, B=0.12, omega_x=1.0, T=5.0,
                             M=2.0).as_array()
GRID = Grid(1.0, 0.05)
PLANT = np.array([0.1, 0.5, 5.0, 2.0, 0.05, 0.0])
MASS_TIP = 2.0 + 0.5 * 0.1 * 0.05
finite = dict(allow_nan=False, allow_infinity=False)


def paper_data(tip: float = 0.1, tip_velocity: float = 0.0) -> np.ndarray:
    """Plant data of a straight string p = tip z with velocity tip_velocity z (d = 0)."""
    pd = np.zeros(len(PLANT_DATA))
    _data_at(tip * GRID.z, tip_velocity * GRID.z, 0.0, PLANT, CONSTS, False, pd)
    return pd


@given(ub=st.floats(-1e22, 1e22, **finite), gamma2=st.floats(0.2501, 1e4, **finite), sign=st.sampled_from([-1, 1]))
def test_command_from_level_inverts_g(ub: float, gamma2: float, sign: int) -> None:
    """ub = G^{-1}(G(ub)) on both monotone branches (|gamma2| > uM), to the conditioning of G: a few
    ulps of its terms (uM + |gamma2|) |ub| divided by its slope |v3|."""
    g2 = sign * gamma2
    level = g_function(ub, g2, 0.25)
    back = command_from_level(level, g2, 0.25)
    slope = abs(0.25 * math.tanh(ub / 0.25) - g2)
    assert back == pytest.approx(ub, abs=1e-12 + 1e-15 * (0.25 + abs(g2)) * abs(ub) / slope)


def test_command_from_level_refuses_a_non_monotone_g() -> None:
    assert math.isnan(command_from_level(1.0, 0.2, 0.25))


@given(x=st.floats(-1e3, 1e3, **finite))
def test_nussbaum_integral_is_the_antiderivative_of_n(x: float) -> None:
    """P' = N (24) by a fourth-order central difference."""
    h = 1e-3
    d = (-nussbaum_integral(x + 2 * h) + 8 * nussbaum_integral(x + h) - 8 * nussbaum_integral(x - h)
         + nussbaum_integral(x - 2 * h)) / (12 * h)
    assert d == pytest.approx(x * x * math.cos(x), abs=1e-6 * (1 + x * x))
    assert nussbaum_integral(0.0) == 0.0


def test_the_level_is_invariant_for_a_frozen_plant_without_kappa() -> None:
    """With kappa = 0 and gamma2 frozen (c_u = r = 0), S = G(ub) - P(x)/(omega_x M) is conserved by the
    exact flow of (18), (25); ROS2 in the command form conserves it to its own second-order error."""
    consts = CONSTS.copy()
    consts[0] = 0.0
    pd = paper_data()
    pd[PD["c_u"]] = 0.0
    errors = []
    for steps in (400, 800, 1600):
        ub, x, q = 0.3, -200.0, 0.0
        s0 = g_function(ub, pd[8], 0.25) - nussbaum_integral(x) / 2.0
        rate = 2.4e11
        h = 40.0 / rate / steps   # 40 rad of x
        for _ in range(steps):
            ub, x, q, _, _ = ros2_step(ub, x, q, h, pd, pd, consts, MASS_TIP, 0.0)
        errors.append(abs(g_function(ub, pd[8], 0.25) - nussbaum_integral(x) / 2.0 - s0))
    orders = [math.log2(errors[i] / errors[i + 1]) for i in range(2)]
    assert all(1.8 < p < 2.3 for p in orders), (errors, orders)


@pytest.mark.parametrize(("tip", "velocity", "level"), [(0.06, -0.1, 0.04), (0.0125, -0.147, 50.0),
                                                        (0.0125, -0.147, -0.3)])
def test_cycle_means_match_the_resolved_cycle(tip: float, velocity: float, level: float) -> None:
    """Over 30 cycles of the resolved level form (RK4, frozen plant), the mean rates of S and x and
    the mean input equal the cycle means (first-order averaging error: change of x^2 per cycle), for
    either sign of gamma2 and a level S/R inside and outside the amplitude (ub of one sign)."""
    pd = paper_data(tip, velocity)
    assert abs(pd[PD["gamma2"]]) > 2 * 0.25
    x0, S0 = -2.0e6, level * 2.0e6 ** 2 / 2.0
    nodes, weights = gauss_legendre(24)
    means = np.zeros(len(CYCLE_MEANS))
    assert cycle_means(S0, x0, pd, CONSTS, nodes, weights, means) == CYCLE_OK
    S, x, q = S0, x0, 0.0
    u_int = t = 0.0
    while x > x0 - 30 * 2 * math.pi:
        h = 0.02 / abs(means[CM["x_rate"]])
        S, x, q, du, _ = rk4_level_step(S, x, q, h, pd, pd, pd, CONSTS, 0.0, MASS_TIP)
        u_int += du
        t += h
    assert (x - x0) / t == pytest.approx(means[CM["x_rate"]], rel=1e-5)
    assert (S - S0) / t == pytest.approx(means[CM["S_rate"]], rel=2e-3)
    assert u_int / t == pytest.approx(means[CM["u"]], abs=2e-3 * 0.25)


def test_cycle_means_refuse_a_cycle_where_v3_can_vanish() -> None:
    pd = paper_data()
    pd[PD["gamma2"]] = 0.1
    out = np.zeros(len(CYCLE_MEANS))
    nodes, weights = gauss_legendre(24)
    assert cycle_means(0.0, -1e6, pd, CONSTS, nodes, weights, out) == CYCLE_V3_CAN_VANISH


@pytest.fixture(scope="module")
def early_brute(paper):
    plant, gains = paper
    edges = np.linspace(2e-8, 2e-7, 10)
    return brute_force(plant, gains, p=0.1 * GRID.z, pdot=0 * GRID.z, x=0.0, S=0.0, t0=0.0, edges=edges, dz=0.05,
                       phase_step=0.1)


def test_macro_method_agrees_with_brute_force_from_t0(paper, early_brute) -> None:
    """First 2e-7 s (x to -4.8e4, 7600 cycles): the level S, x, the window's mean input and the tip."""
    plant, gains = paper
    b = early_brute
    assert b.max_phase_advance <= 0.1 * 1.01
    run = simulate_fast(plant, gains, t_end=2e-7, dt=1e-8, dz=0.05, store_every=1)
    tr = run.trajectory
    assert tr.x[-1] == pytest.approx(b.x[-1], rel=1e-6)
    assert run.extra["S"][-1] == pytest.approx(b.S[-1], rel=1e-2)
    # partial cycles make a window mean uncertain by uM / (cycles in it) ~ 3e-5
    assert np.mean(tr.u[1:]) == pytest.approx(np.mean(b.u_mean), abs=1e-4)
    assert tr.p_s[-1] == pytest.approx(b.p_s[-1], abs=1e-12)
    assert set(MODES[int(m)] for m in run.extra["mode"]) == {"averaged"}


def test_macro_method_converges_at_second_order_in_dt(paper) -> None:
    """Differences of S at 2e-7 s between dt, dt/2 and dt/4 shrink at order 2 (the remaining 2e-3
    against brute force is the averaging's own error at these small |x|: 4 pi/|x| per cycle)."""
    plant, gains = paper
    levels = [simulate_fast(plant, gains, t_end=2e-7, dt=dt, dz=0.05).extra["S"][-1] for dt in (8e-8 / 2, 2e-8, 1e-8,
                                                                                                 5e-9)]
    diffs = np.abs(np.diff(levels))
    orders = np.log2(diffs[:-1] / diffs[1:])
    assert np.all((orders > 1.7) & (orders < 2.4)), (levels, orders)


def test_storing_fewer_samples_changes_no_check(paper) -> None:
    """The checks are accumulated every step; ``u`` is the exact mean over each stored interval."""
    plant, gains = paper
    a = simulate_fast(plant, gains, t_end=0.02, dt=1e-4, dz=0.05, store_every=1)
    b = simulate_fast(plant, gains, t_end=0.02, dt=1e-4, dz=0.05, store_every=10)
    assert a.checks == b.checks
    means = a.trajectory.u[1:].reshape(-1, 10).mean(axis=1)
    assert np.allclose(b.trajectory.u[1:], means, rtol=1e-12, atol=1e-15)
    assert np.array_equal(b.trajectory.p_s, a.trajectory.p_s[::10])


@pytest.mark.slow
def test_the_switch_to_the_resolved_modes_agrees_with_brute_force(paper) -> None:
    """Where the averaging fails (t ~ 0.80 s, the fast cycle slows as |gamma2| falls towards uM), the
    macro method resolves the phase; brute force from the same state over 6 ms agrees on the input's
    1 ms means and the tip, through the hand-over to the command form and the saturation that follows."""
    plant, gains = paper
    run = simulate_fast(plant, gains, t_end=0.81, dt=1e-4, dz=0.05, store_every=1)
    tr = run.trajectory
    j = int(np.argmax(run.extra["mode"] == 1))
    t_h = tr.t[j]
    assert 0.79 < t_h < 0.80
    edges = t_h + np.arange(1, 7) * 1e-3
    b = brute_force(plant, gains, p=tr.p[j], pdot=tr.pdot[j], x=tr.x[j], S=run.extra["S"][j], t0=t_h, edges=edges,
                    dz=0.05)
    cum = np.concatenate([[0.0], np.cumsum(tr.u[1:] * np.diff(tr.t))])
    k = np.searchsorted(tr.t, np.concatenate([[t_h], edges]) - 1e-12)
    macro_means = np.diff(cum[k]) / 1e-3
    assert np.max(np.abs(macro_means - b.u_mean)) < 0.04 * 0.25
    assert np.max(np.abs(tr.p_s[k[1:]] - b.p_s)) < 1e-6
    assert b.u_mean[-1] == pytest.approx(-0.25, abs=0.01 * 0.25)


def test_bad_options_are_refused_with_their_names(paper) -> None:
    plant, gains = paper
    with pytest.raises(SimulationError, match="max_phase_step"):
        simulate_fast(plant, gains, t_end=0.01, dt=1e-4, dz=0.05, max_phase_step=2.0)
    with pytest.raises(SimulationError, match="quadrature_nodes"):
        simulate_fast(plant, gains, t_end=0.01, dt=1e-4, dz=0.05, quadrature_nodes=3)
    with pytest.raises(SimulationError, match="dt"):
        simulate_fast(plant, gains, t_end=0.01, dt=-1.0, dz=0.05)
    with pytest.raises(SimulationError, match="exactly one of S"):
        brute_force(plant, gains, p=0.1 * GRID.z, pdot=0 * GRID.z, x=0.0, t0=0.0, edges=[1e-9], dz=0.05)


def test_a_run_to_the_barrier_says_so(paper) -> None:
    """A tip started 1e-4 below B leaves the barrier's domain, and the trajectory says where."""
    plant, gains = paper
    run = simulate_fast(plant, gains, t_end=0.05, dt=1e-4, dz=0.05, p0=lambda z: 0.1199 * z,
                        pdot0=lambda z: 0.2 * z)
    assert run.trajectory.stop_reason == STOP_BARRIER
    assert np.all(np.abs(run.trajectory.p_s) < 0.12)


def test_refinement_sets_the_converged_flag(paper) -> None:
    """``refine=True`` repeats the run at dt/2, dz/2 and compares the phase-independent quantities."""
    plant, gains = paper
    run = simulate_fast(plant, gains, t_end=0.05, dt=1e-4, dz=0.05, refine=True)
    diffs = run.checks.refinement
    assert set(diffs) == {"tip", "u", "log_abs_x", "level"}
    assert run.checks.converged is True
    assert all(0.0 <= v < 1e-2 for v in diffs.values())
    strict = simulate_fast(plant, gains, t_end=0.05, dt=1e-4, dz=0.05, refine=True, rtol=1e-12)
    assert strict.checks.converged is False


@given(fraction=st.floats(0.0, 1.0, **finite))
def test_a_drawn_phase_moves_x_by_at_most_half_a_turn(fraction: float) -> None:
    """The hand-over keeps |x| (to relative 1e-10 at |x| = 4e10) and only chooses its phase."""
    pd = paper_data(0.04, -0.12)
    x = -3.8725e10
    new = sample_phase(0.3 * x * x / 2.0, x, pd, CONSTS, fraction, 256)
    assert abs(new - x) <= math.pi + 1e-3


def test_drawn_phases_follow_the_time_the_cycle_spends_there() -> None:
    """Phases drawn at uniform fractions of the cycle's time reproduce its mean input."""
    pd = paper_data(0.06, -0.1)
    x, S = -2.0e6, 0.04 * 2.0e6 ** 2 / 2.0
    nodes, weights = gauss_legendre(24)
    means = np.zeros(len(CYCLE_MEANS))
    cycle_means(S, x, pd, CONSTS, nodes, weights, means)
    inputs = []
    for fraction in (np.arange(400) + 0.5) / 400:
        xs = sample_phase(S, x, pd, CONSTS, fraction, 2048)
        ub = command_from_level(S + nussbaum_integral(xs) / 2.0, pd[PD["gamma2"]], 0.25)
        inputs.append(0.25 * math.tanh(ub / 0.25))
    assert np.mean(inputs) == pytest.approx(means[CM["u"]], abs=0.01 * 0.25)


def test_resolved_modes_reproduce_the_scheme_on_a_slow_nussbaum_design(paper) -> None:
    """With omega_x = 1e-6 and p(z,0) = 0.001 z the phase of x is resolved by every macro step and the
    ordinary scheme converges; the multirate method (resolved modes only) converges to it at order 2."""
    plant, gains = paper

    def p0(z):
        return 0.001 * np.asarray(z)

    ref = simulate(plant, gains, omega_x=1e-6, p0=p0, t_end=0.2, dt=1.25e-5, store_every=16)
    errors = []
    for dt in (1e-4, 5e-5, 2.5e-5):
        run = simulate_fast(plant, gains, omega_x=1e-6, p0=p0, t_end=0.2, dt=dt, dz=0.05, store_every=10)
        assert run.checks.steps["averaged"] == 0
        errors.append(abs(run.trajectory.ub[-1] - ref.ub[-1]))
        assert abs(run.trajectory.x[-1] - ref.x[-1]) < 1e-6 * abs(ref.x[-1]) * (dt / 2.5e-5) ** 2 * 10
    orders = np.log2(np.array(errors[:-1]) / np.array(errors[1:]))
    assert np.all((orders > 1.7) & (orders < 2.5)), (errors, orders)


@pytest.mark.parametrize("func", [simulate_fast, brute_force])
def test_every_public_argument_is_documented(func) -> None:
    doc = inspect.getdoc(func) or ""
    missing = [name for name in inspect.signature(func).parameters if name not in doc]
    assert not missing, f"{func.__name__}: {missing} not documented"
