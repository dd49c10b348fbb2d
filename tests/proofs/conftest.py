"""Fixtures for the proof-audit tests (hypothesis profiles come from tests/conftest.py)."""

from __future__ import annotations

from typing import Any

import pytest


@pytest.fixture(scope="session")
def audit() -> dict[str, Any]:
    """The audit, run once per session, indexed by step."""
    from proofs import by_step
    return by_step()
