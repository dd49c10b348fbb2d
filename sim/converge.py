"""Convergence of a run under refinement of dt, of dz and of both together.

Three ladders from the base (dt, dz): dt, dt/2, dt/4 at fixed dz; dz, dz/2, dz/4 at
fixed dt; and (dt, dz), (dt/2, dz/2), (dt/4, dz/4) together (the refinement whose limit
is the PDE's solution when the errors in dt and dz do not cancel).  Every run is
sampled on the same instants (every ``sample_interval`` seconds) and on the base
grid's nodes (which every refined grid contains); for each observed quantity the
study reports the maximum difference between successive runs of a ladder over the
window they have in common, the ratio of successive differences and the observed
order log2(ratio).  The input is compared as ``u_mean``, the exact mean of the
applied input over each sample interval (its samples jump where it switches).

Verdict (``converged``): every ladder's runs end the same way (same stop reason,
stop times within ``time_tolerance``), each comparison has at least
:data:`MIN_COMMON_SAMPLES` sample intervals in common (a shorter run is refused, not
called converged), and for each quantity the finest difference is at most ``rtol``
times the quantity's size on the finest run *over the common window* (a run that
blows up after the others stopped does not set the scale), and the differences
shrink (ratio >= ``min_ratio``) unless they are already below ``noise_floor`` times
that size (accumulated round-off).  Otherwise the report says which quantity failed
and why.  The monitors' verdicts of all runs are reported too, so a finding that
does not depend on the resolution (e.g. "the constraint is left") can be told apart
from trajectories that do not converge pointwise.

:func:`half_step_check` is the cheap form used by ``simulate``: the run repeated at
dt/2, compared on the common window.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from stabcheck.model.params import Gains, Plant

from .grid import Grid
from .monitors import compute_monitors
from .run import DEFAULT_LOOP, paper_initial_deflection, simulate, simulate_ensemble
from .settings import SimSettings
from .trajectory import Trajectory

__all__ = ["convergence_study", "ConvergenceReport", "Ladder", "QUANTITIES", "PerturbationStatistics",
           "half_step_check", "HalfStepCheck", "MIN_COMMON_SAMPLES", "compare_runs"]

#: Quantities compared: the tip deflection, the input (interval means), the command, the Nussbaum state, the field.
QUANTITIES = ("p_s", "u", "ub", "x", "p_field")
#: fewer sample intervals than this in common: the runs are not compared (and not converged)
MIN_COMMON_SAMPLES = 5


@dataclass(frozen=True)
class Ladder:
    """One refinement ladder (in dt, in dz, or in both: ``parameter`` "dt", "dz", "dt,dz"): runs,
    differences, ratios, observed orders; ``values`` are the refined parameter's values (dt for "dt,dz")."""

    parameter: str
    values: tuple[float, ...]
    runs: tuple[dict[str, Any], ...]
    differences: dict[str, tuple[float, ...]]
    scales: dict[str, float]
    compared_until: tuple[float, ...]
    problems: tuple[str, ...]

    @property
    def converged(self) -> bool:
        return not self.problems

    def ratios(self) -> dict[str, tuple[float | None, ...]]:
        out: dict[str, tuple[float | None, ...]] = {}
        for name, diffs in self.differences.items():
            out[name] = tuple((diffs[i] / diffs[i + 1]) if diffs[i + 1] > 0 else None for i in range(len(diffs) - 1))
        return out

    def observed_orders(self) -> dict[str, tuple[float | None, ...]]:
        return {name: tuple(math.log2(r) if r is not None and r > 0 else None for r in ratios)
                for name, ratios in self.ratios().items()}

    def to_dict(self) -> dict[str, Any]:
        return {"parameter": self.parameter, "values": list(self.values), "converged": self.converged,
                "differences": {k: list(v) for k, v in self.differences.items()},
                "ratios": {k: list(v) for k, v in self.ratios().items()},
                "observed_orders": {k: list(v) for k, v in self.observed_orders().items()},
                "scales": self.scales, "compared_until": list(self.compared_until), "problems": list(self.problems),
                "runs": list(self.runs)}


