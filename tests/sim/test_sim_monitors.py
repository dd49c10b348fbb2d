"""Monitors accumulated at every level in the kernel: storing fewer samples never changes them."""

from __future__ import annotations

import json

import numpy as np
import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st

import sim
from sim.monitors import compute_monitors
from sim.trajectory import Trajectory
from stabcheck.model.params import PAPER_GAINS, PAPER_PLANT

CI = settings(max_examples=6, deadline=None, derandomize=True)


TAME = {"omega_x": 1e-6, "p0": lambda z: 0.001 * z}
#: the paper's gains with omega_x = 1e-9: saturated 99.99% of the time, u changes sign 14 times in 2 s
SWITCHING = {"omega_x": 1e-9, "t_end": 2.0}


@pytest.fixture(scope="module")
def every_level() -> Trajectory:
    """The tame loop for 1 s, every level stored (u varies smoothly, unsaturated)."""
    return sim.simulate(PAPER_PLANT, PAPER_GAINS, t_end=1.0, store_every=1, **TAME)


@pytest.mark.parametrize("loop", ["continuous", "sampled"])
def test_store_every_changes_only_what_is_stored(loop: str) -> None:
    fine = sim.simulate(PAPER_PLANT, PAPER_GAINS, store_every=1, loop=loop, **SWITCHING)
    coarse = sim.simulate(PAPER_PLANT, PAPER_GAINS, store_every=1000, loop=loop, **SWITCHING)
    assert fine.step_monitors == coarse.step_monitors
    a, b = compute_monitors(fine).to_dict(), compute_monitors(coarse).to_dict()
    for key in ("saturated_fraction", "u_sign_changes", "max_abs_u", "max_abs_ub", "x_min", "x_max",
                "barrier_margin", "nussbaum_integral", "max_phase_step", "verdict_code"):
        assert a[key] == b[key], key
    assert coarse.t.size == 21 and fine.t.size == 20001
    assert a["u_sign_changes"] > 10 and a["saturated_fraction"] > 0.99


def test_saturation_and_sign_changes_are_counted_at_every_level() -> None:
    """Counted from two stored samples, the same as from every level."""
    fine = sim.simulate(PAPER_PLANT, PAPER_GAINS, store_every=1, **SWITCHING)
    coarse = sim.simulate(PAPER_PLANT, PAPER_GAINS, store_every=100000000, **SWITCHING)
    mon, ref = compute_monitors(coarse), compute_monitors(fine)
    assert coarse.t.size == 2
    assert mon.saturated_fraction == ref.saturated_fraction == np.mean(np.abs(fine.u) >= 0.99 * 0.25)
    assert mon.u_sign_changes == ref.u_sign_changes > 10
    u = fine.u
    signs = np.sign(u[u != 0])
    assert ref.u_sign_changes == int(np.sum(signs[1:] != signs[:-1]))


def _interval_means(u: np.ndarray, levels: np.ndarray) -> np.ndarray:
    """Trapezoidal means of the level values u over [t^a, t^b] between stored levels (u^0 first)."""
    out = [u[0]]
    for a, b in zip(levels[:-1], levels[1:], strict=True):
        seg = u[a:b + 1]
        out.append((0.5 * seg[0] + seg[1:-1].sum() + 0.5 * seg[-1]) / (b - a))
    return np.array(out)


@pytest.mark.parametrize("store_every", [1, 7, 1000])
def test_u_is_the_exact_interval_mean_of_the_applied_input(every_level: Trajectory, store_every: int) -> None:
    """u^l is the tip force over [t^l - dt/2, t^l + dt/2] (the scheme's momentum balance): its exact
    mean over a stored interval is the trapezoidal mean of the levels."""
    tr = sim.simulate(PAPER_PLANT, PAPER_GAINS, t_end=1.0, store_every=store_every, **TAME)
    assert tr.u_mean is not None
    levels = np.rint(tr.t / 1e-4).astype(int)
    np.testing.assert_allclose(tr.u_mean, _interval_means(every_level.u, levels), rtol=1e-12, atol=1e-15)
    assert not np.allclose(tr.u_mean[1:], tr.u[1:], rtol=1e-9, atol=0)     # a mean, not the sample


