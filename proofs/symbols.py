"""The paper's symbols, model (1)-(3) and control design (7)-(25) in sympy.

Notation follows the paper: p(z, t) the deflection on 0 <= z <= s, ( )' = d/dz,
( )dot = d/dt.  Two representations are used:

* time functions ``y1(t) = p(s, t)``, ``P(t) = p'(s, t)``, ``u_b(t)``, ``x(t)``,
  ``d(t)`` for the identities (11)-(29), where the chain rule matters;
* plain scalars (``v1, v2, v3, P_s, Pdot_s, ...``) and the four integrals
  ``Ip = int p^2``, ``Ip2 = int p'^2``, ``Id2 = int pdot^2``, ``Ipp = int p pdot``
  for the inequalities (30)-(61).  ``Q`` stands for the barrier gap
  ``B^2 - v1^2 > 0`` (the constraint |p(s,t)| < B), and ``L`` for
  ``ln(B^2/(B^2 - v1^2))``.
"""

from __future__ import annotations

import sympy as sp

from stabcheck.model import control_law

# --- parameters (all positive) ---------------------------------------------------
s, c, m, T, M, B, uM = sp.symbols("s c m T M B u_M", positive=True)
kappa, k1, k2, k3, k4, omega_x = sp.symbols("kappa kappa1 kappa2 kappa3 kappa4 omega_x", positive=True)
zeta, beta = sp.symbols("zeta beta", positive=True)
chi1, chi2, chi3, chi4, nu = sp.symbols("chi1 chi2 chi3 chi4 nu", positive=True)
#: generic Poincare constant C (int p^2 <= C int p'^2) and Young factor y of (42)
C, y = sp.symbols("C y", positive=True)

# --- time functions (identities (11)-(29)) -----------------------------------------
t, z = sp.symbols("t z", real=True)
y1 = sp.Function("y1", real=True)(t)       # (7): v1 = y1 = p(s, t)
P = sp.Function("P", real=True)(t)         # p'(s, t)
ub = sp.Function("u_b", real=True)(t)      # the command of (4), state of (18)
x = sp.Function("x", real=True)(t)         # Nussbaum argument (24), (25)
d = sp.Function("d", real=True)(t)         # boundary disturbance in (3)
y2 = sp.diff(y1, t)                        # y2 = pdot(s, t)

#: (4): the saturated input u = uo(ub) = uM tanh(ub/uM)
uo = uM * sp.tanh(ub / uM)


def boundary_acceleration(input_: sp.Expr, disturbance: sp.Expr = d) -> sp.Expr:
    """(3): pddot(s, t) = (u + d - T p'(s, t)) / M."""
    return (input_ + disturbance - T * P) / M


def on_trajectory(expr: sp.Expr) -> sp.Expr:
    """Replace ydot2 = pddot(s, t) by the boundary condition (3) with u = uo(ub)."""
    return expr.subs(sp.diff(y1, t, 2), boundary_acceleration(uo))


# --- the control design, as functions of the boundary signals ----------------------
Y1, Y2, PP, PD = sp.symbols("Y1 Y2 Pprime_s Pdotprime_s", real=True)   # y1, y2, p'(s), pdot'(s)


def gamma1_of(Y1_: sp.Expr, P_: sp.Expr) -> sp.Expr:
    """(12): gamma1 = -kappa1 v1 - (B^2 - v1^2) p'(s, t) (from :mod:`stabcheck.model.control_law`)."""
    return control_law.gamma1(Y1_, P_, k1=k1, B=B)


def gamma1_dot_of(Y1_: sp.Expr, Y2_: sp.Expr, P_: sp.Expr, PD_: sp.Expr) -> sp.Expr:
    """d/dt of (12) along the trajectory: -kappa1 y2 + 2 y1 y2 p' - (B^2 - y1^2) pdot'."""
    return control_law.gamma1_dot(Y1_, Y2_, P_, PD_, k1=k1, B=B)


def gamma2_of(Y1_: sp.Expr, Y2_: sp.Expr, P_: sp.Expr, PD_: sp.Expr) -> sp.Expr:
    """(16): gamma2 = -kappa2 v2 - kappa3 v2/(B^2-v1^2) - v1/(B^2-v1^2) + T p'(s,t) + M gamma1dot."""
    return control_law.gamma2(Y1_, Y2_, P_, PD_, k1=k1, k2=k2, k3=k3, B=B, T=T, M=M)


# --- scalars for the inequalities ---------------------------------------------------
v1, v2, v3 = sp.symbols("v1 v2 v3", real=True)
Ps = PP                                            # p'(s, t) as a number
Pds = sp.symbols("pdot_s", real=True)              # pdot(s, t) as a number
dd, g = sp.symbols("d g", real=True)               # d(t); g = d gamma2 / d y2
Q = sp.symbols("Q", positive=True)                 # B^2 - v1^2 > 0
L = sp.symbols("L", nonnegative=True)              # ln(B^2/(B^2 - v1^2))
X = sp.symbols("X", real=True)                     # (1/omega_x)(eta N(x) - 1) xdot
eta = sp.symbols("eta", positive=True)
mu, eps, epsbar, ubs = sp.symbols("mu epsilon epsilon_bar u_b", real=True)
Ip, Ip2, Id2 = sp.symbols("I_pp I_dp2 I_pd2", nonnegative=True)   # int p^2, int p'^2, int pdot^2
Ipp = sp.symbols("I_ppd", real=True)                                # int p pdot

#: B^2 in terms of the barrier gap: B^2 = Q + v1^2
BARRIER = {B: sp.sqrt(Q + v1 ** 2)}


def Ha_of() -> sp.Expr:
    """(26) with (10), (14): Ha = L/2 + M v2^2/2 + M v3^2/2."""
    return L / 2 + M * v2 ** 2 / 2 + M * v3 ** 2 / 2


def Hb_of() -> sp.Expr:
    """(31): Hb = (zeta m/2) int pdot^2 + (zeta T/2) int p'^2."""
    return zeta * m / 2 * Id2 + zeta * T / 2 * Ip2


def Hc_of() -> sp.Expr:
    """(31): Hc = beta m int p pdot."""
    return beta * m * Ipp


def integral_square(a: sp.Expr, b: sp.Expr) -> sp.Expr:
    """int (a p + b pdot)^2 = a^2 Ip + 2 a b Ipp + b^2 Id2 (nonnegative)."""
    return a ** 2 * Ip + 2 * a * b * Ipp + b ** 2 * Id2


# --- the coefficients of (43), i.e. conditions (44)-(50), for a Poincare constant C
#     and a Young factor y in (42) (printed: C = s, y = 1) -------------------------
ONE = sp.Integer(1)


def condition_quantities(C_: sp.Expr = s, y_: sp.Expr = ONE) -> dict[str, sp.Expr]:
    """(44)-(50) as expressions: the names are the equation numbers."""
    w = zeta * T
    a = sp.Abs(beta * T - 1)
    return {
        "(44)": k3 - w / 2,
        "(45)": w / 2 - w * k1 / (2 * chi2),
        "(46)": w / 2 - k1 * w * chi1 / 2 - a * chi4 / 2,
        "(47)": k1 + w * k1 ** 2 / 2 - w * k1 * chi2 / 2 - k1 * w / (2 * chi1) - a / (2 * chi4),
        "(48)": beta * T - beta * chi3 * c * y_ * C_,
        "(49)": c * zeta - beta * m - beta * c * y_ / chi3,
        "(50)": k2 - sp.Rational(1, 2),
    }
