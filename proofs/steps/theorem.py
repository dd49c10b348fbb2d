"""Theorem 1 and the inferences of its proof, each decided by a computed example.

* "Theorem 1": the hypotheses the proof needs but the theorem does not state --
  Lemma 3's 0 < varpi < 1 (not implied by (44)-(51): at the paper's gains (44)-(51)
  have exactly checked solutions, none of which meets Lemma 3 in the paper and
  corrected modes), |p(s,0)| < B (a bounded initial condition with |p(s,0)| >= B
  makes H(0) infinite or undefined), and the Nussbaum step (see :mod:`.nussbaum`);
* "Theorem 1: p'' bounded": H bounds L2 norms only (the family sin(nz)/n);
* "Theorem 1: ub, eps": epsbar contains pddot'(s,t), which no bound on H controls
  (a family of states with H -> 0 and epsbar -> -oo).
"""

from __future__ import annotations

from fractions import Fraction
from functools import cache
from typing import Any

import sympy as sp

from stabcheck.model import conditions as checker
from stabcheck.model.params import PAPER_GAINS, PAPER_PLANT

from .. import symbols as sym
from ..core import Findings, ProofStep, is_zero
from ..symbols import B, M, T, m
from . import nussbaum
from .reduction import paper_gains_subsets

#: p(z, 0) of the paper's simulation section: 0.1 z
PAPER_INITIAL_SLOPE = Fraction(1, 10)


def p2_counterexample(n_values: tuple[int, ...] = (1, 10, 100)) -> dict[str, Any]:
    """p_n = sin(n z)/n on [0, 1]: int p_n'^2 <= 1/2 + 1/(4n) stays bounded, sup |p_n''| = n does not."""
    zz = sp.symbols("z", positive=True)
    rows = {}
    for n in n_values:
        p = sp.sin(n * zz) / n
        energy = sp.integrate(sp.diff(p, zz) ** 2, (zz, 0, 1))
        curvature = abs(float(sp.diff(p, zz, 2).subs(zz, sp.pi / (2 * n))))
        rows[n] = {"int p'^2": float(energy), "|p''(pi/(2n))|": curvature}
    return {"p_n": "sin(n z)/n, s = 1", "values": rows,
            "bounded energy": all(r["int p'^2"] <= 1 for r in rows.values()),
            "unbounded curvature": rows[n_values[-1]]["|p''(pi/(2n))|"] >= n_values[-1] - 1e-9}


def slope_counterexample(n: int = 100) -> dict[str, Any]:
    """p' = n on [0, 1/n^2], 0 after (s = 1): int p'^2 = 1 but sup |p'| = n (p' not bounded by H)."""
    energy = n ** 2 * (1 / n ** 2)
    return {"p'": f"{n} on [0, 1/{n}^2], 0 on (1/{n}^2, 1]", "int p'^2": energy, "sup |p'|": n}


@cache
def epsbar_family() -> dict[str, Any]:
    """States with H -> 0 and epsbar -> -oo: a boundary layer carrying p'''(s) = n.

    p_n(z) = (n/6)(z - s)^3 (1 - (s - z)/h)^4 on [s - h, s], 0 before, h = n^{-1/2}; pdot = 0,
    ub = 0, x arbitrary.  At z = s, p = p' = p'' = 0 and p''' = n, so by (1)
    pddot'(s) = T p'''(s)/m = T n/m, while int p'^2 = c0 n^{-1/2} -> 0.  With every
    boundary signal 0, v1 = v2 = v3 = 0 and H = (zeta T/2) int p'^2 -> 0; (23) with (20)
    gives epsbar = (d gamma2/d pdot'(s)) pddot'(s) = -M B^2 T n/m.
    """
    n, h, u = sp.symbols("n h u", positive=True)
    Y1, Y2, PP, PD = sym.Y1, sym.Y2, sym.PP, sym.PD
    PDD, ubs = sp.symbols("pddot_prime_s u_b", real=True)
    # the field in u = s - z (d/dz = -d/du)
    p = -(n / 6) * u ** 3 * (1 - u / h) ** 4
    derivatives = [sp.diff(p, u, k).subs(u, 0) * (-1) ** k for k in range(4)]
    boundary_ok = derivatives[:3] == [0, 0, 0] and is_zero(derivatives[3] - n)
    energy = sp.factor(sp.integrate(sp.diff(p, u) ** 2, (u, 0, h)))
    energy_n = sp.simplify(energy.subs(h, 1 / sp.sqrt(n)))
    vanishing = sp.limit(energy_n, n, sp.oo) == 0
    # epsbar from (20), (23) with the control law of stabcheck.model.control_law
    gam = sym.gamma2_of(Y1, Y2, PP, PD)
    g = sp.diff(gam, Y2)
    uo = sym.uM * sp.tanh(ubs / sym.uM)
    eta = sp.diff(uo, ubs)
    mu = g * (uo - T * PP) + M * sp.diff(gam, Y1) * Y2 + M * sp.diff(gam, PP) * PD + M * sp.diff(gam, PD) * PDD
    v2 = Y2 - sym.gamma1_of(Y1, PP)
    v3 = uo - gam
    epsbar = eta * sym.kappa * ubs + mu / M - sym.k4 * v3 / M - v2 / M - g ** 2 * v3 / (2 * M)
    state = {Y1: 0, Y2: 0, PP: 0, PD: 0, ubs: 0, PDD: T * n / m}
    value = sp.simplify(epsbar.subs(state))
    signals_zero = all(is_zero(e.subs(state)) for e in (v2, v3))
    linear = is_zero(value + M * B ** 2 * T * n / m)
    return {"int p_n'^2": sp.sstr(energy_n), "-> 0": vanishing, "p, p', p'' = 0 and p''' = n at s": boundary_ok,
            "v2 = v3 = 0": signals_zero, "epsbar": sp.sstr(value), "epsbar = -M B^2 T n/m": linear,
            "refutes": bool(boundary_ok and vanishing and signals_zero and linear)}


