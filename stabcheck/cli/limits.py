"""Limits of the simulation commands, checked before any work: values, counts, memory and time.

Every run option of ``simulate`` and ``converge`` has a finite, physical range
(:data:`RANGES`, :data:`COUNTS`), and the memory and time of the whole command are
estimated from dt, t_end, dz, store_every and the number of runs before anything is
allocated (:func:`estimate`).  Above :data:`DEFAULT_MAX_MEMORY_GIB` GiB or
:data:`DEFAULT_MAX_HOURS` hours the command is refused with the estimate and the flag
that lifts the cap (``--max-memory``, ``--max-hours``).

The estimate is an upper-bound model of the simulator's allocations: per time step
the time levels, the disturbance samples and the level indices (8 bytes each), per
stored level the field p and p_t on every node and the recorded signals (8 bytes
each); the time model is a conservative per-step cost plus a per-node cost of the
compiled kernel (:data:`SECONDS_PER_STEP`, :data:`SECONDS_PER_NODE_STEP`: about twice
the 4.6 us per step measured at 81 nodes on a loaded 2-core machine, so that the time cap
errs on the side of running).
"""

from __future__ import annotations

import argparse
import math
from dataclasses import dataclass

from stabcheck.cli.common import CommandError
from stabcheck.model.params import NUSSBAUM_RATE, to_fraction

__all__ = ["RANGES", "COUNTS", "Estimate", "estimate", "check_run_options", "check_budget",
           "add_budget_options", "DEFAULT_MAX_MEMORY_GIB", "DEFAULT_MAX_HOURS"]

#: allowed (low, high, low inclusive) of the run options (seconds, metres, state units)
RANGES: dict[str, tuple[float, float, bool]] = {
    "t_end": (0.0, 1e4, False),
    "dt": (1e-9, 1e-1, True),
    "dz": (1e-4, 1e3, True),
    "x0": (-1e6, 1e6, True),
    "ub0": (-1e6, 1e6, True),
    "p0_slope": (-1e3, 1e3, True),
}
#: allowed (low, high) of the count options
COUNTS: dict[str, tuple[int, int]] = {"store_every": (1, 10**9), "levels": (2, 6), "perturb": (0, 1000)}

DEFAULT_MAX_MEMORY_GIB = 8.0
DEFAULT_MAX_HOURS = 2.0
#: bytes allocated per time step (time levels, disturbance samples, level indices)
BYTES_PER_STEP = 24
#: signals recorded per stored level, besides p and p_t on every node (with margin)
SIGNALS_PER_LEVEL = 40
#: conservative cost model of one run (seconds): per step, and per node and step
SECONDS_PER_STEP = 5e-6
SECONDS_PER_NODE_STEP = 1e-7
#: the same for a macro step of the fast-Nussbaum method (sim.fast: the cycle means at every step):
#: about twice the 42-46 us per step measured at 21 and 41 nodes on a loaded 2-core machine
SECONDS_PER_FAST_STEP = 1e-4


def _flag(name: str) -> str:
    return "--" + name.replace("_", "-")


def _check_value(name: str, value: float | None) -> None:
    if value is None:
        return
    low, high, inclusive = RANGES[name]
    inside = (low <= value if inclusive else low < value) and value <= high
    if not (math.isfinite(value) and inside):
        bracket = "[" if inclusive else "("
        raise CommandError(f"{_flag(name)} = {value!r} is outside the allowed range {bracket}{low:g}, {high:g}]")


def _check_count(name: str, value: int | None) -> None:
    if value is None:
        return
    low, high = COUNTS[name]
    if not low <= value <= high:
        raise CommandError(f"{_flag(name)} = {value!r} is outside the allowed range {low}..{high}")


def check_run_options(args: argparse.Namespace) -> None:
    """Check every run option of ``simulate``/``converge`` against its range (exit 2 on failure)."""
    for name in RANGES:
        _check_value(name, getattr(args, name, None))
    for name in COUNTS:
        _check_count(name, getattr(args, name, None))
    omega_x = getattr(args, "omega_x", None)
    if omega_x is not None:
        if not (math.isfinite(omega_x) and omega_x > 0 and NUSSBAUM_RATE.contains(to_fraction("omega_x", omega_x))):
            raise CommandError(f"--omega-x = {omega_x!r} is outside the allowed range "
                               f"{NUSSBAUM_RATE.describe()} (the Nussbaum gain of (25))")
    if args.dt > args.t_end:
        raise CommandError(f"--dt = {args.dt:g} is longer than the horizon --t-end = {args.t_end:g}")
    if getattr(args, "store_every", None) is not None:
        steps = int(round(args.t_end / args.dt))
        if args.store_every > steps:
            raise CommandError(f"--store-every = {args.store_every} exceeds the run's {steps} steps "
                               "(at most one stored level would remain)")


