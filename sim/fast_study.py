"""The evidence for what the paper's continuous-time closed loop does: ``python -m sim.fast_study [--json]``.

Five parts, each printed with its numbers (docs/continuous-loop.md quotes them):

1. ``early``: brute force (:mod:`sim.brute`) from t = 0 over 5e-7 s at two phase steps, and the
   multirate method (:mod:`sim.fast`) at three dt against it (level S, x, the mean input);
2. ``averaging`` and ``averaging_after``: at the method's state at t = 0.5 s and at 1.2 s (after
   the hand-over, ub of one sign), brute force over 1e-5 s against the cycle means (rates of S
   and x, mean input);
3. ``handover``: where the averaging fails (t ~ 0.80 s), brute force from the method's state over
   10 ms at two phase steps against the method (1 ms means of u, tip);
4. ``ladder``: the paper's loop over 20 s at dt, dt/2, dt/4 and dz/2 (with dt and dt/2);
5. ``phases``: ensembles over the phase of x drawn at the hand-overs (the averaged method does
   not carry it), at two resolutions.

Takes a few minutes on one core (the numba kernels compile on the first run).
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from typing import Any

import numpy as np

from stabcheck.model.params import PAPER_GAINS, PAPER_PLANT

from .brute import brute_force
from .control import ControllerConstants
from .fast import MODES, FastRun, _data_at, simulate_fast
from .fastcycle import CM, CYCLE_MEANS, PLANT_DATA, cycle_means, gauss_legendre
from .grid import Grid

PLANT, GAINS = PAPER_PLANT, PAPER_GAINS
DZ = 0.05


def _consts() -> Any:
    pf, gf = PLANT.as_floats(), GAINS.as_floats()
    return ControllerConstants(kappa=gf["kappa"], k1=gf["k1"], k2=gf["k2"], k3=gf["k3"], k4=gf["k4"], uM=gf["uM"],
                               B=gf["B"], omega_x=gf["omega_x"], T=pf["T"], M=pf["M"]).as_array()


def _order(a: float, b: float) -> float | None:
    return math.log2(a / b) if a > 0 and b > 0 else None


def early_window() -> dict[str, Any]:
    grid = Grid(1.0, DZ)
    t_end = 5e-7
    edges = np.array([t_end])
    brutes = {ps: brute_force(PLANT, GAINS, p=0.1 * grid.z, pdot=0 * grid.z, x=0.0, S=0.0, t0=0.0, edges=edges,
                              dz=DZ, phase_step=ps) for ps in (0.1, 0.05)}
    ref = brutes[0.05]
    out: dict[str, Any] = {
        "window_s": t_end,
        "brute": {str(ps): {"S": float(b.S[-1]), "x": float(b.x[-1]), "u_mean": float(b.u_mean[-1]),
                            "steps": b.steps} for ps, b in brutes.items()},
        "brute_S_change_with_phase_step": abs(float(brutes[0.1].S[-1] - ref.S[-1])) / abs(float(ref.S[-1])),
        "macro": [],
    }
    errors = []
    for dt in (1e-7, 5e-8, 2.5e-8):
        run = simulate_fast(PLANT, GAINS, t_end=t_end, dt=dt, dz=DZ, store_every=1)
        tr = run.trajectory
        u_mean = float(np.sum(tr.u[1:] * np.diff(tr.t)) / tr.t[-1])
        err = abs(float(run.extra["S"][-1] - ref.S[-1])) / abs(float(ref.S[-1]))
        errors.append(err)
        out["macro"].append({"dt": dt, "S_rel_error": err, "x_rel_error": abs(float(tr.x[-1] / ref.x[-1] - 1)),
                             "u_mean": u_mean, "tip_difference": abs(float(tr.p_s[-1] - ref.p_s[-1]))})
    out["S_orders"] = [_order(errors[i], errors[i + 1]) for i in range(2)]
    return out


def averaging_check(base: FastRun, t: float) -> dict[str, Any]:
    tr = base.trajectory
    j = int(np.searchsorted(tr.t, t - 1e-12))
    consts = _consts()
    plant_arr = np.array([0.1, 0.5, 5.0, 2.0, DZ, 0.0])
    pd = np.zeros(len(PLANT_DATA))
    p, v = tr.p[j].copy(), tr.pdot[j].copy()
    t0 = float(tr.t[j])
    _data_at(p, v, 0.1 * math.sin(2 * t0), plant_arr, consts, False, pd)
    S0, x0 = float(base.extra["S"][j]), float(tr.x[j])
    nodes, weights = gauss_legendre(24)
    means = np.zeros(len(CYCLE_MEANS))
    cycle_means(S0, x0, pd, consts, nodes, weights, means)
    window = 1e-5
    edges = t0 + np.linspace(window / 200, window, 200)
    out: dict[str, Any] = {"t": t0, "x": x0, "S_over_R": S0 / float(base.extra["amplitude"][j]),
                           "cycle_means": {"S_rate": float(means[CM["S_rate"]]), "x_rate": float(means[CM["x_rate"]]),
                                           "u": float(means[CM["u"]]), "period": float(means[CM["period"]])},
                           "window_s": window, "brute": {}}
    for ps in (0.05, 0.025):
        b = brute_force(PLANT, GAINS, p=p, pdot=v, x=x0, S=S0, t0=t0, edges=edges.astype(np.float64), dz=DZ,
                        phase_step=ps)
        # S oscillates inside a cycle (by about |ub| r period): the rate is the slope of a fit over 200 instants
        s_rate = float(np.polyfit(edges - t0, b.S - S0, 1)[0])
        out["brute"][str(ps)] = {"S_rate": s_rate, "x_rate": float((b.x[-1] - x0) / window),
                                 "u": float(np.mean(b.u_mean)), "steps": b.steps}
    b = out["brute"]["0.025"]
    out["relative_differences"] = {k: abs(b[k] / out["cycle_means"][k] - 1) for k in ("S_rate", "x_rate")}
    out["u_difference"] = abs(b["u"] - out["cycle_means"]["u"])
    return out


def handover_window(base: FastRun) -> dict[str, Any]:
    tr = base.trajectory
    j = int(np.argmax(base.extra["mode"] == MODES.index("resolved_level")))
    t_h = float(tr.t[j])
    edges = t_h + np.arange(1, 11) * 1e-3
    cum = np.concatenate([[0.0], np.cumsum(tr.u[1:] * np.diff(tr.t))])
    k = np.searchsorted(tr.t, np.concatenate([[t_h], edges]) - 1e-12)
    macro_u = np.diff(cum[k]) / 1e-3
    out: dict[str, Any] = {"t_handover": t_h, "S_over_R": float(base.extra["S"][j] / base.extra["amplitude"][j]),
                           "macro_u_1ms": macro_u.tolist(), "brute": {}}
    for ps in (0.05, 0.025):
        b = brute_force(PLANT, GAINS, p=tr.p[j], pdot=tr.pdot[j], x=float(tr.x[j]), S=float(base.extra["S"][j]),
                        t0=t_h, edges=edges, dz=DZ, phase_step=ps)
        out["brute"][str(ps)] = {"u_1ms": b.u_mean.tolist(),
                                 "max_u_difference": float(np.max(np.abs(b.u_mean - macro_u))),
                                 "max_tip_difference": float(np.max(np.abs(b.p_s - tr.p_s[k[1:]]))),
                                 "forms": b.form.tolist(), "steps": b.steps}
    return out


def _summary(run: FastRun) -> dict[str, Any]:
    tr, ch = run.trajectory, run.checks

    def at(t: float, arr: Any) -> float | None:
        if t > tr.t[-1] + 1e-12:
            return None
        return float(arr[int(np.searchsorted(tr.t, t - 1e-12))])

    return {"dt": tr.made_with[2].dt, "dz": tr.made_with[2].dz, "stop_reason": tr.stop_reason,
            "stop_time": tr.stop_time, "max_abs_tip": ch.max_abs_tip, "min_barrier_margin": ch.min_barrier_margin,
            "averaging_first_failed": ch.averaging_first_failed, "command_form_first": ch.command_form_first,
            "lock_first": ch.lock_first, "locked_steps": ch.locked_steps, "steps": ch.steps,
            "saturated_fraction": ch.saturated_fraction, "x_min": ch.x_range[0], "max_abs_ub": ch.max_abs_ub,
            "tip": {str(t): at(t, tr.p_s) for t in (0.5, 0.8, 1.0, 1.5, 1.8)},
            "u_1ms_mean": {str(t): _window_mean(tr, t, 1e-3) for t in (0.3, 0.6, 0.79, 0.9, 1.5)},
            "gamma2": {str(t): at(t, tr.gamma2) for t in (0.5, 0.8, 0.9, 1.5)},
            "S_over_R": {str(t): at(t, run.extra["S"] / run.extra["amplitude"]) for t in (0.5, 0.79, 0.9, 1.5)},
            "x": {str(t): at(t, tr.x) for t in (0.5, 0.8, 1.5)}}


def _window_mean(tr: Any, t: float, width: float) -> float | None:
    if t + width > tr.t[-1] + 1e-12:
        return None
    cum = np.concatenate([[0.0], np.cumsum(tr.u[1:] * np.diff(tr.t))])
    a, b = np.searchsorted(tr.t, [t - 1e-12, t + width - 1e-12])
    return float((cum[b] - cum[a]) / (tr.t[b] - tr.t[a]))


def ladder() -> tuple[dict[str, Any], FastRun]:
    runs = {}
    for dt, dz in ((1e-4, 0.05), (5e-5, 0.05), (2.5e-5, 0.05), (1e-4, 0.025), (1e-4, 0.0125), (5e-5, 0.025)):
        runs[(dt, dz)] = simulate_fast(PLANT, GAINS, t_end=20.0, dt=dt, dz=dz, store_every=int(round(1e-3 / dt)))
    out: dict[str, Any] = {"runs": [_summary(r) for r in runs.values()]}
    # differences of the tip over the common stored instants up to the earliest stop
    pairs = [((1e-4, 0.05), (5e-5, 0.05)), ((5e-5, 0.05), (2.5e-5, 0.05)), ((1e-4, 0.05), (1e-4, 0.025)),
             ((1e-4, 0.025), (1e-4, 0.0125)), ((1e-4, 0.05), (5e-5, 0.025))]
    diffs: list[dict[str, Any]] = []
    for a, b in pairs:
        ta, tb = runs[a].trajectory, runs[b].trajectory
        t_stop = min(ta.t[-1], tb.t[-1])
        common = np.round(np.arange(0.0, t_stop - 1e-3, 1e-3), 9)
        ia = np.searchsorted(np.round(ta.t, 9), common)
        ib = np.searchsorted(np.round(tb.t, 9), common)
        # the averaged mode in both (the phase of x plays no part), after the start-up of the first steps
        before = (common >= 0.05) & (common < 0.7)
        ca, cb = np.cumsum(ta.u[1:] * np.diff(ta.t)), np.cumsum(tb.u[1:] * np.diff(tb.t))
        ua = np.diff(np.concatenate([[0.0], ca])[ia]) / 1e-3
        ub = np.diff(np.concatenate([[0.0], cb])[ib]) / 1e-3
        la = runs[a].extra["S"][ia] / runs[a].extra["amplitude"][ia]
        lb = runs[b].extra["S"][ib] / runs[b].extra["amplitude"][ib]
        diffs.append({"a": list(a), "b": list(b), "up_to": float(common[-1]),
                      "max_level_difference_before_0.7s": float(np.max(np.abs(la - lb)[before])),
                      "max_x_relative_difference_before_0.7s": float(np.max(np.abs(ta.x[ia] / tb.x[ib] - 1)[before])),
                      "max_tip_difference_before_0.7s": float(np.max(np.abs(ta.p_s[ia] - tb.p_s[ib])[before])),
                      "max_u_1ms_difference_before_0.7s": float(np.max(np.abs(ua - ub)[before[1:]])),
                      "max_tip_difference": float(np.max(np.abs(ta.p_s[ia] - tb.p_s[ib]))),
                      "stop_time_difference": abs(ta.stop_time - tb.stop_time)})
    out["differences"] = diffs
    out["dz_orders_before_0.7s"] = {
        key: _order(diffs[2][key], diffs[3][key])
        for key in ("max_tip_difference_before_0.7s", "max_u_1ms_difference_before_0.7s",
                    "max_level_difference_before_0.7s", "max_x_relative_difference_before_0.7s")}
    out["dt_orders_before_0.7s"] = {
        key: _order(diffs[0][key], diffs[1][key])
        for key in ("max_u_1ms_difference_before_0.7s", "max_level_difference_before_0.7s",
                    "max_x_relative_difference_before_0.7s")}
    return out, runs[(1e-4, 0.05)]


def phases(count: int = 12) -> dict[str, Any]:
    out = {}
    for dt, dz in ((1e-4, 0.05), (5e-5, 0.025)):
        stops, reasons = [], []
        for seed in range(count):
            run = simulate_fast(PLANT, GAINS, t_end=20.0, dt=dt, dz=dz, store_every=int(round(1e-2 / dt)),
                                phase_seed=seed)
            stops.append(run.trajectory.stop_time)
            reasons.append(run.trajectory.stop_reason)
        out[f"dt={dt:g},dz={dz:g}"] = {"seeds": count, "stop_reasons": sorted(set(reasons)),
                                       "left_barrier_domain": sum(r == "left_barrier_domain" for r in reasons),
                                       "stop_time_min": min(stops), "stop_time_median": float(np.median(stops)),
                                       "stop_time_max": max(stops)}
    return out


def study() -> dict[str, Any]:
    lad, base_run = ladder()
    hand_base = simulate_fast(PLANT, GAINS, t_end=0.82, dt=1e-4, dz=DZ, store_every=1)
    return {"early": early_window(), "averaging": averaging_check(hand_base, 0.5),
            "averaging_after": averaging_check(base_run, 1.2), "handover": handover_window(hand_base),
            "ladder": lad, "phases": phases()}


def _print_averaging(a: dict[str, Any]) -> None:
    print("2. averaging at t = {:.3f} s (x = {:.4e}, S/R = {:.4f}, period {:.2e} s), brute force over {:.0e} s:".format(
        a["t"], a["x"], a["S_over_R"], a["cycle_means"]["period"], a["window_s"]))
    for key in ("S_rate", "x_rate", "u"):
        print("   {:<6s} cycle mean {: .6e}   brute (0.05, 0.025 rad) {: .6e}  {: .6e}".format(
            key, a["cycle_means"][key], a["brute"]["0.05"][key], a["brute"]["0.025"][key]))


def _print(result: dict[str, Any]) -> None:
    e = result["early"]
    print("1. brute force from t = 0 over {:.0e} s (x to {:.3e}):".format(e["window_s"], e["brute"]["0.05"]["x"]))
    print("   brute S at phase steps 0.1 / 0.05 rad differ by {:.1e} (relative)"
          .format(e["brute_S_change_with_phase_step"]))
    for m in e["macro"]:
        print("   macro dt = {:.1e}: S {:.2e}, x {:.1e} (relative errors), window mean u {:.4e} (brute {:.4e})".format(
            m["dt"], m["S_rel_error"], m["x_rel_error"], m["u_mean"], e["brute"]["0.05"]["u_mean"]))
    print("   observed orders of S: {}".format(", ".join(f"{p:.2f}" for p in e["S_orders"] if p is not None)))
    for a in (result["averaging"], result["averaging_after"]):
        _print_averaging(a)
    h = result["handover"]
    print("3. hand-over to the resolved modes at t = {:.4f} s (S/R = {:.3f}), brute force over 10 ms:".format(
        h["t_handover"], h["S_over_R"]))
    print("   macro 1 ms means of u: {}".format(" ".join(f"{u:.4f}" for u in h["macro_u_1ms"])))
    for ps, b in h["brute"].items():
        print("   brute {} rad: {}".format(ps, " ".join(f"{u:.4f}" for u in b["u_1ms"])))
        print("     max |u difference| {:.2e}, max |tip difference| {:.2e} m"
              .format(b["max_u_difference"], b["max_tip_difference"]))
    print("4. the paper's loop over 20 s:")
    for r in result["ladder"]["runs"]:
        print("   dt {:.1e} dz {:.4f}: {} at {:.4f} s, max|p(s,t)| {:.5f}; averaging failed from {:.4f} s, "
              "command form from {:.4f} s; "
              "tip(1.5 s) {:.5f}; u 1 ms mean at 0.6 / 0.9 s: {:.5f} / {:.5f}".format(
                  r["dt"], r["dz"], r["stop_reason"], r["stop_time"], r["max_abs_tip"], r["averaging_first_failed"],
                  r["command_form_first"], r["tip"]["1.5"], r["u_1ms_mean"]["0.6"], r["u_1ms_mean"]["0.9"]))
    for d in result["ladder"]["differences"]:
        print("   {} vs {}: over [0.05, 0.7) s max differences: tip {:.2e} m, 1 ms means of u {:.2e}, S/R {:.2e}, "
              "x (relative) {:.2e}; up to {:.3f} s tip {:.2e} m; stop times differ by {:.1e} s".format(
                  d["a"], d["b"], d["max_tip_difference_before_0.7s"], d["max_u_1ms_difference_before_0.7s"],
                  d["max_level_difference_before_0.7s"], d["max_x_relative_difference_before_0.7s"],
                  d["up_to"], d["max_tip_difference"], d["stop_time_difference"]))
    print("   observed orders in dt over [0.05, 0.7) s: u {:.2f}, S/R {:.2f}, x {:.2f}".format(
        *result["ladder"]["dt_orders_before_0.7s"].values()))
    print("   observed orders in dz over [0.05, 0.7) s: tip {:.2f}, u {:.2f}, S/R {:.2f}, x {:.2f}".format(
        *result["ladder"]["dz_orders_before_0.7s"].values()))
    print("5. phase of x drawn at the hand-overs:")
    for key, p in result["phases"].items():
        print("   {}: {} of {} runs leave |p(s,t)| < B, at {:.4f} .. {:.4f} s (median {:.4f})".format(
            key, p["left_barrier_domain"], p["seeds"], p["stop_time_min"], p["stop_time_max"], p["stop_time_median"]))


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m sim.fast_study", description=__doc__.splitlines()[0])
    parser.add_argument("--json", action="store_true", help="print the results as JSON")
    args = parser.parse_args(argv)
    result = study()
    if args.json:
        json.dump(result, sys.stdout, indent=1)
        print()
    else:
        _print(result)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
