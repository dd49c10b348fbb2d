"""The theorem on simulated trajectories: Lyapunov functional (31), inequalities (36), (54)-(56), (60), (61).

Pure functions of a :class:`sim.Trajectory` (plus the plant, the gains and an
auxiliary point), and the :class:`ValidationResult` that collects every margin.

What is computed
----------------
* H(t) = Ha + Hb + Hc of (31) from the stored state, with the quadratures of
  :class:`sim.Grid` that the scheme conserves its energy under: ``integral``
  (trapezoidal, the lumped masses) for int p_t^2 and int p p_t, and
  ``integral_of_squared_gradient`` (cell slopes) for int p'^2.  Ha uses the
  controller's own v1, v2, v3 (7)-(9) as recorded by the simulator.
* (54) on every stored interval [t_k, t_k+1], in the form averaged over the
  interval: H' as (H_k+1 - H_k)/h (the exact mean of H'), sigma H by the
  trapezoid, and the Nussbaum term (1/omega_x)(eta N(x) - 1) x' through
  M v3 (u' + kappa eta ub) - x'/omega_x (:func:`nussbaum_increments`): the change of x
  and of the applied input u are taken exactly, so that the fast jumps of x and ub
  between stored instants do not turn into sampling errors.  At the interval's
  midpoint this is (54) to second order in h (h^2 H'''/24 from the difference,
  sigma h^2 H''/12 from the trapezoid); the estimate reported is
  sigma |H_k+1 - 2 H_k + H_k-1|/12 plus the Nussbaum increment's error bound
  (eta (21) varies along the interval).  :func:`time_derivative` (central
  differences with a Richardson error) is the pointwise alternative, for reference.
* J(t) = (1/omega_x) int_0^t (eta N - 1) x' e^{-sigma (t - tau)} d tau from the
  same increments, the weight at each interval's midpoint
  (:func:`discounted_nussbaum`).  Then
  (55): H <= H(0) e^{-sigma t} + J(t) + (rho0/sigma)(1 - e^{-sigma t}) and
  (56): H <= H(0) e^{-sigma t} + rho(t)/sigma with rho(t) = rho0 + sigma J(t),
  the rho that (56) defines along this very trajectory.
* (61): |p(z,t)| <= R(t), R(t)^2 = (2 s/(zeta sigma1 T)) [H(0) + rho(t)/sigma]
  (``stabcheck.model.constants.bound61_squared``); R is the signed root when the
  bracket is negative, so a negative bracket is a violation.

Every check is a signed margin (>= 0 holds; for each check, the margin is the
right-hand side minus the left-hand side, in the inequality's own units), its
worst instant (and place, for (61)), a relative margin (the margin divided by
the size of the terms compared, used by the search) and a verdict.  A violation
of an inequality the paper proves becomes a *counterexample* only when it
survives refinement (dt and dz halved); otherwise it is a *numerical artefact*
(see :func:`classify_refinement`).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np
from numpy.typing import NDArray

from sim import simulate, simulate_ensemble
from sim.converge import convergence_study
from stabcheck.model.conditions import Values, condition_set, rho0
from stabcheck.model.constants import (
    LemmaConstants,
    bound61_squared,
    sigma,
    sigma1,
    sigma2,
    ultimate_coefficient,
)
from stabcheck.model.params import AUX_FIELDS, Auxiliary, Design, Gains, Plant
from stabcheck.search.certify import certify, check_point

__all__ = ["HOLDS", "VIOLATED", "COUNTEREXAMPLE", "ARTEFACT", "UNRESOLVED", "NOT_APPLICABLE", "GROWTH_FACTOR",
           "GROWTH_RATE_LIMIT", "LYAPUNOV_CHECKS", "EVENT_CHECKS", "SEARCH_EXCLUDED", "LyapunovFunctional",
           "lyapunov_functional", "lyapunov_from_fields", "time_derivative", "nussbaum_term",
           "discounted_integral", "nussbaum_antiderivative", "nussbaum_increments",
           "discounted_nussbaum", "PointChoice", "choose_point", "Check", "ValidationResult",
           "validate_trajectory", "RunSettings", "simulate_case", "classify_refinement", "validate_case",
           "refine_result", "convergence_evidence", "simulate_cases", "validate_many"]

Array = NDArray[np.float64]

HOLDS = "holds"
VIOLATED = "violated"                 # not (yet) refined
COUNTEREXAMPLE = "counterexample"     # a proved inequality, violated, survives refinement
PERSISTS = "violated, survives refinement"   # a check the theorem does not cover here, still violated
ARTEFACT = "numerical artefact"       # violated, but not after refinement
#: violated at both resolutions, but each time within the estimated numerical error: not established
UNRESOLVED = "numerical artefact (unresolved)"
NOT_APPLICABLE = "not applicable"

#: |ub| > GROWTH_FACTOR uM or |x| > GROWTH_FACTOR counts as runaway (as sim.monitors does)
GROWTH_FACTOR = 1e6
#: a late-horizon growth rate of the envelope above this [1/s] with a tenfold rise counts as unbounded growth
GROWTH_RATE_LIMIT = 0.1
#: relative round-off tolerance of a margin (in units of the terms compared)
ROUNDOFF = 1e-12
#: Below this size a margin is lost to underflow, not computed: the squares that make up H
#: (31) underflow to 0 for quantities under sqrt(tiny) ~ 1.5e-154, so a check such as (60),
#: |p| <= sqrt(2 s H/(zeta sigma1 T)), can "fail" by ~1e-206 for a field of size 1e-206.
UNDERFLOW = float(np.sqrt(np.finfo(float).tiny))

#: the checks that need the auxiliary point (Lyapunov constants)
LYAPUNOV_CHECKS = ("(36) lower", "(36) upper", "(54)", "(55)", "(56)", "(56) barrier", "(60)", "(61)")
#: checks whose violation is an event (leaving the barrier's domain, running away), not a margin that
#: converges with the step: refinement asks only whether the event happens again
EVENT_CHECKS = ("constraint", "saturation", "ub bounded", "x bounded")
#: the checks the falsification search does not minimise: |u| <= uM holds by construction of tanh
#: (its margin is exactly 0 whenever the input saturates)
SEARCH_EXCLUDED = ("saturation",)


# --- the Lyapunov functional ------------------------------------------------------------

@dataclass(frozen=True)
class LyapunovFunctional:
    """Ha, Hb, Hc and H of (31) at the stored instants ``t``; Ha1 is the barrier term (10)."""

    t: Array
    Ha1: Array
    Ha: Array
    Hb: Array
    Hc: Array

    @property
    def H(self) -> Array:
        """(31): H = Ha + Hb + Hc."""
        return self.Ha + self.Hb + self.Hc


def lyapunov_from_fields(t: Array, grid: Any, p: Array, pdot: Array, v1: Array, v2: Array, v3: Array,
                         *, m: float, T: float, M: float, B: float, zeta: float, beta: float
                         ) -> LyapunovFunctional:
    """(10), (14), (26), (31) from fields on ``grid`` (a :class:`sim.Grid`).

    Ha1 = 1/2 ln(B^2/(B^2 - v1^2)), Ha = Ha1 + M v2^2/2 + M v3^2/2,
    Hb = (zeta m/2) int p_t^2 + (zeta T/2) int p'^2, Hc = beta m int p p_t.
    Outside the barrier's domain (|v1| >= B) Ha1 is +inf.
    """
    v1 = np.asarray(v1, dtype=np.float64)
    gap = B * B - v1 * v1
    with np.errstate(divide="ignore", invalid="ignore"):
        Ha1 = np.where(gap > 0, 0.5 * np.log(B * B / np.where(gap > 0, gap, 1.0)), np.inf)
    Ha = Ha1 + 0.5 * M * np.asarray(v2) ** 2 + 0.5 * M * np.asarray(v3) ** 2
    Hb = 0.5 * zeta * m * grid.integral(pdot * pdot) + 0.5 * zeta * T * grid.integral_of_squared_gradient(p)
    Hc = beta * m * grid.integral(p * pdot)
    return LyapunovFunctional(np.asarray(t, dtype=np.float64), Ha1, Ha, np.asarray(Hb), np.asarray(Hc))


def lyapunov_functional(traj: Any, plant: Plant, gains: Gains, aux: Auxiliary) -> LyapunovFunctional:
    """(31) along a trajectory, with the simulator's quadratures and recorded v1, v2, v3."""
    pf, gf, af = plant.as_floats(), gains.as_floats(), aux.as_floats()
    s = traj.signals
    return lyapunov_from_fields(traj.t, traj.grid, traj.p, traj.pdot, s["v1"], s["v2"], s["v3"],
                                m=pf["m"], T=pf["T"], M=pf["M"], B=gf["B"], zeta=af["zeta"],
                                beta=af["beta"])


