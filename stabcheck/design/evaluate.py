"""One candidate design, judged: exact certification first, then the ensemble in the continuous loop.

:func:`evaluate_batch` takes the candidates of one generation and, in order,

1. decides the chosen mode's conditions (44)-(51), Lemma 3 for all of them at once
   (:func:`stabcheck.search.scan.decide_batch`: the exact elimination, floats only where
   their rounding cannot change the sign) -- a hard constraint;
2. for each certified one, finds the exact rational point with the largest smallest
   normalised slack (:func:`stabcheck.search.certify.certified_verdict`: the convex
   program's max-min point, rounded and checked in Fractions) and compares that slack with
   the required margin;
3. simulates the ensemble of the :class:`~stabcheck.design.problem.SimulationPlan` with the
   continuous loop (:func:`stabcheck.validation.simulation.simulate_cases`) and checks every
   :class:`~stabcheck.design.problem.Requirements` entry on every run;
4. for a candidate that meets all of them, repeats the ensemble at dt/2 and accepts it only
   when each run agrees with its refinement (same stop, trajectories within
   ``convergence_rtol``, the same requirement verdicts).

The fitness the optimiser minimises is the objective for a working design and a penalty
above any objective otherwise: 3000 + log(1 + |max G|) uncertified (max G <= 0 is the
elimination's certificate), 2000 + 10 x the margin shortfall, 1000 + the sum of the
normalised requirement violations (each clipped to [0, 10]).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field, replace
from fractions import Fraction
from typing import Any

import numpy as np

from sim import Disturbance, simulate_ensemble
from sim.converge import compare_runs
from sim.monitors import Monitors, compute_monitors
from stabcheck.model.conditions import ConditionSet
from stabcheck.model.constants import bound61, rho0
from stabcheck.model.params import AUX_FIELDS, Auxiliary, Design, Gains, Plant, rational_entry
from stabcheck.search.certify import CertificationError, certified_verdict
from stabcheck.search.optimum import certified_optimum
from stabcheck.search.scan import decide_batch
from stabcheck.validation.cases import Case, paper_case
from stabcheck.validation.draw import draw_cases
from stabcheck.validation.lyapunov import lyapunov_functional
from stabcheck.validation.simulation import REFUSALS, Run, RunSettings, simulate_cases

from .problem import Objective, Requirements, SimulationPlan
from .space import SearchSpace

__all__ = ["DesignProblem", "Certification", "ConvergenceEvidence", "RunEvidence", "RequirementCheck", "Evaluation",
           "Evaluator",
           "ensemble_cases", "certify_candidates", "free_string_evidence", "refinement_of",
           "with_simulation", "bound61_at_start", "simulate_candidate", "evaluate_batch", "PENALTY"]

#: fitness offsets of the three kinds of failure (above any objective value)
PENALTY = {"uncertified": 3000.0, "margin": 2000.0, "requirements": 1000.0}
#: a normalised violation is clipped to this (so one runaway run does not swamp the others)
MAX_VIOLATION = 10.0
#: the simulated quantities compared between a run and its dt/2 refinement
CONVERGENCE_QUANTITIES = ("p_s", "u", "ub", "x")


@dataclass(frozen=True)
class DesignProblem:
    """Everything fixed during a search: the plant, the base gains (uM, B and the non-free gains),
    the search space, the condition set, the requirements, the simulation plan and the objective."""

    plant: Plant
    base: Gains
    space: SearchSpace
    condition_set: ConditionSet
    requirements: Requirements = field(default_factory=Requirements)
    plan: SimulationPlan = field(default_factory=SimulationPlan)
    objective: Objective = field(default_factory=Objective)

    def __post_init__(self) -> None:
        if self.plan.include_paper_case and not float(self.base.B) > 0.1 * float(self.plant.s):
            raise ValueError(f"the paper's initial state p(s,0) = 0.1 s = {0.1 * float(self.plant.s):g} m is not "
                             f"below B = {float(self.base.B):g}: drop it from the ensemble or raise B")
        if self.requirements.settle_time >= self.plan.t_end:
            raise ValueError(f"--settle-time {self.requirements.settle_time:g} s must be shorter than the horizon "
                             f"--t-end {self.plan.t_end:g} s")

    def gains(self, values: Mapping[str, float]) -> Gains:
        return self.space.gains(self.base, values)

    def design(self, values: Mapping[str, float]) -> Design:
        return Design(self.plant, self.gains(values), source="design search")

    def settings(self, refined: bool = False) -> RunSettings:
        return self.plan.settings(refined)

    def to_dict(self) -> dict[str, Any]:
        return {"plant": self.plant.to_dict(), "base_gains": self.base.to_dict(), "space": self.space.to_dict(),
                "mode": self.condition_set.name, "requirements": self.requirements.to_dict(),
                "simulation": self.plan.to_dict(), "objective": self.objective.to_dict()}


def ensemble_cases(plant: Plant, plan: SimulationPlan) -> list[Case]:
    """The paper's initial state (if included) and ``plan.drawn`` reproducible drawn states."""
    cases = [paper_case(float(plant.s))] if plan.include_paper_case else []
    if plan.drawn:
        drawn = draw_cases(plan.drawn, plan.seed, max_amplitude=plan.amplitude_fraction,
                           max_velocity=plan.velocity_fraction, controller_states=False)
        cases += [replace(c, label=f"drawn {i}") for i, c in enumerate(drawn)]
    return cases


