"""Verification of the finite-difference scheme for the plant (1)-(3): issue items 4(a)-(d)."""

from __future__ import annotations

import math

import numpy as np
import pytest

import sim
from sim.monitors import energy_balance
from sim.reference import ModalModel, mode_shape, mode_wavenumbers, natural_frequencies
from sim.scheme import StabilityError, stability_limit
from stabcheck.params import PAPER_GAINS, PAPER_PLANT

UNDAMPED = PAPER_PLANT.replace(c=0, D=0)
PF = PAPER_PLANT.as_floats()
WAVE_SPEED = math.sqrt(PF["T"] / PF["m"])


def observed_orders(errors: list[float]) -> list[float]:
    return [math.log2(errors[i] / errors[i + 1]) for i in range(len(errors) - 1)]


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


def simulated_frequency(k: int, beta: float, dz: float, courant: float = 0.5, periods: int = 6) -> float:
    """omega of mode k measured from the simulation: zero crossings of its modal coordinate."""
    omega = beta * WAVE_SPEED
    dt = courant * dz / WAVE_SPEED
    t_end = math.ceil(periods * 2 * math.pi / omega / dt) * dt
    tr = sim.simulate(UNDAMPED, PAPER_GAINS, free=True, p0=mode_shape(beta), disturbance=sim.Disturbance.none(),
                      t_end=t_end, dt=dt, dz=dz, store_every=1)
    mass = tr.grid.weights * PF["m"]
    mass[-1] += PF["M"]
    q = tr.p @ (mass * np.sin(beta * tr.z))
    idx = np.nonzero(np.sign(q[1:]) * np.sign(q[:-1]) < 0)[0]
    crossings = tr.t[idx] - q[idx] * (tr.t[idx + 1] - tr.t[idx]) / (q[idx + 1] - q[idx])
    return math.pi * (crossings.size - 1) / (crossings[-1] - crossings[0])


@pytest.mark.parametrize("k", [0, 1, 2])
def test_natural_frequencies_converge_at_second_order(k: int) -> None:
    beta = mode_wavenumbers(3, PF["s"], PF["m"], PF["M"])[k]
    exact = beta * WAVE_SPEED
    errors = [abs(simulated_frequency(k, beta, dz) - exact) / exact for dz in (0.1, 0.05, 0.025, 0.0125)]
    # measured: mode 1: 3.6e-5 ... 5.6e-7, mode 2: 3.2e-3 ... 4.9e-5, mode 3: 1.2e-2 ... 1.9e-4
    assert errors[1] < [2e-5, 1e-3, 4e-3][k]          # dz = 0.05, the paper's grid
    orders = observed_orders(errors)
    assert all(1.95 < q < 2.05 for q in orders), orders


# ---------------------------------------------------------------- 4(b) discrete energy
@pytest.mark.parametrize("free", [True, False])
def test_discrete_energy_balance_to_round_off(free: bool) -> None:
    tr = sim.simulate(PAPER_PLANT, PAPER_GAINS, free=free, t_end=2.0, dt=1e-3, store_every=1)
    balance = energy_balance(tr, PAPER_PLANT)
    damping = abs(balance.damping_work[-1])
    assert damping > 1e-3                                    # the check is not vacuous
    assert abs(balance.disturbance_work).max() > 1e-3
    if not free:
        assert abs(balance.input_work).max() > 1e-3
    # measured: 2.9e-13 (free) and 2.7e-13 (controlled) against E(0) = 0.025
    assert balance.max_abs_residual < 2e-12
    assert balance.relative_residual < 1e-10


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
A, B_T = 1.3, 2.1


