"""Convex programs for the auxiliary parameters zeta, beta, chi1..chi4 (cvxpy, solved by Clarabel).

Why the reformulation is exact
------------------------------
As written, conditions (44)-(49) contain the products zeta chi1, zeta chi2,
|beta T - 1| chi4, beta chi3 and the quotients zeta/chi1, zeta/chi2,
1/chi4, beta/chi3, so they are not jointly convex.  The change of variables

    g = zeta chi1,   h = zeta chi2,   q = |beta T - 1| chi4,   j = beta chi3,   e = beta T - 1

is a bijection of the positive orthant onto itself (for a given zeta, beta > 0;
when beta T = 1 exactly, q = 0 and chi4 is arbitrary), with inverse
chi1 = g/zeta, chi2 = h/zeta, chi3 = j/beta, chi4 = q/|beta T - 1|.  In the new
variables every condition is a sum of signed terms, each a nonnegative
coefficient times one of the atoms 1, zeta, beta, g, h, q, j (linear) or
zeta^2/h, zeta^2/g, e^2/q, beta^2/j (quad-over-lin, a rotated second-order
cone), with every quad-over-lin term subtracted -- so every condition is
concave.  :data:`LIFTED` is that table, the one description from which both
programs below are built; a property test evaluates it, and the programs'
constraints, at random points against :mod:`stabcheck.model.conditions`.
The feasible set in the lifted variables is exactly the image of the original
one: the programs are the original problem, not a relaxation.

The two programs
----------------
* :class:`FeasibilityProgram`: max t subject to every normalised slack of a
  subset >= t (the max-min margin; the normalisations of the conditions' table).
* :class:`RateProgram`, for a fixed varpi: the decay rate sigma = sigma3/(1 + varpi)
  and the ultimate-bound coefficient K = 2 s (1 + varpi)/(zeta T (1 - varpi) sigma3)
  are not concave (varpi = omega beta/zeta is a ratio), but for fixed varpi,
  beta = r zeta with r = varpi/omega, and (48), (49) divided by zeta (they are
  homogeneous of degree one in zeta, beta, j) give the sigma3 terms
  2 tau2/(zeta T) and 2 tau3/(zeta m) as concave functions of chi3 = j/beta:
  the same table with the atoms zeta -> 1, beta -> r, j -> r chi3,
  beta^2/j -> r/chi3.  Maximising sigma3 is then convex, and minimising K is
  maximising the geometric mean sqrt(zeta sigma3).  The certified optimum over
  varpi comes from :mod:`stabcheck.search.optimum`; this program is its
  independent cross-check.

For the solver each lifted variable is divided by its natural size (zeta by
zeta_bar = 2 k3/T, g by zeta_bar/k1, j by beta T/(c y C), ...): a diagonal
change of variables that changes nothing mathematically but keeps Clarabel
accurate on badly scaled designs.

Solving fast
------------
Each problem is built once with ``cp.Parameter`` coefficients (DPP:
``problem.is_dpp()`` holds).  cvxpy then compiles it once
(``problem.get_problem_data``); since DPP makes the conic data (c, A, b) affine
in the parameters, :class:`_DirectSolve` records that affine map once, and a
re-solve only forms c, A, b by one matrix-vector product and calls Clarabel
directly -- cvxpy's per-call parameter handling is skipped.  ``Program.solve_cvxpy``
is the reference path through ``problem.solve``.  A status other than solved /
primal infeasible is retried with other Clarabel settings and otherwise raises
:class:`SolverError`; an inaccurate solve is never accepted.

cvxpy (which imports scipy.stats) and clarabel are heavy imports, so they are
deferred into the functions that build and solve the programs: a command that
needs no solver never loads them.
"""

from __future__ import annotations

import warnings
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from fractions import Fraction
from typing import TYPE_CHECKING, Any

import numpy as np

from stabcheck.model.conditions import BY_NAME, CONDITION_NAMES, ConditionSet, Values
from stabcheck.model.params import Auxiliary, Gains, ParameterError, Plant

if TYPE_CHECKING:
    import cvxpy as cp


class SolverError(RuntimeError):
    """The solver returned a status other than optimal / infeasible, or failed."""


#: Smallest bound on each lifted variable of the feasibility program.
BOX = 1e3

