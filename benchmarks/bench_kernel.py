"""Per-core efficiency of the ensemble kernel: where a trajectory's time goes, its flops, GFLOP/s against peak.

    python benchmarks/bench_kernel.py [--t-end 20] [--lanes 16] [--repeat 3]

Everything runs on one thread (``numba.set_num_threads(1)``) and is timed in CPU time
(process time), so the numbers are per core; every figure is measured in this run.

Workloads, both of ``--lanes`` trajectories side by side in one block of
:func:`sim.scheme.advance_block` (what one campaign batch is):

* ``steady``: the paper's plant and gains with omega_x = 1e-6 and p(z,0) = a z^q
  (bench_sim's steady run), which complete every level, so that each loop does the same
  work at every level;
* ``campaign``: the first ``--lanes`` cases of ``docs/campaigns/paper-validation.toml``'s
  draw (the paper's design; a run stops at its first breach of the constraint), CPU time per
  level actually advanced.

Where the time goes.  Each part is timed alone, in a compiled loop of its own that calls the
kernel's own function on the inputs one trajectory met (recorded at every level of a 2 s run of
the workload's first lane, replayed to one ``--t-end`` trajectory's number of levels):

* ``string``: the string's update for all lanes, the kernel's own :func:`sim.scheme.string_step`
  (interior nodes with their running sum, the tip node) and the central velocities, asserted
  to reproduce the free string's levels bit for bit;
* ``law``: :func:`sim.control.control_law_given_u`, once per level (both loops) and once more
  inside the continuous loop's controller step (counted there);
* ``controller``: :func:`sim.controller.advance_controller` (Jacobian, eigenvalues, the
  explicit limit's test where it is due, then ROS2 with its second control-law call or AB2);
* ``monitors``: :func:`sim.controller.monitor_level`;
* ``whole``: :func:`sim.simulate_ensemble` (the kernel with its Python set-up and the
  trajectories' assembly), and the same with ``free=True`` (the string, the boundary
  measurements, the records and the free run's monitors: the kernel without the
  controller); ``rest`` = whole - the parts: the boundary measurements (one-sided slopes,
  model accelerations), the finiteness tests of 25 signals, the records, the set-up.

Floating-point operations per level per trajectory, counted from the kernel's source
(:data:`FLOPS`; additions, subtractions, multiplications, divisions and negations of
doubles each count 1, comparisons, abs and max 0; the transcendental calls counted apart, in
:data:`TRANSCENDENTALS`, not as flops).  The grid has n = s/dz cells (n + 1 nodes), n = 20 at
the default dz = 0.05:

* string: interior node a_s (p_{i+1} + p_{i-1}) + a_m p_i - a_p p-_i: 6 flops for each of the
  n - 1 interior nodes; the running sum: n adds; the tip node: force 5 (u + d - T (p_n -
  p_{n-1}) / dz) and update 6; the velocities (p+ - p-) / (2 dt): 2 for each of n + 1 nodes;
  total 6(n-1) + n + 11 + 2(n+1) = 9n + 7 = 187;
* boundary measurements: the slopes w, w_t 5 each, the model accelerations of the last
  three nodes 7 + 7 + 2 + 6 + 1, p_tt'(s,t) 5, the input u = uM tanh(ub/uM) 2 (and a tanh),
  p_tt' - beta u 2: 42;
* control law: gamma2 and its four partials 52 (2 divisions), the rest of (7)-(25) 46
  (5 divisions) and cos x: 98;
* controller, continuous (ROS2): the Jacobian 32 (cos x, sin x), its eigenvalues 7 (sqrt),
  the rates 5 (sqrt), two 2x2 W-solves 13 each, the stage state and its input 7 (and a
  tanh), the extrapolated measurements 12, the second control-law call 98 (cos x), the
  stage right-hand side 4, the update 10: 201;
* controller, sampled (AB2): the Jacobian, eigenvalues and rates 44, the update 10: 54, and,
  at a level whose step is not tiny (dt |lambda| >= 0.05), the explicit-limit test:
  two AB2 roots of 25 flops (a complex sqrt, two complex moduli and a log each) -- the
  steady workload never reaches it;
* monitors: 14.

The core's peak: 2.0 GHz (lscpu's model name; the VM shows no boost clock) x 2 FMA units x
2 flops x 8 doubles (AVX-512) = 64 GFLOP/s, or 32 with AVX2 (ymm), assuming two FMA units
(every Xeon Gold 6xxx / Platinum; lscpu does not show the count).  Without fast-math,
numba's LLVM neither contracts a*b + c into an FMA nor reorders a sum, so the kernel's
ceiling is one add or multiply per port: 2 x 4 x 2.0 GHz = 16 GFLOP/s with ymm.  The
attainable peak is also measured here (:func:`_fma_peak`: independent FMA chains in L1
with fast-math), so the percentage is against what this core delivers.

SIMD: the number of packed-double arithmetic instructions (v{add,sub,mul,div,fma}pd on ymm
or zmm registers) and of scalar ones (...sd) in the machine code numba produced for
advance_block and for the string loops alone (``inspect_asm`` of a fresh, uncached
compilation), and the vectorised loops (``vector.body`` blocks) of their LLVM IR.
"""

