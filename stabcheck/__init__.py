"""stabcheck: verify the stability conditions of a boundary-controlled vibrating string.

The paper: boundary control of a vibrating string with a tip mass, tanh input
saturation, a barrier-Lyapunov output constraint and a Nussbaum gain
(IEEE Access, 2020, DOI 10.1109/ACCESS.2020.2983054).  This package checks its
gain conditions (44)-(51) and Lemma 3 exactly, searches the auxiliary Lyapunov
parameters by convex programming, simulates the closed loop and audits the proof.

The Python API (docs/api.md)::

    import stabcheck
    design = stabcheck.load_design("paper", k1="3/2")
    result = stabcheck.check(design, mode="sharpened", objective="decay-rate")
    result.feasible, result.to_dict()

Names: :func:`load_design`, :func:`check`, :func:`sweep`, :func:`simulate`, :func:`validate`
(all in :mod:`stabcheck.api`), and the types :class:`Design`, :class:`Plant`, :class:`Gains`,
:class:`Auxiliary`.  They resolve on first use, so ``import stabcheck`` loads no solver,
compiler or simulator.
"""

from __future__ import annotations

import importlib
from typing import Any

__version__ = "0.1.0"

#: public name -> module that defines it (resolved lazily by __getattr__)
_API = {
    "load_design": "stabcheck.api",
    "check": "stabcheck.api",
    "sweep": "stabcheck.api",
    "simulate": "stabcheck.api",
    "validate": "stabcheck.api",
    "Simulation": "stabcheck.api",
    "Design": "stabcheck.model.params",
    "Plant": "stabcheck.model.params",
    "Gains": "stabcheck.model.params",
    "Auxiliary": "stabcheck.model.params",
    "ParameterError": "stabcheck.model.params",
}

__all__ = ["__version__", *_API]


def __getattr__(name: str) -> Any:
    if name in _API:
        value = getattr(importlib.import_module(_API[name]), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module 'stabcheck' has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(__all__)