# --------------------------------------------------------------------------------------
# certification
# --------------------------------------------------------------------------------------

@dataclass(frozen=True)
class Certification:
    """The exact verdict of one candidate and, when feasible, its point's smallest normalised slack."""

    feasible: bool
    max_G: float                     # the elimination's max G (> 0 feasible; <= 0 is the certificate)
    min_slack: Fraction | None       # at the exact point (feasible only)
    point: dict[str, Fraction] | None
    point_source: str
    decay_rate: Fraction | None = None   # certified optimum of sigma (54), when asked for

    def meets(self, margin: float) -> bool:
        return self.feasible and self.min_slack is not None and self.min_slack >= Fraction(repr(margin))

    def to_dict(self) -> dict[str, Any]:
        return {"feasible": self.feasible, "max_G": self.max_G,
                "min_slack": None if self.min_slack is None else rational_entry(self.min_slack),
                "point": None if self.point is None else {k: rational_entry(v) for k, v in self.point.items()},
                "point_source": self.point_source,
                "decay_rate": None if self.decay_rate is None else rational_entry(self.decay_rate)}


def certify_candidates(problem: DesignProblem, candidates: Sequence[Mapping[str, float]],
                       with_decay_rate: bool = False) -> list[Certification]:
    """Exact verdicts for a batch (one vectorised decision), then each feasible one's max-min point."""
    if not candidates:
        return []
    cset = problem.condition_set
    names = problem.space.names
    changes = {n: np.array([c[n] for c in candidates]) for n in names}
    batch = decide_batch(cset, problem.plant, problem.base, changes)
    out = []
    for i, cand in enumerate(candidates):
        G = float(batch.max_G[i])
        if not bool(batch.feasible[i]):
            out.append(Certification(False, G, None, None, "the exact elimination (infeasible)"))
            continue
        gains = problem.gains(cand)
        verdict = certified_verdict(cset, problem.plant, gains)
        if not verdict.feasible:   # the batch decision and the single one are the same elimination
            raise CertificationError(f"decide_batch and decide disagree at {dict(cand)} -- please report this")
        sigma = None
        if with_decay_rate:
            opt = certified_optimum(cset, problem.plant, gains, "decay-rate")
            sigma = None if opt is None else opt.value
        point = {k: getattr(verdict.point.aux, k) for k in AUX_FIELDS}
        out.append(Certification(True, G, verdict.point.min_slack, point, verdict.point_source, sigma))
    return out


# --------------------------------------------------------------------------------------
# simulation evidence
# --------------------------------------------------------------------------------------

@dataclass(frozen=True)
class RunEvidence:
    """What one run of the ensemble did, against the requirements."""

    label: str
    completed: bool
    stop_reason: str
    max_abs_boundary_deflection: float
    barrier_margin: float              # 1 - max |p(s,t)| / B
    settling_time: float | None        # first stored t after which |p(s,t)| <= tol B up to t_end
    residual_after_settle: float       # max |p(s,t)| / (tol B) over [settle_time, t_end]
    saturated_fraction: float
    max_abs_x: float
    max_abs_ub_over_uM: float
    input_energy: float                # int u^2 dt (trapezoid over the stored samples)
    nussbaum_integral: float
    resolved: bool
    max_phase_step: float
    verdict: str

    def to_dict(self) -> dict[str, Any]:
        out: dict[str, Any] = {}
        for k, v in self.__dict__.items():
            out[k] = (None if isinstance(v, float) and not math.isfinite(v) else v)
        return out