from __future__ import annotations

import argparse
import os
import re
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import numba
from numba import njit, types
from numpy.typing import NDArray

import sim
from sim.control import control_law_given_u
from sim.controller import (
    CTRL_HAVE_PREV,
    CTRL_M_PREV,
    CTRL_SIZE,
    LIMIT_EVERY,
    LOOPS,
    advance_controller,
    monitor_level,
)
from sim.run import _prepare
from sim.settings import SimSettings
from sim.scheme import SIG, _scheme_coefficients, advance_block, string_step
from stabcheck.campaign.cases import drawn_cases
from stabcheck.campaign.spec import load_spec
from stabcheck.model.params import PAPER_GAINS, PAPER_PLANT
from stabcheck.validation.simulation import RunSettings, simulate_cases

DT = 1e-4
DZ = 0.05
STEADY_OMEGA_X = 1e-6
SPEC = Path(__file__).resolve().parents[1] / "docs" / "campaigns" / "paper-validation.toml"
U_COL = SIG["u"]


def flops(n: int) -> dict[str, dict[str, int]]:
    """Flops per level per trajectory of each part (module docstring), for a grid of n cells, per loop."""
    string = 9 * n + 7
    measure = 42
    law = 98
    monitors = 14
    return {"continuous": {"string": string, "measurements": measure, "law": law, "controller": 201,
                           "monitors": monitors},
            "sampled": {"string": string, "measurements": measure, "law": law, "controller": 54,
                        "monitors": monitors}}


#: transcendental calls per level per trajectory (not counted as flops)
TRANSCENDENTALS = {"continuous": "2 tanh, 3 cos, 1 sin, 2 sqrt",
                   "sampled": "1 tanh, 2 cos, 1 sin, 2 sqrt (+ 2 csqrt, 4 |z|, 2 log where the step is not tiny)"}


@njit(fastmath={"contract"})
def _fma_peak(x: NDArray[np.float64], reps: int) -> float:  # pragma: no cover - compiled
    """8 dependent FMAs per element on an L1-resident array, elements independent: 16 flops per element.

    Only the contraction of a*b + c into an FMA is allowed (no reassociation, which would fold the chain).
    """
    for _ in range(reps):
        for i in range(x.shape[0]):
            v = x[i]
            v = v * 0.999 + 1e-3
            v = v * 0.998 + 2e-3
            v = v * 0.997 + 3e-3
            v = v * 0.996 + 4e-3
            v = v * 0.995 + 5e-3
            v = v * 0.994 + 6e-3
            v = v * 0.993 + 7e-3
            v = v * 0.992 + 8e-3
            x[i] = v
    return x[0]


