"""Shared fixtures of the validation tests.

The hypothesis profiles ``ci`` (derandomised, no deadline; the default) and ``thorough``
come from ``stabcheck.validation.strategies`` (registered by ``tests/conftest.py``;
environment variable HYPOTHESIS_PROFILE); the tests here set their own example counts.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import pytest
from validation_helpers import synthetic_run


@pytest.fixture
def make_run() -> Callable[..., Any]:
    return synthetic_run
