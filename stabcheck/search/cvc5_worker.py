"""The cvc5 worker process of :mod:`stabcheck.search.smt`: ``python cvc5_worker.py``.

It writes the pickled string ``"ready"`` once cvc5 is loaded, then reads
pickled problems from stdin and writes pickled answers to stdout, one per
problem, until stdin closes.  A problem is ``(names, constraints, timeout)``
with each constraint ``(terms, strict)``: ``sum coef * prod x_i^e_i > 0`` (or
``>= 0``), ``terms`` a list of ``(exponents, (numerator, denominator))``.  An
answer is ``("ok", status, model)`` with status sat, unsat, unknown or timeout
and the model as ``{name: (numerator, denominator)}`` (rational values only),
or ``("error", message, None)``.

The module imports nothing of the package (only cvc5), so a new worker starts
in the time it takes to load cvc5; it runs apart from the caller because
cvc5's time limit is not always honoured inside its coverings procedure, and a
process can be killed at a deadline.
"""

from __future__ import annotations

import pickle
import sys
from fractions import Fraction
from typing import Any

import cvc5

#: QF_NRA enables cylindrical algebraic coverings (complete for nonlinear real arithmetic)
#: beside incremental linearisation
LOGIC = "QF_NRA"
OPTIONS = {"produce-models": "true"}


def solve(problem: tuple[tuple[str, ...], list[Any], float]) -> tuple[str, dict[str, tuple[int, int]] | None]:
    """One conjunction of polynomial constraints: (status, rational model or None)."""
    names, constraints, timeout = problem
    tm = cvc5.TermManager()
    solver = cvc5.Solver(tm)
    solver.setLogic(LOGIC)
    for k, v in OPTIONS.items():
        solver.setOption(k, v)
    solver.setOption("tlimit-per", str(max(1, int(timeout * 1000))))
    real = tm.getRealSort()
    xs = [tm.mkConst(real, n) for n in names]
    zero = tm.mkReal(0)
    kind = cvc5.Kind
    for terms, strict in constraints:
        parts = []
        for exponents, (num, den) in terms:
            factors = [xs[i] for i, e in enumerate(exponents) for _ in range(e)]
            coef = tm.mkReal(f"{num}/{den}")
            if not factors:
                parts.append(coef)
                continue
            prod = factors[0] if len(factors) == 1 else tm.mkTerm(kind.MULT, *factors)
            parts.append(prod if (num, den) == (1, 1) else tm.mkTerm(kind.MULT, coef, prod))
        body = zero if not parts else (parts[0] if len(parts) == 1 else tm.mkTerm(kind.ADD, *parts))
        solver.assertFormula(tm.mkTerm(kind.GT if strict else kind.GEQ, body, zero))
    result = solver.checkSat()
    if result.isSat():
        model = {}
        for n, x in zip(names, xs, strict=True):
            value = solver.getValue(x)
            if value.isRealValue():
                q = Fraction(value.getRealValue())
                model[n] = (q.numerator, q.denominator)
        return "sat", model
    if result.isUnsat():
        return "unsat", None
    explanation = str(result.getUnknownExplanation()).upper()
    return ("timeout" if "TIMEOUT" in explanation or "RESOURCE" in explanation else "unknown"), None


def serve(stdin: Any, stdout: Any) -> None:
    """Say ``"ready"`` (cvc5 is loaded), then answer problems from ``stdin`` until it closes."""
    pickle.dump("ready", stdout)
    stdout.flush()
    while True:
        try:
            problem = pickle.load(stdin)
        except (EOFError, pickle.UnpicklingError):
            return
        try:
            reply: tuple[Any, ...] = ("ok",) + solve(problem)
        except Exception as exc:  # reported to the parent as an error status, never a verdict
            reply = ("error", f"{type(exc).__name__}: {exc}", None)
        pickle.dump(reply, stdout)
        stdout.flush()


if __name__ == "__main__":
    serve(sys.stdin.buffer, sys.stdout.buffer)