@njit
def string_levels(pm: NDArray[np.float64], pc: NDArray[np.float64], d_arr: NDArray[np.float64],
                  plant: NDArray[np.float64], levels: int) -> float:  # pragma: no cover - compiled
    """advance_block's string step alone (its own :func:`sim.scheme.string_step`, then the central
    velocities; free string, u = 0), ``levels`` levels of every lane (in place)."""
    co = _scheme_coefficients(plant[0], plant[1], plant[2], plant[3], plant[4], plant[5])
    inv_2dt = co[6]
    n = pc.shape[0] - 1
    K = pc.shape[1]
    W = np.empty((3, n + 1, K))
    W[0] = pm
    W[1] = pc
    v = np.empty((n + 1, K))
    total = np.zeros(K)
    force = np.zeros(K)
    no_space = np.zeros((0, n + 1))
    no_time = np.zeros((0, 1))
    ia, ib, ic = 0, 1, 2
    check = 0.0
    for k in range(levels):
        for j in range(K):
            force[j] = d_arr[j, k]
        string_step(W, ia, ib, ic, force, co, no_space, no_time, k, total)
        for i in range(n + 1):
            for j in range(K):
                v[i, j] = (W[ic, i, j] - W[ia, i, j]) * inv_2dt
        check += total[0] + v[n, 0]
        tmp = ia
        ia = ib
        ib = ic
        ic = tmp
    pm[:, :] = W[ia]
    pc[:, :] = W[ib]
    return check


@njit
def law_calls(sig: NDArray[np.float64], consts: NDArray[np.float64], calls: int) -> float:  # pragma: no cover
    """control_law_given_u on the recorded levels, ``calls`` times in all (cycling)."""
    acc = 0.0
    rows = sig.shape[0]
    for q in range(calls):
        s = sig[q % rows]
        out = control_law_given_u(s[0], s[1], s[2], s[3], s[4], s[6], s[7], s[U_COL], consts)
        acc += out[14] + out[15]
    return acc


@njit
def controller_calls(sig: NDArray[np.float64], consts: NDArray[np.float64], beta: float, dt: float, loop: int,
                     calls: int, k_mul: int = 1, k_add: int = 0) -> float:  # pragma: no cover - compiled
    """advance_controller on the recorded levels (state and previous level set from the record), ``calls`` times.

    Call q is given the level number q k_mul + k_add: (LIMIT_EVERY, 0) makes the continuous loop's
    explicit-limit test due at every call, (LIMIT_EVERY, 1) at none.
    """
    acc = 0.0
    rows = sig.shape[0]
    ctrl = np.zeros(CTRL_SIZE)
    mon = np.zeros(25)
    for q in range(calls):
        r = q % rows
        s = sig[r]
        p = sig[r - 1] if r > 0 else sig[r]
        out = (s[8], s[9], s[10], s[11], s[12], s[13], s[14], s[15], s[16], s[17], s[18], s[19], s[20], s[21],
               s[22], s[23], s[24])
        ctrl[0] = s[6]
        ctrl[1] = s[7]
        ctrl[2] = p[22]
        ctrl[3] = p[23]
        ctrl[4] = p[3]
        ctrl[CTRL_HAVE_PREV] = 1.0
        for g in range(5):
            ctrl[CTRL_M_PREV + g] = p[g]
        k = q * k_mul + k_add
        advance_controller(ctrl, mon, out, (s[0], s[1], s[2], s[3], s[4] - beta * s[U_COL]), beta, dt, k * dt, k,
                           consts, loop, s[3])
        acc += ctrl[0] + ctrl[1]
    return acc


@njit
def monitor_calls(sig: NDArray[np.float64], consts: NDArray[np.float64], dt: float,
                  calls: int) -> float:  # pragma: no cover - compiled
    """monitor_level on the recorded levels, ``calls`` times."""
    mon = np.zeros(25)
    rows = sig.shape[0]
    for q in range(calls):
        s = sig[q % rows]
        monitor_level(mon, s[0], s[U_COL], s[6], s[7], s[20], s[18], s[23], dt, consts[5], consts[6], consts[7],
                      False)
    return mon[8] + mon[2]


def cpu(repeat: int, func: Callable[[], Any]) -> tuple[float, Any]:
    """Best CPU time (process time) of ``repeat`` calls, and the last result."""
    best, result = float("inf"), None
    for _ in range(repeat):
        c0 = time.process_time()
        result = func()
        best = min(best, time.process_time() - c0)
    return best, result


def steady_inputs(lanes: int, t_end: float) -> dict[str, Any]:
    rng = np.random.default_rng(12345)
    z = sim.Grid(1.0, DZ).z
    p0s = rng.uniform(-0.002, 0.002, lanes)[:, None] * z[None, :] ** rng.uniform(1.0, 3.0, lanes)[:, None]
    return {"p0s": p0s, "omega_x": STEADY_OMEGA_X, "t_end": t_end, "dt": DT, "dz": DZ}