@dataclass(frozen=True)
class PerturbationStatistics:
    """Monitors of an ensemble of runs whose p(z,0) is perturbed by a relative ``size`` at one (dt, dz).

    For a chaotic closed loop single trajectories do not converge, but these
    statistics can: they are what a refinement study of such a loop should compare.
    ``late_boundary_deflection_median`` is the median, over the runs that reached t_end,
    of max |p(s,t)| over the last quarter of the horizon (None when none did).
    """

    dt: float
    dz: float
    runs: int
    size: float
    left_barrier_fraction: float
    non_finite_fraction: float
    ok_fraction: float
    stop_time_min: float
    stop_time_median: float
    stop_time_max: float
    saturated_fraction_min: float
    saturated_fraction_median: float
    max_abs_ub_median: float
    late_boundary_deflection_median: float | None
    verdict_counts: dict[str, int]

    def to_dict(self) -> dict[str, Any]:
        return dict(self.__dict__)


@dataclass(frozen=True)
class ConvergenceReport:
    """The study's result; ``converged`` is True only when all three ladders converge."""

    converged: bool
    time: Ladder
    space: Ladder
    verdicts_agree: bool
    verdict_codes: tuple[str, ...]
    settings: dict[str, Any] = field(default_factory=dict)
    perturbations: tuple[PerturbationStatistics, ...] = ()
    both: Ladder | None = None

    @property
    def ladders(self) -> tuple[Ladder, ...]:
        return (self.time, self.space) + ((self.both,) if self.both is not None else ())

    @property
    def loop(self) -> str:
        return str(self.settings.get("run_options", {}).get("loop", "continuous"))

    @property
    def summary(self) -> str:
        which = f"({self.loop} loop) "
        if self.converged:
            return (f"CONVERGED {which}under dt -> dt/2 -> dt/4, dz -> dz/2 -> dz/4 and both together: every "
                    f"compared quantity agrees to rtol = {self.settings['rtol']:g} over the common window and the "
                    "differences shrink")
        lines = [f"NOT CONVERGED {which}:"] + [f"  {p}" for lad in self.ladders for p in lad.problems]
        if self.verdicts_agree:
            lines.append(f"  (the monitors' verdict is the same in every run: {self.verdict_codes[0]})")
        else:
            lines.append(f"  (the monitors' verdicts differ between runs: {', '.join(self.verdict_codes)})")
        for st in self.perturbations:
            lines.append(f"  perturbed ensemble at dt = {st.dt:g}, dz = {st.dz:g} ({st.runs} runs, relative size "
                         f"{st.size:g}): {100 * st.left_barrier_fraction:.0f}% leave |p(s,t)| < B "
                         f"(stop times {st.stop_time_min:.3g}-{st.stop_time_max:.3g} s, median "
                         f"{st.stop_time_median:.3g}), {100 * st.ok_fraction:.0f}% ok, saturated >= "
                         f"{100 * st.saturated_fraction_min:.1f}% of the time")
        return "\n".join(lines)

    def to_dict(self) -> dict[str, Any]:
        out = {"converged": self.converged, "loop": self.loop, "summary": self.summary,
               "verdicts_agree": self.verdicts_agree, "verdict_codes": list(self.verdict_codes),
               "settings": self.settings, "time_refinement": self.time.to_dict(),
               "space_refinement": self.space.to_dict(),
               "perturbations": [p.to_dict() for p in self.perturbations]}
        if self.both is not None:
            out["joint_refinement"] = self.both.to_dict()
        return out


def _run_summary(traj: Trajectory) -> dict[str, Any]:
    mon = compute_monitors(traj).to_dict()
    keep = ("verdict_code", "stop_reason", "stop_time", "max_abs_boundary_deflection", "first_breach_time",
            "max_abs_u", "max_abs_ub", "x_min", "x_max", "u_sign_changes", "saturated_fraction", "loop",
            "phase_resolved", "max_phase_step", "growth_resolved", "max_growth_step")
    out = {k: mon[k] for k in keep}
    out.update({"dt": traj.made_with[2].dt, "dz": traj.made_with[2].dz})
    return out


