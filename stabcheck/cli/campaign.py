"""``python -m stabcheck campaign run|status|summary``: campaigns on Dask into a resumable store."""

from __future__ import annotations

import argparse
import json
import math
import signal
import sys
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import replace
from typing import Any

from stabcheck.campaign.engine import RunReport, Tick, run_campaign
from stabcheck.campaign.spec import SpecError, load_spec
from stabcheck.campaign.store import Store
from stabcheck.campaign.summary import CampaignSummary, StoreStatus, store_status, summarise
from stabcheck.campaign.tasks import prepare
from stabcheck.cli.common import EXIT_FAIL, EXIT_OK, CommandError, format_number, overrides_from, print_json
from stabcheck.cli.progress import Progress
from stabcheck.files import check_output_dir
from stabcheck.report.campaign_figures import plot_campaign

EXAMPLES = """\
examples:
  python -m stabcheck campaign run spec.toml --store runs/paper       on a local cluster (all cores)
  python -m stabcheck campaign run spec.toml --store runs/paper       again: resumes, skips stored cases
  python -m stabcheck campaign run spec.toml --store runs/paper --count 100000   extend the same draw
  python -m stabcheck campaign run spec.toml --store runs/k1 --set k1=1.5        a design override
  python -m stabcheck campaign run spec.toml --store runs/paper --scheduler tcp://10.0.0.5:8786
  python -m stabcheck campaign status runs/paper --json
  python -m stabcheck campaign summary runs/paper --plots figures/

A spec (TOML) names the kind (validation | perturbation | gain-map | falsification), the
design, the draw, the simulator settings and the batch size; docs/campaigns.md has one of
each kind.  The store is a folder of parquet files, one per finished batch, written
atomically: pandas.read_parquet("runs/paper/batches") opens it.  Ctrl-C or a killed job
loses at most the batches in flight; the same command resumes.  A spec whose identity
(design, mode, seed, settings) differs from the store's is refused, naming the keys.
exit status: run: 0 every case stored, 1 some batch failed (rerun to retry it), 2 bad input
(a malformed spec, a mismatched store), 130 interrupted; status and summary: 0, or 2
"""


def register(sub: Any, common_parser: Any) -> None:
    parser = sub.add_parser(
        "campaign", help="run validation, perturbation, gain-map or falsification campaigns on Dask",
        description="Campaigns of thousands of cases on a Dask cluster (a local one by default), stored "
                    "batch by batch in a resumable parquet store.",
        epilog=EXAMPLES, formatter_class=argparse.RawDescriptionHelpFormatter)
    actions = parser.add_subparsers(dest="action", metavar="ACTION", required=True)
    run = actions.add_parser("run", help="compute the missing cases",
                             description="Compute every case of SPEC that the store lacks.", epilog=EXAMPLES,
                             formatter_class=argparse.RawDescriptionHelpFormatter)
    run.add_argument("spec", metavar="SPEC.toml", help="the campaign spec (the design is its [design] table)")
    run.add_argument("--set", dest="overrides", action="append", default=[], metavar="NAME=VALUE",
                     help="override one design parameter of the spec (s c m T M D kappa k1 k2 k3 k4 uM B omega_x); "
                          "repeatable; part of the campaign's identity")
    run.add_argument("--json", action="store_true", help="print the run's report as one JSON object")
    run.add_argument("--quiet", action="store_true", help="no progress display")
    run.add_argument("--debug", action="store_true", help="on an unexpected error, print the traceback")
    run.add_argument("--store", required=True, metavar="DIR", help="the store folder (made, or resumed)")
    engine = run.add_mutually_exclusive_group()
    engine.add_argument("--workers", type=int, metavar="N",
                        help="worker processes of the local cluster (default: the usable cores)")
    engine.add_argument("--scheduler", metavar="ADDRESS",
                        help="attach to a running Dask scheduler (tcp://host:8786) instead of a local cluster")
    run.add_argument("--count", type=int, metavar="N", help="the number of cases (extends the spec's draw)")
    run.add_argument("--batch", type=int, metavar="N", help="cases per task (overrides the spec's batch)")
    for name, helptext in (("status", "how far a campaign is"), ("summary", "tables and figures of a store")):
        p = actions.add_parser(name, help=helptext, description=helptext.capitalize() + ".", epilog=EXAMPLES,
                               formatter_class=argparse.RawDescriptionHelpFormatter)
        p.add_argument("store", metavar="DIR", help="the store folder")
        p.add_argument("--json", action="store_true", help="print one JSON object instead of tables")
        p.add_argument("--debug", action="store_true", help="on an unexpected error, print the traceback")
        if name == "summary":
            p.add_argument("--plots", metavar="DIR", help="write margins.png, breach_times.png (map.png) here")