def _evidence(run: Run, label: str, gains: Gains, req: Requirements) -> RunEvidence:
    mon: Monitors = compute_monitors(run.trajectory)
    B, uM = float(gains.B), float(gains.uM)
    t = run.t
    ps = np.abs(run.signals["p_s"])
    tol = req.settle_tolerance * B
    above = np.flatnonzero(ps > tol)
    completed = run.completed and mon.finite
    if not completed:
        settling: float | None = None
    elif above.size == 0:
        settling = 0.0
    elif above[-1] + 1 < t.size:
        settling = float(t[above[-1] + 1])
    else:
        settling = None
    late = ps[t >= req.settle_time - 1e-12]
    residual = float(late.max()) / tol if late.size and completed else float("inf")
    u = run.signals["u"]
    energy = float(np.sum(0.5 * (u[1:] ** 2 + u[:-1] ** 2) * np.diff(t))) if t.size > 1 else 0.0
    x_abs = max(abs(mon.x_min), abs(mon.x_max))
    return RunEvidence(label, completed, run.stop_reason, mon.max_abs_boundary_deflection,
                       1.0 - mon.max_abs_boundary_deflection / B, settling, residual, mon.saturated_fraction,
                       x_abs, mon.max_abs_ub / uM, energy, mon.nussbaum_integral, mon.resolved,
                       mon.max_phase_step, mon.verdict)


def bound61_at_start(problem: DesignProblem, e: Evaluation | Mapping[str, float],
                     cert: Certification | None = None) -> float | None:
    """R(0) of (61), sqrt(2 s/(zeta sigma1 T) [H(0) + rho0/sigma]), at the paper's initial state and the
    candidate's certified point (None without one).  H(0) of (31) from the simulator's first stored level
    (v1, v2, v3 as the controller computes them; the quadratures of :mod:`stabcheck.validation.lyapunov`)."""
    values = e.values if isinstance(e, Evaluation) else dict(e)
    cert = e.certification if isinstance(e, Evaluation) else cert
    if cert is None or not cert.feasible or cert.point is None or not problem.plan.include_paper_case:
        return None
    design = problem.design(values)
    settings = replace(problem.settings(), t_end=2 * problem.plan.dt * problem.plan.store_every)
    run = simulate_cases(design, [paper_case(float(problem.plant.s))], settings)[0]
    aux = Auxiliary(**cert.point)
    H0 = float(lyapunov_functional(run, design.plant, design.gains, aux).H[0])
    v = problem.condition_set.values(design.plant, design.gains, aux, exact=False)
    return bound61(v, H0, float(rho0(v)))


def free_string_evidence(problem: DesignProblem, cases: Sequence[Case]) -> tuple[RunEvidence, ...]:
    """The ensemble without control (u = 0), judged like a candidate: the baseline a design must beat."""
    plant, gains, st = problem.plant, problem.base, problem.settings()
    ens = simulate_ensemble(plant, gains, free=True, t_end=st.t_end, dt=st.dt, dz=st.dz, store_every=st.store_every,
                            p0s=[c.initial_deflection(plant, gains) for c in cases],
                            pdot0s=[c.initial_velocity(plant) for c in cases],
                            disturbances=[Disturbance(c.disturbance_function(plant, st.t_end), float(plant.D),
                                                      c.disturbance.describe()) for c in cases],
                            x0s=[float(c.x0) for c in cases], ub0s=[c.ub0(gains) for c in cases])
    return tuple(_evidence(Run(traj, st, float(gains.omega_x)), c.label, gains, problem.requirements)
                 for traj, c in zip(ens.trajectories, cases, strict=True))


