"""The engine: the cases a store still lacks, in batches, on a Dask cluster; each result stored as it lands.

:func:`run_campaign` works out the missing case indices (:meth:`Store.missing`), cuts them
into batches of ``spec.batch`` consecutive indices, and keeps a bounded window of batches
in flight on the cluster (``IN_FLIGHT_PER_WORKER`` per worker thread, so that a
10^6-case campaign is never 10^5 futures at once); each batch that finishes is written to
the store by the client, at once.  What can be lost:

* a worker killed mid-batch: nothing.  The scheduler reruns its batches elsewhere (Dask's
  ``allowed-failures``); a batch that kills workers that often is recorded as a failure
  (``failures/``) and done again by the next run;
* the client killed (Ctrl-C, kill -9, the job's time limit): the batches in flight.
  Every finished batch is already a file; the next ``campaign run`` on the store does the
  rest.

The cluster: a ``LocalCluster`` of worker processes (one thread each, and the environment
of :data:`WORKER_PRE_SPAWN_ENVIRONMENT`, glibc's mmap threshold that Dask's memory trimming
would freeze; every task runs the simulator's parallel kernel on :data:`KERNEL_THREADS` thread;
processes keep one batch's memory from another's) sized to the machine by default, or an existing scheduler at an
address (``dask scheduler`` / ``dask worker``, dask-jobqueue, Kubernetes).  A worker
plugin (:func:`_warm_plugin`) loads the compiled kernels once per worker, when it joins
(numba's on-disk cache makes that a load, not a compilation), not once per task; the
shared :class:`~stabcheck.campaign.tasks.Work` is sent to every worker once.
"""

from __future__ import annotations

import os
import time
import uuid
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

from stabcheck.campaign.spec import CampaignSpec
from stabcheck.campaign.store import Store
from stabcheck.campaign.tasks import Work, prepare, run_batch
from stabcheck.model.params import PAPER_GAINS, PAPER_PLANT, Design
from stabcheck.validation.cases import paper_case
from stabcheck.validation.simulation import RunSettings, simulate_cases

if TYPE_CHECKING:
    from distributed import Client, LocalCluster

__all__ = ["RunReport", "Tick", "run_campaign", "batches", "local_cluster", "IN_FLIGHT_PER_WORKER",
           "KERNEL_THREADS", "WORKER_PRE_SPAWN_ENVIRONMENT", "kernel_threads", "in_worker", "warm_kernels"]

#: batches queued per worker thread (enough that no worker idles between two results)
IN_FLIGHT_PER_WORKER = 3


@dataclass(frozen=True)
class Tick:
    """Progress after each stored batch: counts of this campaign, the rate of this run, failures."""

    done: int
    total: int
    computed: int
    failed_batches: int
    elapsed: float

    @property
    def rate(self) -> float:
        """Cases per second stored by this run."""
        return self.computed / self.elapsed if self.elapsed > 0 else 0.0


@dataclass(frozen=True)
class RunReport:
    """What one ``campaign run`` did."""

    total: int
    already_done: int
    computed: int
    failed_batches: int
    failures: tuple[str, ...]
    elapsed: float
    workers: int
    dashboard: str | None
    identity: str
    notes: tuple[str, ...] = field(default=())

    @property
    def complete(self) -> bool:
        return self.already_done + self.computed == self.total

    @property
    def rate(self) -> float:
        return self.computed / self.elapsed if self.elapsed > 0 else 0.0

    def to_dict(self) -> dict[str, Any]:
        return {"total": self.total, "already_done": self.already_done, "computed": self.computed,
                "complete": self.complete, "failed_batches": self.failed_batches, "failures": list(self.failures),
                "elapsed_s": self.elapsed, "cases_per_s": self.rate, "workers": self.workers,
                "dashboard": self.dashboard, "identity": self.identity, "notes": list(self.notes)}