def time_derivative(t: Array, f: Array) -> tuple[Array, Array]:
    """f'(t) by second-order differences (central inside, one-sided at the ends) and its error estimate.

    The estimate is |D_h - D_2h| / 3 where D_2h is the central difference over t[k-2], t[k+2]
    (Richardson: D_h = f' + h^2 f'''/6 + O(h^4), D_2h = f' + 4 h^2 f'''/6 + ...).  At the two
    first and last instants, where D_2h does not exist, the nearest interior estimate is used.
    """
    t = np.asarray(t, dtype=np.float64)
    f = np.asarray(f, dtype=np.float64)
    if t.size < 3:
        return np.zeros_like(f), np.full_like(f, np.inf)
    d1 = np.gradient(f, t, edge_order=2)
    err = np.zeros_like(f)
    if t.size >= 5:
        d2 = (f[4:] - f[:-4]) / (t[4:] - t[:-4])
        err[2:-2] = np.abs(d1[2:-2] - d2) / 3.0
        err[:2] = err[2]
        err[-2:] = err[-3]
    else:
        err[:] = np.abs(np.diff(d1)).max()
    return d1, err


def nussbaum_term(traj: Any) -> Array:
    """(1/omega_x)(eta N(x) - 1) x' of (30), (54) from the recorded eta (21), N (24), x' (25)."""
    s = traj.signals
    omega_x = float(traj.parameters["omega_x"])
    return (s["eta"] * s["N"] - 1.0) * s["xdot"] / omega_x


def nussbaum_antiderivative(x: Array) -> Array:
    """F(x) = int_0^x N(y) dy for N(y) = y^2 cos y (24): x^2 sin x + 2 x cos x - 2 sin x."""
    x = np.asarray(x, dtype=np.float64)
    return x * x * np.sin(x) + 2.0 * x * np.cos(x) - 2.0 * np.sin(x)