#: Smallest zeta, beta or Young weight proposed by the feasibility program (see
#: FeasibilityProgram.solve).
CHI_FLOOR = 1e-9

#: Settings tried in turn when Clarabel stops with an inaccurate status.  Only a
#: final status of solved or infeasible is accepted; the verdict never rests on it
#: anyway (it is the exact elimination's).
RETRY_OPTIONS: tuple[dict[str, Any], ...] = (
    {"tol_gap_abs": 1e-10, "tol_gap_rel": 1e-10, "tol_feas": 1e-10, "tol_ktratio": 1e-8},
    {},
    {"equilibrate_enable": False},
    {"static_regularization_constant": 1e-7},
    {"direct_solve_method": "qdldl", "iterative_refinement_reltol": 1e-12},
)


# --------------------------------------------------------------------------------------
# the one description: (44)-(49) and Lemma 3 as signed terms in the lifted variables
# --------------------------------------------------------------------------------------

LINEAR_ATOMS = ("1", "zeta", "beta", "g", "h", "q", "j")
#: quad-over-lin atoms: name -> (numerator, denominator)
QUAD_ATOMS = {"zeta^2/h": ("zeta", "h"), "zeta^2/g": ("zeta", "g"), "e^2/q": ("e", "q"),
              "beta^2/j": ("beta", "j")}


@dataclass(frozen=True)
class Term:
    """``sign * coefficient(v) * atom``, with coefficient(v) >= 0 (plant, gains and mode only)."""

    sign: int
    atom: str
    coefficient: Callable[[Values], Any]


def _t(sign: int, atom: str, coefficient: Callable[[Values], Any]) -> Term:
    return Term(sign, atom, coefficient)


#: Each condition's raw expression (stabcheck.model.conditions) in the lifted variables.
LIFTED: dict[str, tuple[Term, ...]] = {
    "(44)": (_t(+1, "1", lambda v: v.k3), _t(-1, "zeta", lambda v: v.T / 2)),
    "(45)": (_t(+1, "zeta", lambda v: v.T / 2), _t(-1, "zeta^2/h", lambda v: v.T * v.k1 / 2)),
    "(46)": (_t(+1, "zeta", lambda v: v.T / 2), _t(-1, "g", lambda v: v.k1 * v.T / 2),
             _t(-1, "q", lambda v: Fraction(1, 2))),
    "(47)": (_t(+1, "1", lambda v: v.k1), _t(+1, "zeta", lambda v: v.T * v.k1 ** 2 / 2),
             _t(-1, "h", lambda v: v.T * v.k1 / 2), _t(-1, "zeta^2/g", lambda v: v.k1 * v.T / 2),
             _t(-1, "e^2/q", lambda v: Fraction(1, 2))),
    "(48)": (_t(+1, "beta", lambda v: v.T), _t(-1, "j", lambda v: v.c * v.y * v.C)),
    "(49)": (_t(+1, "zeta", lambda v: v.c), _t(-1, "beta", lambda v: v.m),
             _t(-1, "beta^2/j", lambda v: v.c * v.y)),
    "lemma3": (_t(+1, "zeta", lambda v: Fraction(1)), _t(-1, "beta", lambda v: v.omega)),
}


def lift(aux: dict[str, Any], T: Any) -> dict[str, Any]:
    """The lifted variables of a point: zeta, beta, g, h, q, j, e."""
    zeta, beta = aux["zeta"], aux["beta"]
    e = beta * T - 1
    return {"zeta": zeta, "beta": beta, "g": zeta * aux["chi1"], "h": zeta * aux["chi2"],
            "q": abs(e) * aux["chi4"], "j": beta * aux["chi3"], "e": e}


def atom_value(atom: str, x: dict[str, Any]) -> Any:
    """An atom at lifted values ``x`` (numbers: exact, floats, or the solver's sizes of the variables)."""
    if atom == "1":
        return 1
    if atom in QUAD_ATOMS:
        top, bottom = QUAD_ATOMS[atom]
        return x[top] ** 2 / x[bottom]
    return x[atom]


def lifted_raw(name: str, v: Values, x: dict[str, Any]) -> Any:
    """The raw expression of condition ``name`` from :data:`LIFTED` at lifted values ``x``."""
    return sum(t.sign * t.coefficient(v) * atom_value(t.atom, x) for t in LIFTED[name])


