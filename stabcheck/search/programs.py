"""Convex search for the auxiliary parameters zeta, beta, chi1..chi4 (cvxpy, solved by Clarabel).

Why the reformulation is exact
------------------------------
As written, conditions (44)-(49) contain the products zeta chi1, zeta chi2,
|beta T - 1| chi4, beta chi3 and the quotients zeta/chi1, zeta/chi2,
1/chi4, beta/chi3, so they are not jointly convex.  The change of variables

    g = zeta chi1,   h = zeta chi2,   q = |beta T - 1| chi4,   j = beta chi3

is a bijection of the positive orthant onto itself (for a given zeta, beta > 0;
when beta T = 1 exactly, q = 0 and chi4 is arbitrary), with inverse
chi1 = g/zeta, chi2 = h/zeta, chi3 = j/beta, chi4 = q/|beta T - 1|.  In the new
variables every condition is concave, with the quotients written as
quad-over-lin terms, each a rotated second-order cone:

    (45)  zeta T/2 - (T k1/2) zeta^2/h                       zeta k1 chi2... -> zeta^2/h
    (46)  zeta T/2 - k1 T g/2 - q/2                          linear
    (47)  k1 + zeta T k1^2/2 - T k1 h/2 - (k1 T/2) zeta^2/g - (beta T - 1)^2/(2 q)
    (48)  beta T - c y C j                                   linear
    (49)  c zeta - beta m - c y beta^2/j

since k1 zeta T/(2 chi1) = (k1 T/2) zeta^2/g, |beta T - 1|/(2 chi4) =
(beta T - 1)^2/(2q) and beta c y/chi3 = c y beta^2/j.  (44), (50), (51) and
Lemma 3 (0 < omega beta < zeta) are linear.  The feasible set in the lifted
variables is therefore exactly the image of the original feasible set: the
program is the original problem, not a relaxation, and its optimal minimum
slack is the supremum of the original minimum slack.

The decay rate sigma = sigma3/(1 + varpi) and the ultimate-bound coefficient
K = 2 s (1 + varpi)/(zeta T (1 - varpi) sigma3) are not concave in these
variables, because varpi = omega beta/zeta is a ratio.  Fixing varpi (the one
scalar searched outside the convex program) makes beta = (varpi/omega) zeta
linear, sigma2 = 1 + varpi and sigma1 = 1 - varpi constant, and turns
2 tau2/(zeta T) = 2 r (T - c y C chi3)/T and 2 tau3/(zeta m) =
(2/m)(c - r m - r c y/chi3) (r = varpi/omega) into concave functions of chi3.
Maximising sigma3 is then convex, and minimising K is maximising
zeta sigma3, i.e. the concave geometric mean sqrt(zeta sigma3).  The outer
search over varpi in (0, 1) is a one-dimensional grid refined by a bounded
scalar search; it is global up to the grid's resolution, which is reported.

For the solver each lifted variable is further divided by its natural size
(zeta by zeta_bar = 2 k3/T, g by zeta_bar/k1, j by beta T/(c y C), ...), a
diagonal change of variables that changes nothing mathematically but keeps
Clarabel accurate on badly scaled designs.

Every problem is built once per condition set with ``cp.Parameter`` values for
the plant and gains (DPP: ``problem.is_dpp()`` holds), so sweeps only re-solve.
A solver status other than optimal or infeasible raises :class:`SolverError`;
``optimal_inaccurate`` is not accepted.
"""

from __future__ import annotations

import warnings
from collections.abc import Iterable
from dataclasses import dataclass
from fractions import Fraction
from typing import Any

import cvxpy as cp
import numpy as np

from stabcheck.model.conditions import CONDITION_NAMES, ConditionSet
from stabcheck.model.params import Auxiliary, Gains, ParameterError, Plant

SOLVER = cp.CLARABEL
SOLVER_OPTIONS: dict[str, Any] = {}


#: Smallest bound on each lifted variable of the feasibility program.
BOX = 1e3

#: Smallest zeta, beta or Young weight proposed by the feasibility program (see
#: FeasibilityProgram.solve).
CHI_FLOOR = 1e-9


class SolverError(RuntimeError):
    """The solver returned a status other than optimal / infeasible, or failed."""