def nussbaum_increments(traj: Any, form: str = "u", *, M: float | None = None,
                        kappa: float | None = None, resolution: bool = True) -> tuple[Array, Array]:
    """int over each stored interval of (1/omega_x)(eta N(x) - 1) x' dt, and an error bound.

    Two quadratures of the same integral, both exact in the part that jumps:

    * ``form="u"`` (default): by (22), (18), (21) and (25), (1/omega_x) eta N x' =
      M v3 eta eps = M v3 (u' + kappa eta ub), so the integral is
      M int v3 du + M kappa int v3 eta ub dt - dx/omega_x.  dx/omega_x is exact, du is the
      actual change of the applied input (|du| <= 2 uM), eta ub is bounded by uM/2 (59);
      v3 is taken as the mean of its end values.  Error bound:
      M (|dv3| |du| + kappa h |d(v3 eta ub)|)/2, plus (with ``resolution``) the controller's
      resolution |dx - h (x'_k + x'_k+1)/2| / omega_x: how far the simulated increment of x
      departs from the rate (25) at the interval's ends.  It is large where the controller
      state moves faster than the time step resolves (the explicit Adams-Bashforth update of
      x can then even step against the sign of x'), and there the continuous-time (54) cannot
      be evaluated on the discrete trajectory to better than that.
    * ``form="x"``: (1/omega_x) int (eta N(x) - 1) dx with the antiderivative F of N
      (:func:`nussbaum_antiderivative`) and eta as the mean of its end values; error bound
      |d eta| |dF| / (2 omega_x) plus round-off.

    ``M`` and ``kappa`` default to the values the trajectory records.  Poorly conditioned when eta jumps from 1 to 0
      while x jumps (the command saturating within one interval).
    """
    s = traj.signals
    omega_x = float(traj.parameters["omega_x"])
    x = np.asarray(s["x"], dtype=np.float64)
    eta = np.asarray(s["eta"], dtype=np.float64)
    eps = np.finfo(np.float64).eps
    if form == "x":
        F = nussbaum_antiderivative(x)
        dF = np.diff(F)
        eta_bar = 0.5 * (eta[1:] + eta[:-1])
        increments = (eta_bar * dF - np.diff(x)) / omega_x
        roundoff = 4 * eps * (np.abs(F[1:]) + np.abs(F[:-1]) + np.abs(x[1:]) + np.abs(x[:-1]))
        return increments, (0.5 * np.abs(np.diff(eta)) * np.abs(dF) + roundoff) / omega_x
    if form != "u":
        raise ValueError(f"form must be 'u' or 'x', got {form!r}")
    M = float(traj.parameters["plant"]["M"]["float"]) if M is None else float(M)
    kappa = float(traj.parameters["gains"]["kappa"]["float"]) if kappa is None else float(kappa)
    h = np.diff(np.asarray(traj.t, dtype=np.float64))
    v3 = np.asarray(s["v3"], dtype=np.float64)
    u = np.asarray(s["u"], dtype=np.float64)
    q = v3 * eta * np.asarray(s["ub"], dtype=np.float64)
    du = np.diff(u)
    increments = M * (0.5 * (v3[1:] + v3[:-1]) * du + kappa * 0.5 * h * (q[1:] + q[:-1])) - np.diff(x) / omega_x
    roundoff = 4 * eps * (np.abs(x[1:]) + np.abs(x[:-1])) / omega_x
    err = M * 0.5 * (np.abs(np.diff(v3)) * np.abs(du) + kappa * h * np.abs(np.diff(q))) + roundoff
    if resolution:
        xdot = np.asarray(s["xdot"], dtype=np.float64)
        err = err + np.abs(np.diff(x) - 0.5 * h * (xdot[1:] + xdot[:-1])) / omega_x
    return increments, err


def discounted_nussbaum(t: Array, increments: Array, errors: Array, rate: float) -> tuple[Array, Array]:
    """J(t_k) = sum over the intervals before t_k of e^{-rate (t_k - tau_mid)} times the increment.

    J(t) = (1/omega_x) int_0^t (eta N - 1) x' e^{-rate (t - tau)} d tau with the weight taken at
    each interval's midpoint; the error adds the increments' bounds and the weight's
    variation over an interval, (rate h)^2/8 of |increment|.
    """
    t = np.asarray(t, dtype=np.float64)
    h = np.diff(t)
    decay = np.exp(-rate * h)
    half = np.exp(-0.5 * rate * h)
    J = np.zeros(t.size)
    err = np.zeros(t.size)
    for k in range(h.size):
        J[k + 1] = decay[k] * J[k] + half[k] * increments[k]
        err[k + 1] = decay[k] * err[k] + errors[k] + (rate * h[k]) ** 2 / 8.0 * abs(increments[k])
    return J, err


def _exp_trapezoid(t: Array, g: Array, rate: float) -> Array:
    J = np.zeros_like(g)
    h = np.diff(t)
    decay = np.exp(-rate * h)
    increments = 0.5 * h * (g[1:] + decay * g[:-1])
    for k in range(h.size):
        J[k + 1] = decay[k] * J[k] + increments[k]
    return J


def discounted_integral(t: Array, g: Array, rate: float) -> tuple[Array, Array]:
    """J(t) = int_0^t g(tau) exp(-rate (t - tau)) d tau at the instants t, and an error estimate.

    Exponential trapezoidal rule J_{k+1} = e^{-rate h} J_k + (h/2)(g_{k+1} + e^{-rate h} g_k);
    error by Richardson against the same rule on every second instant, |J_h - J_2h| / 3
    (the odd instants take the estimate of the preceding even one).
    """
    t = np.asarray(t, dtype=np.float64)
    g = np.asarray(g, dtype=np.float64)
    J = _exp_trapezoid(t, g, rate)
    err = np.zeros_like(J)
    if t.size >= 3:
        J2 = _exp_trapezoid(t[::2], g[::2], rate)
        even = np.abs(J[::2] - J2) / 3.0
        err[::2] = even
        err[1::2] = even[:err[1::2].size]
    return J, err


# --- the auxiliary point ------------------------------------------------------------------

@dataclass(frozen=True)
class PointChoice:
    """The auxiliary point the Lyapunov checks use, or why there is none.

    ``aux`` is None when the mode's conditions are infeasible at these gains (or a given
    point fails them); ``reason`` then says why, and only the checks that need no
    constants are made.
    """

    mode: str
    aux: Auxiliary | None
    source: str
    reason: str | None = None
    constants: LemmaConstants | None = None

    @property
    def valid(self) -> bool:
        return self.aux is not None

    def values(self, design: Design) -> Values:
        """The float bundle of the mode at this point."""
        return condition_set(self.mode).values(design.plant, design.gains, self.aux, exact=False)

    def to_dict(self) -> dict[str, Any]:
        return {"mode": self.mode, "source": self.source, "valid": self.valid, "reason": self.reason,
                "point": None if self.aux is None else self.aux.to_dict(),
                "constants": None if self.constants is None else self.constants.to_dict()}


