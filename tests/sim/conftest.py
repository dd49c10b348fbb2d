"""Shared fixtures for the simulator tests (matplotlib on Agg, the paper's design)."""

from __future__ import annotations

import os

os.environ.setdefault("MPLBACKEND", "Agg")

import numpy as np
import pytest

from stabcheck.model.params import PAPER_GAINS, PAPER_PLANT


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(20200327)


@pytest.fixture(scope="session")
def paper():
    return PAPER_PLANT, PAPER_GAINS