#: Settings tried in turn when Clarabel stops with an inaccurate status.  Only a
#: final status of optimal or infeasible is accepted; the verdict never rests on it
#: anyway (feasible points are re-checked exactly, infeasibility by elimination).
RETRY_OPTIONS: tuple[dict[str, Any], ...] = (
    {"tol_gap_abs": 1e-10, "tol_gap_rel": 1e-10, "tol_feas": 1e-10, "tol_ktratio": 1e-8},
    {},
    {"equilibrate_enable": False},
    {"static_regularization_constant": 1e-7},
    {"direct_solve_method": "qdldl", "iterative_refinement_reltol": 1e-12},
)


def _solve(problem: cp.Problem) -> str:
    statuses = []
    for options in RETRY_OPTIONS:
        try:
            with warnings.catch_warnings():  # statuses are handled explicitly below
                warnings.simplefilter("ignore", UserWarning)
                problem.solve(solver=SOLVER, warm_start=False, **SOLVER_OPTIONS, **options)
        except cp.error.SolverError as exc:
            statuses.append(f"error ({exc})")
            continue
        if problem.status in (cp.OPTIMAL, cp.INFEASIBLE):
            return problem.status
        statuses.append(str(problem.status))
    raise SolverError(f"solver status {statuses[-1]!r} is neither 'optimal' nor 'infeasible' "
                      f"(tried {len(RETRY_OPTIONS)} settings: {', '.join(statuses)}); "
                      "the result is not used")


def _val(expr: cp.Expression) -> float:
    """The solved value of a scalar variable or expression."""
    value = expr.value
    if value is None:
        raise SolverError(f"no value for {expr} after an optimal solve")
    return float(value)


def _pos(name: str) -> cp.Parameter:
    return cp.Parameter(nonneg=True, name=name)


@dataclass
class _Coefficients:
    """Derived nonnegative coefficients fed to the parameters of a problem."""

    values: dict[str, float]

    @classmethod
    def of(cls, cset: ConditionSet, plant: Plant, gains: Gains) -> _Coefficients:
        p, g = plant.as_floats(), gains.as_floats()
        C, y, omega = float(cset.poincare(plant)), float(cset.young42), float(cset.varpi_coefficient(plant))
        zbar = 2 * g["k3"] / p["T"]
        scale49 = (p["c"] if p["c"] > 0 else p["m"]) * zbar
        # natural sizes of the lifted variables where every slack is >= 0: zeta <= zbar (44),
        # beta < zbar max(1/omega, c/m) (lemma3, (49)), g = zeta chi1 <= zeta/k1 (46),
        # h = zeta chi2 <= 2/T + k1 zeta (47), q <= T zeta (46), j = beta chi3 < beta T/(c y C) (48)
        beta_n = zbar * max(1 / omega, p["c"] / p["m"])
        natural = {"zeta": zbar, "beta": beta_n, "g": zbar / g["k1"], "h": 2 / p["T"] + g["k1"] * zbar,
                   "q": p["T"] * zbar, "j": beta_n * p["T"] / (p["c"] * y * C) if p["c"] > 0 else 1.0}
        boxes = {f"box_{k}": max(BOX, 10 * v) for k, v in natural.items()}
        sizes = {f"size_{k}": v for k, v in natural.items()}
        return cls({
            **boxes, **sizes,
            "T": p["T"], "k1": g["k1"], "k3": g["k3"], "k2": g["k2"], "k4": g["k4"], "M": p["M"],
            "c": p["c"], "m": p["m"], "cyC": p["c"] * y * C, "cy": p["c"] * y, "omega": omega,
            "zbar": zbar, "inv_zbar": 1 / zbar, "scale49": scale49,
            "tau4_norm": (g["k2"] - 0.5) / g["k2"],
            # ratios used by the normalised slacks
            "T_2k3": p["T"] / (2 * g["k3"]), "Tk1_2k3": p["T"] * g["k1"] / (2 * g["k3"]),
            "inv_2k3": 1 / (2 * g["k3"]), "Tk1_2": p["T"] * g["k1"] / 2,
            "T_2": p["T"] / 2, "Tk1sq_2": p["T"] * g["k1"] ** 2 / 2,
            "inv_2k1": 1 / (2 * g["k1"]), "cyC_Tzbar": p["c"] * y * C / (p["T"] * zbar),
            "c_s49": p["c"] / scale49, "m_s49": p["m"] / scale49, "cy_s49": p["c"] * y / scale49,
            "omega_zbar": omega / zbar,
        })


# --------------------------------------------------------------------------------------
# (a) feasibility: max over the auxiliaries of the minimum normalised slack
# --------------------------------------------------------------------------------------

