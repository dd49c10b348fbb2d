"""Campaign throughput: cases per second in-process, on one worker, on every local worker; the engine's overhead.

    python benchmarks/bench_campaign.py                      # 20 s runs, 128 cases per configuration
    python benchmarks/bench_campaign.py --t-end 2 --cases 64

Every number is measured in this run, on this machine, so the ratios compare like with like:

* in-process: :func:`stabcheck.campaign.tasks.run_batch` called directly on batches of
  ``--batch`` cases (validate_many: one ensemble per batch), after one warm-up batch, once
  with the simulator's parallel kernel on one thread (the per-core baseline) and once on
  every core (numba's default: what ``validate --examples`` does today);
* 1 worker, N workers: :func:`stabcheck.campaign.engine.run_campaign` on a LocalCluster of
  that many processes into a fresh store, timed from the first submission to the last
  stored batch (cluster start and kernel warm-up excluded, as in a long campaign).  The
  default 128 cases in batches of 8 give 8 batches per worker on 2 workers, so the tail (the
  last batch running while the other worker has nothing left) is a small part of the run;
  the rate ratio is taken apart into the workers' busy time (each worker's sum of its batches'
  wall time, from the store), their imbalance (the busiest worker against the mean: the tail)
  and the rest (elapsed - busiest worker: the client and scheduler between batches), and the
  client process's own CPU (the scheduler runs in it) per case;
* the engine's per-case overhead: 1/rate(1 worker) - 1/rate(in-process, 1 thread) with the
  same runs, and the same with runs of 10 time steps, where nearly all of a case is overhead;
* the simulation's share: simulate_cases alone on the same cases (CPU time per trajectory),
  against run_batch (simulation + every check).

The load average is printed before and after: on a shared machine the absolute rates move
with the other load, the ratios much less.
"""

from __future__ import annotations

import argparse
import os
import shutil
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

import numba

from stabcheck.campaign.engine import local_cluster, run_campaign
from stabcheck.campaign.spec import parse_spec
from stabcheck.campaign.store import Store
from stabcheck.campaign.tasks import prepare, run_batch
from stabcheck.campaign.cases import drawn_cases
from stabcheck.validation.simulation import simulate_cases


def _spec(t_end: float, cases: int, batch: int, dt: float, dz: float):  # type: ignore[no-untyped-def]
    return parse_spec({"kind": "validation", "batch": batch, "design": {"gains": "paper", "mode": "sharpened"},
                       "draw": {"count": cases, "seed": 0}, "simulation": {"t_end": t_end, "dt": dt, "dz": dz}})


def in_process(spec, work) -> tuple[float, float]:  # type: ignore[no-untyped-def]
    """Cases per second of run_batch called in this process, and its CPU seconds per case."""
    run_batch(work, [0])  # warm-up: kernels loaded
    start, cpu = time.perf_counter(), time.process_time()
    for first in range(0, spec.count, spec.batch):
        run_batch(work, list(range(first, min(spec.count, first + spec.batch))))
    return spec.count / (time.perf_counter() - start), (time.process_time() - cpu) / spec.count


def simulation_only(spec, work) -> float:  # type: ignore[no-untyped-def]
    """CPU seconds per trajectory of simulate_cases alone (the same cases, the same ensembles)."""
    start = time.process_time()
    for first in range(0, spec.count, spec.batch):
        simulate_cases(work.design, drawn_cases(spec, range(first, min(spec.count, first + spec.batch))),
                       spec.simulation)
    return (time.process_time() - start) / spec.count


@dataclass(frozen=True)
class ClusterRun:
    """One run_campaign on a LocalCluster: its rate and where its elapsed time went."""

    rate: float
    cpu_per_case: float
    elapsed: float
    busy: tuple[float, ...]  # per worker: the sum of its batches' wall time
    client_cpu: float  # the client process (with the scheduler in it), CPU seconds over the run
    cases: int

    @property
    def imbalance(self) -> float:
        """The busiest worker's busy time over the mean (1: no tail)."""
        return max(self.busy) / (sum(self.busy) / len(self.busy))

    @property
    def between_batches(self) -> float:
        """Elapsed time not spent in the busiest worker's batches [s]."""
        return self.elapsed - max(self.busy)


def on_cluster(spec, work, workers: int) -> ClusterRun:  # type: ignore[no-untyped-def]
    """run_campaign on a LocalCluster of ``workers`` processes (start excluded), taken apart."""
    folder = Path(tempfile.mkdtemp(prefix="bench-campaign-"))
    try:
        from distributed import Client

        with local_cluster(workers) as cluster, Client(cluster) as client:
            store = Store.open(folder / "store", spec, work.design)
            cpu = time.process_time()
            report = run_campaign(spec, store, client=client, work=work)
            client_cpu = time.process_time() - cpu
        assert report.complete, report
        table = store.table()
        busy = table.groupby("worker")["seconds"].sum()
        return ClusterRun(report.rate, float(table["cpu_seconds"].mean()), report.elapsed,
                          tuple(float(b) for b in busy), client_cpu, spec.count)
    finally:
        shutil.rmtree(folder, ignore_errors=True)


