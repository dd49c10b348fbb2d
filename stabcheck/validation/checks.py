"""The trajectory checks as one table: each a named inequality with its equation numbers and a pure function.

Like :data:`stabcheck.model.conditions.CONDITIONS` for the gain conditions,
:data:`TRAJECTORY_CHECKS` holds every inequality of the proof that can be evaluated on a
stored run.  Each entry's function maps the run's :class:`~stabcheck.validation.evidence.Evidence`
to a :class:`~stabcheck.validation.verdicts.Margins` series (margin = right-hand side minus
left-hand side, its scale and its error estimate); :func:`~stabcheck.validation.verdicts.judge`
turns the series into a verdict.  Every error estimate contains the round-off
:data:`~stabcheck.validation.verdicts.ROUNDOFF` times the terms compared; the others are
stated at each function.

``kind`` is ``"event"`` for leaving |p(s,t)| < B and for running away, ``"inequality"``
otherwise; both are refined the same way (margins at matched times).  A ``pointwise``
check compares quantities of one instant's state ((36), (57), (60)); the others depend on
the dynamics (derivatives, integrals, events), and on a run whose dt does not resolve the
controller's fast dynamics they are withheld (undecided): such a run is not the loop.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from stabcheck.validation.evidence import Evidence, LyapunovEvidence, tip_guarantee
from stabcheck.validation.simulation import GROWTH_FACTOR
from stabcheck.validation.verdicts import ROUNDOFF, UNDERFLOW, Margins

__all__ = ["TrajectoryCheck", "TRAJECTORY_CHECKS", "BY_NAME", "CHECK_NAMES", "LYAPUNOV_CHECKS", "EVENT_CHECKS",
           "SEARCH_EXCLUDED", "GROWTH_FACTOR", "GROWTH_RATE_LIMIT"]

Array = NDArray[np.float64]

#: a late-horizon growth rate of the envelope above this [1/s] with a tenfold rise: still growing
GROWTH_RATE_LIMIT = 0.1


@dataclass(frozen=True)
class TrajectoryCheck:
    """One named inequality along a run: equation numbers, statement, strictness and its margin function."""

    name: str
    equations: str
    statement: str
    kind: str
    strict: bool
    needs_constants: bool
    margins: Callable[[Evidence], Margins]
    #: minimised by the falsification search (|u| <= uM holds by construction of tanh: left out)
    searched: bool = True
    #: an inequality between quantities of one instant's state (it holds or fails at each state
    #: whatever dynamics led there), so it is evidence even on a run that is not the true loop
    pointwise: bool = False


# --- checks that need no constants -------------------------------------------------------------

def constraint(ev: Evidence) -> Margins:
    """|p(s,t)| < B (the output constraint): margin B - |p(s,t)| at the stored instants.

    A run that leaves the barrier's domain stops at ``stop_time`` with |p(s,t)| = ``stop_value``
    >= B; that instant is appended with its margin B - stop_value.  Error: round-off only
    (B - |p| is exact by Sterbenz's lemma when |p| is within a factor 2 of B).
    """
    t, m = ev.t, ev.B - ev.abs_tip
    detail = ""
    if ev.run.left_barrier:
        t = np.append(t, ev.run.stop_time)
        m = np.append(m, ev.B - ev.run.stop_value)
        detail = (f"|p(s,t)| reached {ev.run.stop_value:.6g} >= B at t = {ev.run.stop_time:.6g} s; the run stopped "
                  "there (the control law is undefined outside |p(s,t)| < B)")
    return Margins(t, m, np.full_like(t, ev.B), np.full_like(t, ROUNDOFF * ev.B), detail=detail)


def saturation(ev: Evidence) -> Margins:
    """(57) |u| <= uM: margin uM - |u|.

    u = uM tanh(ub/uM) never exceeds uM in floating point, and uM - |u| is exact where it is
    small (Sterbenz), so the error estimate is 0: the margin is 0 whenever tanh saturates.
    """
    return Margins(ev.t, ev.uM - ev.abs_u, np.full_like(ev.t, ev.uM), np.zeros_like(ev.t),
                   detail="holds by construction of u = uM tanh(ub/uM); margin 0 when saturated")


def _growth(ev: Evidence, signal: str, scale: float, unit: str) -> Margins:
    """sup |q| below the runaway level GROWTH_FACTOR * scale (sim.monitors' level), and not still growing.

    Margin at t: ln GROWTH_FACTOR - ln(1 + sup_{tau <= t} |q(tau)| / scale) (the running
    supremum, so the first negative margin is the instant the level is passed).  A run that
    stops on non-finite values gets margin -inf at its stop.  A margin that stays positive
    while the envelope still grows over the last quarter (rate > GROWTH_RATE_LIMIT and a
    tenfold rise over the first half) cannot show boundedness: undecided.  A finite horizon
    never proves boundedness; it can show a runaway.
    """
    t = ev.t
    a = np.abs(ev.run.signals[signal])
    running = np.maximum.accumulate(a) if a.size else a
    m = math.log(GROWTH_FACTOR) - np.log1p(running / scale)
    rate, rise = 0.0, 1.0
    if t.size >= 8 and t[-1] > t[0]:
        span = t[-1] - t[0]
        q1, q2 = (int(np.searchsorted(t, t[0] + f * span)) for f in (0.5, 0.75))
        early = float(a[:q1].max()) + 1e-12 * scale
        mid = float(a[q1:q2].max()) + 1e-12 * scale
        late = float(a[q2:].max()) + 1e-12 * scale
        rate = math.log(late / mid) / (0.25 * span)
        rise = late / early
    sup = float(a.max()) if a.size else 0.0
    if ev.run.stop_reason == "non_finite" or not ev.finite:
        t = np.append(t, ev.run.stop_time)
        m = np.append(m, -np.inf)
    growing = rate > GROWTH_RATE_LIMIT and rise > 10.0
    detail = (f"sup {sup:.4g}; envelope growth rate over the last quarter {rate:.3g}/s, last-quarter/first-half "
              f"peak ratio {rise:.3g}" + ("" if ev.run.completed else "; the run stopped early"))
    blocking = (f"sup |{signal}| = {sup:.4g} stays below {GROWTH_FACTOR:g} {unit}, but the envelope still grows "
                f"at {rate:.3g}/s over the last quarter of the horizon: boundedness is not shown") if growing else None
    return Margins(t, m, np.full_like(t, math.log(GROWTH_FACTOR)), np.zeros_like(t), detail=detail,
                   blocking=blocking, extra={"sup": sup, "growth_rate": rate, "peak_ratio": rise},
                   first_violation=True)


def ub_bounded(ev: Evidence) -> Margins:
    """ub bounded (Theorem 1's proof: "ub(t) ... also bounded"): see :func:`_growth`, scale uM."""
    return _growth(ev, "ub", ev.uM, "uM")


def x_bounded(ev: Evidence) -> Margins:
    """x bounded (the Nussbaum lemma behind (55)-(56)): see :func:`_growth`, scale 1."""
    return _growth(ev, "x", 1.0, "")


# --- the Lyapunov checks --------------------------------------------------------------------------

def _ly(ev: Evidence) -> LyapunovEvidence:
    if ev.lyapunov is None:
        raise ValueError("this check needs a valid auxiliary point")
    return ev.lyapunov


def lemma3_lower(ev: Evidence) -> Margins:
    """(36) sigma1 (Ha + Hb) <= H: margin H - sigma1 (Ha + Hb).

    Error: the quadrature estimates (1 - sigma1)|dHb| + |dHc| (H and Ha + Hb are linear in
    Hb and Hc) plus round-off.
    """
    ly = _ly(ev)
    L = ly.L
    HaHb = L.Ha + L.Hb
    scale = np.abs(ly.H) + ly.sigma1 * np.abs(HaHb)
    err = (1 - ly.sigma1) * np.abs(ly.dHb) + np.abs(ly.dHc) + ROUNDOFF * scale
    return Margins(ev.t, ly.H - ly.sigma1 * HaHb, scale, err)


def lemma3_upper(ev: Evidence) -> Margins:
    """(36) H <= sigma2 (Ha + Hb): margin sigma2 (Ha + Hb) - H; error (sigma2 - 1)|dHb| + |dHc| + round-off."""
    ly = _ly(ev)
    L = ly.L
    HaHb = L.Ha + L.Hb
    scale = np.abs(ly.H) + ly.sigma2 * np.abs(HaHb)
    err = (ly.sigma2 - 1) * np.abs(ly.dHb) + np.abs(ly.dHc) + ROUNDOFF * scale
    return Margins(ev.t, ly.sigma2 * HaHb - ly.H, scale, err)


def decay54(ev: Evidence) -> Margins:
    """(54) H' <= -sigma H + (1/omega_x)(eta N(x) - 1) x' + rho0, averaged over each stored interval.

    On [t_k, t_k+1] (reported at the midpoint): H' as (H_k+1 - H_k)/h (the exact mean of H'),
    sigma H by the trapezoid, the Nussbaum term as the increment of
    :func:`~stabcheck.validation.lyapunov.nussbaum_increments` over h.  Second order at the
    midpoint.  Error: the trapezoid's sigma |H_k+1 - 2 H_k + H_k-1|/12, the increment's bound
    over h (with the controller's resolution), the change of H's quadrature error over the
    interval and round-off (of the difference quotient too: eps (|H_k| + |H_k+1|)/h).
    """
    ly = _ly(ev)
    t, H = ev.t, ly.H
    if t.size < 2:
        empty = np.zeros(0)
        return Margins(empty, empty, empty, empty)
    h = np.diff(t)
    t_mid = 0.5 * (t[1:] + t[:-1])
    dH = np.diff(H) / h
    H_mid = 0.5 * (H[1:] + H[:-1])
    g = ly.increments / h
    margin = -(dH + ly.sigma * H_mid - g - ly.rho0)
    scale = np.abs(dH) + ly.sigma * np.abs(H_mid) + np.abs(g) + ly.rho0
    curvature = np.zeros_like(H_mid)
    if H.size >= 3:
        second = np.abs(np.diff(H, 2))
        curvature[:-1] = second
        curvature[1:] = np.maximum(curvature[1:], second)
    q = ly.dH
    err = (ly.sigma * curvature / 12.0 + ly.increment_errors / h + np.abs(np.diff(q)) / h
           + 0.5 * ly.sigma * (np.abs(q[1:]) + np.abs(q[:-1]))
           + ROUNDOFF * (scale + (np.abs(H[1:]) + np.abs(H[:-1])) / h))
    return Margins(t_mid, margin, scale, err,
                   detail="on each interval [t_k, t_k+1]: H' as (H_k+1 - H_k)/h (exact average), sigma H by the "
                          "trapezoid, the Nussbaum term as M v3 (u' + kappa eta ub) - x'/omega_x with du and dx "
                          "exact; second order at the midpoint")


def _later(ev: Evidence, margin: Array, scale: Array, err: Array) -> Margins:
    """The instants after the first (at t = 0 both sides of (55) are H(0))."""
    keep = ev.t > ev.t[0]
    if not keep.any():
        keep = np.ones_like(ev.t, dtype=bool)
    return Margins(ev.t[keep], margin[keep], scale[keep], err[keep])


def integrated55(ev: Evidence) -> Margins:
    """(55) H(t) <= H(0) e^{-sigma t} + J(t) + (rho0/sigma)(1 - e^{-sigma t}), for t > 0.

    Error: J's (the increments' bounds and the midpoint weight), H(0)'s and H(t)'s quadrature
    estimates, round-off.
    """
    ly = _ly(ev)
    scale = ly.H0 * np.exp(-ly.sigma * (ev.t - ev.t[0])) + np.abs(ly.J) + ly.rho0 / ly.sigma + np.abs(ly.H)
    err = ly.rhs_error() + np.abs(ly.dH) + ROUNDOFF * scale
    return _later(ev, ly.rhs55 - ly.H, scale, err)


def integrated56(ev: Evidence) -> Margins:
    """(56) H(t) <= H(0) e^{-sigma t} + rho(t)/sigma, rho(t) = rho0 + sigma J(t) along this run, for t > 0.

    Error as (55).
    """
    ly = _ly(ev)
    scale = ly.H0 * np.exp(-ly.sigma * (ev.t - ev.t[0])) + np.abs(ly.J) + ly.rho0 / ly.sigma + np.abs(ly.H)
    err = ly.rhs_error() + np.abs(ly.dH) + ROUNDOFF * scale
    return _later(ev, ly.rhs56 - ly.H, scale, err)


def barrier56(ev: Evidence) -> Margins:
    """(10), (36), (56): |p(s,t)| <= B sqrt(1 - exp(-2 [H(0) e^{-sigma t} + rho(t)/sigma]/sigma1)).

    The margin to B the theorem guarantees at the tip.  Error: the guarantee evaluated at the
    right-hand side of (56) plus and minus its error, and round-off.  A run that leaves the
    barrier's domain is checked at its stop too (|p(s,t)| = stop_value against the last
    stored guarantee, whose change over the last stored interval is added to the error).
    """
    ly = _ly(ev)
    E = ly.rhs_error()
    g = ly.guarantee
    hi = tip_guarantee(ev.B, ly.rhs56 + E, ly.sigma1)
    lo = tip_guarantee(ev.B, ly.rhs56 - E, ly.sigma1)
    err = np.maximum(hi - g, g - lo) + ROUNDOFF * ev.B
    t, m = ev.t, g - ev.abs_tip
    if ev.run.left_barrier and t.size:
        change = abs(float(g[-1] - g[-2])) if g.size >= 2 else 0.0
        t = np.append(t, ev.run.stop_time)
        m = np.append(m, float(g[-1]) - ev.run.stop_value)
        err = np.append(err, float(err[-1]) + change)
    return Margins(t, m, np.full_like(t, ev.B), err,
                   detail=f"B minus the guarantee is {ev.B - float(g[-1]):.3g} m at the last stored instant")


def _root_error(R: Array, squared_error: Array) -> Array:
    """|sqrt(a) - sqrt(b)| <= |a - b| / (sqrt(a) + sqrt(|a - b|)) for |a - b| <= squared_error."""
    with np.errstate(divide="ignore", invalid="ignore"):
        out = squared_error / (np.abs(R) + np.sqrt(squared_error))
    return np.where(squared_error > 0, out, 0.0)


def bound61(ev: Evidence) -> Margins:
    """(61) |p(z,t)| <= R(t) = sqrt((2s/(zeta sigma1 T)) [H(0) + rho(t)/sigma]), rho(t) along this run.

    max over the nodes against R.  Error: R^2's from H(0)'s quadrature and J's error
    (propagated through the root), the maximum between nodes (dz^2 max|p''|/8) and round-off;
    one-sided headroom: the underflow of H's squares (sqrt(c tiny)).
    """
    ly = _ly(ev)
    sq_err = ly.c61 * (abs(float(ly.dH[0])) + ly.J_err)
    scale = np.abs(ly.R) + ev.max_abs_p
    err = _root_error(ly.R, sq_err) + ev.between_nodes + ROUNDOFF * scale
    return Margins(ev.t, ly.R - ev.max_abs_p, scale, err, z=ev.worst_z, headroom=UNDERFLOW * math.sqrt(ly.c61),
                   detail="rho(t) from (56) along this run (the Nussbaum integral computed)")


def bound60(ev: Evidence) -> Margins:
    """(60) with (36): |p(z,t)| <= sqrt(2 s H(t)/(zeta sigma1 T)), which needs no rho.

    Error: H's quadrature estimate through the root, the maximum between nodes, round-off;
    headroom: underflow, as (61).
    """
    ly = _ly(ev)
    R60 = np.sqrt(np.maximum(ly.c61 * ly.H, 0.0))
    scale = R60 + ev.max_abs_p
    err = _root_error(R60, ly.c61 * np.abs(ly.dH)) + ev.between_nodes + ROUNDOFF * scale
    return Margins(ev.t, R60 - ev.max_abs_p, scale, err, z=ev.worst_z, headroom=UNDERFLOW * math.sqrt(ly.c61))


TRAJECTORY_CHECKS: tuple[TrajectoryCheck, ...] = (
    TrajectoryCheck("constraint", "(10)", "|p(s,t)| < B", "event", True, False, constraint),
    TrajectoryCheck("saturation", "(57)", "|u(t)| <= uM (57)", "inequality", False, False, saturation,
                    searched=False, pointwise=True),
    TrajectoryCheck("ub bounded", "Theorem 1", f"sup |ub| < {GROWTH_FACTOR:g} x uM", "event", True, False,
                    ub_bounded),
    TrajectoryCheck("x bounded", "Theorem 1, (55)", f"sup |x| < {GROWTH_FACTOR:g} x 1", "event", True, False,
                    x_bounded),
    TrajectoryCheck("(36) lower", "(36)", "sigma1 (Ha + Hb) <= H", "inequality", False, True, lemma3_lower,
                    pointwise=True),
    TrajectoryCheck("(36) upper", "(36)", "H <= sigma2 (Ha + Hb)", "inequality", False, True, lemma3_upper,
                    pointwise=True),
    TrajectoryCheck("(54)", "(54)", "H' + sigma H - (1/omega_x)(eta N(x) - 1) x' - rho0 <= 0, averaged over "
                    "each stored interval", "inequality", False, True, decay54),
    TrajectoryCheck("(55)", "(55)", "H(t) <= H(0) e^{-sigma t} + (e^{-sigma t}/omega_x) int (eta N - 1) x' "
                    "e^{sigma tau} + (rho0/sigma)(1 - e^{-sigma t})", "inequality", False, True, integrated55),
    TrajectoryCheck("(56)", "(56)", "H(t) <= H(0) e^{-sigma t} + rho(t)/sigma, rho(t) = rho0 + "
                    "(sigma/omega_x) int (eta N - 1) x' e^{-sigma (t - tau)}", "inequality", False, True,
                    integrated56),
    TrajectoryCheck("(56) barrier", "(10), (36), (56)", "|p(s,t)| <= B sqrt(1 - exp(-2 [H(0) e^{-sigma t} + "
                    "rho/sigma]/sigma1))", "inequality", False, True, barrier56),
    TrajectoryCheck("(61)", "(61)", "|p(z,t)| <= sqrt(2s/(zeta sigma1 T) [H(0) + rho(t)/sigma])", "inequality",
                    False, True, bound61),
    TrajectoryCheck("(60)", "(60), (36)", "|p(z,t)| <= sqrt(2s H(t)/(zeta sigma1 T))", "inequality", False, True,
                    bound60, pointwise=True),
)

BY_NAME: dict[str, TrajectoryCheck] = {c.name: c for c in TRAJECTORY_CHECKS}
CHECK_NAMES: tuple[str, ...] = tuple(c.name for c in TRAJECTORY_CHECKS)
#: the checks that need the auxiliary point (Lyapunov constants)
LYAPUNOV_CHECKS: tuple[str, ...] = tuple(c.name for c in TRAJECTORY_CHECKS if c.needs_constants)
#: the checks whose violation is an event (leaving the barrier's domain, running away)
EVENT_CHECKS: tuple[str, ...] = tuple(c.name for c in TRAJECTORY_CHECKS if c.kind == "event")
#: the checks the falsification search does not minimise
SEARCH_EXCLUDED: tuple[str, ...] = tuple(c.name for c in TRAJECTORY_CHECKS if not c.searched)