class FeasibilityProgram:
    """max t s.t. every normalised slack in a subset >= t, in the lifted variables.

    Built once per (condition set, subset); ``solve(plant, gains)`` only sets
    parameters and re-solves.
    """

    def __init__(self, subset: Iterable[str] | None = None) -> None:
        self.subset = tuple(CONDITION_NAMES if subset is None else subset)
        # Every coefficient below is one nonnegative parameter (DPP), already multiplied by the
        # natural sizes of the variables it meets: the program works in scaled variables
        # zeta = S_zeta Z, beta = S_beta Bv, g = S_g G, h = S_h H, q = S_q Q, j = S_j J (the
        # sizes of _Coefficients.of), so that every variable is of order one for Clarabel.
        names = ["a44", "a45", "b45", "b46", "c46", "a47", "b47", "c47", "d47", "a48", "b48",
                 "a49", "b49", "c49", "lem_beta", "lem_zeta", "T_sb",
                 "box_zeta", "box_beta", "box_g", "box_h", "box_q", "box_j"]
        self.par = {n: _pos(n) for n in names}
        self.tau4_norm = cp.Parameter(name="tau4_norm")
        P = self.par
        self.zeta = cp.Variable(name="zeta_scaled")
        self.beta = cp.Variable(name="beta_scaled")
        self.g = cp.Variable(name="g_scaled")  # zeta chi1 / S_g
        self.h = cp.Variable(name="h_scaled")  # zeta chi2 / S_h
        self.q = cp.Variable(name="q_scaled", nonneg=True)  # |beta T - 1| chi4 / S_q
        self.j = cp.Variable(name="j_scaled")  # beta chi3 / S_j
        self.t = cp.Variable(name="t")
        self.e = cp.Variable(name="beta_T_minus_1")  # beta T - 1, kept parameter-free for DPP
        zeta, beta, g, h, q, j, t = self.zeta, self.beta, self.g, self.h, self.q, self.j, self.t
        self.slack_exprs: dict[str, cp.Expression] = {
            "(44)": 1 - P["a44"] * zeta,
            "(45)": P["a45"] * zeta - P["b45"] * cp.quad_over_lin(zeta, h),
            "(46)": P["a45"] * zeta - P["b46"] * g - P["c46"] * q,
            "(47)": (1 + P["a47"] * zeta - P["b47"] * h - P["c47"] * cp.quad_over_lin(zeta, g)
                     - P["d47"] * cp.quad_over_lin(self.e, q)),
            "(48)": P["a48"] * beta - P["b48"] * j,
            "(49)": P["a49"] * zeta - P["b49"] * beta - P["c49"] * cp.quad_over_lin(beta, j),
            "(50)": self.tau4_norm + 0 * t,
            "(51)": 1 + 0 * t,
        }
        constraints = [self.e == P["T_sb"] * beta - 1]
        # (51)'s slack is the constant 1, i.e. the constraint t <= 1 added below; the duplicate
        # made Clarabel fail on some subsets, so it is not stated twice.
        constraints += [self.slack_exprs[n] >= t for n in self.subset if n not in ("lemma3", "(51)")]
        if "lemma3" in self.subset:
            # one-sided, as in stabcheck.model.conditions: varpi < 1, i.e. (zeta - omega beta)/zeta_bar
            constraints += [P["lem_zeta"] * zeta - P["lem_beta"] * beta >= t]
        # Keep the program bounded when a subset leaves directions free.  Each bound is
        # max(BOX, 10 x the variable's natural size), here divided by that size.
        self.box = BOX
        constraints += [t <= 1, zeta <= P["box_zeta"], beta <= P["box_beta"], g <= P["box_g"],
                        h <= P["box_h"], q <= P["box_q"], j <= P["box_j"],
                        zeta >= 0, beta >= 0, g >= 0, h >= 0, j >= 0]
        self.problem = cp.Problem(cp.Maximize(t), constraints)
        self.sizes: dict[str, float] = {}

    def is_dpp(self) -> bool:
        return self.problem.is_dpp()

    def set(self, cset: ConditionSet, plant: Plant, gains: Gains) -> None:
        c = _Coefficients.of(cset, plant, gains).values
        sz, sb, sg, sh, sq, sj = (c[f"size_{k}"] for k in ("zeta", "beta", "g", "h", "q", "j"))
        self.sizes = {"zeta": sz, "beta": sb, "g": sg, "h": sh, "q": sq, "j": sj}
        values = {
            "a44": c["T_2k3"] * sz, "a45": c["T_2k3"] * sz, "b45": c["Tk1_2k3"] * sz * sz / sh,
            "b46": c["Tk1_2k3"] * sg, "c46": c["inv_2k3"] * sq,
            "a47": c["Tk1_2"] * sz, "b47": c["T_2"] * sh, "c47": c["T_2"] * sz * sz / sg,
            "d47": c["inv_2k1"] / sq,
            "a48": c["inv_zbar"] * sb, "b48": c["cyC_Tzbar"] * sj,
            "a49": c["c_s49"] * sz, "b49": c["m_s49"] * sb, "c49": c["cy_s49"] * sb * sb / sj,
            "lem_beta": c["omega_zbar"] * sb, "lem_zeta": c["inv_zbar"] * sz, "T_sb": c["T"] * sb,
        }
        for k in self.sizes:
            values[f"box_{k}"] = c[f"box_{k}"] / self.sizes[k]
        for name, par in self.par.items():
            par.value = values[name]
        self.tau4_norm.value = c["tau4_norm"]

    def unscaled(self, name: str) -> float:
        """The solved value of a lifted variable in its own units."""
        return self.sizes[name] * _val(getattr(self, name))

    def solve(self, cset: ConditionSet, plant: Plant, gains: Gains) -> FeasibilitySolution:
        self.set(cset, plant, gains)
        status = _solve(self.problem)
        if status == cp.INFEASIBLE:  # cannot happen: t is free; kept as a guard
            raise SolverError("feasibility program reported infeasible although t is unbounded below")
        zeta, beta, q = self.unscaled("zeta"), self.unscaled("beta"), self.unscaled("q")
        # zeta, beta -> 0+ is optimal for some subsets (e.g. (44) alone); see CHI_FLOOR below
        zeta, beta = max(zeta, CHI_FLOOR), max(beta, CHI_FLOOR)
        a = abs(beta * plant.as_floats()["T"] - 1)
        chi4 = max(q / a, CHI_FLOOR) if a > 1e-14 else 1.0
        # A Young weight whose supremum is at 0+ (chi2 -> 0 without (45), chi3 -> 0 without
        # (49)) comes back as 0 or ~1e-15, which no rational rounding keeps positive; such a
        # weight is lifted to CHI_FLOOR (the exact check decides whether the point holds).
        point = {
            "zeta": zeta, "beta": beta,
            "chi1": max(self.unscaled("g") / zeta, CHI_FLOOR) if zeta > 0 else np.nan,
            "chi2": max(self.unscaled("h") / zeta, CHI_FLOOR) if zeta > 0 else np.nan,
            "chi3": max(self.unscaled("j") / beta, CHI_FLOOR) if beta > 0 else np.nan,
            "chi4": chi4,
        }
        return FeasibilitySolution(_val(self.t), point, status)


