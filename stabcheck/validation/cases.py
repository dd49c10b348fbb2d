"""Initial conditions, disturbances and design perturbations: one parameterisation, two users.

A :class:`Case` is everything a closed-loop run needs besides the plant and the
gains: the initial deflection p(z,0), the initial velocity p_t(z,0), the tip
disturbance d(t) and the controller's initial states x(0), ub(0).  It is built
from a flat parameter vector (:meth:`Case.from_vector`, bounds in
:data:`VECTOR_BOUNDS`), so that the hypothesis strategies of this module and the
global search of :mod:`stabcheck.falsify` share one definition of "an initial
condition and a disturbance from a parameter vector".

Guarantees, by construction (not by rejection):

* p(0,0) = 0 and p_t(0,0) = 0 (boundary condition (2)): every shape is a
  combination of z/s and the clamped-free modes sin((2k-1) pi z / (2 s));
* max over z of |p(z,0)| <= amplitude (1 - margin) B < B, hence |p(s,0)| < B,
  the domain of the barrier function (10);
* |d(t)| <= D for every t (Assumption 1): d is D times a combination of sines,
  a step and seeded piecewise-linear noise in [-1, 1] whose weights have
  absolute sum at most 1.

Hypothesis profiles ``ci`` (derandomised, no deadline, fast) and ``thorough``
are registered by :func:`register_profiles`.
"""

from __future__ import annotations

import json
import math
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass, field
from fractions import Fraction
from typing import Any

import numpy as np
from numpy.typing import NDArray

from sim import Disturbance

from stabcheck.model.params import GAIN_FIELDS, PLANT_FIELDS, Gains, Plant

__all__ = ["SHAPE_MODES", "VECTOR_NAMES", "VECTOR_BOUNDS", "DEFAULT_MARGIN", "DEFAULT_VELOCITY_SCALE",
           "Shape", "DisturbanceSpec", "Case", "paper_case", "shape_strategy", "velocity_strategy",
           "disturbance_strategy", "case_strategy", "cases_strategy", "design_strategy",
           "register_profiles", "PROFILES", "draw_cases"]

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
        return "d(t) = " + json.dumps(asdict(self), sort_keys=True)


