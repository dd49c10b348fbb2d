"""Hypothesis strategies for cases and design perturbations, and the hypothesis profiles (one place).

The strategies draw the flat case vector of :mod:`stabcheck.validation.cases` and build
cases with :meth:`~stabcheck.validation.cases.Case.from_vector`, so a case hypothesis
draws is a case the search and the reproducible draw can reach, and vice versa.

The profiles ``ci`` (derandomised, no deadline, no example database: reproducible in
one checkout) and ``thorough`` (randomised, ten times the examples) are defined here
only; ``tests/conftest.py`` registers them with :func:`register_profiles`.  The
package's own draw of cases (``validate --examples``) does not use hypothesis at all
(:mod:`stabcheck.validation.draw`): hypothesis mixes literal constants of the
non-installed modules it finds into its generation, which makes a derandomised draw
depend on the install layout and writes a ``.hypothesis`` folder into the working
directory.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from fractions import Fraction
from typing import Any

from hypothesis import HealthCheck, settings
from hypothesis import strategies as st

from stabcheck.model.params import GAIN_FIELDS, PLANT_FIELDS, Gains, Plant
from stabcheck.validation.cases import (
    DEFAULT_MARGIN,
    DEFAULT_VELOCITY_SCALE,
    SHAPE_MODES,
    VECTOR_BOUNDS,
    VECTOR_NAMES,
    Case,
    DisturbanceSpec,
    Shape,
)

__all__ = ["PROFILES", "register_profiles", "ignore_local_constants", "shape_strategy", "velocity_strategy",
           "disturbance_strategy",
           "case_strategy", "cases_strategy", "design_strategy"]

#: the health checks every profile suppresses (a case is a large example by design; runs are slow)
SUPPRESSED = (HealthCheck.too_slow, HealthCheck.large_base_example, HealthCheck.data_too_large)

#: name -> hypothesis settings keywords
PROFILES: dict[str, dict[str, Any]] = {
    "ci": {"derandomize": True, "deadline": None, "max_examples": 25, "print_blob": True, "database": None},
    "thorough": {"derandomize": False, "deadline": None, "max_examples": 250, "print_blob": True},
}


def register_profiles() -> None:
    """Register the hypothesis profiles ``ci`` and ``thorough`` of :data:`PROFILES` (idempotent)."""
    for name, kwargs in PROFILES.items():
        settings.register_profile(name, suppress_health_check=list(SUPPRESSED), **kwargs)


def ignore_local_constants() -> bool:
    """Make hypothesis's generation independent of which local modules are imported.

    Hypothesis mixes literal constants of every imported non-installed module into its
    generation (and caches them under ``.hypothesis/constants``), so a derandomised example
    changes when any module is added, renamed or imported by an earlier test.  This replaces
    that pool with an empty one (hypothesis's built-in constants stay).  It reaches into
    ``hypothesis.internal``: where that is absent, nothing is changed and False is returned.
    """
    try:
        from hypothesis.internal.conjecture import providers  # deferred: internal, optional
    except ImportError:  # pragma: no cover
        return False
    empty = getattr(providers, "_local_constants", None)
    if empty is None or not hasattr(providers, "_get_local_constants"):
        return False
    frozen = type(empty)()
    providers._get_local_constants = lambda: frozen
    return True


def _floats(lo: float, hi: float) -> Any:
    return st.floats(min_value=lo, max_value=hi, allow_nan=False, allow_infinity=False)


def shape_strategy(max_amplitude: float = 1.0) -> Any:
    """Shapes (a ramp plus SHAPE_MODES clamped-free sine modes) with amplitude in [0, max_amplitude]."""
    return st.builds(Shape, _floats(0.0, max_amplitude), _floats(-1.0, 1.0),
                     st.tuples(*(_floats(-1.0, 1.0) for _ in range(SHAPE_MODES))))


def velocity_strategy(max_amplitude: float = 1.0) -> Any:
    """Initial-velocity shapes (same family; scaled by the case's velocity_scale)."""
    return shape_strategy(max_amplitude)


def disturbance_strategy(kinds: Sequence[str] = ("sines", "step", "noise")) -> Any:
    """Disturbances with |d| <= D: sums of two sines, a step, seeded noise, or a mixture."""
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
    parts = []
    for name, (lo, hi) in zip(VECTOR_NAMES, VECTOR_BOUNDS, strict=True):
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
    if not 0.0 <= relative < 1.0:
        raise ValueError(f"relative = {relative!r} must lie in [0, 1)")
    plant_names = [n for n in PLANT_FIELDS if n not in fixed]
    gain_names = [n for n in GAIN_FIELDS if n not in fixed]
    factors = st.tuples(*(_floats(1.0 - relative, 1.0 + relative) for _ in plant_names + gain_names))

    def build(f: tuple[float, ...]) -> tuple[Plant, Gains]:
        pf = dict(zip(plant_names, f[:len(plant_names)], strict=True))
        gf = dict(zip(gain_names, f[len(plant_names):], strict=True))
        new_plant = plant.replace(**{n: _perturbed(getattr(plant, n), x) for n, x in pf.items()
                                     if getattr(plant, n) != 0})
        new_gains = gains.replace(**{n: _perturbed(getattr(gains, n), x) for n, x in gf.items()})
        return new_plant, new_gains

    return factors.map(build)