@dataclass(frozen=True)
class FeasibilitySolution:
    """The solver's optimum: min normalised slack t* and the point (floats, untrusted)."""

    min_slack: float
    point: dict[str, float]
    status: str


# --------------------------------------------------------------------------------------
# (b), (c): decay rate and ultimate-bound coefficient, for a fixed varpi
# --------------------------------------------------------------------------------------

class RateProgram:
    """For fixed varpi: maximise sigma3 ("decay-rate") or zeta sigma3 ("bound")."""

    def __init__(self, objective: str) -> None:
        if objective not in ("decay-rate", "bound"):
            raise ValueError(f"objective must be 'decay-rate' or 'bound', got {objective!r}")
        self.objective = objective
        # As in FeasibilityProgram, the variables are divided by their natural sizes
        # (zeta = S_zeta Z, g = S_g G, h = S_h H, q = S_q Q, chi3 = S_chi3 X) and every
        # coefficient is one parameter with the sizes folded in.
        names = ["k3", "a44", "b45", "b46", "c46", "a47", "b47", "c47", "d47", "rT_sz",
                 "two_r", "b_tau2", "b_tau3", "cap", "margin",
                 "box_zeta", "box_g", "box_h", "box_q", "box_chi3"]
        self.par = {n: _pos(n) for n in names}
        P = self.par
        self.zeta = cp.Variable(name="zeta_scaled", nonneg=True)
        self.g = cp.Variable(name="g_scaled", nonneg=True)
        self.h = cp.Variable(name="h_scaled", nonneg=True)
        self.q = cp.Variable(name="q_scaled", nonneg=True)
        self.chi3 = cp.Variable(name="chi3_scaled", nonneg=True)
        self.s3 = cp.Variable(name="sigma3")
        self.e = cp.Variable(name="beta_T_minus_1")  # r T zeta - 1 = beta T - 1, parameter-free for DPP
        zeta, g, h, q, chi3, s3 = self.zeta, self.g, self.h, self.q, self.chi3, self.s3
        self.k1 = _pos("k1")
        tau1 = (self.k1 + P["a47"] * zeta - P["b47"] * h - P["c47"] * cp.quad_over_lin(zeta, g)
                - P["d47"] * cp.quad_over_lin(self.e, q))
        self.r_minus = cp.Parameter(name="two_c_m_minus_2r")  # 2c/m - 2r (may be negative)
        constraints = [
            self.e == P["rT_sz"] * zeta - 1,
            P["k3"] - P["a44"] * zeta >= P["margin"],                               # (44)
            P["a44"] * zeta - P["b45"] * cp.quad_over_lin(zeta, h) >= P["margin"],  # (45)
            P["a44"] * zeta - P["b46"] * g - P["c46"] * q >= P["margin"],           # (46)
            s3 >= P["margin"],
            2 * tau1 >= s3,                                                         # (47) / sigma3
            P["cap"] >= s3,                                                         # 2 tau4/M, 2 k4/M
            P["two_r"] - P["b_tau2"] * chi3 >= s3,                                  # 2 tau2/(zeta T)
            self.r_minus - P["b_tau3"] * cp.inv_pos(chi3) >= s3,                    # 2 tau3/(zeta m)
            zeta <= P["box_zeta"], h <= P["box_h"], g <= P["box_g"], q <= P["box_q"],
            chi3 <= P["box_chi3"],
        ]
        goal: cp.Expression
        if objective == "decay-rate":
            goal = s3
        else:  # zeta sigma3 = S_zeta Z s3: the same maximiser as the geometric mean of (Z, s3)
            goal = cp.geo_mean(cp.hstack([zeta, s3]))
        self.problem = cp.Problem(cp.Maximize(goal), constraints)

    def is_dpp(self) -> bool:
        return self.problem.is_dpp()

    def solve(self, cset: ConditionSet, plant: Plant, gains: Gains, varpi: float,
              margin: float = 0.0) -> tuple[float, dict[str, float]] | None:
        """Optimal objective and point for this varpi, or None when no point has sigma3 > 0.

        ``margin`` > 0 tightens (44)-(46) and sigma3 > 0 by that amount, so that
        a rounded optimum still satisfies them in exact arithmetic.
        """
        p, gg = plant.as_floats(), gains.as_floats()
        C, y, omega = float(cset.poincare(plant)), float(cset.young42), float(cset.varpi_coefficient(plant))
        r = varpi / omega
        T, k1, k3 = p["T"], gg["k1"], gg["k3"]
        zbar = 2 * k3 / T
        sz, sg, sh, sq = zbar, zbar / k1, 2 / T + k1 * zbar, T * zbar
        sx = T / (p["c"] * y * C) if p["c"] > 0 else 1.0
        values = {
            "k3": k3, "a44": T / 2 * sz, "b45": T * k1 / 2 * sz * sz / sh, "b46": T * k1 / 2 * sg,
            "c46": 0.5 * sq, "a47": T * k1 ** 2 / 2 * sz, "b47": T * k1 / 2 * sh,
            "c47": T * k1 / 2 * sz * sz / sg, "d47": 0.5 / sq, "rT_sz": r * T * sz,
            "two_r": 2 * r, "b_tau2": 2 * r * p["c"] * y * C / T * sx,
            "b_tau3": 2 * r * p["c"] * y / p["m"] / sx,
            "cap": max(0.0, min(2 * (gg["k2"] - 0.5) / p["M"], 2 * gg["k4"] / p["M"])),
            "margin": margin,
            "box_zeta": 1e6 / sz, "box_g": 1e6 / sg, "box_h": 1e6 / sh, "box_q": 1e6 / sq,
            "box_chi3": 1e6 / sx,
        }
        for name, par in self.par.items():
            par.value = values[name]
        self.k1.value = k1
        self.r_minus.value = 2 * p["c"] / p["m"] - 2 * r
        if gg["k2"] <= 0.5:
            return None
        status = _solve(self.problem)
        if status == cp.INFEASIBLE:
            return None
        s3 = _val(self.s3)
        if not s3 > 0:
            return None
        zeta = sz * _val(self.zeta)
        point = {"zeta": zeta, "beta": r * zeta, "chi1": sg * _val(self.g) / zeta,
                 "chi2": sh * _val(self.h) / zeta, "chi3": sx * _val(self.chi3)}
        a = abs(r * zeta * T - 1)
        q = sq * _val(self.q)
        point["chi4"] = q / a if a > 1e-14 and q > 0 else 1.0
        value = s3 / (1 + varpi) if self.objective == "decay-rate" else zeta * s3
        return value, point