def natural_sizes(v: Values) -> dict[str, float]:
    """Sizes of the lifted variables where every slack is >= 0 (the solver's units).

    zeta <= zeta_bar (44); beta < zeta_bar max(1/omega, c/m) (Lemma 3, (49)); g = zeta chi1 <=
    zeta/k1 (46); h = zeta chi2 <= 2/T + k1 zeta (47); q <= T zeta (46); j = beta chi3 < beta T/(c y C) (48).
    """
    zbar = 2 * v.k3 / v.T
    beta = zbar * max(1 / v.omega, v.c / v.m)
    return {"zeta": zbar, "beta": beta, "g": zbar / v.k1, "h": 2 / v.T + v.k1 * zbar, "q": v.T * zbar,
            "j": beta * v.T / (v.c * v.y * v.C) if v.c > 0 else 1.0, "e": 1.0}


# --------------------------------------------------------------------------------------
# Clarabel on the compiled data, without cvxpy's per-call parameter handling
# --------------------------------------------------------------------------------------

class _DirectSolve:
    """The affine map parameters -> (c, A, b) of a compiled DPP problem, and a direct Clarabel call."""

    def __init__(self, problem: cp.Problem, parameters: list[cp.Parameter]) -> None:
        # heavy imports deferred on purpose (see the module docstring)
        import cvxpy as cp
        from cvxpy.reductions.solvers.conic_solvers.clarabel_conif import dims_to_solver_cones

        data, _, _ = problem.get_problem_data(cp.CLARABEL)
        prog = data["param_prob"]
        self.parameters = parameters

        def conic(values: list[float]) -> tuple[np.ndarray, float, np.ndarray, np.ndarray]:
            c, d, A, b = prog.apply_parameters({p.id: np.array(x) for p, x in zip(parameters, values,
                                                                                    strict=True)},
                                               keep_zeros=True)
            return np.asarray(c, float), float(d), -np.asarray(A.toarray(), float), np.asarray(b, float)

        zero = [0.0] * len(parameters)
        c0, d0, A0, b0 = conic(zero)
        cols_c, cols_d, cols_A, cols_b = [], [], [], []
        for k in range(len(parameters)):
            unit = list(zero)
            unit[k] = 1.0
            ck, dk, Ak, bk = conic(unit)
            cols_c.append(ck - c0)
            cols_d.append(dk - d0)
            cols_A.append((Ak - A0).ravel())
            cols_b.append(bk - b0)
        self.c0, self.d0, self.A0, self.b0 = c0, d0, A0, b0
        self.Mc, self.Md = np.array(cols_c).T, np.array(cols_d)
        self.MA, self.Mb = np.array(cols_A).T, np.array(cols_b).T
        self.shape = A0.shape
        self.cones = dims_to_solver_cones(data["dims"])
        self.columns = dict(prog.var_id_to_col)

    def solve(self, values: np.ndarray) -> tuple[str, np.ndarray | None]:
        """("optimal" | "infeasible", x) for these parameter values, or SolverError."""
        import clarabel  # deferred with cvxpy (see the module docstring)
        import scipy.sparse as sparse

        c = self.c0 + self.Mc @ values
        A = sparse.csc_matrix(self.A0 + (self.MA @ values).reshape(self.shape))
        b = self.b0 + self.Mb @ values
        P = sparse.csc_matrix((c.size, c.size))
        statuses = []
        for options in RETRY_OPTIONS:
            settings = clarabel.DefaultSettings()
            settings.verbose = False
            for key, value in options.items():
                setattr(settings, key, value)
            try:
                solution = clarabel.DefaultSolver(P, c, A, b, self.cones, settings).solve()
            except Exception as exc:  # Clarabel raises plain exceptions from its Rust core
                statuses.append(f"error ({exc})")
                continue
            status = str(solution.status)
            if status == "Solved":
                return "optimal", np.asarray(solution.x)
            if status == "PrimalInfeasible":
                return "infeasible", None
            statuses.append(status)
        raise SolverError(f"solver status {statuses[-1]!r} is neither 'solved' nor 'infeasible' "
                          f"(tried {len(RETRY_OPTIONS)} settings: {', '.join(statuses)}); "
                          "the result is not used")

    def value(self, x: np.ndarray, variable: cp.Variable) -> float:
        return float(x[self.columns[variable.id]])