def choose_point(design: Design, mode: str, point: Mapping[str, Any] | None = None,
                 objective: str = "decay-rate") -> PointChoice:
    """The certified optimum of ``objective`` in ``mode`` (default) or a given point, checked exactly."""

    cset = condition_set(mode)
    if point:
        missing = [n for n in AUX_FIELDS if n not in point]
        if missing:
            raise ValueError(f"a point needs all of {', '.join(AUX_FIELDS)}; missing {', '.join(missing)}")
        aux = Auxiliary(**{n: point[n] for n in AUX_FIELDS})
        pc = check_point(cset, design.plant, design.gains, aux)
        if not pc.ok:
            return PointChoice(mode, None, "given", reason=(
                f"the given point fails {', '.join(pc.failing())} in mode '{mode}' (exact check), so the "
                "Lyapunov constants of Lemma 3 and (53)-(54) are not valid there"))
        consts = LemmaConstants.at(cset.values(design.plant, design.gains, aux, exact=True))
        return PointChoice(mode, aux, "given (checked exactly)", constants=consts)
    result = certify(design, mode, objective if objective != "feasibility" else "feasibility")
    if not result.feasible:
        subset = ", ".join(result.iis.names) if result.iis is not None else ", ".join(result.point.failing())
        return PointChoice(mode, None, "none", reason=(
            f"conditions (44)-(51) and Lemma 3 are INFEASIBLE in mode '{mode}' for these gains "
            f"(certified by exact elimination; infeasible subset: {subset}): no zeta, beta, chi1..chi4 "
            "exist, so H, sigma, rho and the bound (61) are undefined"))
    return PointChoice(mode, result.point.aux, f"certified optimum ({result.objective})",
                       constants=result.constants)


# --- checks -------------------------------------------------------------------------------------

@dataclass(frozen=True)
class Check:
    """One inequality along one trajectory: signed margin (>= 0 holds), worst instant, verdict."""

    name: str
    statement: str
    margin: float
    relative_margin: float
    worst_time: float | None
    verdict: str
    error_estimate: float = 0.0
    worst_z: float | None = None
    needs_constants: bool = False
    detail: str = ""
    refined_margin: float | None = None
    extrapolated_margin: float | None = None
    extra: dict[str, float] = field(default_factory=dict)

    @property
    def fails(self) -> bool:
        """A check that fails the validation: violated (unrefined), counterexample, or persistent."""
        return self.verdict in (VIOLATED, COUNTEREXAMPLE, PERSISTS)

    def to_dict(self) -> dict[str, Any]:
        def num(x: float | None) -> float | None:
            if x is None:
                return None
            return float(x) if math.isfinite(x) else None
        return {"name": self.name, "statement": self.statement, "margin": num(self.margin),
                "relative_margin": num(self.relative_margin), "worst_time": num(self.worst_time),
                "worst_z": num(self.worst_z), "verdict": self.verdict, "error_estimate": num(self.error_estimate),
                "needs_constants": self.needs_constants, "detail": self.detail,
                "refined_margin": num(self.refined_margin), "extrapolated_margin": num(self.extrapolated_margin),
                **({"extra": {k: num(v) for k, v in self.extra.items()}} if self.extra else {})}


def _worst(t: Array, margin: Array, scale: Array, error: Array | None = None
           ) -> tuple[float, float, float | None, float, int]:
    """(min margin, min relative margin, worst time, error at the worst, index) of a margin series."""
    if margin.size == 0:
        return math.nan, math.nan, None, 0.0, -1
    bad = ~np.isfinite(margin)
    m = np.where(bad, -np.inf, margin)
    k = int(np.argmin(m))
    with np.errstate(divide="ignore", invalid="ignore"):
        rel = np.where(scale > 0, m / np.where(scale > 0, scale, 1.0), np.sign(m))
    rel = np.where(bad, -1.0, rel)
    err = 0.0 if error is None else float(error[k])
    return float(m[k]), float(np.min(rel)), float(t[k]), err, k


def _verdict(margin: float, scale: float, error: float) -> str:
    if not math.isfinite(margin):
        return VIOLATED
    return HOLDS if margin >= -ROUNDOFF * max(scale, 1e-300) - UNDERFLOW else VIOLATED


def _series_check(name: str, statement: str, t: Array, margin: Array, scale: Array, *,
                  error: Array | None = None, needs_constants: bool, detail: str = "",
                  z_of_worst: Callable[[int], float] | None = None) -> Check:
    m, rel, tw, err, k = _worst(t, margin, scale, error)
    verdict = _verdict(m, float(scale[k]) if k >= 0 else 1.0, err)
    return Check(name, statement, m, rel, tw, verdict, err, None if z_of_worst is None or k < 0 else z_of_worst(k),
                 needs_constants, detail)


def _growth_check(name: str, t: Array, q: Array, scale: float, finite: bool, completed: bool) -> Check:
    """sup |q| against the runaway level GROWTH_FACTOR * scale, and the late-horizon growth rate."""
    a = np.abs(q)
    sup = float(a.max()) if a.size else 0.0
    statement = f"sup |{name.split()[0]}| < {GROWTH_FACTOR:g} x {'uM' if name.startswith('ub') else '1'}"
    if not finite or not math.isfinite(sup):
        return Check(name, statement, -math.inf, -1.0, None, VIOLATED, detail="non-finite values")
    margin = math.log(GROWTH_FACTOR) - math.log1p(sup / scale)
    rate = 0.0
    rise = 1.0
    if t.size >= 8 and t[-1] > t[0]:
        span = t[-1] - t[0]
        q1, q2, q3 = (np.searchsorted(t, t[0] + f * span) for f in (0.5, 0.75, 1.0))
        early = float(a[:q1].max()) + 1e-12 * scale
        mid = float(a[q1:q2].max()) + 1e-12 * scale
        late = float(a[q2:].max()) + 1e-12 * scale
        rate = math.log(late / mid) / (0.25 * span)
        rise = late / early
    growing = rate > GROWTH_RATE_LIMIT and rise > 10.0
    worst = float(t[int(np.argmax(a))]) if a.size else None
    verdict = HOLDS if margin > 0 and not growing else VIOLATED
    detail = (f"sup {sup:.4g}; envelope growth rate over the last quarter {rate:.3g}/s, "
              f"last-quarter/first-half peak ratio {rise:.3g}"
              + ("; the run stopped early" if not completed else ""))
    return Check(name, statement, margin, margin / math.log(GROWTH_FACTOR), worst, verdict, detail=detail,
                 extra={"sup": sup, "growth_rate": rate, "peak_ratio": rise})


