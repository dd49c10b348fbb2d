"""Verification of the finite-difference scheme for the plant (1)-(3): issue items 4(a)-(d)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st

import sim
from sim.monitors import energy_balance
from sim.reference import mode_wavenumbers, natural_frequencies
from sim.scheme import StabilityError, stability_limit
from sim.verification import (
    FrequencyStudy,
    energy_study,
    frequency_study,
    manufactured_study,
    measured_frequency,
    modal_crosscheck,
)
from stabcheck.model.params import PAPER_GAINS, PAPER_PLANT

UNDAMPED = PAPER_PLANT.replace(c=0, D=0)
PF = PAPER_PLANT.as_floats()
WAVE_SPEED = math.sqrt(PF["T"] / PF["m"])


# ---------------------------------------------------------------- 4(a) natural frequencies
def test_frequency_equation_roots_are_roots() -> None:
    s, m, M = PF["s"], PF["m"], PF["M"]
    beta = mode_wavenumbers(5, s, m, M)
    assert np.all(np.diff(beta) > 0)
    residual = m * np.cos(beta * s) - M * beta * np.sin(beta * s)
    assert np.max(np.abs(residual)) < 1e-13
    # the first root is close to the spring-mass limit omega^2 = T/(M s) (M >> m s)
    omega = natural_frequencies(3, s, m, PF["T"], M)
    assert omega[0] == pytest.approx(math.sqrt(PF["T"] / (M * s)), rel=2e-2)
    np.testing.assert_allclose(omega, [1.56808278, 22.32638049, 44.48502688], rtol=1e-8)


@pytest.fixture(scope="module")
def frequencies() -> FrequencyStudy:
    return frequency_study()


@pytest.mark.parametrize("k", [0, 1, 2])
def test_natural_frequencies_converge_at_second_order(frequencies: FrequencyStudy, k: int) -> None:
    errors = frequencies.relative_errors[k]
    np.testing.assert_allclose(frequencies.exact[k], [1.56808278, 22.32638049, 44.48502688][k], rtol=1e-8)
    # measured at dz = 0.1 ... 0.0125: mode 1 3.6e-5 ... 5.6e-7, mode 2 3.2e-3 ... 4.9e-5,
    # mode 3 1.2e-2 ... 1.9e-4
    assert errors[1] < [2e-5, 1e-3, 4e-3][k]          # dz = 0.05, the paper's grid
    orders = frequencies.orders(k)
    assert all(1.95 < q < 2.05 for q in orders), orders


def test_measured_frequency_of_a_single_run() -> None:
    beta = mode_wavenumbers(1, PF["s"], PF["m"], PF["M"])[0]
    assert measured_frequency(UNDAMPED, beta, 0.05) == pytest.approx(beta * WAVE_SPEED, rel=2e-5)


# ---------------------------------------------------------------- 4(b) discrete energy
@pytest.mark.parametrize("free", [True, False])
def test_discrete_energy_balance_to_round_off(free: bool) -> None:
    study = energy_study(free)
    assert abs(study.damping_work) > 4e-4                     # the check is not vacuous
    assert abs(study.disturbance_work) > 1e-3
    if not free:
        assert abs(study.input_work) > 1e-3
    # measured: 3.2e-13 (free) and 2.0e-13 (controlled) against E(0) = 0.025
    assert study.max_abs_residual < 2e-12
    assert study.relative_residual < 1e-10


def test_energy_balance_needs_every_level() -> None:
    tr = sim.simulate(PAPER_PLANT, PAPER_GAINS, free=True, t_end=0.1, store_every=2)
    with pytest.raises(ValueError, match="store_every=1"):
        energy_balance(tr, PAPER_PLANT)


def test_undamped_free_energy_is_conserved() -> None:
    tr = sim.simulate(UNDAMPED, PAPER_GAINS, free=True, disturbance=sim.Disturbance.none(), t_end=2.0, dt=1e-3,
                      store_every=1)
    balance = energy_balance(tr, UNDAMPED)
    assert np.ptp(balance.energy) / balance.energy[0] < 1e-10   # measured 1.2e-11


# ---------------------------------------------------------------- 4(c) manufactured solutions
def test_manufactured_solution_converges_at_second_order() -> None:
    """p = sin(1.3 z) cos(2.1 t) with the matching load and tip force."""
    study = manufactured_study()
    # measured: 1.15e-3, 2.88e-4, 7.19e-5, 1.80e-5
    assert study.max_errors[1] < 4e-4
    assert all(1.95 < q < 2.05 for q in study.orders), study.orders


def test_quadratic_solution_is_reproduced_exactly() -> None:
    """p = z^2 (1 + t + t^2): second differences, the half-cell tip and the start are exact for it."""
    m, c, T, M, s = PF["m"], PF["c"], PF["T"], PF["M"], PF["s"]
    tip = lambda t: M * 2 * s**2 + 2 * T * s * (1 + t + t**2)
    t_end = 0.5
    dist = sim.Disturbance(lambda t: tip(np.asarray(t)), tip(t_end) * 1.001)
    load = sim.DistributedLoad((lambda z: np.asarray(z)**2, lambda z: np.ones_like(np.asarray(z))),
                               (lambda t: 2 * m + c * (1 + 2 * np.asarray(t)),
                                lambda t: -2 * T * (1 + np.asarray(t) + np.asarray(t)**2)))
    tr = sim.simulate(PAPER_PLANT, PAPER_GAINS, free=True, p0=lambda z: z**2, pdot0=lambda z: z**2,
                      disturbance=dist, source=load, t_end=t_end, dt=1e-3, dz=0.1, store_every=1)
    exact = tr.z[None, :]**2 * (1 + tr.t + tr.t**2)[:, None]
    assert np.abs(tr.p - exact).max() < 1e-11   # round-off only: measured 1.1e-12 after 500 steps
    assert np.abs(tr.pdot - tr.z[None, :]**2 * (1 + 2 * tr.t)[:, None]).max() < 1e-9


# ---------------------------------------------------------------- 4(d) independent discretisation
def test_finite_differences_agree_with_modal_galerkin_model() -> None:
    """Free damped string, paper's p0 and d(t) = 0.1 sin 2t: p(s,t) over 10 s."""
    check = modal_crosscheck()
    assert check.modal_truncation < 1e-7                       # the reference is converged (measured 1.9e-9)
    # measured: 1.50e-4 (dz = 0.1), 3.76e-5 (dz = 0.05): second order, 4e-4 of the amplitude 0.1
    assert check.max_differences[1] < 5e-5
    assert 1.9 < check.orders[0] < 2.1


