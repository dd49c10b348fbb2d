"""Speed of the simulator, as ratios against a straightforward per-step numpy loop measured in the same run.

    python benchmarks/bench_sim.py [--runs 1000] [--baseline-steps 2000] [--repeat 5]

1. One 20 s closed-loop run at dz = 0.05, dt = 1e-4 (2e5 steps), warm (compiled code
   loaded from the on-disk cache).  The paper's own run leaves the barrier after a few
   seconds and stops, so the 2e5-step timing uses the paper's plant, gains and grid with
   omega_x = 1e-6 and p(z,0) = 0.001 z, which completes all 2e5 steps with the same work
   per step; the paper's run is timed too, with the number of steps it took.
2. An ensemble of ``--runs`` such runs (initial deflections a z^q with random a, q)
   advanced together on all cores.

The numpy baseline (sim.scheme.run_numpy_reference: the same scheme, one numpy
vectorised update per step, the control law in plain Python) is measured on
``--baseline-steps`` steps and scaled linearly to 2e5 steps; the output says so.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import numba

import sim
from sim.run import _initial_state, _prepare
from sim.scheme import run_numpy_reference
from stabcheck.model.params import PAPER_GAINS, PAPER_PLANT

STEPS = 200_000
TAME = {"omega_x": 1e-6}


def best_of(repeat: int, func) -> tuple[float, float, object]:
    walls, cpus, result = [], [], None
    for _ in range(repeat):
        w0, c0 = time.perf_counter(), time.process_time()
        result = func()
        walls.append(time.perf_counter() - w0)
        cpus.append(time.process_time() - c0)
    return min(walls), min(cpus), result


def numpy_baseline(steps: int) -> float:
    setup = _prepare(PAPER_PLANT, PAPER_GAINS, free=False, omega_x=TAME["omega_x"], t_end=steps * 1e-4, dt=1e-4,
                     dz=0.05, store_every=1, controller_uses_d=False, pddot_estimate="model", source=None)
    d = 0.1 * np.sin(2 * np.arange(setup.n_steps + 1) * 1e-4)
    p_prev, p_curr, ctrl = _initial_state(setup, PAPER_PLANT, free=False, p0=lambda z: 0.001 * z, pdot0=None,
                                          x0=0.0, ub0=0.0, d0=0.0, uses_d=False)
    w0 = time.perf_counter()
    run_numpy_reference(p_prev, p_curr, ctrl, setup.n_steps + 1, setup.plant_arr, setup.consts.as_array(), False,
                        0, False, d)
    return time.perf_counter() - w0


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--runs", type=int, default=1000, help="ensemble size (default 1000)")
    parser.add_argument("--baseline-steps", type=int, default=2000, help="numpy baseline steps (default 2000)")
    parser.add_argument("--repeat", type=int, default=5, help="repeats of the single-run timing (default 5)")
    args = parser.parse_args()

    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    print(f"machine: {os.cpu_count()} cores, numba {numba.__version__}, {numba.get_num_threads()} threads, "
          f"load average {load:.2f} at start (wall times include other processes' use of the cores)")
    w0 = time.perf_counter()
    sim.simulate(PAPER_PLANT, PAPER_GAINS, t_end=0.01)
    sim.simulate_ensemble(PAPER_PLANT, PAPER_GAINS, p0s=[lambda z: 0.01 * z] * 2, t_end=0.01)
    print(f"first call (load or compile the cached kernels): {time.perf_counter() - w0:.2f} s")

    base = min(numpy_baseline(args.baseline_steps) for _ in range(3))
    base_full = base * STEPS / args.baseline_steps
    print(f"numpy per-step loop: {base:.3f} s for {args.baseline_steps} steps (best of 3), scaled linearly to "
          f"{STEPS} steps: {base_full:.1f} s (measured on {args.baseline_steps} steps, not run for all {STEPS})")

    wall, cpu, traj = best_of(args.repeat, lambda: sim.simulate(PAPER_PLANT, PAPER_GAINS, p0=lambda z: 0.001 * z,
                                                               **TAME))
    assert traj.completed and traj.t.size == STEPS // 10 + 1
    print(f"single 20 s closed-loop run, {STEPS} steps (omega_x = 1e-6, p(z,0) = 0.001 z): "
          f"{wall * 1e3:.1f} ms wall, {cpu * 1e3:.1f} ms CPU (best of {args.repeat}); "
          f"{base_full / wall:.0f}x the numpy loop; target < 200 ms: {'met' if wall < 0.2 else 'NOT met'}")
    wall_p, cpu_p, paper = best_of(args.repeat, lambda: sim.simulate(PAPER_PLANT, PAPER_GAINS))
    steps_p = int(round(paper.stop_time / 1e-4))
    print(f"the paper's run (defaults): stopped at t = {paper.stop_time:.4g} s ({paper.stop_reason}) after "
          f"{steps_p} steps: {wall_p * 1e3:.1f} ms wall, {1e9 * wall_p / max(steps_p, 1):.0f} ns per step")

    rng = np.random.default_rng(12345)
    amps = rng.uniform(-0.002, 0.002, args.runs)
    powers = rng.uniform(1.0, 3.0, args.runs)
    z = sim.Grid(1.0, 0.05).z
    p0s = amps[:, None] * z[None, :] ** powers[:, None]
    w0, c0 = time.perf_counter(), time.process_time()
    ens = sim.simulate_ensemble(PAPER_PLANT, PAPER_GAINS, p0s=p0s, **TAME)
    wall_e, cpu_e = time.perf_counter() - w0, time.process_time() - c0
    completed = sum(tr.completed for tr in ens.trajectories)
    base_e = base_full * args.runs
    print(f"ensemble of {args.runs} runs of 20 s ({completed} reached t_end): {wall_e:.1f} s wall, {cpu_e:.1f} s CPU "
          f"on {numba.get_num_threads()} threads; {base_e / wall_e:.0f}x the numpy loop ({base_e:.0f} s, "
          f"extrapolated from the measured baseline); "
          f"target for 1000 runs < 60 s: {'met' if wall_e * 1000 / args.runs < 60 else 'NOT met'}")
    threads = numba.get_num_threads()
    print(f"  CPU time per thread {cpu_e / threads:.1f} s: the wall time on {threads} otherwise idle cores "
          f"(load average now {os.getloadavg()[0]:.2f})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