@cache
def barrier_initial_condition() -> dict[str, Any]:
    """H(0) needs |p(s,0)| < B: Ha1 -> oo as p(s,0) -> B, and is not real at p(s,0) = 2B; the paper's 0.1 s < B."""
    v = sp.Symbol("v", positive=True)
    ha1 = sp.log(B ** 2 / (B ** 2 - v ** 2)) / 2
    blows_up = sp.limit(ha1, v, B, "-") == sp.oo
    beyond = ha1.subs(v, 2 * B)
    not_real = sp.simplify(sp.im(sp.expand_log(beyond, force=True))) != 0 or beyond.is_real is False
    paper_value = PAPER_INITIAL_SLOPE * PAPER_PLANT.s
    return {"Ha1 -> oo as p(s,0) -> B-": blows_up, "Ha1 at p(s,0) = 2B (bounded initial data)": sp.sstr(beyond),
            "not real": bool(not_real), "paper p(s,0) = 0.1 s": str(paper_value), "paper B": str(PAPER_GAINS.B),
            "paper satisfies |p(s,0)| < B": paper_value < PAPER_GAINS.B,
            "refutes": bool(blows_up and not_real)}


def _lemma3_omitted(subsets: dict[str, dict[str, Any]]) -> list[str]:
    """The modes in which (44)-(51) hold at a checked point but (44)-(51) + Lemma 3 are certified infeasible."""
    return [mode for mode, r in subsets.items()
            if r["(44)-(51)"].get("feasible") is True and r["(44)-(51) + Lemma 3"].get("feasible") is False]


def _varpi_at(mode: str, point: dict[str, str]) -> tuple[float, float]:
    """The mode's varpi = omega beta/zeta at a point, and the sharp (beta/zeta) sqrt(m K/T) (K = 4 s^2/pi^2)."""
    ratio = Fraction(point["beta"]) / Fraction(point["zeta"])
    omega = checker.CONDITION_SETS[mode].varpi_coefficient(PAPER_PLANT)
    p = PAPER_PLANT
    sharp = sp.Rational(ratio) * sp.sqrt(sp.Rational(p.m) * 4 * sp.Rational(p.s) ** 2 / (sp.pi ** 2 * sp.Rational(p.T)))
    return float(omega * ratio), float(sharp)


def _gains_summary(subsets: dict[str, dict[str, Any]]) -> tuple[str, list[float]]:
    """The per-mode text, and the sharp ratios at the points where (44)-(51) hold but Lemma 3 does not."""
    parts, sharps = [], []
    for mode, r in subsets.items():
        alone, joint = r["(44)-(51)"], r["(44)-(51) + Lemma 3"]
        text = {True: "feasible", False: "infeasible", None: "undecided"}
        varpi = ""
        if alone.get("point"):
            mode_varpi, sharp = _varpi_at(mode, alone["point"])
            varpi = f"; there varpi = {mode_varpi:.4g}, the sharp ratio sup |Hc|/Hb = {sharp:.4g}"
            if alone.get("Lemma 3 at this point") is False:
                sharps.append(sharp)
        parts.append(f"{mode}: (44)-(51) {text[alone.get('feasible')]} ({alone['evidence']}; point "
                     f"{alone.get('point')}; Lemma 3 there: {alone.get('Lemma 3 at this point')}{varpi}), with "
                     f"Lemma 3 {text[joint.get('feasible')]} ({joint['evidence']})")
    return "; ".join(parts), sharps


