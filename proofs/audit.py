"""Run every check of the audit, in the paper's order."""

from __future__ import annotations

import re
from functools import lru_cache

import sympy as sp

from . import symbols
from .core import Claim, ProofStep, Status
from .lemmas import lemma1_printed_claim, lemma1_sharp_claim, lemma1_step, lemma2_step, log_bound_step
from .steps import checker, conclusion, conditions, derivatives, design, lyapunov, reduction, sharpened, theorem

#: the equation numbers the audit must cover
EQUATIONS = tuple(f"({n})" for n in range(10, 62))


@lru_cache(maxsize=1)
def run_audit() -> tuple[ProofStep, ...]:
    """Every step: Lemmas 1-2, (10)-(61), Theorem 1, the condition sets, the reduction and the checker's objects."""
    rows: list[ProofStep] = [lemma1_step(), lemma2_step(), log_bound_step()]
    rows += design.steps() + lyapunov.steps() + derivatives.steps() + conditions.steps()
    rows += conclusion.steps() + theorem.steps() + sharpened.steps() + reduction.steps() + checker.steps()
    equations = [r for r in rows if re.fullmatch(r"\(\d+\)", r.step)]
    others = [r for r in rows if not re.fullmatch(r"\(\d+\)", r.step)]
    equations.sort(key=lambda r: int(r.step.strip("()")))
    lemmas = [r for r in others if r.step.startswith("Lemma") or r.step == "log-bound"]
    rest = [r for r in others if r not in lemmas]
    return tuple(lemmas + equations + rest)


def inequality_claims() -> dict[str, Claim]:
    """Every certified inequality of the audit that holds for all admissible values, by a unique name.

    The numeric spot checks and the mutation tests run over this registry.
    """
    out: dict[str, Claim] = {"Lemma 1": lemma1_printed_claim(), "Lemma 1 (sharp)": lemma1_sharp_claim(),
                             "(30)": design.claim_30(), "(41)": derivatives.claim_41(),
                             "(42) corrected": derivatives.claim_42(symbols.s ** 2),
                             "(52)": conclusion.claim_52(), "(53)": conclusion.claim_53(),
                             "(54)": conclusion.claim_54()}
    for sign, tag in ((1, "+"), (-1, "-")):
        out[f"(33) corrected {tag}"] = lyapunov.claim_33a(sign, symbols.s ** 2)
        for case, claim in lyapunov._conclusion(sign, lyapunov.printed_omega):
            out[f"(34) {tag} {case}"] = claim
        first, second = sharpened.claim_33_weighted(sign, sharpened.sharpened_poincare())
        out[f"sharpened (33) {tag}"] = first
        if sign == 1:
            out["sharpened (33) second"] = second
    for case, claim in lyapunov._second_inequality(symbols.s, lyapunov.printed_omega):
        out[f"(33) second {case}"] = claim
    for case, claim in lyapunov._second_inequality(symbols.s ** 2, lyapunov.corrected_omega):
        out[f"(33) second corrected {case}"] = claim
    out["sharpened (42)"] = derivatives.claim_42(sharpened.sharpened_poincare(), sp.Rational(1, 2))
    for case, claim in derivatives.claims_43(symbols.s ** 2):
        out[f"(43) {case}"] = claim
    for i, claim in enumerate(conclusion.claims_60()):
        out[f"(60) link {i + 1}"] = claim
    for i, claim in enumerate(conclusion.claims_61()):
        out[f"(61) link {i + 1}"] = claim
    return out


#: rows about the checker's own objects (stabcheck.model.conditions): a failure there is a failure of the package
CHECKER_PREFIX = "checker "


def checker_failures(rows: tuple[ProofStep, ...] | list[ProofStep]) -> list[ProofStep]:
    """The rows about the checker's objects that are not verified (error or undecided)."""
    return [r for r in rows if r.step.startswith(CHECKER_PREFIX) and r.status is not Status.VERIFIED]


def by_step() -> dict[str, ProofStep]:
    """The audit indexed by step name."""
    return {r.step: r for r in run_audit()}


def summary(rows: tuple[ProofStep, ...] | list[ProofStep] | None = None) -> dict[str, int]:
    """How many steps (default: of the full audit) have each status."""
    counts = {s.value: 0 for s in Status}
    for r in (run_audit() if rows is None else rows):
        counts[r.status.value] += 1
    return counts
