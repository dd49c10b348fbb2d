"""The cvc5 worker process of :mod:`stabcheck.search.smt`: ``python cvc5_worker.py``.

It writes the pickled string ``"ready"`` once cvc5 is loaded, then reads
pickled problems from stdin and writes pickled answers to stdout, one per
problem, until stdin closes.  A problem is ``(names, constraints, timeout)``
with each constraint ``(terms, strict)``: ``sum coef * prod x_i^e_i > 0`` (or
``>= 0``), ``terms`` a list of ``(exponents, (numerator, denominator))``.  An
answer is ``("ok", status, model)`` with status sat, unsat, unknown or timeout
and the model as ``{name: (numerator, denominator)}`` (rational values only),
or ``("error", message, None)``.  After each answer the worker prepares a fresh
solver for the same unknowns (:class:`Prepared`), so that cvc5's start-up cost
falls between problems, not on the next one (``--cold``: a new solver per
problem, built on its time).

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


class Prepared:
    """A fresh solver with the unknowns declared and cvc5's lazy initialisation done (about 10 ms that
    otherwise fall on the first assertion), built while the worker waits for its next problem.  A
    prepared solver serves one problem only, as a new solver would: no push/pop, nothing carried over
    (cvc5 does not preprocess assertions below a push as it does at the base level)."""

    def __init__(self, names: tuple[str, ...]) -> None:
        self.names = tuple(names)
        self.tm = cvc5.TermManager()
        self.solver = cvc5.Solver(self.tm)
        self.solver.setLogic(LOGIC)
        for k, v in OPTIONS.items():
            self.solver.setOption(k, v)
        real = self.tm.getRealSort()
        self.xs = [self.tm.mkConst(real, n) for n in self.names]
        self.solver.assertFormula(self.tm.mkTrue())   # triggers the initialisation, asserts nothing


def solve(problem: tuple[tuple[str, ...], list[Any], float], prepared: Prepared | None = None
          ) -> tuple[str, dict[str, tuple[int, int]] | None]:
    """One conjunction of polynomial constraints: (status, rational model or None); ``prepared`` is
    used if it declares the same unknowns, else a new solver is built."""
    names, constraints, timeout = problem
    if prepared is None or prepared.names != tuple(names):
        prepared = Prepared(names)
    tm, solver, xs = prepared.tm, prepared.solver, prepared.xs
    solver.setOption("tlimit-per", str(max(1, int(timeout * 1000))))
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


def serve(stdin: Any, stdout: Any, prepare: bool = True) -> None:
    """Say ``"ready"`` (cvc5 is loaded), then answer problems from ``stdin`` until it closes (with
    ``prepare``, a solver for the next problem is built after each answer)."""
    pickle.dump("ready", stdout)
    stdout.flush()
    prepared: Prepared | None = None
    while True:
        try:
            problem = pickle.load(stdin)
        except (EOFError, pickle.UnpicklingError):
            return
        try:
            reply: tuple[Any, ...] = ("ok",) + solve(problem, prepared)
        except Exception as exc:  # reported to the parent as an error status, never a verdict
            reply = ("error", f"{type(exc).__name__}: {exc}", None)
        pickle.dump(reply, stdout)
        stdout.flush()
        if not prepare:
            continue
        try:   # the next problem most likely declares the same unknowns: get its solver ready now
            prepared = Prepared(problem[0])
        except Exception:  # a failure here only costs the time saved; solve() builds its own
            prepared = None


if __name__ == "__main__":
    serve(sys.stdin.buffer, sys.stdout.buffer, prepare="--cold" not in sys.argv[1:])
