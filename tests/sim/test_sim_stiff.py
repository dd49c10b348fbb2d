"""The controller states: their Jacobian, the explicit step's limit, and the stable (ROS2) integrator.

Designs (the paper's plant and gains with uM = 50, so the control acts without saturating):

* UNSATURATED: p(z,0) = 0.04 z, omega_x = 1e-6: |u| <= 47 < 0.99 uM, never saturated; the
  controller rate reaches dt |lambda| = 0.41 at dt = 1e-4.
* PARTLY_SATURATED: p(z,0) = 0.08 z, omega_x = 1e-8: saturated 2.4% of the first 0.5 s.
* STIFF: p(z,0) = 0.06 z, omega_x = 1e-6: the explicit step is unstable at the paper's dt.
"""

from __future__ import annotations

import math
import sys
import types

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import sim
from sim.control import control_law_given_u
from sim.controller import SPURIOUS_RATE, ab2_limit, ab2_spurious_rate, controller_jacobian, eigenvalues_2x2
from sim.monitors import compute_monitors
from sim.verification import observed_orders
from stabcheck.model.params import PAPER_GAINS, PAPER_PLANT

GAINS = PAPER_GAINS.replace(uM=50)
UNSATURATED = {"p0": lambda z: 0.04 * z, "omega_x": 1e-6, "t_end": 1.0}
PARTLY_SATURATED = {"p0": lambda z: 0.08 * z, "omega_x": 1e-8, "t_end": 0.5}
STIFF = {"p0": lambda z: 0.06 * z, "omega_x": 1e-6, "t_end": 1.0}
CONSTS = np.array([8.0, 3.0, 1.0, 6.5, 6.5, 50.0, 0.12, 1e-6, 10.0, 2.0])


@settings(max_examples=30, deadline=None, derandomize=True)
@given(y1=st.floats(-0.11, 0.11), y2=st.floats(-1, 1), w=st.floats(-1, 1), wd=st.floats(-5, 5),
       ub=st.floats(-80, 80), x=st.floats(-3, 3), beta=st.sampled_from([0.0, 14.8]))
def test_jacobian_matches_finite_differences(y1, y2, w, wd, ub, x, beta) -> None:
    """The analytic partials of (ub', x') in ub and x, with p_tt'(s,t) = base + beta u."""
    uM = CONSTS[5]
    base = 0.3

    def rates(ub_: float, x_: float) -> np.ndarray:
        u = uM * math.tanh(ub_ / uM)
        out = control_law_given_u(y1, y2, w, wd, base + beta * u, ub_, x_, u, CONSTS)
        return np.array([out[14], out[15]])

    u0 = uM * math.tanh(ub / uM)
    out = control_law_given_u(y1, y2, w, wd, base + beta * u0, ub, x, u0, CONSTS)
    a, b, c = controller_jacobian(out, ub, x, CONSTS, beta)
    h = 1e-6
    d_ub = (rates(ub + h, x) - rates(ub - h, x)) / (2 * h)
    d_x = (rates(ub, x + h) - rates(ub, x - h)) / (2 * h)
    scale = 1e-6 * (np.abs(d_ub).max() + np.abs(d_x).max() + 1.0)
    assert a == pytest.approx(d_ub[0], abs=scale)
    assert c == pytest.approx(d_ub[1], abs=scale)
    assert b == pytest.approx(d_x[0], abs=scale)
    assert abs(d_x[1]) <= scale                      # x' does not depend on x


def test_explicit_limit_on_the_negative_real_axis_is_one_over_the_rate() -> None:
    lam = -5.5e5
    assert ab2_spurious_rate(lam, 0.0, 0.99 / abs(lam)) < SPURIOUS_RATE < ab2_spurious_rate(lam, 0.0, 1.01 / abs(lam))
    assert ab2_limit(lam, 0.0, 1e-4) == pytest.approx(1 / abs(lam), rel=1e-3)
    # a growing mode is not a stability problem of the step, a decaying oscillation can be
    assert ab2_spurious_rate(1e6, 0.0, 1e-4) < 0.0
    assert ab2_limit(-1e3, 1e4, 1e-4) < 1e-4
    re1, im1, re2, im2 = eigenvalues_2x2(-3.0, 2.0, -1.0)        # [[-3, 2], [-1, 0]]: -1, -2
    assert sorted([re1, re2]) == pytest.approx([-2.0, -1.0]) and im1 == im2 == 0.0


def test_sampled_loop_is_refused_beyond_its_limit_with_the_dt_it_needs() -> None:
    with pytest.raises(sim.ControllerStiffnessError) as info:
        sim.simulate(PAPER_PLANT, GAINS, loop="sampled", **STIFF)
    err = info.value
    assert isinstance(err, sim.StabilityError)
    assert err.dt == 1e-4 and 0 < err.limit < err.dt and 0.5 / err.rate < err.limit <= 1.01 / err.rate
    assert "--loop continuous" in str(err) and f"{err.limit:.4g}" in str(err)