def run(args: argparse.Namespace) -> int:
    if args.action == "run":
        return _run(args)
    store = Store.read(args.store)
    if args.action == "status":
        status = store_status(store)
        if args.json:
            print_json(status.to_dict())
        else:
            print(render_status(status))
        return EXIT_OK
    if args.plots is not None:
        check_output_dir(args.plots, "--plots")
    summary = summarise(store)
    written = [] if args.plots is None else plot_campaign(summary, args.plots)
    if args.json:
        print_json({**summary.to_dict(), "figures": [str(p) for p in written]})
    else:
        print(render_summary(summary))
        for p in written:
            print(f"wrote {p}")
    return EXIT_OK


@contextmanager
def _sigterm_as_interrupt() -> Iterator[None]:
    """SIGTERM (a batch system's time limit) ends the run like Ctrl-C: the lock released, stored batches kept."""
    def handler(signum: int, frame: Any) -> None:
        raise KeyboardInterrupt

    try:
        previous = signal.signal(signal.SIGTERM, handler)
    except ValueError:  # not the main thread
        yield
        return
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)


def _run(args: argparse.Namespace) -> int:
    if args.workers is not None and args.workers < 1:
        raise CommandError(f"--workers must be a positive integer, got {args.workers}")
    spec = load_spec(args.spec)
    if args.overrides:
        spec = spec.with_overrides(overrides_from(args))
    if args.count is not None:
        if args.count < 1:
            raise SpecError(f"--count must be a positive integer, got {args.count}")
        spec = spec.with_count(args.count)
    if args.batch is not None:
        if args.batch < 1:
            raise SpecError(f"--batch must be a positive integer, got {args.batch}")
        spec = replace(spec, batch=args.batch)
    design = spec.resolved_design()
    store = Store.open(args.store, spec, design)  # a mismatched store is refused before any work
    work = prepare(spec, design)
    bar = Progress("campaign", enabled=not args.quiet)
    todo = int(store.missing().size)

    def progress(tick: Tick) -> None:
        left = todo - tick.computed
        eta = left / tick.rate if tick.rate > 0 else math.nan
        bar(tick.computed, todo, detail=f"{tick.done}/{tick.total} stored, {tick.rate:.2f} cases/s, "
                                        f"ETA {eta:.0f} s, {tick.failed_batches} failed batches")

    def info(text: str) -> None:
        if not args.quiet:
            print(f"stabcheck: {text}", file=sys.stderr)

    info(f"campaign {work.identity} ({spec.kind}): {spec.count} cases, {spec.count - todo} stored, {todo} to do, "
         f"batches of {spec.batch}; store {args.store}")
    try:
        with _sigterm_as_interrupt():
            report = run_campaign(spec, store, scheduler=args.scheduler, workers=args.workers, work=work,
                                  progress=progress, info=info)
    except KeyboardInterrupt:
        bar.close()
        stored = store_status(store).stored
        print(f"stabcheck: campaign interrupted with {stored} of {spec.count} cases stored; the same command "
              "resumes", file=sys.stderr)
        raise
    bar.close()
    if args.json:
        print_json(report.to_dict())
    else:
        print(render_report(report))
    return EXIT_OK if report.complete else EXIT_FAIL