def steady_ensemble(kw: dict[str, Any], loop: str, free: bool = False, store_every: int = 1000) -> Any:
    return sim.simulate_ensemble(PAPER_PLANT, PAPER_GAINS, loop=loop, free=free, store_every=store_every, **kw)


def campaign_runs(lanes: int, t_end: float, store_every: int = 10) -> list[Any]:
    """The first ``lanes`` cases of the paper validation campaign's draw, in one ensemble (continuous loop)."""
    spec = load_spec(SPEC)
    settings = RunSettings(t_end=t_end, dt=spec.simulation.dt, dz=spec.simulation.dz, store_every=store_every,
                           loop="continuous")
    return simulate_cases(spec.resolved_design(), drawn_cases(spec, range(lanes)), settings)


def record(traj: Any) -> NDArray[np.float64]:
    """The signals of a run stored at every level, as (levels, N_SIGNALS)."""
    return np.column_stack([traj.signals[name] for name in sim.scheme.SIGNALS])


def block_signature() -> tuple[Any, ...]:
    """advance_block's argument types as advance_blocks calls it: each blocked array less its first axis."""
    outer = sim.scheme.advance_blocks.signatures[0]
    # k_start, k_stop, final, plant, consts, free, pddot_mode, uses_d, store_every, loop, src_space, src_time:
    # not blocked
    shared = {6, 7, 8, 9, 10, 11, 12, 13, 15, 22, 25, 26}
    return tuple(t if i in shared else types.Array(t.dtype, t.ndim - 1, "C") for i, t in enumerate(outer))