def _solve_cvxpy(problem: cp.Problem) -> str:
    """The reference path: ``problem.solve`` with the same retries and status rules."""
    import cvxpy as cp  # deferred on purpose (see the module docstring)

    statuses = []
    for options in RETRY_OPTIONS:
        try:
            with warnings.catch_warnings():  # statuses are handled explicitly below
                warnings.simplefilter("ignore", UserWarning)
                problem.solve(solver=cp.CLARABEL, warm_start=False, **options)
        except cp.error.SolverError as exc:
            statuses.append(f"error ({exc})")
            continue
        if problem.status in (cp.OPTIMAL, cp.INFEASIBLE):
            return str(problem.status)
        statuses.append(str(problem.status))
    raise SolverError(f"solver status {statuses[-1]!r} is neither 'optimal' nor 'infeasible' "
                      f"(tried {len(RETRY_OPTIONS)} settings: {', '.join(statuses)}); "
                      "the result is not used")


class _Program:
    """A DPP problem with named scalar parameters, solvable directly or through cvxpy."""

    problem: cp.Problem
    par: dict[str, cp.Parameter]

    def _finish(self) -> None:
        self._direct: _DirectSolve | None = None
        self._values: dict[str, float] = {}

    def is_dpp(self) -> bool:
        return bool(self.problem.is_dpp())

    def _run(self, values: dict[str, float], via_cvxpy: bool) -> tuple[str, Callable[[Any], float]]:
        self._values = values
        if via_cvxpy:
            for name, par in self.par.items():
                par.value = values[name]
            status = _solve_cvxpy(self.problem)
            return ("optimal" if status == "optimal" else "infeasible"), _cvxpy_value
        if self._direct is None:
            self._direct = _DirectSolve(self.problem, list(self.par.values()))
        vector = np.array([values[name] for name in self.par])
        status, x = self._direct.solve(vector)
        direct = self._direct
        return status, (lambda var: direct.value(x, var)) if x is not None else _cvxpy_value


def _cvxpy_value(expr: Any) -> float:
    value = expr.value
    if value is None:
        raise SolverError(f"no value for {expr} after an optimal solve")
    return float(value)


def _atom_expressions(scaled: dict[str, Any]) -> dict[str, Any]:
    import cvxpy as cp  # deferred on purpose (see the module docstring)

    out: dict[str, Any] = {"1": 1.0, **{a: scaled[a] for a in LINEAR_ATOMS if a != "1" and a in scaled}}
    for atom, (top, bottom) in QUAD_ATOMS.items():
        if top in scaled and bottom in scaled:
            out[atom] = cp.quad_over_lin(scaled[top], scaled[bottom])
    return out


# --------------------------------------------------------------------------------------
# (a) feasibility: max over the auxiliaries of the minimum normalised slack
# --------------------------------------------------------------------------------------

@dataclass(frozen=True)
class FeasibilitySolution:
    """The solver's optimum: min normalised slack t* and the point (floats, untrusted)."""

    min_slack: float
    point: dict[str, float]
    status: str