#: the flat parameter vector: names and bounds (the search box of :mod:`stabcheck.falsify`)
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
    ``x0`` is x(0) of (25), ``ub0_fraction`` is ub(0) / uM.
    """

    shape: Shape
    velocity: Shape
    disturbance: DisturbanceSpec
    x0: float = 0.0
    ub0_fraction: float = 0.0
    margin: float = DEFAULT_MARGIN
    velocity_scale: float = DEFAULT_VELOCITY_SCALE
    label: str = field(default="", compare=False)

    def __post_init__(self) -> None:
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
                       velocity_scale=float(data.get("velocity_scale", DEFAULT_VELOCITY_SCALE)))
        except (KeyError, TypeError) as exc:
            raise ValueError(f"not a case: {exc}") from None

    # --- what the simulator takes ----------------------------------------------------------
    def initial_deflection(self, plant: Plant, gains: Gains) -> Callable[[Any], NDArray[np.float64]]:
        """p(z,0): max |p| <= amplitude (1 - margin) B."""
        return self.shape.function(float(plant.s), (1.0 - self.margin) * float(gains.B))

    def initial_velocity(self, plant: Plant) -> Callable[[Any], NDArray[np.float64]]:
        """p_t(z,0): max |p_t| <= amplitude * velocity_scale."""
        return self.velocity.function(float(plant.s), self.velocity_scale)

    def disturbance_function(self, plant: Plant, t_end: float) -> Callable[[Any], NDArray[np.float64]]:
        """d(t), |d| <= D; the step time is ``step_time`` * t_end."""
        spec = self.disturbance
        scaled = DisturbanceSpec(spec.level, spec.sine_weights, spec.frequencies, spec.phases,
                                 spec.step_weight, spec.step_time * t_end, spec.noise_weight,
                                 spec.knot_rate, spec.seed)
        return scaled.function(float(plant.D), t_end)

    def ub0(self, gains: Gains) -> float:
        return self.ub0_fraction * float(gains.uM)

    def simulator_inputs(self, plant: Plant, gains: Gains, t_end: float) -> dict[str, Any]:
        """Keyword arguments for :func:`sim.simulate`: p0, pdot0, disturbance, x0, ub0."""

        return {"p0": self.initial_deflection(plant, gains), "pdot0": self.initial_velocity(plant),
                "disturbance": Disturbance(self.disturbance_function(plant, t_end), float(plant.D),
                                           self.disturbance.describe()),
                "x0": float(self.x0), "ub0": self.ub0(gains)}


def paper_case() -> Case:
    """Section IV as a case: p(z,0) = 0.1 z, p_t(z,0) = 0, d(t) = 0.1 sin(2t), x(0) = ub(0) = 0.

    With the paper's B = 0.12 and D = 0.1: the ramp 0.1 z is amplitude 0.1 / ((1 - margin) B),
    margin 0.05; the disturbance is level 1 (D = 0.1), one sine of weight 1 at 2 rad/s.
    Exact only for the paper's B and D; for others it keeps the shapes and scales them.
    """
    margin = DEFAULT_MARGIN
    amplitude = 0.1 / ((1 - margin) * 0.12)
    return Case(Shape(amplitude, 1.0, (0.0,) * SHAPE_MODES), Shape(0.0, 0.0, (0.0,) * SHAPE_MODES),
                DisturbanceSpec(1.0, (1.0, 0.0), (2.0, 1.0), (0.0, 0.0), 0.0, 0.0, 0.0, 1.0, 0),
                margin=margin, label="paper")


# --- hypothesis strategies ------------------------------------------------------------------

def _floats(lo: float, hi: float) -> Any:
    from hypothesis import strategies as st

    return st.floats(min_value=lo, max_value=hi, allow_nan=False, allow_infinity=False)


def _vector_part(names: Sequence[str]) -> Any:
    from hypothesis import strategies as st

    index = {n: i for i, n in enumerate(VECTOR_NAMES)}
    return st.tuples(*(_floats(*VECTOR_BOUNDS[index[n]]) for n in names))


def shape_strategy(max_amplitude: float = 1.0) -> Any:
    """Shapes (a ramp plus SHAPE_MODES clamped-free sine modes) with amplitude in [0, max_amplitude]."""
    from hypothesis import strategies as st

    return st.builds(Shape, _floats(0.0, max_amplitude), _floats(-1.0, 1.0),
                     st.tuples(*(_floats(-1.0, 1.0) for _ in range(SHAPE_MODES))))


def velocity_strategy(max_amplitude: float = 1.0) -> Any:
    """Initial-velocity shapes (same family; scaled by the case's velocity_scale)."""
    return shape_strategy(max_amplitude)


def disturbance_strategy(kinds: Sequence[str] = ("sines", "step", "noise")) -> Any:
    """Disturbances with |d| <= D: sums of two sines, a step, seeded noise, or a mixture."""
    from hypothesis import strategies as st

    zero = st.just(0.0)
    sines = "sines" in kinds
    return st.builds(
        DisturbanceSpec,
        level=_floats(0.0, 1.0),
        sine_weights=st.tuples(_floats(-1.0, 1.0) if sines else zero, _floats(-1.0, 1.0) if sines else zero),
        frequencies=st.tuples(_floats(0.1, 20.0), _floats(0.1, 20.0)),
        phases=st.tuples(_floats(0.0, 2 * math.pi), _floats(0.0, 2 * math.pi)),
        step_weight=_floats(-1.0, 1.0) if "step" in kinds else zero,
        step_time=_floats(0.0, 1.0),
        noise_weight=_floats(-1.0, 1.0) if "noise" in kinds else zero,
        knot_rate=_floats(0.5, 20.0),
        seed=st.integers(0, 1000))


def case_strategy(*, margin: float = DEFAULT_MARGIN, velocity_scale: float = DEFAULT_VELOCITY_SCALE,
                  max_amplitude: float = 1.0, max_velocity: float = 1.0, controller_states: bool = True) -> Any:
    """Cases drawn as parameter vectors and built by :meth:`Case.from_vector` (the search's map).

    ``max_amplitude`` and ``max_velocity`` cap the shape amplitudes (fractions of their
    scales); ``controller_states=False`` fixes x(0) = ub(0) = 0.
    """
    from hypothesis import strategies as st

    parts = []
    for name, (lo, hi) in zip(VECTOR_NAMES, VECTOR_BOUNDS, strict=False):
        if name == "p_amplitude":
            hi = max_amplitude
        elif name == "v_amplitude":
            hi = max_velocity
        elif name in ("x0", "ub0") and not controller_states:
            parts.append(st.just(0.0))
            continue
        parts.append(_floats(lo, hi))
    return st.tuples(*parts).map(lambda v: Case.from_vector(v, margin=margin, velocity_scale=velocity_scale))


def cases_strategy(size: int, **kwargs: Any) -> Any:
    """Lists of exactly ``size`` cases (one hypothesis example = one ensemble of runs)."""
    from hypothesis import strategies as st

    return st.lists(case_strategy(**kwargs), min_size=size, max_size=size)


def _perturbed(value: Fraction, factor: float) -> Fraction:
    return Fraction(float(value) * factor).limit_denominator(1000)


def design_strategy(plant: Plant, gains: Gains, relative: float = 0.1,
                    fixed: Sequence[str] = ("s", "D", "B", "uM", "omega_x")) -> Any:
    """(Plant, Gains) with each parameter multiplied by a factor in [1 - relative, 1 + relative].

    The names in ``fixed`` are kept: s (the grid's dz must divide it), D and B, uM (the
    disturbance bound, the constraint and the saturation level define the problem) and
    omega_x by default.  Values are rounded to fractions with denominators <= 1000.
    """
    from hypothesis import strategies as st

    if not 0.0 <= relative < 1.0:
        raise ValueError(f"relative = {relative!r} must lie in [0, 1)")
    plant_names = [n for n in PLANT_FIELDS if n not in fixed]
    gain_names = [n for n in GAIN_FIELDS if n not in fixed]
    factors = st.tuples(*(_floats(1.0 - relative, 1.0 + relative) for _ in plant_names + gain_names))

    def build(f: tuple[float, ...]) -> tuple[Plant, Gains]:
        pf = dict(zip(plant_names, f[:len(plant_names)], strict=False))
        gf = dict(zip(gain_names, f[len(plant_names):], strict=False))
        new_plant = plant.replace(**{n: _perturbed(getattr(plant, n), x) for n, x in pf.items()
                                     if getattr(plant, n) != 0})
        new_gains = gains.replace(**{n: _perturbed(getattr(gains, n), x) for n, x in gf.items()})
        return new_plant, new_gains

    return factors.map(build)


#: name -> hypothesis settings keywords
PROFILES: dict[str, dict[str, Any]] = {
    "ci": {"derandomize": True, "deadline": None, "max_examples": 10, "print_blob": True,
           "database": None},
    "thorough": {"derandomize": False, "deadline": None, "max_examples": 200, "print_blob": True},
}


def register_profiles() -> None:
    """Register the hypothesis profiles ``ci`` and ``thorough`` of :data:`PROFILES` (idempotent).

    For scripts and notebooks; a test suite with its own profiles of these names need not call it.
    """
    from hypothesis import HealthCheck, settings

    for name, kwargs in PROFILES.items():
        settings.register_profile(name, suppress_health_check=[HealthCheck.too_slow, HealthCheck.large_base_example,
                                                               HealthCheck.data_too_large], **kwargs)


def draw_cases(count: int, profile: str = "ci", **kwargs: Any) -> list[Case]:
    """``count`` cases drawn by hypothesis from :func:`case_strategy` under a profile.

    With the ``ci`` profile the draw is derandomised (the same cases every time).  The
    cases are collected by running a property that always holds, so nothing shrinks.
    """
    from hypothesis import given, settings

    if count < 1:
        raise ValueError(f"--examples needs a positive count, got {count}")
    if profile not in PROFILES:
        raise ValueError(f"unknown hypothesis profile {profile!r}; known: {', '.join(PROFILES)}")
    from hypothesis import HealthCheck

    drawn: list[Case] = []
    options = {**PROFILES[profile], "max_examples": count, "database": None}

    # a settings object of its own: the named profiles of the caller's process are left alone
    @settings(suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large,
                                     HealthCheck.large_base_example], **options)
    @given(case_strategy(**kwargs))
    def collect(case: Case) -> None:
        if len(drawn) < count:
            drawn.append(case)

    collect()
    return drawn