def theorem_row() -> ProofStep:
    subsets = paper_gains_subsets()
    omitted = _lemma3_omitted(subsets)
    barrier = barrier_initial_condition()
    family = nussbaum.unbounded_family()
    w = sp.symbols("w", real=True)
    inf_eta = sp.limit(1 / sp.cosh(w) ** 2, w, sp.oo)
    refuted = bool(omitted) or barrier["refutes"] or family["refutes"]
    summary, sharps = _gains_summary(subsets)
    rescue = (" although the sharp ratio stays below 1 there (the sharpened mode, with a valid smaller varpi, "
              "finds the design feasible)" if sharps and max(sharps) < 1 else "")
    return ProofStep(
        "Theorem 1", "under (4), (12), (16), (18), (23), bounded initial conditions and (44)-(51): the input is "
        "bounded and p(z,t) is uniformly bounded", Findings(certified=False, inference_refuted=refuted),
        "the proof needs Lemma 3's 0 < varpi < 1 and |p(s,0)| < B, which the theorem omits, and a constant rho "
        "the Nussbaum step does not give",
        f"Lemma 3's condition on beta is used by (35)-(36) and (60)-(61) (sigma1 = 1 - varpi > 0) but is not "
        f"among the theorem's hypotheses, and (44)-(51) do not imply it: at the paper's plant and gains, "
        f"{summary}. So the paper's gains meet (44)-(51) but, in the modes {', '.join(omitted) or '(none)'}, no "
        "choice of beta, zeta meets them together with Lemma 3; at such a point the printed "
        f"proof's (35) fails{rescue}. |p(s,0)| < B is needed for H(0) < oo: "
        f"{barrier}; the theorem asks only for bounded initial conditions. The uniform bound needs a constant "
        f"rho in (56), which the step does not give: {nussbaum.describe()} Also: |u(t)| = |uo(ub)| <= uM for "
        "every ub by (57), whatever the proof; the control uses pdot'(s,t) and pddot'(s,t) ((16), (20)), so a "
        "solution regular enough for them is assumed; inf over ub of eta = sech^2(ub/uM) is "
        f"{inf_eta}, so not even eta >= eta_min > 0 is given a priori.",
        "For initial data with |p(s,0)| < B, a classical solution on [0, t_f) and a design satisfying "
        "(44)-(51) and 0 < varpi < 1 (with a valid varpi, e.g. the sharpened one): H > 0 and, at each t, "
        "|p(z,t)| <= sqrt((2s/(zeta sigma1 T)) (H(0) e^{-sigma t} + rho(t)/sigma)) with rho(t) of (56); a bound "
        "uniform in t needs sup_t rho(t) < oo, which needs a hypothesis excluding the family of (56) "
        "(e.g. a constant control coefficient); |u| <= uM always.")


def steps() -> list[ProofStep]:
    """Theorem 1 and the two inferences of its proof."""
    cx2 = p2_counterexample()
    cx1 = slope_counterexample()
    eps = epsbar_family()
    dg_dpd = sp.factor(sp.diff(sym.gamma2_of(sym.Y1, sym.Y2, sym.PP, sym.PD), sym.PD))
    return [
        theorem_row(),
        ProofStep(
            "Theorem 1: p'' bounded", "proof of Theorem 1: v1, v2, v3, p, pdot, p', p'' are bounded by Lemma 3",
            Findings(certified=False, inference_refuted=cx2["bounded energy"] and cx2["unbounded curvature"]),
            "H bounds only int pdot^2 and int p'^2: p'' (and pointwise pdot, p') do not follow",
            f"H >= sigma1 Hb controls L2 norms only. Family with bounded H and unbounded p'': {cx2}; for p' "
            f"pointwise: {cx1}. v1 (|v1| < B), v2, v3 and p (by (60)) do follow from a bound on H.",
            "a bound on H gives |v1| < B, bounded v2, v3, int pdot^2, int p'^2 and |p(z,t)|; bounds on "
            "p'(z,t), pdot(z,t), p''(z,t) need higher-order energy estimates"),
        ProofStep(
            "Theorem 1: ub, eps", "epsbar is bounded by (23), (57)-(59), hence ub and eps are bounded",
            Findings(certified=False, inference_refuted=eps["refutes"]),
            "epsbar contains mu, i.e. pdot'(s,t) and pddot'(s,t), which H does not bound; eps = N(x) epsbar needs "
            "x bounded",
            f"mu in (20) contains M (d gamma2/d pdot'(s)) pddot'(s,t) with d gamma2/d pdot'(s) = {sp.sstr(dg_dpd)} "
            f"(sympy, from the control law). Family of states (boundary layer p_n = (n/6)(z - s)^3 "
            f"(1 - (s - z)/h)^4, h = n^(-1/2), pdot = 0, ub = 0): {eps}; so H -> 0 while epsbar -> -oo, and "
            "(57)-(59) bound only the uo and eta terms. eps = N(x) epsbar with N(x) = x^2 cos x is bounded only "
            "if x is (see (56)); ub solves ubdot = eps - kappa ub and is bounded iff eps is (kappa > 0).",
            "ub, eps bounded if x and epsbar are; epsbar bounded needs bounds on p'(s,t), pdot'(s,t), "
            "pddot'(s,t) not provided by H"),
    ]