class FeasibilityProgram(_Program):
    """max t s.t. every normalised slack of a subset >= t, built from :data:`LIFTED`.

    Built once per subset; ``solve(cset, plant, gains)`` only sets parameters and re-solves.
    """

    def __init__(self, subset: Iterable[str] | None = None) -> None:
        import cvxpy as cp  # deferred on purpose (see the module docstring)

        self.subset = tuple(CONDITION_NAMES if subset is None else subset)
        # no variable attributes (nonneg=True would make cvxpy substitute new variables, and the
        # direct solve reads the compiled variables' columns): signs are explicit constraints
        self.vars = {name: cp.Variable(name=f"{name}_scaled") for name in ("zeta", "beta", "g", "h", "q", "j")}
        self.vars["e"] = cp.Variable(name="beta_T_minus_1")   # kept parameter-free for DPP
        self.t = cp.Variable(name="t")
        atoms = _atom_expressions(self.vars)
        self.par: dict[str, cp.Parameter] = {}

        def par(name: str, nonneg: bool = True) -> cp.Parameter:
            self.par[name] = cp.Parameter(nonneg=nonneg, name=name) if nonneg else cp.Parameter(name=name)
            return self.par[name]

        v = self.vars
        self.slack_exprs: dict[str, Any] = {}
        for name, terms in LIFTED.items():
            self.slack_exprs[name] = sum(t.sign * par(f"{name}#{i}") * atoms[t.atom] for i, t in enumerate(terms))
        self.slack_exprs["(50)"] = par("tau4_norm", nonneg=False) + 0 * self.t
        self.slack_exprs["(51)"] = 1 + 0 * self.t
        constraints = [v["e"] == par("T_size_beta") * v["beta"] - 1]
        # (51)'s slack is the constant 1, i.e. the constraint t <= 1 added below; the duplicate
        # made Clarabel fail on some subsets, so it is not stated twice.
        constraints += [self.slack_exprs[n] >= self.t for n in self.subset if n != "(51)"]
        # Keep the program bounded when a subset leaves directions free.  Each bound is
        # max(BOX, 10 x the variable's natural size), here divided by that size.
        constraints += [self.t <= 1]
        for name in ("zeta", "beta", "g", "h", "q", "j"):
            constraints += [v[name] <= par(f"box_{name}"), v[name] >= 0]
        self.problem = cp.Problem(cp.Maximize(self.t), constraints)
        self.sizes: dict[str, float] = {}
        self._finish()

    def parameter_values(self, cset: ConditionSet, plant: Plant, gains: Gains) -> dict[str, float]:
        """Every parameter's value: LIFTED's coefficients x the atom's size / the condition's scale."""
        v = cset.values(plant, gains, None, exact=False)
        sizes = natural_sizes(v)
        scales = _scales(v)
        values: dict[str, float] = {}
        for name, terms in LIFTED.items():
            for i, t in enumerate(terms):
                values[f"{name}#{i}"] = float(t.coefficient(v)) * atom_value(t.atom, sizes) / scales[name]
        values["tau4_norm"] = (v.k2 - 0.5) / v.k2
        values["T_size_beta"] = v.T * sizes["beta"]
        for name in ("zeta", "beta", "g", "h", "q", "j"):
            values[f"box_{name}"] = max(BOX, 10 * sizes[name]) / sizes[name]
        self.sizes = sizes
        return values

    def set(self, cset: ConditionSet, plant: Plant, gains: Gains) -> None:
        """Set the cvxpy parameters (for inspecting the expressions; solving does not need it)."""
        for name, value in self.parameter_values(cset, plant, gains).items():
            self.par[name].value = value

    def solve(self, cset: ConditionSet, plant: Plant, gains: Gains, via_cvxpy: bool = False
              ) -> FeasibilitySolution:
        values = self.parameter_values(cset, plant, gains)
        status, value = self._run(values, via_cvxpy)
        if status == "infeasible":  # cannot happen: t is free; kept as a guard
            raise SolverError("feasibility program reported infeasible although t is unbounded below")
        unscaled = {k: self.sizes[k] * value(self.vars[k]) for k in ("zeta", "beta", "g", "h", "q", "j")}
        # zeta, beta -> 0+ is optimal for some subsets (e.g. (44) alone); see CHI_FLOOR below
        zeta, beta = max(unscaled["zeta"], CHI_FLOOR), max(unscaled["beta"], CHI_FLOOR)
        a = abs(beta * float(plant.T) - 1)
        chi4 = max(unscaled["q"] / a, CHI_FLOOR) if a > 1e-14 else 1.0
        # A Young weight whose supremum is at 0+ (chi2 -> 0 without (45), chi3 -> 0 without
        # (49)) comes back as 0 or ~1e-15, which no rational rounding keeps positive; such a
        # weight is lifted to CHI_FLOOR (the exact check decides whether the point holds).
        point = {"zeta": zeta, "beta": beta, "chi1": max(unscaled["g"] / zeta, CHI_FLOOR),
                 "chi2": max(unscaled["h"] / zeta, CHI_FLOOR), "chi3": max(unscaled["j"] / beta, CHI_FLOOR),
                 "chi4": chi4}
        return FeasibilitySolution(value(self.t), point, status)