def _on_grid(t: np.ndarray, interval: float) -> np.ndarray:
    """Mask of the instants that are multiples of ``interval``."""
    k = np.rint(t / interval)
    return np.abs(t - k * interval) <= 1e-9 * max(1.0, interval)


def _sample(traj: Trajectory, name: str, base_nodes: int) -> np.ndarray:
    if name == "p_field":
        step = (traj.z.size - 1) // (base_nodes - 1)
        return traj.p[:, ::step]
    if name == "u" and traj.u_mean is not None:
        return traj.u_mean
    return traj.signals[name]


@dataclass(frozen=True)
class Comparison:
    """Two runs on their common sampling grid: max differences and sizes over the common window."""

    common_samples: int
    compared_until: float
    differences: dict[str, float]
    scales: dict[str, float]


def compare_runs(a: Trajectory, b: Trajectory, sample_interval: float, base_nodes: int,
                 quantities: tuple[str, ...] = QUANTITIES) -> Comparison:
    """Max |a - b| of each quantity over the instants both stored on the ``sample_interval`` grid,
    and each quantity's size max |b| over those same instants (the common window).

    A run that stops also stores its last good level, which is off the grid: it is left out.
    The input is compared as its interval means (``u_mean``), which the two runs define over the
    same intervals.
    """
    on_a = _on_grid(a.t, sample_interval)
    on_b = _on_grid(b.t, sample_interval)
    common = min(int(on_a.sum()), int(on_b.sum()))
    differences: dict[str, float] = {}
    scales: dict[str, float] = {}
    for q in quantities:
        xa = _sample(a, q, base_nodes)[on_a][:common]
        xb = _sample(b, q, base_nodes)[on_b][:common]
        if q == "u":              # the first sample's mean is the single level t = 0
            xa, xb = xa[1:], xb[1:]
        differences[q] = float(np.abs(xa - xb).max()) if xa.size else float("nan")
        scales[q] = float(np.abs(xb).max(initial=0.0))
    until = float(a.t[on_a][common - 1]) if common else 0.0
    return Comparison(common, until, differences, scales)


def _ladder(parameter: str, values: tuple[float, ...], trajs: list[Trajectory], base_nodes: int,
            sample_interval: float, rtol: float, min_ratio: float, time_tolerance: float,
            noise_floor: float) -> Ladder:
    runs = tuple(_run_summary(t) for t in trajs)
    problems: list[str] = []
    differences: dict[str, list[float]] = {q: [] for q in QUANTITIES}
    until: list[float] = []
    comparisons = []
    for a, b in zip(trajs[:-1], trajs[1:], strict=False):
        if a.stop_reason != b.stop_reason:
            problems.append(f"{parameter} ladder: runs end differently ({a.stop_reason} at t = {a.stop_time:.6g} s "
                            f"vs {b.stop_reason} at t = {b.stop_time:.6g} s)")
        elif abs(a.stop_time - b.stop_time) > time_tolerance:
            problems.append(f"{parameter} ladder: stop times differ: {a.stop_time:.6g} s vs {b.stop_time:.6g} s")
        cmp = compare_runs(a, b, sample_interval, base_nodes)
        comparisons.append(cmp)
        until.append(cmp.compared_until)
        if cmp.common_samples - 1 < MIN_COMMON_SAMPLES:
            problems.append(f"{parameter} ladder: the runs have only {max(cmp.common_samples - 1, 0)} sample "
                            f"intervals of {sample_interval:g} s in common (until t = {cmp.compared_until:.6g} s), "
                            f"fewer than {MIN_COMMON_SAMPLES}: nothing to call converged")
        for q in QUANTITIES:
            differences[q].append(cmp.differences[q])
    scales = dict(comparisons[-1].scales)
    for q in QUANTITIES:
        diffs = differences[q]
        scale = scales[q]
        if scale == 0.0:
            continue
        if not math.isfinite(diffs[-1]) or diffs[-1] > rtol * scale:
            problems.append(f"{parameter} ladder: {q} differs by {diffs[-1]:.3g} between the two finest runs, "
                            f"more than rtol = {rtol:g} of its size {scale:.3g} over the common window")
        elif (len(diffs) > 1 and diffs[-1] > 0 and diffs[-2] / diffs[-1] < min_ratio
              and diffs[-2] > noise_floor * scale):
            problems.append(f"{parameter} ladder: {q} differences do not shrink ({diffs[-2]:.3g} then {diffs[-1]:.3g})")
    return Ladder(parameter, values, runs, {q: tuple(v) for q, v in differences.items()}, scales, tuple(until),
                  tuple(problems))


