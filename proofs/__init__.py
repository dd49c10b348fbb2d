"""proofs: a machine-checked audit of the derivation in Section III of the paper.

``run_audit()`` returns one :class:`ProofStep` per step -- (10)-(61), Lemmas 1-2,
Theorem 1, the corrected and sharpened condition sets, the feasibility reduction,
and the checker's own objects (rows ``checker ...``: the conditions and constants
of ``stabcheck.model.conditions``, certified against the derivation). Each step's
status follows from its :class:`Findings` by one rule (:data:`RULE`);
``python -m proofs`` prints them and exits 1 if a ``checker`` row is not verified.
"""

from .audit import by_step, checker_failures, run_audit, summary
from .core import RULE, Findings, ProofStep, Status

__all__ = ["RULE", "Findings", "ProofStep", "Status", "by_step", "checker_failures", "run_audit", "summary"]