def manufactured_run(dz: float, t_end: float = 2.0):
    m, c, T, M, s = PF["m"], PF["c"], PF["T"], PF["M"], PF["s"]
    tip = -M * B_T**2 * math.sin(A * s) + T * A * math.cos(A * s)
    dist = sim.Disturbance(lambda t: tip * np.cos(B_T * np.asarray(t)), abs(tip), "manufactured tip force")
    load = sim.DistributedLoad(
        (lambda z: np.sin(A * np.asarray(z)),),
        (lambda t: (T * A**2 - m * B_T**2) * np.cos(B_T * np.asarray(t)) - c * B_T * np.sin(B_T * np.asarray(t)),))
    dt = 0.5 * dz / WAVE_SPEED
    tr = sim.simulate(PAPER_PLANT, PAPER_GAINS, free=True, p0=lambda z: np.sin(A * z), disturbance=dist,
                      source=load, t_end=round(t_end / dt) * dt, dt=dt, dz=dz, store_every=1)
    exact = np.sin(A * tr.z)[None, :] * np.cos(B_T * tr.t)[:, None]
    return float(np.abs(tr.p - exact).max())


def test_manufactured_solution_converges_at_second_order() -> None:
    """p = sin(1.3 z) cos(2.1 t) with the matching load and tip force."""
    errors = [manufactured_run(dz) for dz in (0.1, 0.05, 0.025, 0.0125)]
    # measured: 1.15e-3, 2.88e-4, 7.19e-5, 1.80e-5
    assert errors[1] < 4e-4
    orders = observed_orders(errors)
    assert all(1.95 < q < 2.05 for q in orders), orders


def test_quadratic_solution_is_reproduced_exactly() -> None:
    """p = z^2 (1 + t + t^2): second differences, the half-cell tip and the start are exact for it."""
    m, c, T, M, s = PF["m"], PF["c"], PF["T"], PF["M"], PF["s"]
    tip = lambda t: M * 2 * s**2 + 2 * T * s * (1 + t + t**2)  # noqa: E731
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
    times = np.arange(0, 10.0 + 1e-9, 0.01)
    model = ModalModel(PF["s"], PF["c"], PF["m"], PF["T"], PF["M"], modes=20)
    reference = model.simulate(lambda z: 0.1 * np.asarray(z), None, lambda t: 0.1 * np.sin(2 * t), times)
    richer = ModalModel(PF["s"], PF["c"], PF["m"], PF["T"], PF["M"], modes=30)
    assert np.abs(richer.simulate(lambda z: 0.1 * np.asarray(z), None, lambda t: 0.1 * np.sin(2 * t), times[:200])
                  - reference[:200]).max() < 1e-7
    differences = []
    for dz in (0.1, 0.05):
        tr = sim.simulate(PAPER_PLANT, PAPER_GAINS, free=True, t_end=10.0, dz=dz, store_every=100)
        np.testing.assert_allclose(tr.t, times, atol=1e-9)
        differences.append(float(np.abs(tr.boundary_deflection - reference).max()))
    # measured: 1.50e-4 (dz = 0.1), 3.76e-5 (dz = 0.05): second order, 4e-4 of the amplitude 0.1
    assert differences[1] < 5e-5
    assert 1.9 < observed_orders(differences)[0] < 2.1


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
    from sim.scheme import STATUS_NONFINITE, advance, scratch_size
    grid = sim.Grid(1.0, 0.05)
    limit = stability_limit(grid, PF["m"], PF["T"], PF["M"])
    dt = 1.02 * limit
    n = grid.n
    rng = np.random.default_rng(1)
    p = np.concatenate([[0.0], 1e-3 * rng.standard_normal(n)])
    steps = 200000
    plant = np.array([PF["m"], 0.0, PF["T"], PF["M"], grid.dz, dt])
    out_p = np.zeros((3, n + 1))
    status = advance(p.copy(), p.copy(), np.zeros(6), 0, steps, True, plant, np.ones(10), True, 0, False,
                     np.zeros(steps), np.zeros((0, n + 1)), np.zeros((0, steps)), steps, out_p, out_p.copy(),
                     np.zeros((3, 25)), np.zeros(3, dtype=np.int64), np.array([0, -1, -1]),
                     np.zeros(scratch_size(n)))
    assert status == STATUS_NONFINITE