@dataclass(frozen=True)
class Estimate:
    """Memory (bytes, the largest single run) and time (seconds, all runs) of a command."""

    memory_bytes: float
    seconds: float
    runs: int

    def describe(self) -> str:
        return (f"{self.runs} run(s), about {self.memory_bytes / 2**30:.3g} GiB for the largest and "
                f"{self.seconds / 3600:.3g} h in all")


def estimate(*, t_end: float, dt: float, dz: float, s: float, store_every: int | None = None,
             sample_interval: float | None = None,
             runs: tuple[tuple[float, float], ...] = ((1.0, 1.0),),
             fast_runs: tuple[tuple[float, float], ...] = ()) -> Estimate:
    """Estimate a command of several runs, each given as (dt factor, dz factor) of the base run.

    A run at ``dt * a`` and ``dz * b`` has ``t_end / (dt a)`` steps and ``s / (dz b) + 1`` nodes;
    it stores every ``store_every``-th level, or (a convergence study) one level every
    ``sample_interval`` seconds whatever its step.  ``fast_runs`` are runs of the fast-Nussbaum
    method (:data:`SECONDS_PER_FAST_STEP` per step besides the string's cost).
    """
    if (store_every is None) == (sample_interval is None):
        raise ValueError("give store_every or sample_interval")
    memory = 0.0
    seconds = 0.0
    interval = 1.0 if sample_interval is None else sample_interval
    for j, (a, b) in enumerate(runs + fast_runs):
        steps = t_end / (dt * a)
        nodes = s / (dz * b) + 1
        stored = (steps / store_every if store_every is not None else t_end / interval) + 1
        memory = max(memory, BYTES_PER_STEP * steps + 8.0 * stored * (2 * nodes + SIGNALS_PER_LEVEL))
        per_step = SECONDS_PER_STEP + SECONDS_PER_NODE_STEP * nodes
        seconds += steps * (per_step + (SECONDS_PER_FAST_STEP if j >= len(runs) else 0.0))
    return Estimate(memory, seconds, len(runs) + len(fast_runs))


def add_budget_options(parser: argparse.ArgumentParser) -> None:
    """The two flags that lift the caps of :func:`check_budget`."""
    group = parser.add_argument_group("limits (checked before the run)")
    group.add_argument("--max-memory", type=float, default=DEFAULT_MAX_MEMORY_GIB, metavar="GIB",
                       help=f"refuse a run estimated above GIB GiB (default {DEFAULT_MAX_MEMORY_GIB:g})")
    group.add_argument("--max-hours", type=float, default=DEFAULT_MAX_HOURS, metavar="H",
                       help=f"refuse a command estimated above H hours (default {DEFAULT_MAX_HOURS:g})")


def check_budget(args: argparse.Namespace, found: Estimate) -> None:
    """Refuse a command whose estimate exceeds ``--max-memory`` or ``--max-hours`` (exit 2)."""
    for flag, cap in (("--max-memory", args.max_memory), ("--max-hours", args.max_hours)):
        if not (math.isfinite(cap) and cap > 0):
            raise CommandError(f"{flag} = {cap!r} must be a positive number")
    if found.memory_bytes > args.max_memory * 2**30:
        raise CommandError(f"this run needs about {found.memory_bytes / 2**30:.3g} GiB of memory, above "
                           f"--max-memory {args.max_memory:g} ({found.describe()}); store fewer levels "
                           "(--store-every), shorten --t-end, coarsen --dt/--dz, or raise --max-memory")
    if found.seconds > args.max_hours * 3600:
        raise CommandError(f"this command is estimated at {found.seconds / 3600:.3g} h, above --max-hours "
                           f"{args.max_hours:g} ({found.describe()}); shorten --t-end, coarsen --dt/--dz, "
                           "or raise --max-hours")