@dataclass(frozen=True)
class ValidationResult:
    """Every margin of one run, the point and constants used (or why none), and the (61) envelope.

    ``series`` holds the time series the plots draw (not part of :meth:`to_dict` unless
    asked for): ``t``, ``H``, ``rhs55``, ``rhs56``, ``max_abs_p``, ``bound61``, ``abs_tip``,
    ``abs_u`` and ``margin:<check>`` for the relative margin of each time-resolved check.
    """

    mode: str
    design: Design
    choice: PointChoice
    checks: tuple[Check, ...]
    bound61: dict[str, float] | None
    run: dict[str, Any]
    series: dict[str, Array] = field(repr=False, default_factory=dict)
    case: dict[str, Any] | None = None
    refinement: dict[str, Any] | None = None
    worst_case: dict[str, Any] | None = None
    replay: str | None = None
    notes: tuple[str, ...] = ()

    @property
    def failed(self) -> list[Check]:
        return [c for c in self.checks if c.fails]

    @property
    def passed(self) -> bool:
        """Every check that applies holds (numerical artefacts count as holding)."""
        return not self.failed

    def check(self, name: str) -> Check:
        for c in self.checks:
            if c.name == name:
                return c
        raise KeyError(name)

    def search_margin(self, targets: Sequence[str] | None = None) -> tuple[float, str]:
        """The smallest relative margin over the checks the search minimises, and its check.

        ``targets`` restricts the minimum to the named checks (default: every check that
        applies except those in :data:`SEARCH_EXCLUDED`).
        """
        cands = [(c.relative_margin, c.name) for c in self.checks
                 if c.verdict != NOT_APPLICABLE and not math.isnan(c.relative_margin)
                 and (c.name in targets if targets else c.name not in SEARCH_EXCLUDED)]
        return min(cands) if cands else (math.inf, "")

    def to_dict(self, include_series: bool = False) -> dict[str, Any]:
        out: dict[str, Any] = {
            "mode": self.mode,
            "point": None if self.choice.aux is None else self.choice.aux.to_dict(),
            "point_source": self.choice.source,
            "constants_valid": self.choice.valid,
            "no_constants_reason": self.choice.reason,
            "constants": None if self.choice.constants is None else self.choice.constants.to_dict(),
            "checks": [c.to_dict() for c in self.checks],
            "bound61": self.bound61,
            "passed": self.passed,
            "failed": [c.name for c in self.failed],
            "run": self.run,
            "case": self.case,
            "design": self.design.to_dict(),
            "refinement": self.refinement,
            "worst_case": self.worst_case,
            "replay": self.replay,
            "notes": list(self.notes),
        }
        if include_series:
            out["series"] = {k: [float(x) if math.isfinite(x) else None for x in v]
                             for k, v in self.series.items()}
        return out