def asm_counts(dispatcher: Any, signature: tuple[Any, ...] | None = None) -> dict[str, int]:
    """Packed (ymm, zmm) and scalar double arithmetic instructions, and LLVM's vectorised loops."""
    if signature is not None:
        dispatcher.compile(signature)
        asm = dispatcher.inspect_asm(signature)
        ir = dispatcher.inspect_llvm(signature)
    else:
        asm = "\n".join(dispatcher.inspect_asm().values())
        ir = "\n".join(dispatcher.inspect_llvm().values())
    ops = r"v(?:add|sub|mul|div|fn?m(?:add|sub)\d{3})"
    return {"ymm": len(re.findall(ops + r"pd\s+[^\n]*%ymm", asm)),
            "zmm": len(re.findall(ops + r"pd\s+[^\n]*%zmm", asm)),
            "xmm_packed": len(re.findall(ops + r"pd\s+[^\n]*%xmm", asm)),
            "scalar": len(re.findall(ops + r"sd\s", asm)),
            "fma": len(re.findall(r"vfn?m(?:add|sub)\d{3}[ps]d", asm)),
            "vector_loops": len(re.findall(r"^vector\.body[\w.]*:", ir, flags=re.M))}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--t-end", type=float, default=20.0, help="horizon of each trajectory [s] (default 20)")
    parser.add_argument("--lanes", type=int, default=16, help="trajectories side by side (default 16, a batch)")
    parser.add_argument("--repeat", type=int, default=3, help="repeats, best CPU time kept (default 3)")
    args = parser.parse_args()
    numba.set_num_threads(1)
    levels = int(round(args.t_end / DT))
    n = int(round(1.0 / DZ))
    counts = flops(n)
    print(f"load average {os.getloadavg()[0]:.2f} on {os.cpu_count()} cores at start; one kernel thread; "
          f"CPU (process) times, best of {args.repeat}")

    x = np.ones(64)
    _fma_peak(x, 10)
    reps = 200_000
    t_peak, _ = cpu(args.repeat, lambda: _fma_peak(x, reps))
    peak = 16.0 * x.size * reps / t_peak / 1e9
    print(f"core peak: 2.0 GHz x 2 FMA x 2 x 8 doubles = 64 GFLOP/s (AVX-512), 32 (AVX2), 16 for separate "
          f"add/mul on ymm (no FMA contraction, numba's default); measured FMA chains in L1: {peak:.1f} GFLOP/s")

    kw = steady_inputs(args.lanes, args.t_end)
    for loop in ("continuous", "sampled"):  # load the compiled kernels
        steady_ensemble(steady_inputs(2, 0.01), loop)
    steady_ensemble(steady_inputs(2, 0.01), "continuous", free=True)
    short = sim.simulate(PAPER_PLANT, PAPER_GAINS, p0=kw["p0s"][0], omega_x=STEADY_OMEGA_X, t_end=min(2.0, args.t_end),
                         dt=DT, dz=DZ, store_every=1, loop="continuous")
    setup = _prepare(PAPER_PLANT, PAPER_GAINS, SimSettings(omega_x=STEADY_OMEGA_X, t_end=1.0, dt=DT, dz=DZ,
                                                           store_every=1), free=False, source=None)
    consts = setup.consts.as_array()
    beta = 3.0 / (2.0 * DZ) / (PAPER_PLANT.as_floats()["M"] + 0.5 * PAPER_PLANT.as_floats()["m"] * DZ)

    # the string alone: the kernel's string step, checked against the kernel's free string
    free = steady_ensemble(steady_inputs(args.lanes, 0.05), "continuous", free=True, store_every=1)
    z_levels = int(round(0.05 / DT))
    traj0 = free.trajectories
    p_first = np.stack([tr.p[0] for tr in traj0], axis=1)
    p_second = np.stack([tr.p[1] for tr in traj0], axis=1)
    d_free = np.stack([tr.signals["d"] for tr in traj0])
    pm, pc = p_first.copy(), p_second.copy()
    string_levels(pm, pc, np.ascontiguousarray(d_free[:, 1:]), setup.plant_arr, z_levels - 1)
    same = np.array_equal(pc, np.stack([tr.p[z_levels] for tr in traj0], axis=1))
    print(f"string loops alone reproduce the kernel's free string after {z_levels - 1} levels bit for bit: {same}")
    d_long = np.zeros((args.lanes, levels))
    t_string, _ = cpu(args.repeat, lambda: string_levels(p_first.copy(), p_second.copy(), d_long, setup.plant_arr,
                                                         levels))
    t_string /= args.lanes

    print(f"\n{args.lanes} trajectories of {args.t_end:g} s ({levels} levels, n = {n} cells), per trajectory:")
    # % of 16: of the 16 GFLOP/s ceiling of separate add/mul instructions on ymm (the kernel's own code)
    header = f"  {'part':<24}{'CPU ms':>9}{'ns/level':>10}{'flops/level':>13}{'GFLOP/s':>9}{'% of 16':>9}"

    def row(name: str, seconds: float, fl: int | None) -> None:
        ns = 1e9 * seconds / levels
        rate = fl * levels / seconds / 1e9 if fl else float("nan")
        fl_text = f"{fl:13d}" if fl else f"{'':13}"
        print(f"  {name:<24}{1e3 * seconds:9.1f}{ns:10.1f}{fl_text}{rate:9.2f}{100 * rate / 16:9.1f}")

    def parts(sig: NDArray[np.float64], loop: str) -> tuple[float, float, float]:
        code = LOOPS[loop]
        law_calls(sig, consts, 10)
        controller_calls(sig, consts, beta, DT, code, 10)
        monitor_calls(sig, consts, DT, 10)
        t_law, _ = cpu(args.repeat, lambda: law_calls(sig, consts, levels))
        t_ctrl, _ = cpu(args.repeat, lambda: controller_calls(sig, consts, beta, DT, code, levels))
        t_mon, _ = cpu(args.repeat, lambda: monitor_calls(sig, consts, DT, levels))
        return t_law, t_ctrl, t_mon

    def limit_test(sig: NDArray[np.float64]) -> float:
        """CPU per level of the continuous loop's explicit-limit test (due every LIMIT_EVERY levels)."""
        code = LOOPS["continuous"]
        calls = levels // LIMIT_EVERY
        controller_calls(sig, consts, beta, DT, code, 10, LIMIT_EVERY, 0)
        due, _ = cpu(args.repeat, lambda: controller_calls(sig, consts, beta, DT, code, calls, LIMIT_EVERY, 0))
        never, _ = cpu(args.repeat, lambda: controller_calls(sig, consts, beta, DT, code, calls, LIMIT_EVERY, 1))
        return max(due - never, 0.0)

    def table(loop: str, t_whole: float, t_law: float, t_ctrl: float, t_mon: float, t_free: float | None) -> None:
        c = counts[loop]
        total_fl = sum(c.values())
        print(header)
        row("string (all lanes)", t_string, c["string"])
        row("control law", t_law, c["law"])
        row("controller step", t_ctrl, c["controller"])
        row("monitors", t_mon, c["monitors"])
        row("rest (measurements...)", t_whole - t_string - t_law - t_ctrl - t_mon, c["measurements"])
        row("whole (simulate_ensemble)", t_whole, total_fl)
        if t_free is not None:
            row("  free string, whole", t_free, c["string"] + c["measurements"] - 4)
        print(f"  transcendental calls per level: {TRANSCENDENTALS[loop]}")
        print(f"  whole: {total_fl} flops/level x {levels} levels = {total_fl * levels / 1e6:.0f} Mflop per "
              f"trajectory in {1e3 * t_whole:.0f} ms: {total_fl * levels / t_whole / 1e9:.2f} GFLOP/s, "
              f"{100 * total_fl * levels / t_whole / 1e9 / peak:.1f} % of the measured peak")

    sig_steady = record(short)
    for loop in ("continuous", "sampled"):
        print(f" {loop} loop, steady workload")
        t_law, t_ctrl, t_mon = parts(sig_steady, loop)
        t_whole, ens = cpu(args.repeat, lambda loop=loop: steady_ensemble(kw, loop))
        assert all(tr.completed for tr in ens.trajectories)
        t_free, _ = cpu(args.repeat, lambda loop=loop: steady_ensemble(kw, loop, free=True))
        table(loop, t_whole / args.lanes, t_law, t_ctrl, t_mon, t_free / args.lanes)

    # the campaign's runs (continuous only: the sampled loop refuses the paper design's first step)
    print(" continuous loop, campaign workload (paper design, drawn cases; runs stop at the first breach)")
    campaign_runs(2, 0.01)
    (first,) = campaign_runs(1, min(2.0, args.t_end), store_every=1)
    sig_campaign = record(first.trajectory)
    t_law, t_ctrl, t_mon = parts(sig_campaign, "continuous")
    t_c, runs = cpu(args.repeat, lambda: campaign_runs(args.lanes, args.t_end))
    advanced = sum(float(r.trajectory.step_monitors["levels"]) for r in runs)
    per_level_whole = t_c / advanced * levels  # CPU of a trajectory that advanced every level
    print(f"  {advanced / args.lanes:.0f} levels advanced per run on average "
          f"({sum(r.trajectory.completed for r in runs)} of {args.lanes} completed): "
          f"{1e3 * t_c / args.lanes:.1f} ms CPU per run; per {levels} levels advanced:")
    table("continuous", per_level_whole, t_law, t_ctrl, t_mon, None)
    for name, sig in (("steady", sig_steady), ("campaign", sig_campaign)):
        t_lim = limit_test(sig)
        print(f"  of the controller step, the explicit-limit test every {LIMIT_EVERY} levels "
              f"(ab2_spurious_rate, ab2_limit's bisection where the step is beyond it), {name} inputs: "
              f"{1e3 * t_lim:.1f} ms per trajectory, {1e9 * t_lim / levels:.0f} ns per level")

    print("\nmachine code (numba's inspect_asm / inspect_llvm):")
    fresh_block = njit(advance_block.py_func)  # compiled here: numba shows no machine code of a cached function
    for name, disp, sig in (("advance_block", fresh_block, block_signature()),
                            ("string loops alone", string_levels, None), ("FMA peak loop", _fma_peak, None)):
        a = asm_counts(disp, sig)
        print(f"  {name:<20} packed double ops: {a['ymm']} ymm, {a['zmm']} zmm, {a['xmm_packed']} xmm; scalar "
              f"{a['scalar']}; FMA {a['fma']}; vectorised loops in the IR: {a['vector_loops']}")
    print(f"load average {os.getloadavg()[0]:.2f} at the end")
    return 0


if __name__ == "__main__":
    sys.exit(main())
