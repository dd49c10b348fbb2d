"""Initial conditions, disturbances and design perturbations: one parameterisation, three users.

A :class:`Case` is everything a closed-loop run needs besides the plant and the
gains: the initial deflection p(z,0), the initial velocity p_t(z,0), the tip
disturbance d(t) and the controller's initial states x(0), ub(0).  It is built
from a flat parameter vector (:meth:`Case.from_vector`, bounds in
:data:`VECTOR_BOUNDS`), so that the reproducible draw
(:mod:`stabcheck.validation.draw`), the hypothesis strategies
(:mod:`stabcheck.validation.strategies`) and the falsification search
(:mod:`stabcheck.validation.falsify`) share one definition of "an initial condition
and a disturbance from a parameter vector".

Guarantees of a case built from a vector, by construction (not by rejection):

* p(0,0) = 0 and p_t(0,0) = 0 (boundary condition (2)): every shape is a
  combination of z/s and the clamped-free modes sin((2k-1) pi z / (2 s));
* max over z of |p(z,0)| <= amplitude (1 - margin) B < B, hence |p(s,0)| < B,
  the domain of the barrier function (10): a drawn deflection is *relative to B*;
* |d(t)| <= D for every t (Assumption 1): d is D times a combination of sines,
  a step and seeded piecewise-linear noise in [-1, 1] whose weights have
  absolute sum at most 1.

A case can instead carry absolute scales (``deflection_scale`` in metres,
``disturbance_scale`` in newtons): :func:`paper_case` is Section IV's p(z,0) = 0.1 z
and d(t) = 0.1 sin(2t) whatever B and D are, so that a design with B <= 0.1 or
D < 0.1 is refused by the simulator exactly as ``simulate`` refuses it, never
silently rescaled.  ``deflection_factor`` is the one explicit rescaling of p(z,0)
(``validate --p0-scale``); it is stored with the case and printed.
"""

from __future__ import annotations

import json
import math
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from stabcheck.model.params import Gains, Plant

__all__ = ["SHAPE_MODES", "VECTOR_NAMES", "VECTOR_BOUNDS", "DEFAULT_MARGIN", "DEFAULT_VELOCITY_SCALE",
           "MAX_NOISE_KNOTS", "Shape", "DisturbanceSpec", "Case", "paper_case"]

#: number of clamped-free sine modes in a shape
SHAPE_MODES = 3
#: default relative margin to B: max |p(z,0)| <= (1 - margin) B
DEFAULT_MARGIN = 0.05
#: default velocity scale [m/s]: max |p_t(z,0)| <= amplitude * scale
DEFAULT_VELOCITY_SCALE = 0.1
#: the noise of a disturbance is piecewise linear between seeded knots; at most this many knots
MAX_NOISE_KNOTS = 4096


def _mode(k: int, z: NDArray[np.float64], s: float) -> NDArray[np.float64]:
    """The k-th clamped-free sine mode sin((2k-1) pi z / (2 s)), k = 1, 2, ..."""
    return np.sin((2 * k - 1) * math.pi * z / (2.0 * s))