def validate_trajectory(traj: Any, design: Design, choice: PointChoice) -> ValidationResult:
    """Every check on one stored trajectory (see the module docstring)."""
    plant, gains = design.plant, design.gains
    gf = gains.as_floats()
    B, uM = gf["B"], gf["uM"]
    t = np.asarray(traj.t, dtype=np.float64)
    s = traj.signals
    completed = traj.stop_reason == "completed"
    finite = all(bool(np.all(np.isfinite(a))) for a in (traj.p, traj.pdot, *s.values()))
    abs_p = np.abs(traj.p)
    max_abs_p = abs_p.max(axis=1)
    abs_tip = np.abs(s["p_s"])
    abs_u = np.abs(s["u"])
    series: dict[str, Array] = {"t": t, "max_abs_p": max_abs_p, "abs_tip": abs_tip, "abs_u": abs_u}
    checks: list[Check] = []
    notes: list[str] = []

    # --- checks that need no constants -----------------------------------------------------------
    tip_margin = B - abs_tip
    c = _series_check("constraint", "|p(s,t)| < B", t, tip_margin, np.full_like(t, B), needs_constants=False)
    if traj.stop_reason == "left_barrier_domain":
        m = B - float(traj.stop_value)
        c = replace(c, margin=min(m, c.margin), relative_margin=min(m / B, c.relative_margin),
                    worst_time=float(traj.stop_time), verdict=VIOLATED,
                    detail=f"|p(s,t)| reached {traj.stop_value:.6g} >= B at t = {traj.stop_time:.6g} s; "
                           "the run stopped there (the control law is undefined outside |p(s,t)| < B)")
    elif c.verdict == HOLDS and c.margin == 0.0:
        c = replace(c, verdict=VIOLATED, detail="|p(s,t)| = B (strict inequality)")
    checks.append(c)
    series["margin:constraint"] = tip_margin / B
    checks.append(_series_check("saturation", "|u(t)| <= uM (57)", t, uM - abs_u, np.full_like(t, uM),
                                needs_constants=False,
                                detail="holds by construction of u = uM tanh(ub/uM); margin 0 when saturated"))
    series["margin:saturation"] = (uM - abs_u) / uM
    checks.append(_growth_check("ub bounded", t, s["ub"], uM, finite, completed))
    checks.append(_growth_check("x bounded", t, s["x"], 1.0, finite, completed))

    bound_summary: dict[str, float] | None = None
    if choice.aux is not None:
        v = choice.values(design)
        sg, s1, s2, r0 = float(sigma(v)), float(sigma1(v)), float(sigma2(v)), float(rho0(v))
        L = lyapunov_functional(traj, plant, gains, choice.aux)
        H = L.H
        HaHb = L.Ha + L.Hb
        series.update({"H": H, "Ha": L.Ha, "Hb": L.Hb, "Hc": L.Hc})
        lo = H - s1 * HaHb
        hi = s2 * HaHb - H
        checks.append(_series_check("(36) lower", "sigma1 (Ha + Hb) <= H", t, lo, np.abs(HaHb),
                                    needs_constants=True))
        checks.append(_series_check("(36) upper", "H <= sigma2 (Ha + Hb)", t, hi, np.abs(HaHb),
                                    needs_constants=True))
        series["margin:(36) lower"] = lo / np.maximum(np.abs(HaHb), 1e-300)
        series["margin:(36) upper"] = hi / np.maximum(np.abs(HaHb), 1e-300)

        dG, dG_err = nussbaum_increments(traj, M=float(plant.M), kappa=float(gains.kappa))
        h = np.diff(t)
        t_mid = 0.5 * (t[1:] + t[:-1])
        dH_mid = np.diff(H) / h
        H_mid = 0.5 * (H[1:] + H[:-1])
        g_mid = dG / h
        m54 = -(dH_mid + sg * H_mid - g_mid - r0)
        scale54 = np.abs(dH_mid) + sg * np.abs(H_mid) + np.abs(g_mid) + r0
        curvature = np.zeros_like(H_mid)
        if H.size >= 3:
            second = np.abs(np.diff(H, 2))
            curvature[:-1] = second
            curvature[1:] = np.maximum(curvature[1:], second)
        err54 = sg * curvature / 12.0 + dG_err / h
        c54 = _series_check("(54)", "H' + sigma H - (1/omega_x)(eta N(x) - 1) x' - rho0 <= 0, averaged over "
                            "each stored interval", t_mid, m54, scale54, error=err54, needs_constants=True,
                            detail="on each interval [t_k, t_k+1]: H' as (H_k+1 - H_k)/h (exact average), "
                                   "sigma H by the trapezoid, the Nussbaum term as M v3 (u' + kappa eta ub) - "
                                   "x'/omega_x with du and dx exact; "
                                   "second order at the midpoint; error_estimate at the worst interval")
        checks.append(c54)
        series["t_mid"] = t_mid
        series["margin:(54)"] = m54 / np.maximum(scale54, 1e-300)

        J, J_err = discounted_nussbaum(t, dG, dG_err, sg)
        decay = np.exp(-sg * (t - t[0]))
        H0 = float(H[0])
        rhs55 = H0 * decay + J + (r0 / sg) * (1.0 - decay)
        rho_t = r0 + sg * J
        rhs56 = H0 * decay + rho_t / sg
        scale55 = H0 * decay + np.abs(J) + r0 / sg + np.abs(H)
        m55, m56 = rhs55 - H, rhs56 - H
        later = t > t[0]          # at t = 0 both sides of (55) are H(0): margin 0 by definition
        t_later = t[later] if later.any() else t
        checks.append(_series_check("(55)", "H(t) <= H(0) e^{-sigma t} + (e^{-sigma t}/omega_x) int (eta N - 1) x' "
                                    "e^{sigma tau} + (rho0/sigma)(1 - e^{-sigma t})", t_later,
                                    m55[later] if later.any() else m55, scale55[later] if later.any() else scale55,
                                    error=J_err[later] if later.any() else J_err, needs_constants=True,
                                    detail="over t > 0 (equality at t = 0); integral by the exponential "
                                           "trapezoidal rule; error_estimate by Richardson against step 2h"))
        checks.append(_series_check("(56)", "H(t) <= H(0) e^{-sigma t} + rho(t)/sigma, rho(t) = rho0 + "
                                    "(sigma/omega_x) int (eta N - 1) x' e^{-sigma (t - tau)}", t_later,
                                    m56[later] if later.any() else m56, scale55[later] if later.any() else scale55,
                                    error=J_err[later] if later.any() else J_err, needs_constants=True,
                                    detail="over t > 0 (at t = 0 the margin is rho0/sigma by definition)"))
        series.update({"rhs55": rhs55, "rhs56": rhs56, "rho": rho_t,
                       "margin:(55)": m55 / np.maximum(scale55, 1e-300),
                       "margin:(56)": m56 / np.maximum(scale55, 1e-300)})

        # (10), (36), (56): Ha1 <= Ha + Hb <= H/sigma1 <= rhs56/sigma1, so
        # |p(s,t)| <= B sqrt(1 - exp(-2 rhs56/sigma1)): the constraint margin the theorem guarantees
        with np.errstate(over="ignore"):
            guaranteed = B * np.sqrt(-np.expm1(-2.0 * np.maximum(rhs56, 0.0) / s1))
            guaranteed_hi = B * np.sqrt(-np.expm1(-2.0 * np.maximum(rhs56 + J_err, 0.0) / s1))
        m_bar = guaranteed - abs_tip
        checks.append(_series_check("(56) barrier", "|p(s,t)| <= B sqrt(1 - exp(-2 [H(0) e^{-sigma t} + rho/sigma]"
                                    "/sigma1))  [(10), (36), (56)]", t, m_bar, np.full_like(t, B),
                                    error=guaranteed_hi - guaranteed, needs_constants=True,
                                    detail="the margin to B that (56) guarantees; B minus the guarantee is "
                                           f"{B - float(guaranteed[-1]):.3g} m at the last stored instant"))
        series["barrier_guarantee"] = guaranteed
        series["margin:(56) barrier"] = m_bar / B
        R2 = np.asarray(bound61_squared(v, H0, rho_t), dtype=np.float64)
        R = np.sign(R2) * np.sqrt(np.abs(R2))
        z = np.asarray(traj.z)
        worst_node = np.argmax(abs_p, axis=1)
        m61 = R - max_abs_p
        scale61 = np.abs(R) + max_abs_p
        checks.append(_series_check("(61)", "|p(z,t)| <= sqrt(2s/(zeta sigma1 T) [H(0) + rho(t)/sigma])", t, m61,
                                    scale61, error=np.sqrt(2 * float(v.s) / (float(v.zeta) * s1 * float(v.T)) * J_err),
                                    needs_constants=True,
                                    z_of_worst=lambda k: float(z[worst_node[k]]),
                                    detail="rho(t) from (56) along this trajectory (Nussbaum integral computed)"))
        series["bound61"] = R
        series["margin:(61)"] = m61 / np.maximum(scale61, 1e-300)
        R60 = np.sqrt(np.maximum(2 * float(v.s) * H / (float(v.zeta) * s1 * float(v.T)), 0.0))
        m60 = R60 - max_abs_p
        checks.append(_series_check("(60)", "|p(z,t)| <= sqrt(2s H(t)/(zeta sigma1 T))  [(36) with (60)]", t, m60,
                                    R60 + max_abs_p, needs_constants=True,
                                    z_of_worst=lambda k: float(z[worst_node[k]])))
        series["bound60"] = R60
        series["margin:(60)"] = m60 / np.maximum(R60 + max_abs_p, 1e-300)
        rho_max = float(np.max(rho_t))
        if rho_max > 1e3 * max(r0, 1e-300) and rho_max > 1.0:
            notes.append(f"the Nussbaum integral drives rho(t) of (56) up to {rho_max:.3g} (rho0 = {r0:g}); "
                         f"(56) then allows H up to {float(np.max(rhs56)):.3g} and (61) allows |p| up to "
                         f"{float(R.max()):.3g} m, and Ha1 <= H/sigma1 no longer keeps |p(s,t)| "
                         "measurably below B: the Lyapunov inequalities can hold while the bounds are vacuous")
        bound_summary = {"t0": float(R[0]), "min": float(R.min()), "max": float(R.max()),
                         "ultimate": math.sqrt(float(ultimate_coefficient(v)) * r0)}
    else:
        for name in LYAPUNOV_CHECKS:
            checks.append(Check(name, "", math.nan, math.nan, None, NOT_APPLICABLE, needs_constants=True,
                                detail=choice.reason or "no valid auxiliary point"))

    params = traj.parameters
    run = {"stop_reason": traj.stop_reason, "stop_time": float(traj.stop_time),
           "t_end": float(params["t_end"]), "dt": float(params["dt"]), "dz": float(params["dz"]),
           "store_every": int(params["store_every"]), "omega_x": float(params["omega_x"]),
           "x0": float(params["x0"]), "ub0": float(params["ub0"]),
           "controller_uses_d": bool(params["controller_uses_d"]),
           "pddot_estimate": params["pddot_estimate"], "stored_instants": int(t.size),
           "disturbance": params.get("disturbance")}
    if not completed:
        notes.append(f"the run stopped at t = {traj.stop_time:.6g} s ({traj.stop_reason}); the checks cover "
                     "the stored instants before the stop")
    return ValidationResult(choice.mode, design, choice, tuple(checks), bound_summary, run, series,
                            notes=tuple(notes))