def render_report(report: RunReport) -> str:
    lines = [f"campaign {report.identity}: {report.already_done + report.computed} of {report.total} cases stored "
             f"({report.already_done} before this run, {report.computed} computed in {report.elapsed:.1f} s, "
             f"{report.rate:.2f} cases/s on {report.workers} workers)"]
    lines += [f"note: {n}" for n in report.notes]
    for text in report.failures:
        lines.append(f"failed batch: {text}")
    if report.failed_batches:
        lines.append("the failed batches are not stored; rerun the same command to retry them")
    return "\n".join(lines)


def render_status(status: StoreStatus) -> str:
    lines = [f"campaign {status.identity} ({status.kind}), stabcheck {status.package_version}",
             f"cases: {status.stored} of {status.total} stored, {status.missing} missing"
             + (" (complete)" if status.complete else ""),
             f"runs so far: {status.runs}; failed batches on record: {status.failed_batches}"]
    if status.running is not None:
        lines.append(f"a run holds the store's lock: host {status.running.get('host')}, pid "
                     f"{status.running.get('pid')}, since {status.running.get('started')}")
    lines.append("spec: " + json.dumps(status.spec, sort_keys=True))
    return "\n".join(lines)


def render_summary(summary: CampaignSummary) -> str:
    st = summary.status
    lines = [render_status(st).split("\nspec:")[0], ""]
    if summary.table.empty:
        lines.append("no case stored yet")
        return "\n".join(lines)
    lines.append("cases by status: " + ", ".join(f"{k} {v}" for k, v in summary.statuses.items()))
    lines.append("runs by stop reason: " + ", ".join(f"{k} {v}" for k, v in summary.stop_reasons.items()))
    b = summary.breach
    lines.append(f"constraint breached (|p(s,t)| >= B): {b.breached} of {b.runs} runs ({100 * b.fraction:.1f} %); "
                 f"breach time min {format_number(b.earliest, 4)} s, median {format_number(b.median, 4)} s, "
                 f"max {format_number(b.latest, 4)} s")
    if summary.wall_seconds_per_case is not None:
        cpu = None if summary.cpu_seconds_per_case is None else summary.cpu_seconds_per_case * 1e3
        lines.append(f"worker time per case: {format_number(cpu, 4)} "
                     f"ms CPU, {summary.wall_seconds_per_case * 1e3:.1f} ms wall")
    lines.append("")
    lines.append(f"{'check':<13} {'applic.':>7} {'holds':>6} {'undec.':>6} {'cand.':>6} {'min rel.':>10} "
                 f"{'q1%':>10} {'q5%':>10} {'median':>10}  worst case")
    for c in summary.checks:
        if not c.applicable:
            lines.append(f"{c.name:<13} {'-':>7}  not applicable in {c.not_applicable} cases")
            continue
        q = c.quantiles
        lines.append(f"{c.name:<13} {c.applicable:>7} {c.holds:>6} {c.undecided:>6} {c.candidates:>6} "
                     + "".join(f"{format_number(x, 4):>10} " for x in (c.worst_relative_margin, *q))
                     + f" {c.worst_case_id}")
    lines.append("(cand.: a violation beyond the error estimate on the unrefined run; replay its case with "
                 "validate --replay to refine it)")
    extra = summary.extra
    if "falsification" in extra:
        f = extra["falsification"]
        lines.append(f"falsification: {f['searches']} searches; smallest relative margin "
                     f"{format_number(f['worst_margin'], 4)} "
                     f"in {f['worst_check']} (case {f['worst_case_id']}, seed {f['worst_seed']})")
    if "feasible_members" in extra:
        lines.append(f"perturbation: the conditions are feasible (certified) for {extra['feasible_members']} of "
                     f"{len(summary.table)} members")
    if "map" in extra:
        pts = extra["map"]["points"]
        lines.append(f"gain map over {extra['map']['x']}" + (f", {extra['map']['y']}" if extra["map"]["y"] else "")
                     + f": {sum(1 for p in pts if p['feasible'])} of {len(pts)} points feasible (certified), "
                     f"{sum(1 for p in pts if p['breach_time'] is not None)} runs breached")
    return "\n".join(lines)
