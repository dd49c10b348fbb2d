"""What no gain can change: exact lower bounds at an initial state, from the control law and the conditions.

At t = 0 with p_t(z,0) = 0 (so y2 = p_t(s,0) = 0 and p_t'(s,0) = 0), ub(0) = 0, a tip
deflection y1 = p(s,0) > 0 and slope w = p'(s,0) >= 0, the control law (12), (16) gives,
with gap = B^2 - y1^2 and V = kappa1 y1 + gap w > 0 (so v2(0) = V by (8)):

    gamma2(0) = -(kappa2 + kappa3/gap) V - y1/gap + T w            (gamma1_dot(0) = 0)

Every gain term is <= 0, hence for every positive gain

    |gamma2(0)| >= L = y1/gap - T w                                    (the demand),

and v3(0) = uo(0) - gamma2(0) = (kappa2 + kappa3/gap) V + L  (9).  The Lyapunov functional
obeys H(0) >= sigma1 (Ha + Hb) >= sigma1 M v3(0)^2 / 2 ((26), and (36), which holds at every
point with Lemma 3's 0 < varpi < 1), and (44) allows
zeta <= 2 kappa3 / T, so the right-hand side R(0) of (61) satisfies

    R(0)^2 >= s M v3(0)^2 / (zeta T) >= s M v3(0)^2 / (2 kappa3)
           >= 2 s M (kappa2 V + L) V / gap                 (minimum over kappa3 > 0: (a + b k)^2/k >= 4ab),

increasing in kappa1 and kappa2.  At the smallest kappa1, kappa2 of a box this is a lower
bound of (61) at the initial state over the whole box (every kappa3, kappa4, kappa, omega_x,
every auxiliary point satisfying (44) and Lemma 3); with kappa1, kappa2 -> 0 (V -> gap w) it is 2 s M L w, a bound for
every positive gain.  All of it in exact rational arithmetic (squares compared with B^2).
"""

from __future__ import annotations

from dataclasses import dataclass
from fractions import Fraction
from typing import Any

from stabcheck.model.params import Gains, Plant, rational_entry

__all__ = ["InitialStateBound", "initial_state_bound"]


@dataclass(frozen=True)
class InitialStateBound:
    """Exact gain-independent facts at one initial state (see the module docstring)."""

    y1: Fraction
    slope: Fraction
    demand: Fraction                   # L: |gamma2(0)| >= L for every positive gain
    uM: Fraction
    bound61_squared_box: Fraction      # R(0)^2 >= this over the box
    bound61_squared_all: Fraction      # R(0)^2 >= this for every positive gain
    B: Fraction
    k1_low: Fraction
    k2_low: Fraction

    @property
    def demand_exceeds_uM(self) -> bool:
        return self.demand > self.uM

    @property
    def bound61_vacuous_in_box(self) -> bool:
        """(61) at t = 0 allows at least B: it cannot certify |p| < B for any design in the box."""
        return self.bound61_squared_box >= self.B ** 2

    @property
    def bound61_vacuous_everywhere(self) -> bool:
        return self.bound61_squared_all >= self.B ** 2

    def sentences(self) -> list[str]:
        out = [f"at p(s,0) = {float(self.y1):g}, p'(s,0) = {float(self.slope):g}, p_t = 0, ub(0) = 0 the control law "
               f"demands |gamma2(0)| >= y1/(B^2 - y1^2) - T p'(s,0) = {float(self.demand):.6g} N for every positive "
               f"gain, {float(self.demand / self.uM):.4g} times uM = {float(self.uM):g} N: the input starts saturated "
               "whatever the gains"]
        out.append("the theorem's bound (61) at this initial state is R(0) >= "
                   f"{float(self.bound61_squared_box) ** 0.5:.6g} m "
                   f"for every design in the box (kappa1 >= {float(self.k1_low):g}, kappa2 >= {float(self.k2_low):g}, "
                   f"any other gain, any auxiliary point satisfying (44) and Lemma 3) and R(0) >= "
                   f"{float(self.bound61_squared_all) ** 0.5:.6g} m for every positive gain, "
                   f"against B = {float(self.B):g} m: "
                   + ("(61) cannot certify |p(z,t)| < B from this state for any gain (proved, exact)"
                      if self.bound61_vacuous_everywhere else
                      "(61) cannot certify |p(z,t)| < B for any design in the box (proved, exact)"
                      if self.bound61_vacuous_in_box else "not vacuous by this bound"))
        return out

    def to_dict(self) -> dict[str, Any]:
        return {"p_s0": float(self.y1), "slope_s0": float(self.slope),
                "gamma2_demand_lower_bound": rational_entry(self.demand), "uM": float(self.uM),
                "demand_exceeds_uM": self.demand_exceeds_uM,
                "bound61_t0_lower_bound_box": float(self.bound61_squared_box) ** 0.5,
                "bound61_t0_lower_bound_squared_box": rational_entry(self.bound61_squared_box),
                "bound61_t0_lower_bound_any_gain": float(self.bound61_squared_all) ** 0.5,
                "B": float(self.B), "bound61_vacuous_in_box": self.bound61_vacuous_in_box,
                "bound61_vacuous_for_every_gain": self.bound61_vacuous_everywhere,
                "k1_low": float(self.k1_low), "k2_low": float(self.k2_low),
                "statements": self.sentences()}


def initial_state_bound(plant: Plant, gains: Gains, y1: Fraction, slope: Fraction,
                        k1_low: Fraction | None = None, k2_low: Fraction | None = None) -> InitialStateBound | None:
    """The exact bounds of the module docstring at p(s,0) = ``y1`` > 0, p'(s,0) = ``slope`` >= 0, p_t = 0.

    ``k1_low``, ``k2_low``: the smallest kappa1, kappa2 of the box (default: the gains' values,
    i.e. fixed).  None when the signs the argument needs do not hold (y1 <= 0, slope < 0,
    |y1| >= B, or L <= 0).
    """
    B, T, M, s = gains.B, plant.T, plant.M, plant.s
    if not (0 < y1 < B and slope >= 0):
        return None
    gap = B * B - y1 * y1
    demand = y1 / gap - T * slope
    if demand <= 0:
        return None
    k1 = gains.k1 if k1_low is None else k1_low
    k2 = gains.k2 if k2_low is None else k2_low
    V = k1 * y1 + gap * slope
    box = 2 * s * M * (k2 * V + demand) * V / gap
    everywhere = 2 * s * M * demand * slope
    return InitialStateBound(y1, slope, demand, gains.uM, box, everywhere, B, k1, k2)