@dataclass(frozen=True)
class HalfStepCheck:
    """A run against itself at dt/2 over their common window (``simulate``'s convergence check).

    ``converged`` when both end the same way (stop times within two base steps), they have at
    least :data:`MIN_COMMON_SAMPLES` sample intervals in common, and p(s,t), the interval means
    of u, ub and x differ by at most ``rtol`` of their sizes over that window.
    """

    converged: bool
    dt: float
    half_dt: float
    sample_interval: float
    compared_until: float
    differences: dict[str, float]
    scales: dict[str, float]
    stop: tuple[str, float, str, float]
    rtol: float
    problems: tuple[str, ...]

    def to_dict(self) -> dict[str, Any]:
        return {"converged": self.converged, "dt": self.dt, "half_dt": self.half_dt,
                "sample_interval": self.sample_interval, "compared_until": self.compared_until,
                "differences": {k: (v if math.isfinite(v) else None) for k, v in self.differences.items()},
                "scales": self.scales, "rtol": self.rtol,
                "stop": {"run": [self.stop[0], self.stop[1]], "half_dt": [self.stop[2], self.stop[3]]},
                "problems": list(self.problems)}


def half_step_check(plant: Plant, gains: Gains, traj: Trajectory, *, rtol: float = 1e-2,
                    sample_interval: float | None = None, **run_kwargs: Any) -> HalfStepCheck:
    """Repeat ``traj``'s run at dt/2 (same options, ``run_kwargs`` as given to :func:`sim.simulate`)
    and compare the two on the common window, sampled every ``sample_interval`` (default the
    run's stored spacing if at most 0.01 s, which needs no second run at dt; else 0.01 s); converged
    when every compared quantity agrees to ``rtol`` of its size over that window (:class:`HalfStepCheck`)."""
    ran = traj.made_with[2]
    dt = ran.dt
    every = ran.store_every
    if sample_interval is None:
        # the run's own spacing (no second run at dt), unless it stored too little to compare
        sample_interval = dt * every if dt * every <= 0.01 * (1 + 1e-9) else 0.01
    per = max(1, int(round(sample_interval / dt)))
    interval = per * dt
    kwargs = dict(run_kwargs)
    kwargs.update(dt=dt / 2, store_every=2 * per)
    kwargs.setdefault("t_end", ran.t_end)
    kwargs.setdefault("dz", ran.dz)
    kwargs.setdefault("loop", ran.loop)
    coarse = traj if every == per else simulate(plant, gains, **(dict(kwargs) | {"dt": dt, "store_every": per}))
    fine = simulate(plant, gains, **kwargs)
    base_nodes = traj.z.size
    quantities = ("p_s", "u", "ub", "x")
    cmp = compare_runs(coarse, fine, interval, base_nodes, quantities)
    problems: list[str] = []
    if coarse.stop_reason != fine.stop_reason:
        problems.append(f"the runs end differently: {coarse.stop_reason} at t = {coarse.stop_time:.6g} s with dt, "
                        f"{fine.stop_reason} at t = {fine.stop_time:.6g} s with dt/2")
    elif abs(coarse.stop_time - fine.stop_time) > 2 * dt:
        problems.append(f"stop times differ: {coarse.stop_time:.6g} s with dt, {fine.stop_time:.6g} s with dt/2")
    if cmp.common_samples - 1 < MIN_COMMON_SAMPLES:
        problems.append(f"only {max(cmp.common_samples - 1, 0)} sample intervals of {interval:g} s in common: "
                        "too short to call converged")
    for q in quantities:
        d, size = cmp.differences[q], cmp.scales[q]
        if not math.isfinite(d) or d > rtol * size:
            problems.append(f"{q} differs by {d:.3g} at dt/2, more than rtol = {rtol:g} of its size {size:.3g} "
                            f"up to t = {cmp.compared_until:.6g} s")
    return HalfStepCheck(not problems, dt, dt / 2, interval, cmp.compared_until, cmp.differences, cmp.scales,
                         (coarse.stop_reason, coarse.stop_time, fine.stop_reason, fine.stop_time), rtol,
                         tuple(problems))