def refinement_of(problem: DesignProblem, evaluation: Evaluation, cases: Sequence[Case]) -> ConvergenceEvidence | None:
    """The dt/2 check of a simulated candidate that was not checked (a nearest miss): do its verdicts,
    failing ones included, survive refinement?"""
    if not evaluation.checks:
        return None
    runs, why = simulate_candidate(problem, evaluation.values, cases)
    if runs is None:
        return ConvergenceEvidence(False, (), (why,))
    return convergence_evidence(problem, evaluation.values, cases, runs, evaluation.checks)


def with_simulation(problem: DesignProblem, evaluation: Evaluation, cases: Sequence[Case]) -> Evaluation:
    """``evaluation`` with its ensemble simulated and checked even where the certificate stopped it
    (for the side-by-side comparison of the base gains); its stage and fitness are unchanged."""
    if evaluation.runs:
        return evaluation
    runs, why = simulate_candidate(problem, evaluation.values, cases)
    if runs is None:
        return replace(evaluation, note=why)
    gains = problem.gains(evaluation.values)
    evidence = tuple(_evidence(r, c.label, gains, problem.requirements) for r, c in zip(runs, cases, strict=True))
    return replace(evaluation, runs=evidence, checks=tuple(requirement_checks(evidence, problem.requirements)),
                   note=evaluation.note
                   or f"simulated for comparison; the search stopped it at stage {evaluation.stage}")


def simulate_candidate(problem: DesignProblem, values: Mapping[str, float], cases: Sequence[Case],
                       refined: bool = False) -> tuple[list[Run] | None, str]:
    """The ensemble of one candidate (one ensemble call); None and the reason when the simulator refuses."""
    try:
        return simulate_cases(problem.design(values), cases, problem.settings(refined)), ""
    except REFUSALS as exc:
        return None, f"the simulator refused the run: {exc}"


@dataclass(frozen=True)
class RequirementCheck:
    """One requirement on the ensemble: its worst value, the limit, and the normalised violation (0 = met)."""

    name: str
    value: float
    limit: float
    violation: float
    description: str

    @property
    def met(self) -> bool:
        return self.violation == 0.0

    def to_dict(self) -> dict[str, Any]:
        return {"name": self.name, "value": self.value if math.isfinite(self.value) else None,
                "limit": self.limit, "met": self.met, "violation": self.violation,
                "description": self.description}


def _clip(v: float) -> float:
    return float(min(MAX_VIOLATION, max(0.0, v))) if not math.isnan(v) else MAX_VIOLATION


def requirement_checks(evidence: Sequence[RunEvidence], req: Requirements) -> list[RequirementCheck]:
    """The simulated requirements on the worst run of the ensemble."""
    n = len(evidence)
    failed = sum(not e.completed for e in evidence)
    worst_ps = max(1.0 - e.barrier_margin for e in evidence)
    settle = [e.settling_time if e.settling_time is not None else math.inf for e in evidence]
    residual = max(e.residual_after_settle for e in evidence)
    sat = max(e.saturated_fraction for e in evidence)
    x_abs = max(e.max_abs_x for e in evidence)
    ub_abs = max(e.max_abs_ub_over_uM for e in evidence)
    unresolved = sum(not e.resolved for e in evidence)
    limit_ps = 1.0 - req.barrier_margin
    return [
        RequirementCheck("completed", float(failed), 0.0, _clip(MAX_VIOLATION * failed / n),
                         "every run reaches t_end with finite values"),
        RequirementCheck("barrier", worst_ps, limit_ps, _clip((worst_ps - limit_ps) / req.barrier_margin
                                                              if req.barrier_margin else worst_ps - limit_ps),
                         f"max |p(s,t)| / B <= 1 - barrier_margin = {limit_ps:g}"),
        RequirementCheck("settling", max(settle), req.settle_time, _clip(residual - 1.0),
                         f"|p(s,t)| <= {req.settle_tolerance:g} B for t in [{req.settle_time:g} s, t_end]"),
        RequirementCheck("saturation", sat, req.max_saturated_fraction,
                         _clip((sat - req.max_saturated_fraction) / max(req.max_saturated_fraction, 0.01)),
                         f"saturated (|u| >= 0.99 uM) at most {req.max_saturated_fraction:g} of the time"),
        RequirementCheck("x_bounded", x_abs, req.max_abs_x,
                         _clip(math.log10(x_abs / req.max_abs_x)) if x_abs > req.max_abs_x else 0.0,
                         f"|x(t)| <= {req.max_abs_x:g}"),
        RequirementCheck("ub_bounded", ub_abs, req.max_abs_ub,
                         _clip(math.log10(ub_abs / req.max_abs_ub)) if ub_abs > req.max_abs_ub else 0.0,
                         f"|ub(t)| <= {req.max_abs_ub:g} uM"),
        RequirementCheck("resolved", float(unresolved), 0.0, _clip(MAX_VIOLATION * unresolved / n),
                         "dt resolves x's phase and the loop's growing rates on every run (max |x'| dt <= 0.1)"),
    ]