# --- running a case ----------------------------------------------------------------------------

@dataclass(frozen=True)
class RunSettings:
    """The simulator options of a validation run (see :func:`sim.simulate`)."""

    t_end: float = 20.0
    dt: float = 1e-4
    dz: float = 0.05
    store_every: int = 10
    omega_x: float | None = None
    controller_uses_d: bool = False
    pddot_estimate: str = "model"

    def refined(self) -> RunSettings:
        """dt and dz halved, store_every kept (so the stored spacing halves too)."""
        return replace(self, dt=self.dt / 2, dz=self.dz / 2)

    def simulator_kwargs(self) -> dict[str, Any]:
        return {"t_end": self.t_end, "dt": self.dt, "dz": self.dz, "store_every": self.store_every,
                "omega_x": self.omega_x, "controller_uses_d": self.controller_uses_d,
                "pddot_estimate": self.pddot_estimate}

    def to_dict(self) -> dict[str, Any]:
        return dict(self.simulator_kwargs())


def simulate_case(design: Design, case: Any, settings: RunSettings) -> Any:
    """One closed-loop run of a :class:`stabcheck.validation.cases.Case` (the compiled path of :mod:`sim`)."""

    return simulate(design.plant, design.gains, **case.simulator_inputs(design.plant, design.gains,
                                                                         settings.t_end),
                    **settings.simulator_kwargs())


def simulate_cases(design: Design, cases: Sequence[Any], settings: RunSettings) -> list[Any]:
    """Many cases of one design at once (:func:`sim.simulate_ensemble`, threads over runs)."""

    inputs = [c.simulator_inputs(design.plant, design.gains, settings.t_end) for c in cases]
    kw = settings.simulator_kwargs()
    ens = simulate_ensemble(design.plant, design.gains, p0s=[i["p0"] for i in inputs],
                            pdot0s=[i["pdot0"] for i in inputs], disturbances=[i["disturbance"] for i in inputs],
                            x0s=[i["x0"] for i in inputs], ub0s=[i["ub0"] for i in inputs], **kw)
    return list(ens.trajectories)