def convergence_study(plant: Plant, gains: Gains, *, dt: float = SimSettings.dt, dz: float = SimSettings.dz,
                      levels: int = 3, t_end: float = SimSettings.t_end, sample_interval: float = 0.01,
                      rtol: float = 1e-2, min_ratio: float = 1.5, time_tolerance: float | None = None,
                      noise_floor: float = 1e-6,
                      perturbations: int = 0, perturbation_size: float = 1e-9, seed: int = 2020,
                      progress: Callable[[float], None] | None = None, **run_kwargs: Any) -> ConvergenceReport:
    """Run the three ladders (``levels`` runs each, halving dt, dz, and both) and compare them.

    Parameters
    ----------
    dt, dz
        the base resolution (default the paper's 1e-4 and 0.05).
    levels
        runs per ladder (default 3: h, h/2, h/4); the base run is shared, so 3 levels take 7 runs.
    t_end
        horizon of every run [s].
    sample_interval
        the runs are compared every ``sample_interval`` seconds (a multiple of ``dt``); ``t_end``
        must span at least :data:`MIN_COMMON_SAMPLES` of them.
    rtol, min_ratio, noise_floor
        converged when the finest difference is at most ``rtol`` times a quantity's size and the
        differences shrink by ``min_ratio`` (unless below ``noise_floor`` times the size:
        accumulated round-off need not shrink).
    time_tolerance
        stop times of successive runs must agree to this (default 10 base steps).
    perturbations, perturbation_size, seed
        if ``perturbations`` > 0, also run at each of the (dt, dz) of the ladders that many runs with p(z,0)
        multiplied by 1 + ``perturbation_size`` * xi (xi uniform in [-1, 1], seeded by ``seed``)
        and report their statistics (:class:`PerturbationStatistics`).
    progress
        called with the fraction of the ladder runs done.
    run_kwargs
        passed to :func:`sim.simulate` (free, p0, disturbance, omega_x, x0, ub0, loop, ...).
    """

    if levels < 2:
        raise ValueError(f"levels = {levels!r}: a convergence study needs at least 2 levels")
    per = sample_interval / dt
    if abs(per - round(per)) > 1e-9 * per or round(per) < 1:
        raise ValueError(f"sample_interval = {sample_interval:g} must be a multiple of dt = {dt:g}")
    if t_end < MIN_COMMON_SAMPLES * sample_interval * (1 - 1e-12):
        raise ValueError(f"t_end = {t_end:g} s is shorter than {MIN_COMMON_SAMPLES} sample intervals of "
                         f"{sample_interval:g} s: too short to compare; lengthen t_end or shorten sample_interval")
    tol = 10 * dt if time_tolerance is None else time_tolerance
    base_nodes = int(round(float(plant.s) / dz)) + 1
    cache: dict[tuple[float, float], Trajectory] = {}
    time_jobs = [(dt / 2**i, dz) for i in range(levels)]
    space_jobs = [(dt, dz / 2**i) for i in range(levels)]
    both_jobs = [(dt / 2**i, dz / 2**i) for i in range(levels)]
    jobs = list(dict.fromkeys(time_jobs + space_jobs + both_jobs))
    total_jobs = len(jobs) * (2 if perturbations > 0 else 1)
    done = 0

    def get(step: float, spacing: float) -> Trajectory:
        nonlocal done
        key = (step, spacing)
        if key not in cache:
            every = int(round(sample_interval / step))
            cache[key] = simulate(plant, gains, dt=step, dz=spacing, t_end=t_end, store_every=every, **run_kwargs)
            done += 1
            if progress is not None:
                progress(done / total_jobs)
        return cache[key]

    ladders = []
    for name, ladder_jobs, values in (("dt", time_jobs, [j[0] for j in time_jobs]),
                                      ("dz", space_jobs, [j[1] for j in space_jobs]),
                                      ("dt,dz", both_jobs, [j[0] for j in both_jobs])):
        trajs = [get(step, spacing) for step, spacing in ladder_jobs]
        ladders.append(_ladder(name, tuple(values), trajs, base_nodes, sample_interval, rtol, min_ratio, tol,
                               noise_floor))
    time_ladder, space_ladder, both_ladder = ladders
    stats_list = []
    for step, spacing in (jobs if perturbations > 0 else []):
        stats_list.append(_perturbed(plant, gains, step, spacing, t_end, sample_interval, perturbations,
                                     perturbation_size, seed, run_kwargs))
        done += 1
        if progress is not None:
            progress(done / total_jobs)
    stats = tuple(stats_list)
    codes = tuple(_run_summary(cache[key])["verdict_code"] for key in jobs)
    settings = {"dt": dt, "dz": dz, "levels": levels, "t_end": t_end, "sample_interval": sample_interval,
                "rtol": rtol, "min_ratio": min_ratio, "time_tolerance": tol, "noise_floor": noise_floor,
                "min_common_samples": MIN_COMMON_SAMPLES,
                "perturbations": perturbations, "perturbation_size": perturbation_size, "seed": seed,
                "run_options": {k: (v if isinstance(v, (int, float, str, bool, type(None))) else repr(v))
                                for k, v in run_kwargs.items()} | {"loop": run_kwargs.get("loop", DEFAULT_LOOP)}}
    return ConvergenceReport(all(lad.converged for lad in ladders), time_ladder, space_ladder,
                             len(set(codes)) == 1, codes, settings, stats, both_ladder)