def batches(indices: Sequence[int] | np.ndarray, size: int) -> list[list[int]]:
    """Cut sorted indices into batches of at most ``size``, each of consecutive indices."""
    out: list[list[int]] = []
    current: list[int] = []
    for i in (int(x) for x in indices):
        if current and (len(current) == size or i != current[-1] + 1):
            out.append(current)
            current = []
        current.append(i)
    if current:
        out.append(current)
    return out


def warm_kernels() -> None:
    """One tiny ensemble run, so the compiled kernels are loaded before the first task."""
    design = Design(PAPER_PLANT, PAPER_GAINS)
    simulate_cases(design, [paper_case()], RunSettings(t_end=2e-3, dt=1e-4, dz=0.25, store_every=1))


#: the name the warm-up plugin is registered under (registering again replaces it)
WARM_PLUGIN = "stabcheck-warm-kernels"


def _warm_plugin() -> Any:
    """A worker plugin that loads the compiled kernels on every worker that joins (also a replacement)."""
    from distributed import WorkerPlugin  # deferred on purpose: every command imports the CLI, few use Dask

    class WarmKernels(WorkerPlugin):
        name = WARM_PLUGIN

        def setup(self, worker: Any) -> None:
            warm_kernels()

    return WarmKernels()


#: threads of the simulator's parallel ensemble kernel per task (numba's default, every core in every
#: worker process, oversubscribes the machine: measured, 2 workers on 2 cores were 0.73x one worker).
#: Set in the thread that runs the task (numba's setting is per thread), not through
#: NUMBA_NUM_THREADS: Dask writes a worker's start-up environment into the client's own, where it
#: would clash with the client's numba
KERNEL_THREADS = 1
#: environment set before a local worker process starts (Dask's pre-spawn environment, which Dask
#: also leaves in the client's own environment: only what the client ignores goes here).  Dask sets
#: MALLOC_TRIM_THRESHOLD_, which freezes glibc's mmap threshold at 128 KiB: every large numpy
#: temporary of the checks is then a fresh mmap (measured: +50 % CPU per case); a 32 MiB threshold
#: gives the speed of a plain process back (glibc reads it once, at a process's start)
WORKER_PRE_SPAWN_ENVIRONMENT = {"MALLOC_MMAP_THRESHOLD_": 32 * 2 ** 20}


def local_cluster(workers: int | None = None) -> LocalCluster:
    """A LocalCluster of ``workers`` processes (default: the usable cores), one thread each."""
    import dask  # deferred on purpose (see _warm_plugin)
    from distributed import LocalCluster

    n = workers if workers is not None else max(1, len(os.sched_getaffinity(0)))
    pre_spawn = {f"distributed.nanny.pre-spawn-environ.{k}": v for k, v in WORKER_PRE_SPAWN_ENVIRONMENT.items()}
    with dask.config.set(pre_spawn):
        return LocalCluster(n_workers=n, threads_per_worker=1, processes=True, dashboard_address=":0",
                            silence_logs=40)


@contextmanager
def _client(scheduler: str | None, workers: int | None, client: Client | None) -> Iterator[Client]:
    from distributed import Client  # deferred on purpose (see _warm_plugin)

    if client is not None:
        yield client
        return
    if scheduler is not None:
        with Client(scheduler, timeout=30) as c:
            yield c
        return
    with local_cluster(workers) as cluster, Client(cluster) as c:
        yield c


def _as_completed() -> Any:
    from distributed import as_completed  # deferred on purpose (see _warm_plugin)

    return as_completed()


def kernel_threads() -> int:
    """The number of threads the simulator's parallel ensemble kernel uses in this thread."""
    import numba  # deferred on purpose: asked in the workers only

    return int(numba.get_num_threads())


def in_worker(task: Callable[[Work, list[int]], Any], work: Work, indices: list[int]) -> Any:
    """Run ``task`` with :data:`KERNEL_THREADS` kernel threads (the function a worker is sent)."""
    import numba  # deferred on purpose (see kernel_threads)

    numba.set_num_threads(min(KERNEL_THREADS, numba.get_num_threads()))
    return task(work, indices)