@dataclass(frozen=True)
class ConvergenceEvidence:
    """Each run against its dt/2 refinement."""

    converged: bool
    runs: tuple[dict[str, Any], ...]
    problems: tuple[str, ...]

    def to_dict(self) -> dict[str, Any]:
        return {"converged": self.converged, "runs": list(self.runs), "problems": list(self.problems)}


def convergence_evidence(problem: DesignProblem, values: Mapping[str, float], cases: Sequence[Case],
                         runs: Sequence[Run], checks: Sequence[RequirementCheck]) -> ConvergenceEvidence:
    """Repeat the ensemble at dt/2 (same stored instants) and compare run by run and verdict by verdict."""
    fine_runs, why = simulate_candidate(problem, values, cases, refined=True)
    if fine_runs is None:
        return ConvergenceEvidence(False, (), (why,))
    rtol = problem.requirements.convergence_rtol
    interval = problem.plan.dt * problem.plan.store_every
    problems: list[str] = []
    out = []
    gains = problem.gains(values)
    for case, a, b in zip(cases, runs, fine_runs, strict=True):
        label = case.label or "case"
        cmp = compare_runs(a.trajectory, b.trajectory, interval, a.z.size, CONVERGENCE_QUANTITIES)
        if a.stop_reason != b.stop_reason:
            problems.append(f"{label}: ends {a.stop_reason} with dt, {b.stop_reason} with dt/2")
        for q in CONVERGENCE_QUANTITIES:
            d, size = cmp.differences[q], cmp.scales[q]
            if not math.isfinite(d) or d > rtol * size:
                problems.append(f"{label}: {q} differs by {d:.3g} at dt/2, more than {rtol:g} of its size {size:.3g}")
        out.append({"label": label, "differences": {q: (v if math.isfinite(v) else None)
                                                    for q, v in cmp.differences.items()},
                    "scales": cmp.scales, "compared_until": cmp.compared_until})
    fine_ev = [_evidence(r, c.label, gains, problem.requirements) for r, c in zip(fine_runs, cases, strict=True)]
    for coarse, fine in zip(checks, requirement_checks(fine_ev, problem.requirements), strict=True):
        if coarse.met != fine.met:
            problems.append(f"requirement {coarse.name} is {'met' if coarse.met else 'not met'} with dt and "
                            f"{'met' if fine.met else 'not met'} with dt/2")
    return ConvergenceEvidence(not problems, tuple(out), tuple(problems))


# --------------------------------------------------------------------------------------
# one candidate, judged
# --------------------------------------------------------------------------------------

@dataclass(frozen=True)
class Evaluation:
    """One candidate: its gains, certificate, simulation evidence, requirement checks, objective, fitness."""

    values: dict[str, float]
    fitness: float
    working: bool
    certification: Certification | None = None
    checks: tuple[RequirementCheck, ...] = ()
    runs: tuple[RunEvidence, ...] = ()
    convergence: ConvergenceEvidence | None = None
    terms: dict[str, float] = field(default_factory=dict)
    objective: float | None = None
    stage: str = ""                     # how far it got: uncertified | margin | requirements | converged | working
    note: str = ""

    @property
    def binding(self) -> str | None:
        """The requirement that fails worst (None when it works)."""
        if self.working:
            return None
        if self.stage in ("uncertified", "margin"):
            return "certified" if self.stage == "uncertified" else "certificate_margin"
        failing = [c for c in self.checks if not c.met]
        if failing:
            return max(failing, key=lambda c: c.violation).name
        return "converged" if self.stage == "converged" else self.stage or None

    @property
    def certificate_margin(self) -> float | None:
        c = self.certification
        return None if c is None or c.min_slack is None else float(c.min_slack)

    def to_dict(self) -> dict[str, Any]:
        return {"gains": dict(self.values), "fitness": self.fitness, "working": self.working,
                "stage": self.stage, "binding": self.binding, "note": self.note,
                "certificate": None if self.certification is None else self.certification.to_dict(),
                "certificate_margin": self.certificate_margin,
                "requirements": [c.to_dict() for c in self.checks],
                "runs": [r.to_dict() for r in self.runs],
                "convergence": None if self.convergence is None else self.convergence.to_dict(),
                "objective_terms": dict(self.terms), "objective": self.objective}