def wall_per_cpu(run: ClusterRun) -> float:
    """The workers' wall seconds per CPU second inside their batches (1: never descheduled)."""
    return sum(run.busy) / (run.cpu_per_case * run.cases)


def describe(run: ClusterRun, workers: int) -> str:
    busy = ", ".join(f"{b:.1f}" for b in run.busy)
    return (f"      elapsed {run.elapsed:.1f} s: workers busy {busy} s (imbalance {run.imbalance:.3f}), "
            f"{run.between_batches:.1f} s beyond the busiest worker; client + scheduler CPU "
            f"{1e3 * run.client_cpu / run.cases:.1f} ms per case ({100 * run.client_cpu / run.elapsed:.0f} % of "
            f"one core)")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--t-end", type=float, default=20.0, help="horizon of each run [s] (default 20)")
    parser.add_argument("--cases", type=int, default=128, help="cases per configuration (default 128)")
    parser.add_argument("--batch", type=int, default=8, help="cases per task (default 8)")
    parser.add_argument("--dt", type=float, default=1e-4)
    parser.add_argument("--dz", type=float, default=0.05)
    args = parser.parse_args()
    cores = max(1, len(os.sched_getaffinity(0)))
    print(f"load average before: {os.getloadavg()[0]:.2f} on {cores} cores")
    spec = _spec(args.t_end, args.cases, args.batch, args.dt, args.dz)
    work = prepare(spec)
    all_threads = numba.get_num_threads()
    numba.set_num_threads(1)
    rate0, cpu0 = in_process(spec, work)
    cpu_sim = simulation_only(spec, work)
    numba.set_num_threads(all_threads)
    rate_threads, _ = in_process(spec, work)
    print(f"runs of {args.t_end:g} s (dt {args.dt:g}, dz {args.dz:g}), {args.cases} cases, batches of {args.batch}")
    print("                         rate         CPU per case (process time: what the load does not change)")
    print(f"  in-process, 1 thread  {rate0:7.3f} cases/s  {1e3 * cpu0:7.1f} ms (simulation + checks)")
    print(f"  in-process, {all_threads} threads {rate_threads:7.3f} cases/s  "
          f"(ratio to 1 thread {rate_threads / rate0:.3f}: numba "
          "threads over the ensemble, the checks serial)")
    print(f"  simulation alone      {1 / cpu_sim:7.3f} traj/s   {1e3 * cpu_sim:7.1f} ms per trajectory "
          f"({100 * cpu_sim / cpu0:.0f} % of a case)")
    one = on_cluster(spec, work, 1)
    rate1, cpu1 = one.rate, one.cpu_per_case
    print(f"  1 worker              {rate1:7.3f} cases/s  {1e3 * cpu1:7.1f} ms (rate ratio to in-process 1 thread "
          f"{rate1 / rate0:.3f}, CPU ratio {cpu1 / cpu0:.3f})")
    print(describe(one, 1))
    if cores > 1:
        many = on_cluster(spec, work, cores)
        rate_n, cpu_n = many.rate, many.cpu_per_case
        per_worker = -(-spec.count // spec.batch) / cores
        print(f"  {cores} workers             {rate_n:7.3f} cases/s  {1e3 * cpu_n:7.1f} ms (rate ratio to 1 worker "
              f"{rate_n / rate1:.3f}, ideal {cores}, target 1.7: {'met' if rate_n / rate1 >= 1.7 else 'NOT met'}; "
              f"CPU ratio {cpu_n / cpu1:.3f}, ideal 1; {per_worker:.1f} batches per worker)")
        print(describe(many, cores))
        print(f"      the ratio taken apart: {cores} x (CPU per case 1 worker / {cores} workers "
              f"{cpu1 / cpu_n:.3f}) x (1 / imbalance {1 / many.imbalance:.3f}) x (busy share of elapsed, "
              f"{cores} workers {max(many.busy) / many.elapsed:.3f} against 1 worker "
              f"{max(one.busy) / one.elapsed:.3f}) x (wall per CPU second in a batch, 1 worker against "
              f"{cores}: {wall_per_cpu(one) / wall_per_cpu(many):.3f}; in the batches, 1 worker "
              f"{wall_per_cpu(one):.3f}, {cores} workers {wall_per_cpu(many):.3f} wall s per CPU s)")
    print(f"  engine overhead       {1e3 * (1 / rate1 - 1 / rate0):7.2f} ms wall per case at these runs")
    numba.set_num_threads(1)
    tiny = _spec(10 * args.dt, max(args.cases, 64), args.batch, args.dt, args.dz)
    tiny_work = prepare(tiny, work.design)
    (t0, _), t1 = in_process(tiny, tiny_work), on_cluster(tiny, tiny_work, 1).rate
    print(f"  runs of 10 steps:     in-process {t0:.1f} cases/s, 1 worker {t1:.1f} cases/s: engine overhead "
          f"{1e3 * (1 / t1 - 1 / t0):.2f} ms per case ({1e3 * (1 / t1 - 1 / t0) * args.batch:.1f} ms per task)")
    print(f"load average after: {os.getloadavg()[0]:.2f}")


if __name__ == "__main__":
    main()
