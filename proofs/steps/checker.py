"""The checker's own objects, certified: what ``stabcheck.model.conditions`` evaluates is what the derivation proves.

The audit does not keep a copy of the checker's constants.  It reads, at run
time, the objects the checker uses -- each :class:`Condition` of
``conditions.CONDITIONS`` (its ``raw`` expression and strictness) and each
:class:`ConditionSet`'s ``poincare(plant)``, ``young42`` and
``varpi_coefficient(plant)`` -- evaluates them on sympy symbols through
``conditions.Values`` for a general plant (symbolic s, c, m, T, M, D) and
general gains and auxiliaries, and decides for each whether the checker's
condition implies the one the certified derivation needs:

* (44)-(47), (50): the derivation needs the negated coefficients of the certified
  (43) (:func:`proofs.symbols.condition_quantities`, tied to (43) by the rows
  (44)-(50)) to be >= 0 ((44)-(46)) or > 0 ((47), (50)).
* (48)-(49), per mode: the checker's tau2 = beta T - beta c a, tau3 = c zeta - beta m
  - beta c b make (42) true for every field iff 4 a b >= K = 4 s^2/pi^2 (sufficient
  by a certificate, necessary by the eigenfunction family): decided for all plants.
* varpi, per mode: |Hc| <= (omega beta/zeta) Hb for every field iff
  omega >= sqrt(m K/T) (certificate and eigenfunction family): decided for all plants.
* Lemma 3: the checker's condition must imply varpi < 1, both for the derivation's
  varpi = omega beta/zeta and for the checker's ``varpi(v)`` (which its constants use).
* (51): the checker's condition holds for every D, and its rho0 bounds d^2 <= D^2.

Each answer is a certificate for every value, or an exact counterexample (a
rational point, and for (42) and (34) a field), or "undecided".  A ``min`` or
``max`` in the checker's expressions becomes sympy's Min/Max
(:func:`proofs.decide.symbolic_builtins`); a function that cannot run on
symbols (the sharpened Young weight rounds a float) is evaluated exactly at a
fixed family of rational plants, and its row says so.

The module is longer than the others on purpose: every row about the checker's objects and
the decisions they share (implication, the (42) pair criterion, the varpi criterion with its
case split, the counterexample fields) stay together, so a reader sees the whole link in one file.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from dataclasses import dataclass
from fractions import Fraction
from functools import cache, lru_cache
from typing import Any

import sympy as sp

from stabcheck.model import conditions as checker
from stabcheck.model.params import Plant

from .. import symbols as sym
from ..core import INTEGRAL_SQUARE, Claim, Findings, ProofStep, Term, is_zero
from ..decide import Point, holds, nonnegative, positive, rationalize, search, sign_changes, symbolic_builtins
from ..lemmas import SHARP_POINCARE, eigenfunction, field_integrals, poincare_term, young_integral_term
from ..symbols import Hb_of, Hc_of, Id2, Ip, Ip2, Ipp, T, beta, c, condition_quantities, m, s, zeta
from . import lyapunov

#: the plant, the disturbance bound and the coefficients the Values bundle carries, as symbols
D = sp.Symbol("D", positive=True)
W = sp.Symbol("omega", positive=True)            # the coefficient omega of varpi = omega beta / zeta
K = SHARP_POINCARE                               # 4 s^2/pi^2, the sharp Poincare constant

#: which derivation conditions are strict (> 0) and which are not (>= 0)
STRICT = {"(44)": False, "(45)": False, "(46)": False, "(47)": True, "(48)": True, "(49)": True,
          "(50)": True, "(51)": True, "lemma3": True}


@dataclass(frozen=True)
class SymbolicPlant:
    """A plant whose fields are sympy symbols (the attributes the condition sets read)."""

    s: Any = sym.s
    c: Any = sym.c
    m: Any = sym.m
    T: Any = sym.T
    M: Any = sym.M
    D: Any = D


def symbolic_values(plant: Any = None, **coefficients: Any) -> checker.Values:
    """``conditions.Values`` with a symbol for every field (the plant's, or ``coefficients`` given)."""
    plant = plant or SymbolicPlant()
    table: dict[str, Any] = {"kappa": sym.kappa, "k1": sym.k1, "k2": sym.k2, "k3": sym.k3, "k4": sym.k4,
                             "uM": sym.uM, "B": sym.B, "omega_x": sym.omega_x, "zeta": zeta, "beta": beta,
                             "chi1": sym.chi1, "chi2": sym.chi2, "chi3": sym.chi3, "chi4": sym.chi4,
                             "C": sym.C, "y": sym.y, "omega": W}
    table.update({f.name: getattr(plant, f.name) for f in dataclasses.fields(plant)})
    table.update(coefficients)
    return checker.Values(**{f.name: table.get(f.name, sp.Symbol(f.name, positive=True))
                             for f in dataclasses.fields(checker.Values)})


def evaluate(fn: Callable[..., Any], *args: Any) -> sp.Expr:
    """``fn(*args)`` with symbolic min/max, floats made rational."""
    with symbolic_builtins():
        return rationalize(fn(*args))


def _conditions() -> dict[str, checker.Condition]:
    return {cond.name: cond for cond in checker.CONDITIONS}


# --- implications --------------------------------------------------------------------

@dataclass(frozen=True)
class Implication:
    """Whether ``raw rel 0`` (the checker's condition) implies ``derived rel' 0`` (the derivation's)."""

    verdict: str                 # identical | equivalent | stricter | unsound | undecided
    detail: str
    point: Point | None = None

    @property
    def sound(self) -> bool:
        return self.verdict in ("identical", "equivalent", "stricter")


def _rel(strict: bool) -> str:
    return ">" if strict else ">="


def _fails(strict: bool) -> str:
    return "<=" if strict else "<"


def _zero_point(expr: sp.Expr, others: list[tuple[sp.Expr, str]]) -> Point | None:
    """A rational point with ``expr = 0`` (solved for a symbol it is linear in) and ``others`` holding."""
    for x in sorted(expr.free_symbols, key=lambda v: v.name):
        try:
            if sp.degree(sp.numer(sp.together(expr)), x) != 1:
                continue
        except sp.PolynomialError:          # x inside an Abs: not solved for
            continue
        solution = sp.solve(sp.Eq(expr, 0), x)
        if len(solution) != 1:
            continue
        point = search([(solution[0], ">")] + [(e.subs(x, solution[0]), r) for e, r in others], tries=500)
        if point is not None:
            return Point({**point.values, x: sp.nsimplify(point.subs(solution[0]))})
    return None


@lru_cache(maxsize=512)
def implication(raw: sp.Expr, raw_strict: bool, derived: sp.Expr, derived_strict: bool) -> Implication:
    """Decide ``raw rel 0 => derived rel' 0`` for all values; a Min in ``raw`` means all its arguments."""
    parts = list(raw.args) if isinstance(raw, sp.Min) else [raw]
    for part in parts:
        if is_zero(part - derived):
            kind, text = "identical", f"the checker's {sp.sstr(part)} is the derivation's expression"
        else:
            ratio = sp.cancel(part / derived)
            if positive(ratio):
                kind, text = "equivalent", f"checker / derivation = {sp.sstr(ratio)} > 0"
            elif (positive if derived_strict and not raw_strict else nonnegative)(derived - part):
                kind, text = "stricter", f"derivation - checker = {sp.sstr(sp.factor(derived - part))} >= 0"
            else:
                continue
        if derived_strict and not raw_strict and kind != "stricter":
            point = _zero_point(part, [(p, _rel(raw_strict)) for p in parts if p is not part])
            if point is None:
                return Implication("undecided", f"{text}, but the checker's condition is not strict")
            return Implication("unsound", f"{text}, but the checker accepts it = 0 where the derivation needs > 0: "
                               f"at {point.describe()} it is {point.subs(part)}", point)
        return Implication(kind, text)
    relations = [(p, _rel(raw_strict)) for p in parts] + [(derived, _fails(derived_strict))]
    point = search(relations)
    if point is not None:
        return Implication("unsound", f"at {point.describe()}: checker's condition holds "
                           f"({', '.join(sp.sstr(point.subs(p)) for p in parts)} {_rel(raw_strict)} 0), "
                           f"the derivation's fails ({sp.sstr(sp.N(point.subs(derived), 6))} "
                           f"{_fails(derived_strict)} 0)", point)
    return Implication("undecided", "neither a certificate nor a counterexample was found")


def _findings(result: Implication) -> Findings:
    return Findings(certified=result.sound, refuted=result.verdict == "unsound")


# --- (44)-(47), (50), (51) and Lemma 3 ---------------------------------------------------

def condition_row(name: str) -> ProofStep:
    """The checker's condition ``name`` implies the derivation's (44)-(47) or (50)."""
    derived = condition_quantities(sym.C, sym.y)[name]
    cond = _conditions().get(name)
    if cond is None:
        return ProofStep(f"checker {name}", f"the checker evaluates condition {name}", Findings(certified=False),
                         "the checker has no such condition", "conditions.CONDITIONS lacks it.")
    v = symbolic_values()
    raw = evaluate(cond.raw, v)
    result = implication(raw, cond.strict, derived, STRICT[name])
    rate = _rate_check(name, v, derived)
    if result.sound and rate is not None and not rate.sound:
        result = rate
    return ProofStep(
        f"checker {name}", f"the checker's {name}: {sp.sstr(raw)} {cond.relation} 0 implies the derivation's "
        f"{sp.sstr(derived)} {_rel(STRICT[name])} 0", _findings(result),
        f"{result.verdict}: the negated coefficient of the certified (43) (see row {name})",
        f"sympy on the checker's Condition.raw evaluated through conditions.Values with symbols: {result.detail}"
        + (f"; the rate the checker's constants use: {rate.detail}" if rate is not None else "") + ".",
        None if result.sound else f"{name}: {sp.sstr(derived)} {_rel(STRICT[name])} 0")


#: the checker's rate functions that sigma3 (53) is built from
RATES = {"(47)": "tau1", "(48)": "tau2", "(49)": "tau3", "(50)": "tau4"}


def _rate_check(name: str, v: checker.Values, derived: sp.Expr) -> Implication | None:
    """The rate function of the constants (tau1..tau4) is at most the derivation's coefficient."""
    fn = getattr(checker, RATES.get(name, ""), None)
    if fn is None:
        return None
    rate = evaluate(fn, v)
    if is_zero(rate - derived):
        return Implication("identical", f"conditions.{fn.__name__} is the derivation's coefficient")
    if nonnegative(derived - rate):
        return Implication("stricter", f"conditions.{fn.__name__} <= the derivation's coefficient")
    point = search([(derived - rate, "<")])
    return Implication("unsound" if point else "undecided",
                       f"conditions.{fn.__name__} = {sp.sstr(rate)} exceeds the derivation's coefficient"
                       + (f" at {point.describe()}" if point else " (not decided)"), point)


def condition_51_row() -> ProofStep:
    """(51): the checker's condition holds for every D, and its rho0 is at least sup d^2 = D^2."""
    cond = _conditions().get("(51)")
    v = symbolic_values()
    rho0 = evaluate(checker.rho0, v)
    raw = evaluate(cond.raw, v) if cond is not None else sp.Integer(-1)
    always = positive(raw) if cond is not None and cond.strict else nonnegative(raw)
    bound = nonnegative(rho0 - D ** 2)
    point = None if bound else search([(rho0 - D ** 2, "<")])
    refuted = point is not None or (cond is None)
    evidence = (f"the checker's (51) raw = {sp.sstr(raw)} > 0 for every value: {always}; its rho0 = "
                f"{sp.sstr(rho0)} and rho0 - D^2 >= 0 for every D: {bound}")
    if point is not None:
        d = point.subs(D)
        evidence += (f"; counterexample: D = {d} and the admissible disturbance d(t) = D give "
                     f"d^2 = {d ** 2} > rho0 = {point.subs(rho0)}")
    return ProofStep("checker (51)", "the checker's (51) holds for every disturbance bound D, and its "
                     "rho0 >= D^2 >= d(t)^2 (Assumption 1)", Findings(certified=always and bound, refuted=refuted),
                     "rho0 = D^2 bounds d^2 in (52); (51) itself is no restriction", evidence + ".",
                     None if always and bound else "rho0 = D^2")


def lemma3_row() -> ProofStep:
    """The checker's Lemma 3 implies 0 < varpi < 1, for omega beta/zeta and for the checker's varpi(v)."""
    cond = _conditions().get("lemma3")
    if cond is None:
        return ProofStep("checker lemma3", "the checker evaluates Lemma 3's condition", Findings(certified=False),
                         "the checker has no lemma3 condition", "conditions.CONDITIONS lacks it.")
    v = symbolic_values()
    raw = evaluate(cond.raw, v)
    checker_varpi = evaluate(checker.varpi, v)
    derived = zeta - W * beta                       # zeta (1 - varpi) with varpi = omega beta/zeta
    first = implication(raw, cond.strict, derived, True)
    second = implication(raw, cond.strict, sp.cancel(zeta * (1 - checker_varpi)), True)
    conservative = nonnegative(checker_varpi - W * beta / zeta)
    positive_varpi = positive(checker_varpi)
    sound = first.sound and second.sound and conservative and positive_varpi
    refuted = first.verdict == "unsound" or second.verdict == "unsound"
    point = first.point or second.point
    evidence = (f"raw = {sp.sstr(raw)} ({'all arguments of Min' if isinstance(raw, sp.Min) else 'one expression'});"
                f" raw > 0 => zeta - omega beta > 0: {first.verdict} ({first.detail}); the checker's varpi(v) = "
                f"{sp.sstr(checker_varpi)}: raw > 0 => varpi(v) < 1: {second.verdict}; varpi(v) >= omega beta/zeta "
                f"(so its sigma1 = 1 - varpi, sigma2 = 1 + varpi are safe): {conservative}; varpi(v) > 0: "
                f"{positive_varpi}")
    if point is not None:
        evidence += f". Counterexample: at {point.describe()} varpi = {point.subs(W * beta / zeta)} >= 1"
    return ProofStep(
        "checker lemma3", f"the checker's Lemma 3, {sp.sstr(raw)} > 0, implies 0 < varpi < 1 (35)",
        Findings(certified=sound, refuted=refuted),
        "varpi < 1 makes phi1 = 1 - varpi > 0 in (35) and sigma1 > 0 in (36), (60), (61)",
        evidence + ".", None if sound else "zeta - omega beta > 0")


# --- (48)-(49) and varpi, per mode ----------------------------------------------------------

def plant_grid() -> tuple[Any, ...]:
    """Rational plants for functions that cannot run on symbols (s from 1/100 to 100, m <> T)."""
    F = Fraction
    rows = []
    for sv in (F(1, 100), F(1, 10), F(1, 2), F(1), F(2), F(3), F(9), F(10), F(20), F(100)):
        for mv, Tv in ((F(1, 10), F(5)), (F(1), F(1)), (F(7), F(2)), (F(1, 100), F(100)), (F(100), F(1, 100))):
            rows.append(checker_plant(sv, mv, Tv))
    return tuple(rows)


def checker_plant(s_: Fraction, m_: Fraction, T_: Fraction) -> Any:
    """A rational plant of the checker (c = 1/2, M = 2, D = 1/10)."""
    return Plant(s=s_, c=Fraction(1, 2), m=m_, T=T_, M=Fraction(2), D=Fraction(1, 10))


def _on_plants(fn: Callable[[Any], Any]) -> tuple[str, Any]:
    """``("symbolic", fn(general plant))`` or, if fn needs numbers, ``("sampled", [(plant, fn(plant)), ...])``."""
    try:
        return "symbolic", evaluate(fn, SymbolicPlant())
    except TypeError:
        return "sampled", [(p, fn(p)) for p in plant_grid()]


def _plant_subs(plant: Any) -> dict[sp.Symbol, sp.Rational]:
    return {sym.s: sp.Rational(plant.s), sym.c: sp.Rational(plant.c), sym.m: sp.Rational(plant.m),
            sym.T: sp.Rational(plant.T), sym.M: sp.Rational(plant.M), D: sp.Rational(plant.D)}


def pair_42(cset: checker.ConditionSet, plant: Any) -> tuple[sp.Expr, sp.Expr]:
    """(a, b) with the checker's tau2 = beta T - beta c a and tau3 = c zeta - beta m - beta c b."""
    conds = _conditions()
    v = symbolic_values(plant, C=evaluate(cset.poincare, plant), y=sp.nsimplify(cset.young42))
    a = sp.cancel((beta * T - evaluate(conds["(48)"].raw, v)) / (beta * c))
    b = sp.cancel((c * zeta - beta * m - evaluate(conds["(49)"].raw, v)) / (beta * c))
    return a, b


@cache
def pair_certificate() -> tuple[bool, bool]:
    """(42) with (a, b): slack = beta c (a int p'^2 + b int pdot^2 + int p pdot) >= 0 when 4ab >= K; tight family.

    Certificate: beta c a (int p'^2 - int p^2/K) + beta c b int (pdot + p/(2b))^2 + beta c ((4ab - K)/(4bK)) int p^2.
    Family p = sin(pi z/(2s)), pdot = -p/(2b): slack = beta c s (4ab - K)/(8 b K).
    """
    a, b = sp.symbols("a b", positive=True)
    slack = beta * c * (a * Ip2 + b * Id2 + Ipp)
    gap = sp.Symbol("g", nonnegative=True)            # 4ab - K >= 0
    claim = Claim("(42) pair", "inequality", sp.Integer(0), slack,
                  (poincare_term(beta * c * a / K, K), young_integral_term(beta * c * b, 1 / (2 * b), 1),
                   Term(beta * c * gap / (4 * b * K), Ip, INTEGRAL_SQUARE)),
                  {a: (K + gap) / (4 * b)})
    sufficient = claim.check().ok
    zz = sp.Symbol("z", positive=True)
    p = eigenfunction(s, zz)
    f = field_integrals(p, -p / (2 * b), s, zz)
    family = (beta * c * (a * f["Ip2"] + b * f["Id2"] + f["Ipp"]))
    tight = is_zero(family - beta * c * s * (4 * a * b - K) / (8 * b * K))
    return sufficient, tight


def field_42_counterexample(point: Point, a: sp.Expr, b: sp.Expr) -> str:
    """At a point with 4ab < K: the field p = sin(pi z/(2s)), pdot = -p/(2b) violates (42) (exact)."""
    length, av, bv = point.subs(s), point.subs(a), point.subs(b)
    zz = sp.Symbol("z", positive=True)
    p = eigenfunction(length, zz)
    f = field_integrals(p, -p / (2 * bv), length, zz)
    slack = sp.nsimplify(av * f["Ip2"] + bv * f["Id2"] + f["Ipp"])
    return (f"s = {length}, a = {av}, b = {bv}: field p = sin(pi z/(2s)), pdot = -p/(2b) gives "
            f"(bound - dHc/dt)/(beta c) = a int p'^2 + b int pdot^2 + int p pdot = {sp.sstr(sp.simplify(slack))} "
            f"= {float(slack):.4g} < 0")


def _mode_row(name: str, what: str,
              row: Callable[[str, checker.ConditionSet, str], ProofStep]) -> ProofStep:
    """``row(name, cset, step)`` for the checker's mode ``name``, its step named "checker {name}: {what}";
    a row that fails where the checker has no such mode."""
    cset = checker.CONDITION_SETS.get(name)
    step = f"checker {name}: {what}"
    if cset is None:
        return ProofStep(step, f"the checker has a mode {name}", Findings(certified=False), "no such mode",
                         "conditions.CONDITION_SETS lacks it.")
    return row(name, cset, step)


def pair_row(name: str) -> ProofStep:
    """The checker's (48)-(49) in one mode: (42) holds with its (tau2, tau3) for every field and plant."""
    return _mode_row(name, "C, y in (48)-(49)", _pair_row)


def _pair_row(name: str, cset: checker.ConditionSet, step: str) -> ProofStep:
    sufficient, tight = pair_certificate()
    mode, value = _on_plants(lambda p: pair_42(cset, p))
    printed = condition_quantities()
    if mode == "symbolic":
        a, b = value
        criterion = sp.factor(4 * a * b - K)
        valid = nonnegative(criterion)
        roots = sign_changes(criterion, s) if not valid else ()
        point = None if valid else search([(criterion, "<")], a.free_symbols | b.free_symbols)
        where = f"4ab - K = {sp.sstr(criterion)}"
        if roots:
            where += f", sign change at s = {', '.join(sp.sstr(r) for r in roots)} (valid iff s <= {sp.sstr(roots[0])})"
    else:
        bad = [(p, ab) for p, ab in value if not nonnegative(sp.factor(4 * ab[0] * ab[1] - K).subs(_plant_subs(p)))]
        valid, roots = not bad, ()
        a, b = value[0][1]
        point = None
        where = f"at {len(value)} rational plants (the checker's function needs numbers): 4ab >= K at each: {valid}"
        if bad:
            p0, (a, b) = bad[0]
            point = search([((4 * a * b - K).subs(_plant_subs(p0)), "<")], a.free_symbols | b.free_symbols,
                           fixed=_plant_subs(p0))
    family = f"certificate for 4ab >= K: {sufficient}; eigenfunction family slack = beta c s (4ab - K)/(8bK): {tight}"
    if name == "paper":
        reproduces = mode == "symbolic" and is_zero(beta * T - beta * c * a - printed["(48)"]) and \
            is_zero(c * zeta - beta * m - beta * c * b - printed["(49)"])
        warns = _warns_beyond(roots[0]) if roots else False
        certified = reproduces and warns and sufficient and tight and tuple(roots) == (sp.pi ** 2,)
        claim = ("the checker's paper mode evaluates the printed (48)-(49) (a = chi3 s, b = 1/chi3), valid for "
                 "s <= pi^2, and warns beyond")
        evidence = (f"a = {sp.sstr(a)}, b = {sp.sstr(b)}; equal to the printed tau2, tau3: {reproduces}; {where}; "
                    f"{family}; conditions.mode_warnings('paper', plant) non-empty just above the threshold and "
                    f"at s = 20: {warns}")
        refuted = mode == "symbolic" and not reproduces
    else:
        certified = valid and sufficient and tight
        claim = f"the checker's {name} (48)-(49) (a = {sp.sstr(a)}, b = {sp.sstr(b)}) make (42) true for every plant"
        evidence = f"{where}; {family}"
        refuted = point is not None
        if point is not None:
            evidence += ". Counterexample: " + field_42_counterexample(point, a, b)
    return ProofStep(step, claim, Findings(certified=certified, refuted=refuted),
                     "tau2, tau3 bound beta c |int p pdot| by beta c (a int p'^2 + b int pdot^2): valid "
                     "iff 4ab >= 4s^2/pi^2",
                     evidence + ".", None if certified else "4 a b >= 4 s^2/pi^2, e.g. y = 1/2 with C >= 4 s^2/pi^2")


def _warns_beyond(threshold: sp.Expr) -> bool:
    """conditions.mode_warnings('paper', plant) is non-empty for s just above the threshold and at s = 20."""
    above = Fraction(str(sp.N(threshold * (1 + sp.Rational(1, 10 ** 6)), 20)))
    return all(checker.mode_warnings("paper", checker_plant(sv, Fraction(1, 10), Fraction(5)))
               for sv in (above, Fraction(20)))


def _resolve_extrema(expr: sp.Expr, subs: dict[Any, Any]) -> sp.Expr | None:
    """``expr`` in one case of the split (s vs 1, m vs T): each Max/Min replaced by its dominating argument."""
    expr = expr.subs(subs)
    for _ in range(10):
        atoms = [a for a in expr.atoms(sp.Max, sp.Min)]
        if not atoms:
            return expr
        atom = atoms[0]
        for candidate in atom.args:
            others = [o for o in atom.args if o is not candidate]
            gaps = [(candidate - o) if isinstance(atom, sp.Max) else (o - candidate) for o in others]
            if all(nonnegative(gp) for gp in gaps):
                expr = expr.xreplace({atom: candidate})
                break
        else:
            return None
    return None


@lru_cache(maxsize=64)
def omega_criterion(omega: sp.Expr) -> tuple[bool, tuple[str, ...]]:
    """omega^2 T pi^2 - 4 m s^2 >= 0 (omega >= sqrt(m K/T)) in each case of (s vs 1, m vs T)."""
    details, ok = [], True
    for label, subs, _, _ in lyapunov.CASES:
        resolved = _resolve_extrema(omega, subs)
        if resolved is None:
            return False, (f"{label}: max/min not resolved",)
        gap = sp.factor((resolved ** 2 * T * sp.pi ** 2 - 4 * m * s ** 2).subs(subs))
        case_ok = nonnegative(gap)
        ok &= case_ok
        details.append(f"{label}: {case_ok}")
    return ok, tuple(details)


@cache
def omega_certificate() -> tuple[bool, bool]:
    """|Hc| <= (beta/zeta) sqrt(mK/T) Hb: Young weight nu = sqrt(T/(mK)) and Poincare K; tight by the family."""
    nu = sp.sqrt(T / (m * K))
    ok = True
    for sign in (1, -1):
        claim = Claim("(34)s", "inequality", sign * Hc_of(), beta / zeta * sp.sqrt(m * K / T) * Hb_of(),
                      (young_integral_term(beta * m / (2 * nu), nu, -sign), poincare_term(beta * m * nu / 2, K)))
        ok &= claim.check().ok
    lam = sp.sqrt(T / (m * K))
    Ip_ = s / 2
    ratio = sp.simplify(m * lam * Ip_ / (m / 2 * lam ** 2 * Ip_ + T / 2 * Ip_ / K))
    return ok, is_zero(ratio - sp.sqrt(m * K / T))


def omega_row(name: str) -> ProofStep:
    """The checker's varpi coefficient omega in one mode: |Hc| <= varpi Hb for every field and plant."""
    return _mode_row(name, "omega in varpi", _omega_row)


def _omega_row(name: str, cset: checker.ConditionSet, step: str) -> ProofStep:
    sufficient, tight = omega_certificate()
    mode, value = _on_plants(cset.varpi_coefficient)
    point_text = ""
    refuted = False
    if mode == "symbolic":
        valid, details = omega_criterion(value)
        where = f"omega = {sp.sstr(value)}; omega^2 T pi^2 - 4 m s^2 >= 0 in the 4 cases: {'; '.join(details)}"
        if not valid:
            point = search([(value ** 2 * T * sp.pi ** 2 - 4 * m * s ** 2, "<")])
            if point is not None:
                refuted = True
                point_text = _omega_counterexample(point.subs(s), point.subs(m), point.subs(T), point.subs(value))
        if name == "paper":
            printed = lyapunov.printed_omega(sp.Max(s, 1), sp.Min(m, T))
            differences = [_resolve_extrema(value - printed, subs) for _, subs, _, _ in lyapunov.CASES]
            same = all(d is not None and is_zero(d) for d in differences)
            where += f"; equal to the printed m max(s,1)/min(m,T): {same}"
            valid = valid and same
            refuted = refuted or not same
    else:
        bad = [(p, w) for p, w in value if not _omega_at_least_optimum(p, w)]
        valid = not bad
        where = (f"the checker's function needs numbers: evaluated exactly at {len(value)} rational plants "
                 f"(s from 1/100 to 100, m/T from 1e-4 to 1e4); omega >= sqrt(mK/T) at each: {valid}")
        if bad:
            p0, w0 = bad[0]
            refuted = True
            point_text = _omega_counterexample(sp.Rational(p0.s), sp.Rational(p0.m), sp.Rational(p0.T), w0)
    certified = valid and sufficient and tight
    scope = "every plant" if mode == "symbolic" else f"{len(value)} rational plants"
    return ProofStep(
        step, f"the checker's {name} omega gives |Hc| <= (omega beta/zeta) Hb for every field, at {scope}",
        Findings(certified=certified, refuted=refuted),
        "sound iff omega >= sqrt(m K/T), K = 4 s^2/pi^2 (the best constant of (34))",
        f"{where}; certificate for omega = sqrt(mK/T) (Young weight sqrt(T/(mK)), Poincare K): {sufficient}; "
        f"no smaller omega (p = sin(pi z/(2s)), pdot = sqrt(T/(mK)) p attains it): {tight}"
        + (f". Counterexample: {point_text}" if point_text else "") + ".",
        None if certified else "omega >= sqrt(m K/T), e.g. the printed m max(s,1)/min(m,T)")


#: rational bounds of pi for fast exact decisions (checked against sympy's pi by :func:`pi_bounds_ok`)
PI_BELOW, PI_ABOVE = Fraction(31415926535897932384, 10 ** 19), Fraction(31415926535897932385, 10 ** 19)


@cache
def pi_bounds_ok() -> bool:
    return bool(sp.Rational(PI_BELOW) < sp.pi) and bool(sp.pi < sp.Rational(PI_ABOVE))


def _omega_at_least_optimum(plant: Any, omega: Any) -> bool:
    """omega^2 T pi^2 >= 4 m s^2 at a rational plant: exact with rational bounds of pi, sympy in between."""
    w2T, target = Fraction(omega) ** 2 * plant.T, 4 * plant.m * plant.s ** 2
    if not pi_bounds_ok():
        return holds(sp.Rational(w2T) * sp.pi ** 2 - sp.Rational(target), ">=")
    if w2T * PI_BELOW ** 2 >= target:
        return True
    if w2T * PI_ABOVE ** 2 < target:
        return False
    return holds(sp.Rational(w2T) * sp.pi ** 2 - sp.Rational(target), ">=")


def _omega_counterexample(s_: sp.Expr, m_: sp.Expr, T_: sp.Expr, omega_: sp.Expr) -> str:
    """p = sin(pi z/(2s)), pdot = lam p with lam = sqrt(T/(mK)): beta m int p pdot exceeds (omega beta/zeta) Hb."""
    k = 4 * s_ ** 2 / sp.pi ** 2
    lam = sp.sqrt(T_ / (m_ * k))
    zz = sp.Symbol("z", positive=True)
    p = eigenfunction(s_, zz)
    f = field_integrals(p, lam * p, s_, zz)
    hc = m_ * f["Ipp"]                                  # Hc/beta
    hb = (m_ * f["Id2"] + T_ * f["Ip2"]) / 2            # Hb/zeta
    return (f"s = {s_}, m = {m_}, T = {T_}, omega = {omega_}: field p = sin(pi z/(2s)), pdot = sqrt(T/(mK)) p "
            f"gives Hc/beta = {float(hc):.6g} > omega Hb/zeta = {float(omega_ * hb):.6g}")


def steps() -> list[ProofStep]:
    """The rows linking the audit to the checker's objects."""
    rows = [condition_row(n) for n in ("(44)", "(45)", "(46)", "(47)", "(50)")]
    rows += [condition_51_row(), lemma3_row()]
    for name in ("paper", "corrected", "sharpened"):
        rows += [pair_row(name), omega_row(name)]
    return rows