@dataclass(frozen=True)
class Shape:
    """A smooth profile f(z) on [0, s] with f(0) = 0 and max |f| = ``amplitude`` * ``scale``.

    f = amplitude * scale * g / max|g|, g(z) = ramp z/s + sum_k modes[k] sin((2k-1) pi z/(2s)),
    the maximum taken on a fine grid of [0, s] that contains z = s.
    """

    amplitude: float
    ramp: float
    modes: tuple[float, ...]

    def __post_init__(self) -> None:
        for name, value in (("amplitude", self.amplitude), ("ramp", self.ramp)):
            if not math.isfinite(value):
                raise ValueError(f"Shape.{name} = {value!r} must be finite")
        if not 0.0 <= self.amplitude <= 1.0:
            raise ValueError(f"Shape.amplitude = {self.amplitude!r} must lie in [0, 1]")
        object.__setattr__(self, "modes", tuple(float(a) for a in self.modes))

    def raw(self, z: NDArray[np.float64], s: float) -> NDArray[np.float64]:
        """g(z) before scaling."""
        z = np.asarray(z, dtype=np.float64)
        g = self.ramp * z / s
        for k, a in enumerate(self.modes, start=1):
            g = g + a * _mode(k, z, s)
        return g

    def peak(self, s: float) -> float:
        """max over z of |g(z)| on 4001 points of [0, s] (z = s included)."""
        return float(np.max(np.abs(self.raw(np.linspace(0.0, s, 4001), s))))

    def function(self, s: float, scale: float) -> Callable[[Any], NDArray[np.float64]]:
        """f(z) = amplitude * scale * g(z) / max|g| (zero when g = 0 or amplitude = 0)."""
        peak = self.peak(s)
        factor = 0.0 if peak == 0.0 else self.amplitude * scale / peak

        def f(z: Any) -> NDArray[np.float64]:
            return factor * self.raw(np.asarray(z, dtype=np.float64), s)

        return f


def _noise_knots(seed: int, count: int) -> NDArray[np.float64]:
    return np.random.default_rng(seed).uniform(-1.0, 1.0, size=count)


@dataclass(frozen=True)
class DisturbanceSpec:
    """d(t) = D * level * [sum_i w_i sin(f_i t + phi_i) + w_s H(t - t_s) + w_n n(t)] / max(1, W).

    W = sum |w| (so |d| <= D level <= D), H the unit step, n(t) the piecewise-linear
    interpolation of seeded uniform values in [-1, 1] at knots spaced 1/knot_rate s.
    """

    level: float
    sine_weights: tuple[float, ...]
    frequencies: tuple[float, ...]
    phases: tuple[float, ...]
    step_weight: float
    step_time: float
    noise_weight: float
    knot_rate: float
    seed: int

    def __post_init__(self) -> None:
        if not 0.0 <= self.level <= 1.0:
            raise ValueError(f"DisturbanceSpec.level = {self.level!r} must lie in [0, 1]")
        if not (len(self.sine_weights) == len(self.frequencies) == len(self.phases)):
            raise ValueError("DisturbanceSpec: one frequency and one phase per sine weight")
        if not self.knot_rate > 0:
            raise ValueError(f"DisturbanceSpec.knot_rate = {self.knot_rate!r} must be > 0")
        for name in ("sine_weights", "frequencies", "phases"):
            object.__setattr__(self, name, tuple(float(a) for a in getattr(self, name)))
        object.__setattr__(self, "seed", int(self.seed))

    @property
    def weight_sum(self) -> float:
        return sum(abs(w) for w in self.sine_weights) + abs(self.step_weight) + abs(self.noise_weight)

    def function(self, D: float, t_end: float) -> Callable[[Any], NDArray[np.float64]]:
        """d(t) as a vectorised function, |d| <= D (Assumption 1)."""
        count = min(MAX_NOISE_KNOTS, int(math.ceil(max(t_end, 1e-9) * self.knot_rate)) + 2)
        knots_t = np.arange(count) / self.knot_rate
        knots_v = _noise_knots(self.seed, count) if self.noise_weight != 0.0 else np.zeros(count)
        scale = D * self.level / max(1.0, self.weight_sum)

        def d(t: Any) -> NDArray[np.float64]:
            t = np.asarray(t, dtype=np.float64)
            out = np.zeros_like(t)
            for w, f, ph in zip(self.sine_weights, self.frequencies, self.phases, strict=False):
                out = out + w * np.sin(f * t + ph)
            out = out + self.step_weight * (t >= self.step_time)
            if self.noise_weight != 0.0:
                out = out + self.noise_weight * np.interp(t, knots_t, knots_v)
            return scale * out

        return d

    def describe(self) -> str:
        """The parameters as JSON (exact: what the case stores)."""
        return "d(t) = " + json.dumps(asdict(self), sort_keys=True)

    def formula(self, size: float) -> str:
        """d(t) as a formula for amplitude ``size`` (D, or the case's absolute scale); the step at its time [s]."""
        if self.level == 0.0 or self.weight_sum == 0.0:
            return "d(t) = 0"
        terms = [f"{w:.6g} sin({f:.6g} t" + (f" + {ph:.6g})" if ph else ")")
                 for w, f, ph in zip(self.sine_weights, self.frequencies, self.phases, strict=True) if w]
        if self.step_weight:
            terms.append(f"{self.step_weight:.6g} H(t - {self.step_time:.6g})")
        if self.noise_weight:
            terms.append(f"{self.noise_weight:.6g} noise(seed {self.seed}, {self.knot_rate:.6g} knots/s)")
        factor = size * self.level / max(1.0, self.weight_sum)
        return f"d(t) = {factor:.6g} [" + " + ".join(terms) + "]"