# ---------------------------------------------------------------- stability limit
def test_stability_limit_is_enforced_with_the_limit_in_the_message() -> None:
    grid = sim.Grid(1.0, 0.05)
    limit = stability_limit(grid, PF["m"], PF["T"], PF["M"])
    assert limit == pytest.approx(0.05 / WAVE_SPEED, rel=2e-2)   # close to the CFL limit
    with pytest.raises(StabilityError, match=f"{limit:.6g}"):
        sim.simulate(PAPER_PLANT, PAPER_GAINS, free=True, dt=1.01 * limit, t_end=1.0)
    # just below the limit the free run stays bounded
    tr = sim.simulate(PAPER_PLANT, PAPER_GAINS, free=True, dt=0.999 * limit, t_end=5.0)
    assert tr.completed and np.abs(tr.p).max() < 0.2


def test_instability_above_the_limit_is_real() -> None:
    """The limit is not conservative: a step slightly above it blows up (compiled kernel called directly)."""
    from sim.controller import CTRL_SIZE, LOOP_SAMPLED, initial_monitors
    from sim.scheme import N_SIGNALS, STATUS_NONFINITE, STATUS_OK, advance_block
    grid = sim.Grid(1.0, 0.05)
    limit = stability_limit(grid, PF["m"], PF["T"], PF["M"])
    dt = 1.02 * limit
    n = grid.n
    rng = np.random.default_rng(1)
    p = np.concatenate([[0.0], 1e-3 * rng.standard_normal(n)])
    steps = 200000
    plant = np.array([PF["m"], 0.0, PF["T"], PF["M"], grid.dz, dt])
    levels = np.zeros((3, n + 1, 1))
    levels[0, :, 0] = p
    levels[1, :, 0] = p
    status = np.array([STATUS_OK])
    out_p = np.zeros((1, 3, n + 1))
    advance_block(levels, np.zeros((2, n + 1, 1)), np.zeros((2, 1, N_SIGNALS)), np.array([0, 1, 2, 0]),
                  np.zeros((1, CTRL_SIZE)), status, 0, steps, True, plant, np.ones(10), True, 0, False,
                  np.zeros((1, steps)), steps, out_p, out_p.copy(), np.zeros((1, 3, N_SIGNALS)),
                  np.zeros((1, 3), dtype=np.int64), np.array([[0, -1, -1]]), np.full(1, np.nan), LOOP_SAMPLED,
                  initial_monitors()[None], np.zeros((1, 3)), np.zeros((0, n + 1)), np.zeros((0, steps)))
    status = int(status[0])
    assert status == STATUS_NONFINITE