# --------------------------------------------------------------------------------------
# cached programs (one build per subset / objective)
# --------------------------------------------------------------------------------------

_FEAS: dict[tuple[str, ...], FeasibilityProgram] = {}
_RATE: dict[str, RateProgram] = {}


def feasibility_program(subset: Iterable[str] | None = None) -> FeasibilityProgram:
    key = tuple(CONDITION_NAMES if subset is None else subset)
    if key not in _FEAS:
        _FEAS[key] = FeasibilityProgram(key)
    return _FEAS[key]


def rate_program(objective: str) -> RateProgram:
    if objective not in _RATE:
        _RATE[objective] = RateProgram(objective)
    return _RATE[objective]


@dataclass(frozen=True)
class OuterSearch:
    """Result of the one-dimensional search over varpi."""

    varpi: float
    value: float
    point: dict[str, float]
    grid_points: int
    resolution: float


def search_varpi(cset: ConditionSet, plant: Plant, gains: Gains, objective: str,
                 grid: int = 48) -> OuterSearch | None:
    """Maximise the objective over varpi in (0, 1): grid, then bounded refinement."""
    from scipy.optimize import minimize_scalar

    program = rate_program(objective)
    # Grid dense near 0 and 1, where the optimum often sits.
    u = np.linspace(0.0, 1.0, grid + 2)[1:-1]
    grid_values = 0.5 - 0.5 * np.cos(np.pi * u)

    def score(value: float, varpi: float) -> float:
        # "bound": the program maximises zeta sigma3 for a fixed varpi, but
        # K = 2 s (1 + varpi) / (T (1 - varpi) zeta sigma3) also depends on varpi,
        # so varpi is ranked by zeta sigma3 (1 - varpi) / (1 + varpi) = 2 s / (T K).
        return value if objective == "decay-rate" else value * (1 - varpi) / (1 + varpi)

    results: list[tuple[float, float, dict[str, float]]] = []
    for varpi in grid_values:
        out = program.solve(cset, plant, gains, float(varpi))
        if out is not None:
            results.append((out[0], float(varpi), out[1]))
    if not results:
        return None
    best_value, best_varpi, best_point = max(results, key=lambda r: score(r[0], r[1]))
    idx = int(np.argmin(np.abs(grid_values - best_varpi)))
    lo = float(grid_values[idx - 1]) if idx > 0 else best_varpi / 2
    # At the last grid point the supremum may lie at varpi -> 1 (decay-rate: sigma3/(1 + varpi)
    # can increase all the way), so the bracket then reaches up to 1 - 1e-9.
    hi = float(grid_values[idx + 1]) if idx + 1 < len(grid_values) else 1 - 1e-9

    def negative(v: float) -> float:
        out = program.solve(cset, plant, gains, v)
        return -score(out[0], v) if out is not None else 0.0

    refined = minimize_scalar(negative, bounds=(lo, hi), method="bounded", options={"xatol": 1e-7})
    if -refined.fun > score(best_value, best_varpi):
        out = program.solve(cset, plant, gains, float(refined.x))
        if out is not None:
            best_value, best_varpi, best_point = out[0], float(refined.x), out[1]
    return OuterSearch(best_varpi, best_value, best_point, grid, float(hi - lo))


def rationalise(point: dict[str, float], max_denominator: int) -> Auxiliary | None:
    """The float point as an Auxiliary of nearby rationals, or None if some value is not positive."""
    try:
        values = {k: Fraction(v).limit_denominator(max_denominator) for k, v in point.items()}
        if any(v <= 0 for v in values.values()):
            return None
        return Auxiliary(**values)
    except (ParameterError, ValueError, OverflowError):
        return None