def classify_refinement(coarse: Check, fine: Check, *, covered: bool) -> Check:
    """Verdict of a violated check after refinement (dt, dz halved).

    A violation that does not survive only because the refined one lies within its error
    estimate is :data:`UNRESOLVED` ("numerical artefact (unresolved)"): not established, not
    refuted.  For the event checks (:data:`EVENT_CHECKS`: the constraint, the saturation and the
    boundedness of ub and x) a violation survives when the refined run violates too.  For
    the inequalities, with a second-order method the margin behaves like m_h = m_0 + C h^2, so the
    extrapolated margin is m_0 = (4 m_{h/2} - m_h) / 3.  The violation *survives* when the
    refined margin and the extrapolated margin are both negative; it is then a
    counterexample when the inequality is one the theorem covers here (``covered``: a valid
    auxiliary point, or a check that needs none but is implied by the theorem at a valid
    point), else "violated, survives refinement".  Otherwise it is a numerical artefact.
    """
    m_h, m_h2 = coarse.margin, fine.margin
    if coarse.name in EVENT_CHECKS:
        # leaving |p(s,t)| < B or running away is an event: the overshoot beyond B is one step's
        # motion, O(dt), whether or not the violation is real, so nothing is extrapolated
        m0 = m_h2
        survives = fine.verdict != HOLDS
    else:
        if math.isfinite(m_h) and math.isfinite(m_h2):
            m0 = (4.0 * m_h2 - m_h) / 3.0
        else:
            m0 = m_h2
        # beyond the refined run's own error estimate, and still negative when extrapolated
        survives = (not math.isfinite(m_h2) or m_h2 < -fine.error_estimate) \
            and (not math.isfinite(m0) or m0 < 0) and fine.verdict != HOLDS
    within = coarse.name not in EVENT_CHECKS and math.isfinite(m_h2) and m_h2 < 0 \
        and abs(m_h2) <= fine.error_estimate
    verdict = (COUNTEREXAMPLE if covered else PERSISTS) if survives else (UNRESOLVED if within else ARTEFACT)
    note = (f"refined (dt, dz halved): margin {m_h2:.6g} (error estimate {fine.error_estimate:.3g}) at t = "
            f"{fine.worst_time}, extrapolated {m0:.6g}: "
            f"{'the violation survives' if survives else 'the violation does not survive'}"
            + (" (the refined violation is within its estimated numerical error: unresolved)" if within else ""))
    return replace(coarse, verdict=verdict, refined_margin=m_h2, extrapolated_margin=m0,
                   detail=(coarse.detail + "; " if coarse.detail else "") + note)


def refine_result(result: ValidationResult, fine: ValidationResult, settings: RunSettings) -> ValidationResult:
    """Re-judge the violated checks of ``result`` with the run at dt/2, dz/2 (``fine``)."""
    new_checks = []
    for c in result.checks:
        if c.verdict == VIOLATED:
            covered = result.choice.valid and c.name not in ("saturation",)
            if c.name == "constraint" and covered and "barrier_guarantee" in result.series:
                # a crossing of B contradicts a proved inequality only where (56) keeps |p(s,t)|
                # below B by more than the crossing's overshoot
                gap = float(result.design.gains.B) - float(result.series["barrier_guarantee"][-1])
                if gap <= abs(c.margin):
                    covered = False
                    c = replace(c, detail=c.detail + f"; at the last stored instant (56) guarantees only "
                                f"|p(s,t)| <= B - {gap:.3g}, less than the overshoot {abs(c.margin):.3g}: the "
                                "crossing contradicts no resolvable proved margin")
            new_checks.append(classify_refinement(c, fine.check(c.name), covered=covered))
        else:
            new_checks.append(c)
    if fine.run["stop_reason"] != result.run["stop_reason"] or \
            abs(fine.run["stop_time"] - result.run["stop_time"]) > 1e-9:
        result = replace(result, notes=result.notes + (
            f"the refined run (dt, dz halved) stops at t = {fine.run['stop_time']:.6g} s "
            f"({fine.run['stop_reason']}), the base run at t = {result.run['stop_time']:.6g} s "
            f"({result.run['stop_reason']}): the trajectory is not converged in time step and grid",))
    info = {"settings": settings.refined().to_dict(),
            "margins": {c.name: fine.check(c.name).margin for c in result.checks if c.verdict == VIOLATED},
            "stop_reason": fine.run["stop_reason"], "stop_time": fine.run["stop_time"]}
    return replace(result, checks=tuple(new_checks), refinement=info)


def validate_case(design: Design, choice: PointChoice, case: Any, settings: RunSettings,
                  refine: bool = True, convergence: bool = True) -> ValidationResult:
    """Simulate ``case``, make every check, and refine any violation (dt and dz halved).

    With ``convergence`` a violation also gets the simulator's convergence study of the run
    (``refinement["convergence"]``): the verdict is the refinement's, the study is evidence.
    """
    traj = simulate_case(design, case, settings)
    result = replace(validate_trajectory(traj, design, choice), case=case.to_dict())
    if refine and any(c.verdict == VIOLATED for c in result.checks):
        fine_traj = simulate_case(design, case, settings.refined())
        fine = validate_trajectory(fine_traj, design, choice)
        result = refine_result(result, fine, settings)
        if convergence:
            result = replace(result, refinement={**(result.refinement or {}),
                                                 "convergence": convergence_evidence(design, case, settings)})
    return result


def convergence_evidence(design: Design, case: Any, settings: RunSettings) -> dict[str, Any]:
    """:func:`sim.converge.convergence_study` of the case (dt and dz ladders of two levels each).

    Evidence beside the verdict: whether the trajectory itself converges under refinement.
    """

    inputs = case.simulator_inputs(design.plant, design.gains, settings.t_end)
    interval = settings.dt * settings.store_every
    report = convergence_study(design.plant, design.gains, dt=settings.dt, dz=settings.dz, levels=2,
                               t_end=settings.t_end, sample_interval=interval, omega_x=settings.omega_x,
                               controller_uses_d=settings.controller_uses_d,
                               pddot_estimate=settings.pddot_estimate, **inputs)
    return {"converged": report.converged, "summary": report.summary,
            "verdict_codes": list(report.verdict_codes)}


def validate_many(design: Design, choice: PointChoice, cases: Sequence[Any], settings: RunSettings,
                  batch: int = 16, progress: Callable[[int, int], None] | None = None
                  ) -> list[ValidationResult]:
    """Every check on many cases of one design (unrefined), simulated in ensembles of ``batch``."""
    results: list[ValidationResult] = []
    for start in range(0, len(cases), batch):
        chunk = list(cases[start:start + batch])
        for case, traj in zip(chunk, simulate_cases(design, chunk, settings), strict=False):
            results.append(replace(validate_trajectory(traj, design, choice), case=case.to_dict()))
        if progress is not None:
            progress(len(results), len(cases))
    return results
