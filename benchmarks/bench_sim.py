"""Speed of the simulator, as ratios against a pure numpy step loop timed over the same whole run.

    python benchmarks/bench_sim.py [--runs 1000] [--repeat 3] [--t-end 20]

Baseline: :func:`sim.scheme.run_numpy_reference`, the same scheme as a per-step loop with one
vectorised numpy update of the string per step and the control law, the controller
integrator and the monitors as plain Python (:func:`sim.scheme.pure_python`: no compiled code
anywhere in it).  It is timed over the whole run it is compared with (no extrapolation), once
per loop, in this same process.

1. One closed-loop run of ``--t-end`` seconds at dz = 0.05, dt = 1e-4, warm (compiled code
   loaded from the on-disk cache), for each loop (continuous: ROS2; sampled: AB2).  The paper's
   own run is not used for the 2e5-step timing because it is not a fair workload for the sampled
   loop (refused at the first step); the paper's plant, gains and grid with omega_x = 1e-6 and
   p(z,0) = 0.001 z complete every step with the same work per step.
2. An ensemble of ``--runs`` such runs (initial deflections a z^q with random a, q) advanced
   together on all cores (continuous loop); its baseline is the measured single-run baseline
   times the number of runs (the numpy loop has no ensemble form; the output says so).
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import numba

import sim
from sim.controller import LOOPS
from sim.run import _initial_state, _prepare
from sim.settings import SimSettings
from sim.scheme import run_numpy_reference
from stabcheck.model.params import PAPER_GAINS, PAPER_PLANT

DT = 1e-4
TAME: dict[str, Any] = {"omega_x": 1e-6, "p0": lambda z: 0.001 * z}


def best_of(repeat: int, func: Callable[[], Any]) -> tuple[float, float, Any]:
    walls, cpus, result = [], [], None
    for _ in range(repeat):
        w0, c0 = time.perf_counter(), time.process_time()
        result = func()
        walls.append(time.perf_counter() - w0)
        cpus.append(time.process_time() - c0)
    return min(walls), min(cpus), result


def numpy_baseline(t_end: float, loop: str) -> tuple[float, dict[str, Any]]:
    """Wall time of the pure numpy loop over the whole run (levels 0 .. t_end/dt)."""
    setup = _prepare(PAPER_PLANT, PAPER_GAINS, SimSettings(omega_x=TAME["omega_x"], t_end=t_end, dt=DT, dz=0.05,
                                                           store_every=1, loop=loop), free=False, source=None)
    d = 0.1 * np.sin(2 * np.arange(setup.n_steps + 1) * DT)
    p_prev, p_curr, ctrl = _initial_state(setup, PAPER_PLANT, free=False, p0=TAME["p0"], pdot0=None,
                                          x0=0.0, ub0=0.0, d0=0.0)
    w0 = time.perf_counter()
    out = run_numpy_reference(p_prev, p_curr, ctrl, setup.n_steps + 1, setup.plant_arr, setup.consts.as_array(),
                              False, 0, False, d, LOOPS[loop])
    return time.perf_counter() - w0, out


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--runs", type=int, default=1000, help="ensemble size (default 1000)")
    parser.add_argument("--repeat", type=int, default=3, help="repeats of the compiled single-run timing (default 3)")
    parser.add_argument("--t-end", type=float, default=20.0, help="horizon of every run in s (default 20)")
    args = parser.parse_args()
    steps = int(round(args.t_end / DT))

    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    print(f"machine: {os.cpu_count()} cores, numba {numba.__version__}, {numba.get_num_threads()} threads, "
          f"load average {load:.2f} at start (wall times include other processes' use of the cores)")
    w0 = time.perf_counter()
    for loop in ("continuous", "sampled"):
        sim.simulate(PAPER_PLANT, PAPER_GAINS, t_end=0.01, loop=loop, **TAME)
    sim.simulate_ensemble(PAPER_PLANT, PAPER_GAINS, p0s=[lambda z: 0.01 * z] * 2, t_end=0.01)
    print(f"first call (load or compile the cached kernels): {time.perf_counter() - w0:.2f} s")

    singles: dict[str, float] = {}
    for loop in ("continuous", "sampled"):
        base, ref = numpy_baseline(args.t_end, loop)
        wall, cpu, traj = best_of(args.repeat, lambda loop=loop: sim.simulate(PAPER_PLANT, PAPER_GAINS,
                                                                              t_end=args.t_end, loop=loop, **TAME))
        assert traj.completed and ref["p"].shape[0] == steps + 1
        same = float(np.abs(traj.p_s[-1] - ref["signals"][-1, 0]))
        singles[loop] = base
        print(f"{loop} loop, one {args.t_end:g} s run ({steps} steps, omega_x = 1e-6, p(z,0) = 0.001 z): "
              f"compiled {wall * 1e3:.1f} ms wall, {cpu * 1e3:.1f} ms CPU (best of {args.repeat}); pure numpy loop "
              f"{base:.1f} s over the same {steps} steps (one run, measured, not extrapolated); ratio "
              f"{base / wall:.0f}x; |p(s,t_end)| of the two differs by {same:.1e}; target < 200 ms: "
              f"{'met' if wall < 0.2 else 'NOT met'}")

    wall_p, _, paper = best_of(args.repeat, lambda: sim.simulate(PAPER_PLANT, PAPER_GAINS, t_end=args.t_end))
    steps_p = int(round(paper.stop_time / DT))
    print(f"the paper's run (defaults, continuous loop): stopped at t = {paper.stop_time:.4g} s ({paper.stop_reason}) "
          f"after {steps_p} steps: {wall_p * 1e3:.1f} ms wall, {1e9 * wall_p / max(steps_p, 1):.0f} ns per step")

    rng = np.random.default_rng(12345)
    amps = rng.uniform(-0.002, 0.002, args.runs)
    powers = rng.uniform(1.0, 3.0, args.runs)
    z = sim.Grid(1.0, 0.05).z
    p0s = amps[:, None] * z[None, :] ** powers[:, None]
    w0, c0 = time.perf_counter(), time.process_time()
    ens = sim.simulate_ensemble(PAPER_PLANT, PAPER_GAINS, p0s=p0s, omega_x=TAME["omega_x"], t_end=args.t_end)
    wall_e, cpu_e = time.perf_counter() - w0, time.process_time() - c0
    completed = sum(tr.completed for tr in ens.trajectories)
    base_e = singles["continuous"] * args.runs
    print(f"ensemble of {args.runs} runs of {args.t_end:g} s, continuous loop ({completed} reached t_end): "
          f"{wall_e:.1f} s wall, {cpu_e:.1f} s CPU on {numba.get_num_threads()} threads; {base_e / wall_e:.0f}x "
          f"{args.runs} times the measured single-run numpy loop ({base_e:.0f} s); "
          f"target for 1000 runs < 60 s: {'met' if wall_e * 1000 / args.runs < 60 else 'NOT met'}")
    threads = numba.get_num_threads()
    print(f"  CPU time per thread {cpu_e / threads:.1f} s (load average now {os.getloadavg()[0]:.2f})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
