"""proofs: a machine-checked audit of the derivation in Section III of the paper.

``run_audit()`` returns one :class:`ProofStep` per step, (10)-(61), Lemmas 1-2,
Theorem 1, the corrected and sharpened condition sets and the feasibility
reduction; ``python -m proofs`` prints them.
"""

from .audit import by_step, run_audit, summary
from .core import ProofStep, Status

__all__ = ["ProofStep", "Status", "by_step", "run_audit", "summary"]