def _perturbed(plant: Plant, gains: Gains, dt: float, dz: float, t_end: float, sample_interval: float, runs: int,
               size: float, seed: int, run_kwargs: dict[str, Any]) -> PerturbationStatistics:
    grid = Grid(float(plant.s), dz)
    base = grid.sample(run_kwargs.get("p0") or paper_initial_deflection, "p0")
    xi = np.random.default_rng(seed).uniform(-1.0, 1.0, runs)
    p0s = base[None, :] * (1.0 + size * xi[:, None])
    kwargs = {k: v for k, v in run_kwargs.items() if k not in ("p0", "pdot0", "disturbance", "x0", "ub0", "source")}
    ens = simulate_ensemble(plant, gains, p0s=p0s, pdot0s=run_kwargs.get("pdot0"),
                            disturbances=run_kwargs.get("disturbance"), x0s=run_kwargs.get("x0", 0.0),
                            ub0s=run_kwargs.get("ub0", 0.0), t_end=t_end, dt=dt, dz=dz,
                            store_every=int(round(sample_interval / dt)), **kwargs)
    mons = ens.monitors()
    stops = np.array([m.stop_time for m in mons])
    late = [float(np.abs(tr.p_s[tr.t >= 0.75 * t_end]).max()) for tr in ens.trajectories
            if tr.completed and np.any(tr.t >= 0.75 * t_end)]
    counts: dict[str, int] = {}
    for m in mons:
        counts[m.verdict_code] = counts.get(m.verdict_code, 0) + 1
    return PerturbationStatistics(
        dt=dt, dz=dz, runs=runs, size=size,
        left_barrier_fraction=float(np.mean([m.stop_reason == "left_barrier_domain" for m in mons])),
        non_finite_fraction=float(np.mean([m.stop_reason == "non_finite" for m in mons])),
        ok_fraction=float(np.mean([m.verdict_code == "ok" for m in mons])),
        stop_time_min=float(stops.min()), stop_time_median=float(np.median(stops)), stop_time_max=float(stops.max()),
        saturated_fraction_min=float(min(m.saturated_fraction for m in mons)),
        saturated_fraction_median=float(np.median([m.saturated_fraction for m in mons])),
        max_abs_ub_median=float(np.median([m.max_abs_ub for m in mons])),
        late_boundary_deflection_median=float(np.median(late)) if late else None, verdict_counts=counts)
