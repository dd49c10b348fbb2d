"""A real local cluster: the same results as in-process, resume after an interruption, a killed worker.

Every test asserts the store's end state: each case of the campaign exactly once, with the
results the in-process path gives for the same cases, bit for bit.
"""

from __future__ import annotations

import json
import os
import signal
import sys
from functools import partial
from pathlib import Path
from typing import Any

import cloudpickle
import numpy as np
import pandas as pd
import pytest
from campaign_helpers import tiny_spec

from stabcheck.campaign.cases import drawn_cases
from stabcheck.campaign.engine import Tick, run_campaign
from stabcheck.campaign.spec import CampaignSpec
from stabcheck.campaign.store import Store
from stabcheck.campaign.tasks import CHECK_FIELDS, Work, prepare, result_row, run_batch, slug
from stabcheck.cli.main import main
from stabcheck.validation.checks import CHECK_NAMES
from stabcheck.validation.draw import draw_cases
from stabcheck.validation.runner import validate_many

# the kill hook below runs on the workers, which cannot import this test module
cloudpickle.register_pickle_by_value(sys.modules[__name__])

RESULT_COLUMNS = ["status", "stop_reason", "stop_time", "breach_time", "constants_valid"] + [
    f"check.{slug(n)}.{k}" for n in CHECK_NAMES for k in CHECK_FIELDS]


def _in_process(spec: CampaignSpec, work: Work) -> pd.DataFrame:
    """validate_many on the same cases in this process, in its own default ensembles (batch 16)."""
    assert work.choice is not None
    cases = draw_cases(spec.count, spec.draw.seed, margin=spec.draw.margin, velocity_scale=spec.draw.velocity_scale)
    results = validate_many(work.design, work.choice, cases, spec.simulation)
    return pd.DataFrame([result_row(r) for r in results])[RESULT_COLUMNS]


def _assert_complete_and_equal(store: Store, expected: pd.DataFrame) -> None:
    table = store.table()
    assert table["case_index"].tolist() == list(range(len(expected)))  # every case, exactly once
    assert table["case_id"].is_unique
    pd.testing.assert_frame_equal(table[RESULT_COLUMNS].reset_index(drop=True), expected,
                                  check_exact=True, check_dtype=False)


def test_campaign_results_equal_the_in_process_path_bit_for_bit(tmp_path: Path, client: Any) -> None:
    spec = tiny_spec()
    work = prepare(spec)
    store = Store.open(tmp_path / "s", spec, work.design)
    report = run_campaign(spec, store, client=client, work=work)
    assert report.complete and report.computed == spec.count and report.failed_batches == 0
    expected = _in_process(spec, work)
    assert set(expected["status"]) and expected["check.54.margin"].notna().all()
    _assert_complete_and_equal(store, expected)
    # the stored case is the drawn case (its JSON replays it)
    assert store.table()["case"].iloc[5] == pd.Series([json.dumps(
        drawn_cases(spec, [5])[0].to_dict(), sort_keys=True)]).iloc[0]


def test_resume_after_an_interrupted_run_gives_exactly_the_complete_set(tmp_path: Path, client: Any) -> None:
    spec = tiny_spec(batch=2)
    work = prepare(spec)
    store = Store.open(tmp_path / "s", spec, work.design)

    def stop_after_two(tick: Tick) -> None:
        if tick.computed >= 4:
            raise KeyboardInterrupt  # what Ctrl-C raises in the client

    with pytest.raises(KeyboardInterrupt):
        run_campaign(spec, store, client=client, work=work, progress=stop_after_two)
    partial = store.completed()
    assert 4 <= partial.size < spec.count
    assert not (tmp_path / "s" / "run.lock").exists()
    resumed = Store.open(tmp_path / "s", spec, work.design)
    report = run_campaign(spec, resumed, client=client, work=work)
    assert report.already_done == partial.size and report.computed == spec.count - partial.size
    _assert_complete_and_equal(resumed, _in_process(spec, work))
    again = run_campaign(spec, resumed, client=client, work=work)
    assert again.computed == 0 and again.complete
    runs = resumed.manifest["runs"]  # the interrupted run is on record, with how it ended
    assert [r["end"] for r in runs] == ["KeyboardInterrupt", "finished"]
    assert runs[1]["stored_before"] == partial.size and runs[1]["computed"] == spec.count - partial.size