# ---------------------------------------------------------------- invariants (hypothesis)
finite = dict(allow_nan=False, allow_infinity=False)
amplitudes = st.lists(st.floats(-0.1, 0.1, **finite), min_size=1, max_size=3)
frequencies_st = st.lists(st.floats(0.1, 30.0, **finite), min_size=3, max_size=3)


@settings(max_examples=20, deadline=None, derandomize=True)
@example(amps=[0.1], freqs=[2.0, 2.0, 2.0], shape=[0.1, 0.0, 0.0], free=True)
@given(amps=amplitudes, freqs=frequencies_st, shape=st.lists(st.floats(-0.05, 0.05, **finite), min_size=3, max_size=3),
       free=st.booleans())
def test_energy_balance_holds_for_any_disturbance_and_initial_shape(amps, freqs, shape, free) -> None:
    """E(t) - E(0) = work of damping, u and d, for d(t) = sum a_k sin(w_k t) and p(z,0) = sum b_j z^(j+1)."""
    bound = sum(abs(a) for a in amps)
    dist = sim.Disturbance(lambda t: sum(a * np.sin(w * np.asarray(t)) for a, w in zip(amps, freqs, strict=False)),
                           bound, "random sines")
    p0 = lambda z: sum(b * np.asarray(z) ** (j + 1) for j, b in enumerate(shape))
    if not free and abs(p0(1.0)) >= 0.12:
        return
    tr = sim.simulate(PAPER_PLANT, PAPER_GAINS, free=free, p0=p0, disturbance=dist, t_end=0.5, dt=1e-3,
                      store_every=1, omega_x=1e-6)
    if tr.t.size < 10:
        return
    balance = energy_balance(tr, PAPER_PLANT)
    scale = max(float(np.abs(balance.energy).max()), abs(float(balance.disturbance_work[-1])), 1e-12)
    assert balance.max_abs_residual < 1e-10 * scale + 1e-15


@settings(max_examples=20, deadline=None, derandomize=True)
@given(amplitude=st.floats(0.01, 1.0, **finite), excess=st.floats(1.01, 2.0, **finite))
def test_disturbance_above_its_bound_is_refused(amplitude: float, excess: float) -> None:
    dist = sim.Disturbance(lambda t: excess * amplitude * np.cos(np.asarray(t)), amplitude)
    with pytest.raises(sim.SimulationError, match="exceeds its stated bound"):
        sim.simulate(PAPER_PLANT, PAPER_GAINS, free=True, disturbance=dist, t_end=0.1)