def _threads(client: Client) -> int:
    return max(1, sum(client.nthreads().values()))


def run_campaign(spec: CampaignSpec, store: Store, *, scheduler: str | None = None, workers: int | None = None,
                 client: Client | None = None, work: Work | None = None,
                 progress: Callable[[Tick], None] | None = None,
                 info: Callable[[str], None] | None = None,
                 task: Callable[[Work, list[int]], Any] = run_batch) -> RunReport:
    """Compute every case the store lacks (module docstring); returns what this run did.

    ``client`` uses an existing Dask client (else ``scheduler``, else a local cluster of
    ``workers``); ``progress`` is called after every stored batch, ``info`` with one-line
    messages (the dashboard address); ``task`` is the batch function (tests wrap it).
    """
    work = prepare(spec) if work is None else work
    total = int(store.manifest["count"])
    todo = store.missing()
    already = total - int(todo.size)
    start = time.monotonic()
    computed = failed = 0
    errors: list[str] = []
    dashboard: str | None = None
    nworkers = 0
    store.lock()
    run_number: int | None = None
    try:
        if todo.size == 0:
            return RunReport(total, already, 0, 0, (), 0.0, 0, None, work.identity,
                             ("every case was already stored",))
        with _client(scheduler, workers, client) as c:
            c.register_plugin(_warm_plugin(), name=WARM_PLUGIN)
            dashboard = c.dashboard_link
            nworkers = len(c.nthreads())
            if info is not None:
                info(f"Dask: {nworkers} workers, {_threads(c)} threads, {KERNEL_THREADS} simulator-kernel thread "
                     f"per task; dashboard {dashboard}")
            run_number = store.record_run({"stored_before": already, "workers": nworkers,
                                           "scheduler": scheduler or ("given client" if client else "local")})
            shared = c.scatter(work, broadcast=True, hash=False)
            start = time.monotonic()  # the rate counts computing, not the cluster's start
            pending = iter(batches(todo, spec.batch))
            run_token = uuid.uuid4().hex[:8]  # keys unique per run: a key cancelled by an interrupted run is not reused
            window = IN_FLIGHT_PER_WORKER * _threads(c)
            flight: dict[Any, list[int]] = {}
            queue = _as_completed()

            def submit(n: int) -> None:
                for chunk in pending:
                    key = f"stabcheck-{work.identity}-{run_token}-{chunk[0]}-{chunk[-1]}"
                    fut = c.submit(in_worker, task, shared, chunk, key=key, pure=False)
                    flight[fut] = chunk
                    queue.add(fut)
                    n -= 1
                    if n <= 0:
                        return

            submit(window)
            try:
                for fut in queue:
                    chunk = flight.pop(fut)
                    if fut.status == "finished":
                        store.write_batch(fut.result())
                        computed += len(chunk)
                    else:
                        failed += 1
                        exc = fut.exception() if fut.status == "error" else None
                        text = f"cases {chunk[0]}-{chunk[-1]}: " + (
                            f"{type(exc).__name__}: {exc}" if exc is not None else f"the task was {fut.status}")
                        errors.append(text)
                        store.write_failure(chunk, text)
                    fut.release()
                    submit(1)
                    if progress is not None:
                        progress(Tick(already + computed, total, computed, failed, time.monotonic() - start))
            finally:
                for fut in flight:
                    fut.cancel()
        elapsed = time.monotonic() - start
        report = RunReport(total, already, computed, failed, tuple(errors), elapsed, nworkers, dashboard,
                           work.identity)
        store.finish_run(run_number, {"computed": computed, "failed_batches": failed, "elapsed_s": elapsed,
                                      "complete": report.complete, "end": "finished"})
        return report
    except BaseException as exc:
        if run_number is not None:
            store.finish_run(run_number, {"end": f"{type(exc).__name__}", "computed": computed})
        raise
    finally:
        store.unlock()