def kill_worker_once(marker: str, work: Work, indices: list[int]) -> pd.DataFrame:
    """The batch function, except that the first worker to reach case 4 dies there (SIGKILL)."""
    if 4 in indices:
        try:
            fd = os.open(marker, os.O_CREAT | os.O_EXCL | os.O_WRONLY)
        except FileExistsError:
            pass
        else:
            os.close(fd)
            os.kill(os.getpid(), signal.SIGKILL)
    return run_batch(work, indices)


def test_a_worker_killed_mid_run_still_yields_the_complete_set(tmp_path: Path, client: Any) -> None:
    spec = tiny_spec(batch=2)
    work = prepare(spec)
    store = Store.open(tmp_path / "s", spec, work.design)
    marker = tmp_path / "killed"
    report = run_campaign(spec, store, client=client, work=work, task=partial(kill_worker_once, str(marker)))
    assert marker.exists()  # a worker did die mid-batch
    assert report.complete and report.failed_batches == 0
    _assert_complete_and_equal(store, _in_process(spec, work))


def test_cli_refuses_a_mismatched_store_and_summarises_a_complete_one(tmp_path: Path, client: Any,
                                                                      capsys: pytest.CaptureFixture[str]) -> None:
    spec = tiny_spec()
    work = prepare(spec)
    store = Store.open(tmp_path / "s", spec, work.design)
    run_campaign(spec, store, client=client, work=work)
    other = tmp_path / "other.toml"
    other.write_text("kind = 'validation'\nbatch = 3\n[design]\ngains = 'paper'\nmode = 'sharpened'\n"
                     "[draw]\ncount = 14\nseed = 8\n[simulation]\nt_end = 0.05\ndz = 0.1\n")
    assert main(["campaign", "run", str(other), "--store", str(tmp_path / "s"), "--quiet"]) == 2
    assert "differs in: draw.seed" in capsys.readouterr().err
    assert main(["campaign", "status", str(tmp_path / "s"), "--json"]) == 0
    status = json.loads(capsys.readouterr().out)
    assert status["stored"] == 14 and status["complete"] and status["runs"] == 1
    assert main(["campaign", "summary", str(tmp_path / "s"), "--json", "--plots", str(tmp_path / "fig")]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert sum(summary["statuses"].values()) == 14
    for c in summary["checks"]:
        assert c["holds"] + c["undecided"] + c["candidates"] + c["violated"] == c["applicable"]
        assert c["applicable"] + c["not_applicable"] == 14
    table = store.table()
    rel = table["check.54.relative_margin"].to_numpy()
    (c54,) = [c for c in summary["checks"] if c["name"] == "(54)"]
    assert c54["worst_relative_margin"] == float(np.min(rel))
    assert {Path(p).name for p in summary["figures"]} == {"margins.png", "breach_times.png"}
    assert all(Path(p).stat().st_size > 1000 for p in summary["figures"])


def test_tasks_run_one_kernel_thread_and_the_client_keeps_its_own(client: Any) -> None:
    """A task runs the simulator's kernel on one thread; this process's numba setting is untouched."""
    import numba

    from stabcheck.campaign.engine import in_worker, kernel_threads

    before = numba.get_num_threads()
    assert client.submit(in_worker, lambda w, i: kernel_threads(), None, [0], pure=False).result() == 1
    assert numba.get_num_threads() == before and "NUMBA_NUM_THREADS" not in os.environ
    assert set(client.run(lambda: os.environ.get("MALLOC_MMAP_THRESHOLD_")).values()) == {str(32 * 2 ** 20)}
