"""The spec: strict TOML with named errors; the identity hash ignores exactly count and batch."""

from __future__ import annotations

from pathlib import Path

import pytest
from hypothesis import given
from hypothesis import strategies as st

from stabcheck.campaign.spec import SpecError, load_spec, parse_spec
from stabcheck.cli.main import main

from campaign_helpers import TINY, tiny_spec, write_spec

GOOD = """
kind = "validation"
batch = 4
[design]
gains = "paper"
mode = "sharpened"
[draw]
count = 10
seed = 3
[simulation]
t_end = 0.05
dz = 0.1
"""


@pytest.mark.parametrize("text, named", [
    ("kind = 'nonsense'", "kind must be one of"),
    ("kind = 'validation'\nbatch = 0", "batch must be an integer in [1, 100000]"),
    ("kind = 'validation'\n[draw]\ncount = -1", "[draw] count must be an integer"),
    ("kind = 'validation'\n[draw]\ncount = '10'", "[draw] count must be an integer"),
    ("kind = 'validation'\n[draw]\nmargin = 1.5", "[draw] margin must lie in (0, 1)"),
    ("kind = 'validation'\n[simulation]\ndt = -1e-4", "[simulation] dt must be > 0"),
    ("kind = 'validation'\n[simulation]\nt_end = '1'", "[simulation] t_end must be a number"),
    ("kind = 'validation'\n[simulation]\nloop = 'free'", "[simulation] loop must be one of 'continuous'"),
    ("kind = 'validation'\n[simulation]\ndtt = 1", "[simulation]: unknown key 'dtt'"),
    ("kind = 'validation'\n[design]\nmode = 'loose'", "[design] mode must be one of"),
    ("kind = 'validation'\n[design]\nset = { k9 = 1 }", "unknown parameter 'k9'"),
    ("kind = 'validation'\n[design]\nset = { k1 = -1 }", "[design]"),
    ("kind = 'validation'\n[map]\nx = 'k1'\nx_range = '1:2:3'", "[map] belongs to kind = 'gain-map'"),
    ("kind = 'gain-map'", "kind = 'gain-map' needs a [map] table"),
    ("kind = 'gain-map'\n[map]\nx = 'k1'\nx_range = 'a:b'", "[map] x_range"),
    ("kind = 'gain-map'\n[map]\nx = 'zeta'\nx_range = '1:2:3'", "[map] x: 'zeta' cannot be swept"),
    ("kind = 'perturbation'\n[perturbation]\nspread = { k1 = 2.0 }", "spread.k1 must lie in (0, 1)"),
    ("kind = 'falsification'\n[falsification]\noptimiser = 'magic'", "[falsification] optimiser"),
    ("kind = 'falsification'\n[falsification]\ntargets = ['(99)']", "[falsification] targets"),
    ("colour = 'red'\nkind = 'validation'", "unknown top-level key 'colour'"),
    ("kind = 'validation'\n[design]\ngains = 'missing.toml'", "[design]"),
    ("kind = [", "not valid TOML"),
])
def test_malformed_spec_is_a_named_error(tmp_path: Path, text: str, named: str) -> None:
    path = write_spec(tmp_path / "bad.toml", text)
    with pytest.raises(SpecError) as err:
        spec = load_spec(path)
        spec.resolved_design()
    assert named in str(err.value)
    assert "bad.toml" in str(err.value) or "[design]" in str(err.value)


def test_malformed_spec_exits_2_before_any_work(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    path = write_spec(tmp_path / "bad.toml", "kind = 'validation'\n[draw]\ncount = 0\n")
    store = tmp_path / "store"
    assert main(["campaign", "run", str(path), "--store", str(store)]) == 2
    err = capsys.readouterr().err
    assert "[draw] count must be an integer in [1, " in err and "Traceback" not in err
    assert not store.exists()


def test_missing_spec_file_exits_2(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["campaign", "run", str(tmp_path / "none.toml"), "--store", str(tmp_path / "s")]) == 2
    assert "no such spec file" in capsys.readouterr().err


def test_gains_file_is_relative_to_the_spec(tmp_path: Path) -> None:
    (tmp_path / "sub").mkdir()
    write_spec(tmp_path / "sub" / "mine.toml", "[gains]\nk1 = 1.5\n")
    spec = load_spec(write_spec(tmp_path / "sub" / "spec.toml", GOOD.replace('gains = "paper"',
                                                                              'gains = "mine.toml"')))
    assert float(spec.resolved_design().gains.k1) == 1.5
    # the identity is the design's values, not its file's name: the same values give the same hash
    same = tiny_spec(design={"gains": "paper", "mode": "sharpened", "set": {"k1": 1.5}}, draw__seed=3)
    assert spec.identity()["design"] == same.identity()["design"]


@given(count=st.integers(1, 10 ** 6), batch=st.integers(1, 1000))
def test_count_and_batch_are_not_identity(count: int, batch: int) -> None:
    base = tiny_spec()
    assert tiny_spec(draw__count=count, batch=batch).identity_hash() == base.identity_hash()


@pytest.mark.parametrize("change", [
    {"draw__seed": 8}, {"draw__margin": 0.1}, {"draw__velocity_scale": 0.2}, {"simulation__dt": 5e-5},
    {"simulation__t_end": 0.06}, {"simulation__store_every": 5}, {"simulation__pddot_estimate": "difference"},
    {"design": {"gains": "paper", "mode": "paper"}}, {"design": {"gains": "paper", "mode": "sharpened",
                                                              "set": {"k2": 2.5}}},
    {"design": {"gains": "paper", "mode": "sharpened", "objective": "bound"}},
])
def test_what_decides_a_result_is_identity(change: dict[str, object]) -> None:
    assert tiny_spec(**change).identity_hash() != tiny_spec().identity_hash()


@given(seed=st.integers(0, 2 ** 40), count=st.integers(1, 10 ** 6), t_end=st.floats(1e-3, 100.0),
       mode=st.sampled_from(["paper", "corrected", "sharpened"]))
def test_the_recorded_spec_parses_back_to_itself(seed: int, count: int, t_end: float, mode: str) -> None:
    spec = tiny_spec(draw={"seed": seed, "count": count}, simulation={"t_end": t_end},
                     design={"gains": "paper", "mode": mode})
    assert parse_spec(spec.to_dict()) == spec


def test_tiny_spec_is_valid() -> None:
    assert tiny_spec().count == TINY["draw"]["count"]  # type: ignore[index]


EXAMPLES = sorted((Path(__file__).resolve().parents[2] / "docs" / "campaigns").glob("*.toml"))


@pytest.mark.parametrize("path", EXAMPLES, ids=[p.name for p in EXAMPLES])
def test_the_documented_example_specs_parse(path: Path) -> None:
    spec = load_spec(path)
    assert path.stem.endswith(spec.kind) and spec.count >= 64


def test_every_kind_has_a_documented_example() -> None:
    assert {load_spec(p).kind for p in EXAMPLES} == {"validation", "perturbation", "gain-map", "falsification"}