def test_default_step_report_that_refinement_removes_is_the_explicit_step_s() -> None:
    """The issue's "Done when": the old explicit step reports a violation at dt that dt/2 removes;
    the sampled loop now refuses it, and the continuous loop does not report it at dt or dt/2.

    Measured (STIFF design): unchecked AB2 leaves B at t = 0.774 s (dt = 5e-5) and 0.282 s
    (2.5e-5) and stays inside at 1.25e-5; ROS2 stays inside at 1e-4 and 5e-5, final |p(s,t)|
    5.41e-4 and 5.43e-4.
    """
    old = [sim.simulate(PAPER_PLANT, GAINS, loop="sampled_unchecked", dt=dt, store_every=400, **STIFF)
           for dt in (2.5e-5, 1.25e-5)]
    assert compute_monitors(old[0]).verdict_code == "constraint_violated"
    assert compute_monitors(old[1]).first_breach_time is None
    with pytest.raises(sim.ControllerStiffnessError):
        sim.simulate(PAPER_PLANT, GAINS, loop="sampled", dt=2.5e-5, **STIFF)
    new = [sim.simulate(PAPER_PLANT, GAINS, dt=dt, store_every=int(round(0.01 / dt)), **STIFF)
           for dt in (1e-4, 5e-5)]
    for tr in new:
        mon = compute_monitors(tr)
        assert tr.completed and mon.first_breach_time is None and mon.barrier_margin > 0.05
        assert mon.loop == "continuous"
    assert abs(new[0].p_s[-1] - new[1].p_s[-1]) < 1e-2 * 0.12


def _orders(design: dict, dts: tuple[float, ...]) -> tuple[dict[str, list[float]], list[sim.Trajectory]]:
    runs = [sim.simulate(PAPER_PLANT, GAINS, dt=dt, store_every=int(round(0.01 / dt)), **design) for dt in dts]
    diffs = {q: [float(np.abs(a.signals[q] - b.signals[q]).max()) for a, b in zip(runs[:-1], runs[1:], strict=True)]
             for q in ("p_s", "u", "ub", "x")}
    return diffs, runs


def test_continuous_loop_converges_at_second_order_unsaturated() -> None:
    """Measured: u differs by 9.0e-3, 2.5e-3, 6.4e-4 (orders 1.87, 1.94), x by 4.7e-4, 1.0e-4,
    2.3e-5 (2.23, 2.17), p(s,t) by 4.9e-7, 1.4e-7, 3.7e-8 (1.82, 1.92) at dt = 2.5e-5 ... 3.125e-6."""
    diffs, runs = _orders(UNSATURATED, (2.5e-5, 1.25e-5, 6.25e-6, 3.125e-6))
    for tr in runs:
        mon = compute_monitors(tr)
        assert mon.saturated_fraction == 0.0 and 10.0 < mon.max_abs_u < 0.99 * 50.0
        assert mon.resolved
    for q, values in diffs.items():
        orders = observed_orders(values)
        assert all(1.75 < o < 2.35 for o in orders), (q, values, orders)


def test_continuous_loop_converges_at_second_order_partly_saturated() -> None:
    """Measured: saturated 2.4% of the time; u differs by 6.9e-3, 1.8e-3, 4.7e-4 (1.91, 1.98),
    ub by 1.2, 0.24, 0.051 (2.3, 2.2), x by 7.9e-5, 2.3e-5, 6.4e-6 (1.80, 1.83), p(s,t) by 3.6e-7,
    1.2e-7, 3.5e-8 (1.61, 1.72)."""
    diffs, runs = _orders(PARTLY_SATURATED, (2.5e-5, 1.25e-5, 6.25e-6, 3.125e-6))
    for tr in runs:
        assert 0.005 < compute_monitors(tr).saturated_fraction < 0.5
    for q, values in diffs.items():
        orders = observed_orders(values)
        assert all(1.5 < o < 2.5 for o in orders), (q, values, orders)
        assert orders[-1] > 1.7, (q, orders)


@pytest.mark.parametrize(("uM", "ub", "x", "amplitude"), [(50.0, 10.0, -1.5, 0.06), (50.0, 10.0, -0.3, 0.04),
                                                          (0.25, 0.05, -0.5, 0.1), (50.0, -20.0, 0.8, 0.02)])
