"""sim.settings.SimSettings: one frozen dataclass holds every simulator default; trajectories carry objects."""

from __future__ import annotations

import math
from fractions import Fraction

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import sim
from sim.settings import ENSEMBLE_STORE_EVERY, SimSettings, SimulationError
from stabcheck.model.params import PAPER_GAINS, PAPER_PLANT
from stabcheck.validation.simulation import RunSettings

SHORT = dict(t_end=0.02, dt=1e-4, dz=0.25)


def test_a_run_records_the_settings_plant_and_gains_as_objects() -> None:
    tr = sim.simulate(PAPER_PLANT, PAPER_GAINS, **SHORT)
    assert tr.settings == SimSettings(**SHORT)
    assert tr.plant == PAPER_PLANT and tr.gains == PAPER_GAINS
    # the JSON record says the same
    assert tr.parameters["dt"] == tr.settings.dt and tr.parameters["loop"] == tr.settings.loop
    assert tr.parameters["store_every"] == SimSettings.store_every


def test_the_defaults_are_the_dataclass_defaults() -> None:
    ens = sim.simulate_ensemble(PAPER_PLANT, PAPER_GAINS, p0s=[None, None], **SHORT)
    assert ens[0].settings == SimSettings(store_every=ENSEMBLE_STORE_EVERY, **SHORT)
    assert sim.run.DEFAULT_T_END == SimSettings().t_end == 20.0


def test_settings_and_keywords_give_the_same_run_bit_for_bit() -> None:
    chosen = SimSettings(t_end=0.05, dt=5e-5, dz=0.125, store_every=3, omega_x=1e-6, loop="continuous")
    a = sim.simulate(PAPER_PLANT, PAPER_GAINS, settings=chosen)
    b = sim.simulate(PAPER_PLANT, PAPER_GAINS, **chosen.simulator_kwargs())
    np.testing.assert_array_equal(a.p, b.p)
    np.testing.assert_array_equal(a.ub, b.ub)
    # a keyword changes one field of the settings and nothing else
    c = sim.simulate(PAPER_PLANT, PAPER_GAINS, settings=chosen, store_every=6)
    assert c.settings == SimSettings(t_end=0.05, dt=5e-5, dz=0.125, store_every=6, omega_x=1e-6, loop="continuous")
    np.testing.assert_array_equal(c.p, a.p[::2][: len(c.p)])


def test_npz_round_trip_restores_the_objects(tmp_path) -> None:  # type: ignore[no-untyped-def]
    gains = PAPER_GAINS.replace(k1=Fraction(7, 3))
    tr = sim.simulate(PAPER_PLANT, gains, omega_x=2.5e-3, **SHORT)
    back = sim.Trajectory.load_npz(tr.save_npz(tmp_path / "run.npz"))
    assert back.plant == PAPER_PLANT and back.gains == gains
    assert back.settings == tr.settings and back.settings.omega_x == 2.5e-3
    assert back.omega == tr.omega == 2.5e-3


@pytest.mark.parametrize("field, value", [("dt", 0.0), ("dt", -1e-4), ("dt", math.nan), ("t_end", math.inf),
                                          ("dz", -0.05), ("store_every", 0), ("store_every", 2.5),
                                          ("omega_x", 0.0), ("omega_x", math.nan), ("loop", "implicit"),
                                          ("pddot_estimate", "oracle")])
def test_a_bad_setting_is_refused_by_name(field: str, value: object) -> None:
    with pytest.raises(SimulationError, match=rf"SimSettings\.{field} = "):
        SimSettings(**{field: value})
    with pytest.raises(SimulationError, match=rf"SimSettings\.{field} = "):
        sim.simulate(PAPER_PLANT, PAPER_GAINS, **{field: value})


def test_validation_settings_are_simulator_settings_with_the_users_loops() -> None:
    assert isinstance(RunSettings(), SimSettings) and RunSettings().dt == SimSettings().dt
    with pytest.raises(SimulationError, match=r"RunSettings\.loop = 'sampled_unchecked'"):
        RunSettings(loop="sampled_unchecked")
    assert SimSettings(loop="sampled_unchecked").loop == "sampled_unchecked"


@settings(max_examples=40, deadline=None)
@given(dt=st.floats(1e-6, 1e-3), dz=st.floats(1e-3, 0.5), every=st.integers(1, 100), k=st.integers(0, 5))
def test_a_refinement_level_keeps_the_stored_instants(dt: float, dz: float, every: int, k: int) -> None:
    base = SimSettings(dt=dt, dz=dz, store_every=every)
    fine = base.level(k)
    assert fine.dt == dt / 2 ** k and fine.dz == dz / 2 ** k and fine.store_every == every * 2 ** k
    assert fine.spacing == pytest.approx(base.spacing, rel=1e-15)
    assert fine.level(0) == fine and base.refined() == base.level(1)


@settings(max_examples=30, deadline=None)
@given(value=st.one_of(st.text(max_size=3), st.booleans(), st.none(), st.floats(max_value=0.0),
                       st.just(math.inf), st.just(math.nan)))
def test_any_non_positive_or_non_number_step_is_refused(value: object) -> None:
    """dt, dz and t_end accept positive finite numbers only (numpy's too), never text, booleans or None."""
    for field in ("dt", "dz", "t_end"):
        with pytest.raises(SimulationError, match=rf"SimSettings\.{field} = "):
            SimSettings(**{field: value})


def test_numpy_numbers_are_accepted_and_stored_as_python_numbers() -> None:
    chosen = SimSettings(dt=np.float64(5e-5), store_every=np.int64(4), omega_x=np.float32(0.5))
    assert type(chosen.dt) is float and type(chosen.store_every) is int and type(chosen.omega_x) is float
    assert chosen == SimSettings(dt=5e-5, store_every=4, omega_x=0.5)