def _scales(v: Values) -> dict[str, float]:
    return {name: float(BY_NAME[name].scale(v)) for name in LIFTED}


# --------------------------------------------------------------------------------------
# (b), (c): decay rate and ultimate-bound coefficient, for a fixed varpi
# --------------------------------------------------------------------------------------

#: Per-zeta atoms of (48), (49) for a fixed r = beta/zeta: zeta -> 1, beta -> r, j -> r chi3,
#: beta^2/j -> r/chi3 (as multiples of r, with chi3 the program's variable).
_PER_ZETA = {"zeta": ("1", False), "beta": ("1", True), "j": ("chi3", True), "beta^2/j": ("1/chi3", True)}
_SIGMA3_FACTOR = {"(48)": lambda v: 2 / v.T, "(49)": lambda v: 2 / v.m}   # 2 tau2/(zeta T), 2 tau3/(zeta m)


class RateProgram(_Program):
    """For fixed varpi: maximise sigma3 ("decay-rate") or zeta sigma3 ("bound"), from :data:`LIFTED`."""

    def __init__(self, objective: str) -> None:
        if objective not in ("decay-rate", "bound"):
            raise ValueError(f"objective must be 'decay-rate' or 'bound', got {objective!r}")
        import cvxpy as cp  # deferred on purpose (see the module docstring)

        self.objective = objective
        # no variable attributes (see FeasibilityProgram): signs are explicit constraints
        self.vars = {name: cp.Variable(name=f"{name}_scaled") for name in ("zeta", "g", "h", "q")}
        self.vars["e"] = cp.Variable(name="beta_T_minus_1")   # r T zeta - 1 = beta T - 1, parameter-free
        self.chi3 = cp.Variable(name="chi3_scaled")
        self.s3 = cp.Variable(name="sigma3")
        atoms = _atom_expressions(self.vars)
        per_zeta = {"1": 1.0, "chi3": self.chi3, "1/chi3": cp.inv_pos(self.chi3)}
        self.par: dict[str, cp.Parameter] = {}

        def par(name: str) -> cp.Parameter:
            self.par[name] = cp.Parameter(nonneg=True, name=name)
            return self.par[name]

        v, s3 = self.vars, self.s3
        self.exprs: dict[str, Any] = {}
        for name in ("(44)", "(45)", "(46)", "(47)"):
            self.exprs[name] = sum(t.sign * par(f"{name}#{i}") * atoms[t.atom] for i, t in enumerate(LIFTED[name]))
        for name in ("(48)", "(49)"):
            self.exprs[name] = sum(t.sign * par(f"{name}#{i}") * per_zeta[_PER_ZETA[t.atom][0]]
                                   for i, t in enumerate(LIFTED[name]))
        constraints = [v["e"] == par("rT_size_zeta") * v["zeta"] - 1,
                       self.exprs["(44)"] >= par("margin44"), self.exprs["(45)"] >= self.par["margin44"],
                       self.exprs["(46)"] >= self.par["margin44"], s3 >= self.par["margin44"],
                       2 * self.exprs["(47)"] >= s3,           # 2 tau1
                       par("cap") >= s3,                        # 2 tau4/M, 2 k4/M
                       self.exprs["(48)"] >= s3,                # 2 tau2/(zeta T)
                       self.exprs["(49)"] >= s3]                # 2 tau3/(zeta m)
        for name in ("zeta", "g", "h", "q"):
            constraints += [v[name] <= par(f"box_{name}"), v[name] >= 0]
        constraints += [self.chi3 <= par("box_chi3"), self.chi3 >= 0]
        goal: Any
        if objective == "decay-rate":
            goal = s3
        else:  # zeta sigma3 = S_zeta Z s3: the same maximiser as the geometric mean of (Z, s3)
            goal = cp.geo_mean(cp.hstack([v["zeta"], s3]))
        self.problem = cp.Problem(cp.Maximize(goal), constraints)
        self._finish()

    def parameter_values(self, cset: ConditionSet, plant: Plant, gains: Gains, varpi: float,
                         margin: float = 0.0) -> tuple[dict[str, float], dict[str, float]]:
        """(parameter values, sizes) for this varpi; (48), (49) per zeta with beta = r zeta."""
        v = cset.values(plant, gains, None, exact=False)
        r = varpi / v.omega
        sizes = natural_sizes(v)
        sizes["chi3"] = v.T / (v.c * v.y * v.C) if v.c > 0 else 1.0
        values: dict[str, float] = {}
        for name in ("(44)", "(45)", "(46)", "(47)"):
            for i, t in enumerate(LIFTED[name]):
                values[f"{name}#{i}"] = float(t.coefficient(v)) * atom_value(t.atom, sizes)
        for name in ("(48)", "(49)"):
            for i, t in enumerate(LIFTED[name]):
                kind, times_r = _PER_ZETA[t.atom]
                size = {"1": 1.0, "chi3": sizes["chi3"], "1/chi3": 1 / sizes["chi3"]}[kind]
                values[f"{name}#{i}"] = (_SIGMA3_FACTOR[name](v) * float(t.coefficient(v)) * size
                                         * (r if times_r else 1.0))
        values["rT_size_zeta"] = r * v.T * sizes["zeta"]
        values["margin44"] = margin
        values["cap"] = max(0.0, min(2 * (v.k2 - 0.5) / v.M, 2 * v.k4 / v.M))
        for name in ("zeta", "g", "h", "q", "chi3"):
            values[f"box_{name}"] = 1e6 / sizes[name]
        return values, sizes

    def set(self, cset: ConditionSet, plant: Plant, gains: Gains, varpi: float, margin: float = 0.0) -> None:
        """Set the cvxpy parameters (for inspecting the expressions; solving does not need it)."""
        for name, value in self.parameter_values(cset, plant, gains, varpi, margin)[0].items():
            self.par[name].value = value

    def solve(self, cset: ConditionSet, plant: Plant, gains: Gains, varpi: float,
              margin: float = 0.0, via_cvxpy: bool = False) -> tuple[float, dict[str, float]] | None:
        """Optimal objective and point for this varpi, or None when no point has sigma3 > 0.

        ``margin`` > 0 tightens (44)-(46) and sigma3 > 0 by that amount.
        """
        if gains.k2 <= Fraction(1, 2):
            return None
        values, sizes = self.parameter_values(cset, plant, gains, varpi, margin)
        status, value = self._run(values, via_cvxpy)
        if status == "infeasible":
            return None
        s3 = value(self.s3)
        if not s3 > 0:
            return None
        r = varpi / float(cset.coefficients(plant)[2])
        zeta = sizes["zeta"] * value(self.vars["zeta"])
        point = {"zeta": zeta, "beta": r * zeta, "chi1": sizes["g"] * value(self.vars["g"]) / zeta,
                 "chi2": sizes["h"] * value(self.vars["h"]) / zeta, "chi3": sizes["chi3"] * value(self.chi3)}
        a = abs(r * zeta * float(plant.T) - 1)
        q = sizes["q"] * value(self.vars["q"])
        point["chi4"] = q / a if a > 1e-14 and q > 0 else 1.0
        result = s3 / (1 + varpi) if self.objective == "decay-rate" else zeta * s3
        return result, point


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
    """Result of the solver's own one-dimensional search over varpi."""

    varpi: float
    value: float
    point: dict[str, float]
    grid_points: int
    resolution: float


def search_varpi(cset: ConditionSet, plant: Plant, gains: Gains, objective: str,
                 grid: int = 48) -> OuterSearch | None:
    """The solver's optimum over varpi in (0, 1): a grid, then a bounded scalar refinement.

    Independent of :mod:`stabcheck.search.optimum` (which certifies the optimum); kept as
    its cross-check.
    """
    from scipy.optimize import minimize_scalar  # deferred: scipy.optimize is heavy

    program = rate_program(objective)
    u = np.linspace(0.0, 1.0, grid + 2)[1:-1]
    grid_values = 0.5 - 0.5 * np.cos(np.pi * u)   # dense near 0 and 1, where the optimum often sits

    def score(value: float, varpi: float) -> float:
        # "bound": the program maximises zeta sigma3 for a fixed varpi, but K also depends on
        # varpi, so varpi is ranked by zeta sigma3 (1 - varpi) / (1 + varpi) = 2 s / (T K).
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