def test_interval_means_of_u_converge_at_second_order() -> None:
    """The interval means at dt, dt/2, dt/4 (tame loop, 0.01 s intervals): order 2 like u itself."""
    runs = [sim.simulate(PAPER_PLANT, PAPER_GAINS, t_end=1.0, dt=dt, store_every=int(round(0.01 / dt)), **TAME)
            for dt in (2e-4, 1e-4, 5e-5)]
    means = [r.u_mean for r in runs]
    assert all(m is not None for m in means)
    d1 = np.abs(means[0][1:] - means[1][1:]).max()   # type: ignore[index]
    d2 = np.abs(means[1][1:] - means[2][1:]).max()   # type: ignore[index]
    assert 1.9 < np.log2(d1 / d2) < 2.1


def test_npz_u_is_the_interval_mean_and_round_trips(tmp_path) -> None:
    tr = sim.simulate(PAPER_PLANT, PAPER_GAINS, t_end=0.5, store_every=100)
    path = tr.save_npz(tmp_path / "run.npz")
    with np.load(path) as data:
        np.testing.assert_array_equal(data["u"], tr.u_mean)
        np.testing.assert_array_equal(data["u_sample"], tr.u)
        meta = json.loads(str(data["metadata"]))
        assert meta["loop"] == "continuous" and meta["step_monitors"] == tr.step_monitors
    back = Trajectory.load_npz(path)
    np.testing.assert_array_equal(back.u, tr.u)
    assert back.u_mean is not None
    np.testing.assert_array_equal(back.u_mean, tr.u_mean)
    assert compute_monitors(back).to_dict() == compute_monitors(tr).to_dict()


def test_a_stopped_run_keeps_the_monitors_of_every_level_it_took() -> None:
    plant = PAPER_PLANT.replace(D="0.5")
    strong = sim.Disturbance(lambda t: 0.5 * np.sin(2 * t), 0.5, "0.5*sin(2*t)")
    kwargs = {"omega_x": 1e-12, "p0": lambda z: 0.001 * z, "disturbance": strong, "t_end": 3.0}
    fine = sim.simulate(plant, PAPER_GAINS, store_every=1, **kwargs)
    coarse = sim.simulate(plant, PAPER_GAINS, store_every=5000, **kwargs)
    assert fine.stop_reason == coarse.stop_reason == "left_barrier_domain"
    assert fine.step_monitors == coarse.step_monitors
    assert fine.step_monitors["levels"] == fine.t.size == round(fine.stop_time / 1e-4)
    assert coarse.u_mean is not None
    levels = np.rint(coarse.t / 1e-4).astype(int)
    assert coarse.u_mean[-1] == pytest.approx(_interval_means(fine.u, levels)[-1], rel=1e-12)


@CI
@example(amplitude=0.1, store_every=3)
@given(amplitude=st.floats(-0.11, 0.11), store_every=st.integers(2, 5000))
def test_monitors_do_not_depend_on_storage(amplitude: float, store_every: int) -> None:
    kwargs = {"p0": lambda z: amplitude * z, "t_end": 0.5}
    a = sim.simulate(PAPER_PLANT, PAPER_GAINS, store_every=1, **kwargs)
    b = sim.simulate(PAPER_PLANT, PAPER_GAINS, store_every=store_every, **kwargs)
    assert a.step_monitors == b.step_monitors
    assert b.u_mean is not None
    # the time-weighted mean of the stored interval means is the mean of the input over the run
    weights = np.diff(np.rint(b.t / 1e-4).astype(int))
    whole = (0.5 * a.u[0] + a.u[1:-1].sum() + 0.5 * a.u[-1]) / (a.u.size - 1)
    assert np.sum(weights * b.u_mean[1:]) / weights.sum() == pytest.approx(whole, rel=1e-9, abs=1e-15)


def test_ensemble_monitors_equal_single_runs() -> None:
    p0s = [lambda z: 0.1 * z, lambda z: 0.001 * z]
    ens = sim.simulate_ensemble(PAPER_PLANT, PAPER_GAINS, p0s=p0s, t_end=0.5, store_every=500)
    for j, p0 in enumerate(p0s):
        single = sim.simulate(PAPER_PLANT, PAPER_GAINS, p0=p0, t_end=0.5, store_every=500)
        assert ens[j].step_monitors == single.step_monitors
        assert ens[j].u_mean is not None and single.u_mean is not None
        np.testing.assert_array_equal(ens[j].u_mean, single.u_mean)