def test_controller_block_carries_the_stiffest_rate_of_the_whole_loop(uM, ub, x, amplitude) -> None:
    """The 2x2 block (plant frozen) against the finite-difference Jacobian of the whole semi-discrete
    closed loop (42 states at dz = 0.05): the stiffest eigenvalue's modulus agrees within 2%, while
    the string alone has omega_max = 282 rad/s.  Measured: 4.005e4 vs 3.986e4, 7128 vs 7132,
    4.385e5 vs 4.385e5, 2.132e4 vs 2.108e4."""
    from sim.scheme import model_acceleration

    pf = PAPER_PLANT.as_floats()
    m, c, T, M = pf["m"], pf["c"], pf["T"], pf["M"]
    dz, n = 0.05, 20
    z = np.linspace(0.0, 1.0, n + 1)
    consts = np.array([8.0, 3.0, 1.0, 6.5, 6.5, uM, 0.12, 1e-6, T, M])

    def slope(f: np.ndarray) -> float:
        return float((3 * f[-1] - 4 * f[-2] + f[-3]) / (2 * dz))

    def rhs(y: np.ndarray) -> tuple[np.ndarray, tuple]:
        p, v = np.concatenate([[0.0], y[:n]]), np.concatenate([[0.0], y[n:2 * n]])
        u = uM * math.tanh(y[2 * n] / uM)
        a = model_acceleration(p, v, u, None, m, c, T, M, dz)
        out = control_law_given_u(p[-1], v[-1], slope(p), slope(v), slope(a), y[2 * n], y[2 * n + 1], u, consts)
        return np.concatenate([y[n:2 * n], a[1:], [out[14], out[15]]]), out

    y0 = np.concatenate([amplitude * z[1:], np.zeros(n), [ub, x]])
    _, out = rhs(y0)
    jac = np.zeros((2 * n + 2, 2 * n + 2))
    for i in range(2 * n + 2):
        step = np.zeros_like(y0)
        step[i] = 1e-7 * max(1.0, abs(y0[i]))
        jac[:, i] = (rhs(y0 + step)[0] - rhs(y0 - step)[0]) / (2 * step[i])
    full = float(np.abs(np.linalg.eigvals(jac)).max())
    plant_only = jac.copy()
    plant_only[2 * n:, :] = 0.0
    assert float(np.abs(np.linalg.eigvals(plant_only)).max()) == pytest.approx(281.97, rel=1e-3)
    l1r, l1i, _, _ = eigenvalues_2x2(*controller_jacobian(out, ub, x, consts, 3 / (2 * dz * (M + 0.5 * m * dz))))
    assert math.hypot(l1r, l1i) == pytest.approx(full, rel=0.02)
    assert full > 20 * 281.97


@settings(max_examples=40, deadline=None, derandomize=True)
@given(rate=st.floats(1e1, 1e10), h=st.floats(1e-6, 1e-2))
def test_explicit_limit_is_one_over_the_rate_for_any_decaying_real_mode(rate: float, h: float) -> None:
    limit = ab2_limit(-rate, 0.0, h)
    if h * rate <= 1.0:
        assert limit == h
    else:
        # the spurious root -(1 + 3z/2 + ...) passes -1 at z = -1; the 1/s tolerance moves it by < 1e-3
        assert limit == pytest.approx(1.0 / rate, rel=2e-3)
        assert ab2_spurious_rate(-rate, 0.0, 1.01 * limit) > SPURIOUS_RATE


def test_ensemble_runs_beyond_the_limit_stop_and_say_so() -> None:
    ens = sim.simulate_ensemble(PAPER_PLANT, GAINS, p0s=[STIFF["p0"], lambda z: 0.001 * z], omega_x=1e-6,
                                t_end=0.2, store_every=100, loop="sampled")
    refused, tame = ens.trajectories
    assert refused.stop_reason == "explicit_step_refused" and refused.stop_time == pytest.approx(1e-4)
    assert compute_monitors(refused).verdict_code == "explicit_step_refused"
    assert refused.step_monitors["explicit_limit_dt"] < 1e-4
    assert tame.completed and compute_monitors(tame).verdict_code == "ok"


def test_the_numpy_reference_runs_no_compiled_code() -> None:
    from numba.core.registry import CPUDispatcher

    from sim.controller import advance_controller
    from sim.scheme import pure_python

    seen: set[int] = set()

    def walk(func) -> None:
        """Every function ``func`` calls that is compiled in its module must be plain Python here."""
        if id(func) in seen:
            return
        seen.add(id(func))
        module = sys.modules[func.__module__].__dict__
        for name, value in func.__globals__.items():
            assert not isinstance(value, CPUDispatcher), name
            if isinstance(module.get(name), CPUDispatcher):
                assert isinstance(value, types.FunctionType), name
                walk(value)

    walk(pure_python(advance_controller))
    assert len(seen) > 3      # advance_controller, the law, gamma2, the Jacobian, ...