#: the flat parameter vector: names and bounds (the search box of :mod:`stabcheck.validation.falsify`)
_SPEC: tuple[tuple[str, float, float], ...] = (
    ("p_amplitude", 0.0, 1.0),
    ("p_ramp", -1.0, 1.0),
    *((f"p_mode{k}", -1.0, 1.0) for k in range(1, SHAPE_MODES + 1)),
    ("v_amplitude", 0.0, 1.0),
    ("v_ramp", -1.0, 1.0),
    *((f"v_mode{k}", -1.0, 1.0) for k in range(1, SHAPE_MODES + 1)),
    ("d_level", 0.0, 1.0),
    ("d_sine1", -1.0, 1.0), ("d_freq1", 0.1, 20.0), ("d_phase1", 0.0, 2 * math.pi),
    ("d_sine2", -1.0, 1.0), ("d_freq2", 0.1, 20.0), ("d_phase2", 0.0, 2 * math.pi),
    ("d_step", -1.0, 1.0), ("d_step_time", 0.0, 1.0),
    ("d_noise", -1.0, 1.0), ("d_knot_rate", 0.5, 20.0), ("d_seed", 0.0, 1000.0),
    ("x0", -2 * math.pi, 2 * math.pi),
    ("ub0", -1.0, 1.0),
)

VECTOR_NAMES: tuple[str, ...] = tuple(n for n, _, _ in _SPEC)
#: (lower, upper) of every vector entry; d_step_time is a fraction of t_end, ub0 a multiple of uM
VECTOR_BOUNDS: tuple[tuple[float, float], ...] = tuple((lo, hi) for _, lo, hi in _SPEC)