#: a batch evaluator: the candidates of one generation -> their evaluations (injectable for tests)
Evaluator = Callable[[Sequence[Mapping[str, float]]], list[Evaluation]]


def objective_terms(problem: DesignProblem, evidence: Sequence[RunEvidence], cert: Certification) -> dict[str, float]:
    t_end, B, uM = problem.plan.t_end, float(problem.base.B), float(problem.base.uM)
    settle = [e.settling_time if e.settling_time is not None else t_end for e in evidence]
    terms = {"settling": max(settle) / t_end,
             "peak": max(e.max_abs_boundary_deflection for e in evidence) / B,
             "energy": float(np.mean([e.input_energy for e in evidence])) / (uM ** 2 * t_end)}
    if cert.decay_rate is not None:
        terms["decay-rate"] = -float(cert.decay_rate)
    return terms


def evaluate_batch(problem: DesignProblem, candidates: Sequence[Mapping[str, float]],
                   cases: Sequence[Case] | None = None, check_convergence: bool = True) -> list[Evaluation]:
    """Evaluate one generation (see the module docstring)."""
    cases = ensemble_cases(problem.plant, problem.plan) if cases is None else cases
    req = problem.requirements
    certs = certify_candidates(problem, candidates, with_decay_rate="decay-rate" in problem.objective.names)
    out = []
    for cand, cert in zip(candidates, certs, strict=True):
        values = dict(cand)
        if not cert.feasible:
            out.append(Evaluation(values, PENALTY["uncertified"] + math.log1p(max(0.0, -cert.max_G)), False, cert,
                                  stage="uncertified"))
            continue
        if not cert.meets(req.certificate_margin):
            slack = float(cert.min_slack) if cert.min_slack is not None else 0.0
            short = (req.certificate_margin - slack) / max(req.certificate_margin, 1e-12)
            out.append(Evaluation(values, PENALTY["margin"] + 10 * min(1.0, max(0.0, short)), False, cert,
                                  stage="margin"))
            continue
        runs, why = simulate_candidate(problem, values, cases)
        if runs is None:
            out.append(Evaluation(values, PENALTY["requirements"] + 10 * MAX_VIOLATION, False, cert,
                                  stage="requirements", note=why))
            continue
        gains = problem.gains(values)
        evidence = [_evidence(r, c.label, gains, req) for r, c in zip(runs, cases, strict=True)]
        checks = requirement_checks(evidence, req)
        if req.bound61_at_start:
            r0 = bound61_at_start(problem, values, cert)
            ratio = float("inf") if r0 is None else r0 / float(problem.base.B)
            checks.append(RequirementCheck("bound61_at_start", ratio, 1.0, _clip(ratio - 1.0) if ratio >= 1.0 else 0.0,
                                           "R(0) of (61) at the paper's initial state below B (the theorem "
                                           "itself guarantees the constraint)"))
        terms = objective_terms(problem, evidence, cert)
        objective = problem.objective.value(terms)
        violation = sum(c.violation for c in checks)
        if violation > 0:
            out.append(Evaluation(values, PENALTY["requirements"] + violation, False, cert, tuple(checks),
                                  tuple(evidence), None, terms, objective, "requirements"))
            continue
        conv = convergence_evidence(problem, values, cases, runs, checks) if check_convergence else None
        if conv is not None and not conv.converged:
            out.append(Evaluation(values, PENALTY["requirements"] + 1.0, False, cert, tuple(checks), tuple(evidence),
                                  conv, terms, objective, "converged"))
            continue
        out.append(Evaluation(values, objective, True, cert, tuple(checks), tuple(evidence), conv, terms, objective,
                              "working"))
    return out
