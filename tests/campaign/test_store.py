"""The store: refuses another campaign by name, stores a case once, resumes from what is stored."""

from __future__ import annotations

import json
import os
import socket
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from campaign_helpers import tiny_spec

from stabcheck.campaign.store import LOCK, Store, StoreError, StoreLocked, StoreMismatch
from stabcheck.campaign.tasks import columns, frame


def _open(path: Path, **changes: object) -> Store:
    spec = tiny_spec(**changes)
    return Store.open(path, spec, spec.resolved_design())


def _rows(indices: list[int]) -> pd.DataFrame:
    return frame("validation", [{"case_index": i, "case_id": f"x:{i}", "status": "holds"} for i in indices])


def test_a_new_store_records_the_spec_its_identity_and_the_version(tmp_path: Path) -> None:
    store = _open(tmp_path / "s")
    m = json.loads((tmp_path / "s" / "manifest.json").read_text())
    assert m["identity_hash"] == tiny_spec().identity_hash() and m["count"] == 14
    assert m["package_version"] and m["spec"]["draw"]["seed"] == 7
    assert store.missing().tolist() == list(range(14))


@pytest.mark.parametrize("change, named", [
    ({"draw__seed": 8}, "draw.seed"),
    ({"simulation__dt": 5e-5}, "simulation.dt"),
    ({"design": {"gains": "paper", "mode": "sharpened", "set": {"k1": 1.5}}}, "design.gains.k1"),
    ({"design": {"gains": "paper", "mode": "corrected"}}, "design.mode"),
])
def test_a_spec_that_does_not_match_the_store_is_refused_by_name(tmp_path: Path, change: dict[str, object],
                                                                 named: str) -> None:
    _open(tmp_path / "s")
    with pytest.raises(StoreMismatch) as err:
        _open(tmp_path / "s", **change)
    assert named in str(err.value)


def test_count_may_grow_but_not_shrink_and_batch_may_change(tmp_path: Path) -> None:
    _open(tmp_path / "s")
    grown = _open(tmp_path / "s", draw__count=20, batch=5)
    assert grown.missing().size == 20
    with pytest.raises(StoreError, match="extended, not shortened"):
        _open(tmp_path / "s", draw__count=3)


def test_a_folder_with_other_files_is_not_made_a_store(tmp_path: Path) -> None:
    (tmp_path / "s").mkdir()
    (tmp_path / "s" / "notes.txt").write_text("mine")
    with pytest.raises(StoreError, match="not empty"):
        _open(tmp_path / "s")


def test_batches_are_written_whole_and_a_rewrite_replaces_itself(tmp_path: Path) -> None:
    store = _open(tmp_path / "s")
    store.write_batch(_rows([0, 1, 2]))
    store.write_batch(_rows([0, 1, 2]))  # a batch computed twice (a worker killed after finishing it)
    store.write_batch(_rows([5, 6]))
    assert store.completed().tolist() == [0, 1, 2, 5, 6]
    assert store.missing().tolist() == [3, 4] + list(range(7, 14))
    assert not [p for p in (tmp_path / "s" / "batches").iterdir() if p.name.startswith(".")]
    table = pd.read_parquet(tmp_path / "s" / "batches")  # pandas opens the store directly
    assert sorted(table["case_index"]) == [0, 1, 2, 5, 6]
    assert list(table.columns) == list(columns("validation"))


def test_a_case_in_two_batch_files_is_an_error_not_counted_twice(tmp_path: Path) -> None:
    store = _open(tmp_path / "s")
    store.write_batch(_rows([0, 1, 2]))
    store.write_batch(_rows([2, 3]))
    with pytest.raises(StoreError, match="cases stored twice: 2"):
        store.completed()


def test_the_lock_refuses_a_live_run_and_takes_over_a_dead_one(tmp_path: Path) -> None:
    store = _open(tmp_path / "s")
    store.lock()
    with pytest.raises(StoreLocked, match=f"pid {os.getpid()}"):
        _open(tmp_path / "s").lock()
    store.unlock()
    dead = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"], capture_output=True, text=True)
    holder = json.loads((tmp_path / "s" / LOCK).read_text()) if (tmp_path / "s" / LOCK).exists() else {}
    assert holder == {}
    (tmp_path / "s" / LOCK).write_text(json.dumps({"host": socket.gethostname(), "pid": int(dead.stdout)}))
    store.lock()  # the process that held it is gone
    assert json.loads((tmp_path / "s" / LOCK).read_text())["pid"] == os.getpid()
    store.unlock()


def test_failures_are_recorded_and_cleared_when_the_batch_is_stored(tmp_path: Path) -> None:
    store = _open(tmp_path / "s")
    store.write_failure([3, 4, 5], "RuntimeError: boom")
    assert [f["error"] for f in store.failures()] == ["RuntimeError: boom"]
    store.write_batch(_rows([3, 4, 5]))
    assert store.failures() == []
    assert np.array_equal(store.missing(), np.array([0, 1, 2] + list(range(6, 14))))


def test_a_batch_is_consecutive_cases_and_its_files_are_readable_by_others(tmp_path: Path) -> None:
    store = _open(tmp_path / "s")
    with pytest.raises(StoreError, match="consecutive case indices"):
        store.write_batch(_rows([0, 2]))
    path = store.write_batch(_rows([7, 8]))
    assert path.name == "cases-0000000007-0000000008.parquet"
    assert path.stat().st_mode & 0o777 == 0o644 and (tmp_path / "s" / "manifest.json").stat().st_mode & 0o777 == 0o644