@dataclass(frozen=True)
class Case:
    """One initial condition (p, p_t, x, ub at t = 0) and one disturbance d(t).

    ``margin`` (relative, to B) and ``velocity_scale`` [m/s] fix the physical scale;
    ``x0`` is x(0) of (25), ``ub0_fraction`` is ub(0) / uM.  ``deflection_scale`` [m]
    (None: (1 - margin) B) and ``disturbance_scale`` [N] (None: D) make the deflection and
    the disturbance absolute; ``deflection_factor`` multiplies p(z,0) (an explicit rescaling).
    """

    shape: Shape
    velocity: Shape
    disturbance: DisturbanceSpec
    x0: float = 0.0
    ub0_fraction: float = 0.0
    margin: float = DEFAULT_MARGIN
    velocity_scale: float = DEFAULT_VELOCITY_SCALE
    deflection_scale: float | None = None
    disturbance_scale: float | None = None
    deflection_factor: float = 1.0
    label: str = field(default="", compare=False)

    def __post_init__(self) -> None:
        for name in ("deflection_scale", "disturbance_scale"):
            value = getattr(self, name)
            if value is not None and not (math.isfinite(value) and value >= 0):
                raise ValueError(f"Case.{name} = {value!r} must be None or a finite number >= 0")
        if not (math.isfinite(self.deflection_factor) and self.deflection_factor >= 0):
            raise ValueError(f"Case.deflection_factor = {self.deflection_factor!r} must be a finite number >= 0")
        if not 0.0 < self.margin < 1.0:
            raise ValueError(f"Case.margin = {self.margin!r} must lie in (0, 1)")
        if not (math.isfinite(self.velocity_scale) and self.velocity_scale >= 0):
            raise ValueError(f"Case.velocity_scale = {self.velocity_scale!r} must be >= 0")
        if not (math.isfinite(self.x0) and math.isfinite(self.ub0_fraction)):
            raise ValueError("Case.x0 and Case.ub0_fraction must be finite")

    # --- the flat vector -------------------------------------------------------------
    @classmethod
    def from_vector(cls, vector: Sequence[float], *, margin: float = DEFAULT_MARGIN,
                    velocity_scale: float = DEFAULT_VELOCITY_SCALE) -> Case:
        """The case of a parameter vector (entries clipped to :data:`VECTOR_BOUNDS`)."""
        v = [float(a) for a in vector]
        if len(v) != len(VECTOR_NAMES):
            raise ValueError(f"a case vector has {len(VECTOR_NAMES)} entries ({', '.join(VECTOR_NAMES)}), "
                             f"got {len(v)}")
        if not all(math.isfinite(a) for a in v):
            raise ValueError("a case vector must be finite")
        v = [min(max(a, lo), hi) for a, (lo, hi) in zip(v, VECTOR_BOUNDS, strict=False)]
        named = dict(zip(VECTOR_NAMES, v, strict=False))
        k = SHAPE_MODES
        shape = Shape(named["p_amplitude"], named["p_ramp"], tuple(v[2:2 + k]))
        vel = Shape(named["v_amplitude"], named["v_ramp"], tuple(v[4 + k:4 + 2 * k]))
        dist = DisturbanceSpec(
            level=named["d_level"],
            sine_weights=(named["d_sine1"], named["d_sine2"]),
            frequencies=(named["d_freq1"], named["d_freq2"]),
            phases=(named["d_phase1"], named["d_phase2"]),
            step_weight=named["d_step"], step_time=named["d_step_time"],
            noise_weight=named["d_noise"], knot_rate=named["d_knot_rate"],
            seed=int(round(named["d_seed"])))
        return cls(shape, vel, dist, x0=named["x0"], ub0_fraction=named["ub0"], margin=margin,
                   velocity_scale=velocity_scale)

    def to_vector(self) -> tuple[float, ...]:
        """The inverse of :meth:`from_vector` (for cases built from a vector)."""
        d = self.disturbance
        if len(d.sine_weights) != 2 or len(self.shape.modes) != SHAPE_MODES \
                or len(self.velocity.modes) != SHAPE_MODES:
            raise ValueError("only cases with two sines and SHAPE_MODES modes have a vector form")
        return (self.shape.amplitude, self.shape.ramp, *self.shape.modes,
                self.velocity.amplitude, self.velocity.ramp, *self.velocity.modes,
                d.level, d.sine_weights[0], d.frequencies[0], d.phases[0],
                d.sine_weights[1], d.frequencies[1], d.phases[1],
                d.step_weight, d.step_time, d.noise_weight, d.knot_rate, float(d.seed),
                self.x0, self.ub0_fraction)

    # --- JSON ----------------------------------------------------------------------------
    def to_dict(self) -> dict[str, Any]:
        """JSON-ready; floats are written with ``repr`` precision, so the round trip is exact."""
        out = asdict(self)
        out.pop("label")
        return out

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> Case:
        try:
            return cls(shape=Shape(**data["shape"]), velocity=Shape(**data["velocity"]),
                       disturbance=DisturbanceSpec(**data["disturbance"]),
                       x0=float(data.get("x0", 0.0)), ub0_fraction=float(data.get("ub0_fraction", 0.0)),
                       margin=float(data.get("margin", DEFAULT_MARGIN)),
                       velocity_scale=float(data.get("velocity_scale", DEFAULT_VELOCITY_SCALE)),
                       deflection_scale=_optional(data.get("deflection_scale")),
                       disturbance_scale=_optional(data.get("disturbance_scale")),
                       deflection_factor=float(data.get("deflection_factor", 1.0)))
        except (KeyError, TypeError) as exc:
            raise ValueError(f"not a case: {exc}") from None

    # --- what the simulator takes ----------------------------------------------------------
    def deflection_size(self, gains: Gains) -> float:
        """The scale of p(z,0) [m]: ``deflection_factor`` times ``deflection_scale`` or (1 - margin) B."""
        base = (1.0 - self.margin) * float(gains.B) if self.deflection_scale is None else self.deflection_scale
        return self.deflection_factor * base

    def initial_deflection(self, plant: Plant, gains: Gains) -> Callable[[Any], NDArray[np.float64]]:
        """p(z,0): max |p| <= amplitude times :meth:`deflection_size` ((1 - margin) B for a drawn case)."""
        return self.shape.function(float(plant.s), self.deflection_size(gains))

    def initial_velocity(self, plant: Plant) -> Callable[[Any], NDArray[np.float64]]:
        """p_t(z,0): max |p_t| <= amplitude * velocity_scale."""
        return self.velocity.function(float(plant.s), self.velocity_scale)

    def disturbance_function(self, plant: Plant, t_end: float) -> Callable[[Any], NDArray[np.float64]]:
        """d(t), |d| <= D; the step time is ``step_time`` * t_end."""
        spec = self.disturbance
        scaled = DisturbanceSpec(spec.level, spec.sine_weights, spec.frequencies, spec.phases,
                                 spec.step_weight, spec.step_time * t_end, spec.noise_weight,
                                 spec.knot_rate, spec.seed)
        return scaled.function(self.disturbance_size(plant), t_end)

    def disturbance_size(self, plant: Plant) -> float:
        """The amplitude scale of d(t) [N]: ``disturbance_scale``, or D."""
        return float(plant.D) if self.disturbance_scale is None else self.disturbance_scale

    def describe_disturbance(self, plant: Plant, t_end: float) -> str:
        """d(t) as a formula (the step time in seconds)."""
        spec = self.disturbance
        return DisturbanceSpec(spec.level, spec.sine_weights, spec.frequencies, spec.phases, spec.step_weight,
                               spec.step_time * t_end, spec.noise_weight, spec.knot_rate,
                               spec.seed).formula(self.disturbance_size(plant))

    def ub0(self, gains: Gains) -> float:
        return self.ub0_fraction * float(gains.uM)

    def describe(self) -> str:
        """One line: what p(z,0), p_t(z,0), d(t), x(0) and ub(0) are."""
        if self.label == "paper":
            text = "Section IV: p(z,0) = 0.1 z"
        else:
            text = (f"p(z,0) = shape (amplitude {self.shape.amplitude:.6g}, ramp {self.shape.ramp:.6g}, modes "
                    f"{', '.join(f'{a:.3g}' for a in self.shape.modes)})")
        if self.deflection_factor != 1.0:
            text += f" x {self.deflection_factor!r} (rescaled by --p0-scale)"
        return text


def _optional(value: Any) -> float | None:
    return None if value is None else float(value)


def paper_case(s: float = 1.0) -> Case:
    """Section IV as a case: p(z,0) = 0.1 z, p_t(z,0) = 0, d(t) = 0.1 sin(2t), x(0) = ub(0) = 0.

    Absolute, whatever the design: the ramp z/s at scale 0.1 s [m] is 0.1 z on [0, s]; the
    disturbance is one sine of weight 1 at 2 rad/s with amplitude 0.1 N.  A design with
    B <= 0.1 s or D < 0.1 is refused by the simulator, as ``simulate`` refuses it.
    """
    return Case(Shape(1.0, 1.0, (0.0,) * SHAPE_MODES), Shape(0.0, 0.0, (0.0,) * SHAPE_MODES),
                DisturbanceSpec(1.0, (1.0, 0.0), (2.0, 1.0), (0.0, 0.0), 0.0, 0.0, 0.0, 1.0, 0),
                deflection_scale=0.1 * float(s), disturbance_scale=0.1, label="paper")


