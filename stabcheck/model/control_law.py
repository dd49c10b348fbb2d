"""The virtual controls gamma1 (12) and gamma2 (16) as ONE sympy model.

Both the simulator (which compiles gamma2 and its partial derivatives, see
:mod:`sim.symbolic`) and the proof audit (:mod:`proofs.symbols`) build their
expressions from the functions here, each with its own symbols, so the control
law is written once.

gamma2 is a function of the four measured boundary quantities

    y1 = p(s,t),  y2 = p_t(s,t),  w = p'(s,t),  wd = p_t'(s,t)

(the tip acceleration never enters, because gamma1 (12) depends on y1 and w
only, so M d(gamma1)/dt in (16) depends on y1, y2, w, wd).
"""

from __future__ import annotations

import sympy as sp

__all__ = ["gamma1", "gamma1_dot", "gamma2", "gamma2_partials", "PARTIAL_NAMES"]

#: Names of :func:`gamma2_partials`' entries, in order.
PARTIAL_NAMES = ("gamma2", "dgamma2_dy1", "dgamma2_dy2", "dgamma2_dw", "dgamma2_dwd")

_Y1, _Y2, _W, _WD = sp.symbols("_y1 _y2 _w _wd", real=True)


def gamma1(y1: sp.Expr, w: sp.Expr, *, k1: sp.Expr, B: sp.Expr) -> sp.Expr:
    """Virtual control (12): gamma1 = -kappa1 v1 - (B^2 - v1^2) p'(s,t), with v1 = y1 (7)."""
    return -k1 * y1 - (B ** 2 - y1 ** 2) * w


def gamma1_dot(y1: sp.Expr, y2: sp.Expr, w: sp.Expr, wd: sp.Expr, *, k1: sp.Expr, B: sp.Expr) -> sp.Expr:
    """d(gamma1)/dt along solutions by the chain rule on (12): y1' = y2 and p'(s,t)' = wd."""
    g1 = gamma1(_Y1, _W, k1=k1, B=B)
    rate = sp.diff(g1, _Y1) * _Y2 + sp.diff(g1, _W) * _WD
    return rate.subs({_Y1: y1, _Y2: y2, _W: w, _WD: wd}, simultaneous=True)


def gamma2(y1: sp.Expr, y2: sp.Expr, w: sp.Expr, wd: sp.Expr, *, k1: sp.Expr, k2: sp.Expr, k3: sp.Expr,
           B: sp.Expr, T: sp.Expr, M: sp.Expr) -> sp.Expr:
    """Virtual control (16) with v1 = y1 (7) and v2 = y2 - gamma1 (8).

    gamma2 = -kappa2 v2 - kappa3 v2/(B^2 - v1^2) - v1/(B^2 - v1^2) + T p'(s,t) + M gamma1_dot.
    """
    v1 = y1
    v2 = y2 - gamma1(y1, w, k1=k1, B=B)
    gap = B ** 2 - v1 ** 2
    return (-k2 * v2 - k3 * v2 / gap - v1 / gap + T * w
            + M * gamma1_dot(y1, y2, w, wd, k1=k1, B=B))


def gamma2_partials(y1: sp.Symbol, y2: sp.Symbol, w: sp.Symbol, wd: sp.Symbol, **gains: sp.Expr
                    ) -> dict[str, sp.Expr]:
    """gamma2 (16) and its partial derivatives in y1, y2, w, wd (they enter mu (20) and eps_bar (23))."""
    g2 = gamma2(y1, y2, w, wd, **gains)
    return dict(zip(PARTIAL_NAMES, (g2, sp.diff(g2, y1), sp.diff(g2, y2), sp.diff(g2, w), sp.diff(g2, wd)),
                    strict=True))
