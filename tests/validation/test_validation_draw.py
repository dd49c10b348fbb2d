"""Reproducible draws: the same cases for the same seed and count, from a copied package in another folder."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from stabcheck.model.params import PRESETS
from stabcheck.validation.cases import VECTOR_BOUNDS, Case
from stabcheck.validation.draw import EDGE_PROBABILITY, draw_cases, draw_vectors

ROOT = Path(__file__).resolve().parents[2]
PLANT, GAINS = PRESETS["paper"]
SCRIPT = ("import json, sys; from stabcheck.validation.draw import draw_cases; "
          "print(json.dumps([c.to_dict() for c in draw_cases(int(sys.argv[1]), int(sys.argv[2]))]))")


def test_the_draw_is_the_same_from_a_copied_package_in_another_folder(tmp_path: Path) -> None:
    """Copy the package (stabcheck; sim is not needed for a draw) to a temporary site folder, run the draw in a
    subprocess whose working directory is another empty folder, compare with the in-process draw, and check
    that nothing was written into that folder."""
    site = tmp_path / "site"
    shutil.copytree(ROOT / "stabcheck", site / "stabcheck", ignore=shutil.ignore_patterns("__pycache__"))
    work = tmp_path / "work"
    work.mkdir()
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "HYPOTHESIS_PROFILE")}
    env["PYTHONPATH"] = str(site)
    env["PYTHONDONTWRITEBYTECODE"] = "1"
    out = subprocess.run([sys.executable, "-c", SCRIPT, "12", "7"], cwd=work, env=env, capture_output=True,
                         text=True, check=True)
    there = json.loads(out.stdout)
    here = json.loads(json.dumps([c.to_dict() for c in draw_cases(12, 7)]))
    assert there == here
    assert list(work.iterdir()) == []
    # and the copy really was what ran
    probe = subprocess.run([sys.executable, "-c", "import stabcheck; print(stabcheck.__file__)"], cwd=work,
                           env=env, capture_output=True, text=True, check=True)
    assert probe.stdout.strip().startswith(str(site))


def test_draws_are_prefixes_and_seeds_differ() -> None:
    assert draw_vectors(5, 3) == draw_vectors(9, 3)[:5]
    assert draw_vectors(5, 3) != draw_vectors(5, 4)


@settings(max_examples=20)
@given(st.integers(1, 40), st.integers(0, 2 ** 32 - 1))
def test_drawn_vectors_lie_in_the_box_and_build_valid_cases(count: int, seed: int) -> None:
    vectors = draw_vectors(count, seed)
    box = np.array(VECTOR_BOUNDS)
    arr = np.array(vectors)
    assert arr.shape == (count, len(VECTOR_BOUNDS))
    assert np.all(arr >= box[:, 0]) and np.all(arr <= box[:, 1])
    z = np.linspace(0.0, float(PLANT.s), 101)
    for v in vectors:
        case = Case.from_vector(v)
        p0 = case.initial_deflection(PLANT, GAINS)(z)
        assert p0[0] == 0.0 and abs(p0[-1]) < float(GAINS.B)
        assert Case.from_vector(case.to_vector()) == case


def test_edge_values_are_drawn_at_the_stated_rate() -> None:
    """About EDGE_PROBABILITY of the entries are edges (bounds or 0), the rest uniform (binomial, 5 sigma)."""
    arr = np.array(draw_vectors(400, 11))
    box = np.array(VECTOR_BOUNDS)
    edge = (arr == box[:, 0]) | (arr == box[:, 1]) | (arr == 0.0)
    n = arr.size
    sd = (n * EDGE_PROBABILITY * (1 - EDGE_PROBABILITY)) ** 0.5
    assert abs(edge.sum() - n * EDGE_PROBABILITY) < 5 * sd


@settings(max_examples=30, deadline=None)
@given(seed=st.integers(0, 2**32), start=st.integers(0, 40), count=st.integers(1, 8))
def test_a_draw_from_an_offset_is_the_tail_of_the_whole_draw(seed: int, start: int, count: int) -> None:
    """``start`` advances the generator instead of drawing: the same vectors, bit for bit."""
    assert draw_vectors(count, seed, start=start) == draw_vectors(start + count, seed)[start:]
