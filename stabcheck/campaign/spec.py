"""A campaign's specification: what to compute, for which design, how many cases, with which simulator settings.

A spec is a TOML file read strictly (:func:`load_spec`): every table and key is known,
every value has its type and range, and an error names the key and what is allowed
(:class:`SpecError`).  Format::

    kind = "validation"        # validation | perturbation | gain-map | falsification
    batch = 16                 # cases per task (one ensemble call); a performance knob only

    [design]
    gains = "paper"            # a preset, or a gains TOML file (relative to the spec's folder)
    mode = "sharpened"         # condition set: paper | corrected | sharpened
    objective = "decay-rate"   # which certified optimum is the auxiliary point
    set = { k1 = 1.5 }         # overrides, as --set NAME=VALUE

    [draw]                     # validation, perturbation: cases; falsification: searches
    count = 1000
    seed = 0
    margin = 0.05              # drawn p(z,0) stays (1 - margin) B inside the constraint
    velocity_scale = 0.1       # [m/s]

    [simulation]               # the simulator's settings (RunSettings)
    loop = "continuous"        # "continuous" (default: the continuous-time loop) or "sampled" (the digital one)
    t_end = 20.0
    dt = 1e-4
    dz = 0.05
    store_every = 10
    controller_uses_d = false
    pddot_estimate = "model"   # model | difference
    # omega_x = 1.0            # Nussbaum gain (default: the design's)

    [perturbation]             # kind = "perturbation": each member a perturbed design
    spread = { k1 = 0.1, T = 0.05 }   # relative half-width of a uniform perturbation per parameter
    case = "paper"             # "paper" (Section IV's initial state) or "drawn" (the draw's case i)

    [map]                      # kind = "gain-map": the certified verdict and a simulation per point
    x = "k1"
    x_range = "0.5:3:8"        # START:STOP:COUNT, inclusive
    y = "k2"                   # optional (a 1-D map without it)
    y_range = "1:10:8"
    case = "paper"

    [falsification]            # kind = "falsification": [draw] count searches, seeds seed, seed+1, ...
    budget = 200               # simulations per search
    optimiser = "dual-annealing"
    targets = ["(54)"]         # optional: the checks the search minimises

The *identity* of a spec (:meth:`CampaignSpec.identity`) is everything that decides a
case's result: the resolved design (its exact values, not the file name it came from),
the mode, the point objective, the draw's seed and scales, the simulator settings and the
kind's table.  ``draw.count`` and ``batch`` are not part of it: a campaign can be extended
(draws are prefixes of each other, :mod:`stabcheck.validation.draw`) and rebatched on
resume without a case changing.  A store refuses a spec of another identity
(:mod:`stabcheck.campaign.store`).
"""

from __future__ import annotations

import hashlib
import json
import math
import tomllib
from collections.abc import Mapping
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

from stabcheck.model.conditions import MODES
from stabcheck.model.params import Design, ParameterError, resolve_design
from stabcheck.search.scan import SWEEPABLE
from stabcheck.search.sweep import parse_range
from stabcheck.validation.checks import CHECK_NAMES
from stabcheck.validation.falsify import DEFAULT_OPTIMISER, OPTIMISERS
from stabcheck.validation.simulation import LOOPS, RunSettings

__all__ = ["KINDS", "OBJECTIVES", "SpecError", "DesignSpec", "DrawSpec", "PerturbationSpec", "MapSpec",
           "FalsificationSpec", "CampaignSpec", "load_spec", "parse_spec", "DEFAULT_BATCH_SIZE", "MAX_COUNT"]

KINDS = ("validation", "perturbation", "gain-map", "falsification")
OBJECTIVES = ("decay-rate", "feasibility", "bound")
CASE_CHOICES = ("paper", "drawn")
#: cases per task unless the spec says otherwise
DEFAULT_BATCH_SIZE = 16
#: the largest campaign a spec may ask for (case ids are 10 digits)
MAX_COUNT = 10 ** 9


class SpecError(ParameterError):
    """A malformed campaign spec: names the key (``[table] key``) and what it allows."""


# --- strict reading helpers -----------------------------------------------------------------
def _table(data: Mapping[str, Any], name: str, allowed: tuple[str, ...], required: bool = False
           ) -> dict[str, Any]:
    value = data.get(name)
    if value is None:
        if required:
            raise SpecError(f"[{name}] is missing; it takes {', '.join(allowed)}")
        return {}
    if not isinstance(value, dict):
        raise SpecError(f"[{name}] must be a table, got {type(value).__name__} {value!r}")
    unknown = sorted(set(value) - set(allowed))
    if unknown:
        raise SpecError(f"[{name}]: unknown key {unknown[0]!r}; allowed: {', '.join(allowed)}")
    return dict(value)


def _number(where: str, value: Any, *, positive: bool = False, nonnegative: bool = False,
            lower: float | None = None, upper: float | None = None) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise SpecError(f"{where} must be a number, got {type(value).__name__} {value!r}"
                        + (" (write it without quotes)" if isinstance(value, str) else ""))
    x = float(value)
    if not math.isfinite(x):
        raise SpecError(f"{where} must be finite, got {value!r}")
    if positive and not x > 0:
        raise SpecError(f"{where} must be > 0, got {value!r}")
    if nonnegative and not x >= 0:
        raise SpecError(f"{where} must be >= 0, got {value!r}")
    if (lower is not None and x <= lower) or (upper is not None and x >= upper):
        raise SpecError(f"{where} must lie in ({lower:g}, {upper:g}), got {value!r}")
    return x


def _integer(where: str, value: Any, low: int, high: int) -> int:
    if isinstance(value, bool) or not isinstance(value, int):
        raise SpecError(f"{where} must be an integer in [{low}, {high}], got {type(value).__name__} {value!r}")
    if not low <= value <= high:
        raise SpecError(f"{where} must be an integer in [{low}, {high}], got {value}")
    return int(value)


def _choice(where: str, value: Any, allowed: tuple[str, ...]) -> str:
    if not isinstance(value, str) or value not in allowed:
        raise SpecError(f"{where} must be one of {', '.join(repr(a) for a in allowed)}, got {value!r}")
    return value


def _string(where: str, value: Any) -> str:
    if not isinstance(value, str) or not value.strip():
        raise SpecError(f"{where} must be a non-empty string, got {value!r}")
    return value


# --- the tables -------------------------------------------------------------------------------
@dataclass(frozen=True)
class DesignSpec:
    """``[design]``: the gains (preset or file), overrides, the condition set and the point objective."""

    gains: str = "paper"
    mode: str = "paper"
    objective: str = "decay-rate"
    overrides: tuple[tuple[str, str], ...] = ()

    def __post_init__(self) -> None:
        _choice("[design] mode", self.mode, MODES)
        _choice("[design] objective", self.objective, OBJECTIVES)

    def resolve(self) -> Design:
        """The design: the gains with the overrides applied (a bad name or value is a :class:`SpecError`)."""
        try:
            design, aux = resolve_design(self.gains, dict(self.overrides))
        except ParameterError as exc:
            raise SpecError(f"[design]: {exc}") from None
        if aux:
            raise SpecError(f"[design] set: {', '.join(sorted(aux))} are auxiliary parameters; a campaign uses the "
                            "certified optimum of [design] objective")
        return design


@dataclass(frozen=True)
class DrawSpec:
    """``[draw]``: how many cases (or searches), the seed, and the scales of a drawn case."""

    count: int = 100
    seed: int = 0
    margin: float = 0.05
    velocity_scale: float = 0.1

    def __post_init__(self) -> None:
        _integer("[draw] count", self.count, 1, MAX_COUNT)
        _integer("[draw] seed", self.seed, 0, 2 ** 63 - 1)
        _number("[draw] margin", self.margin, lower=0.0, upper=1.0)
        _number("[draw] velocity_scale", self.velocity_scale, nonnegative=True)


@dataclass(frozen=True)
class PerturbationSpec:
    """``[perturbation]``: relative half-widths of uniform design perturbations, and the initial state."""

    spread: tuple[tuple[str, float], ...] = ()
    case: str = "paper"

    def __post_init__(self) -> None:
        if not self.spread:
            raise SpecError("[perturbation] spread must name at least one parameter, e.g. { k1 = 0.1 }")
        for name, value in self.spread:
            if name not in SWEEPABLE:
                raise SpecError(f"[perturbation] spread: unknown parameter {name!r}; known: {', '.join(SWEEPABLE)}")
            if not 0.0 < value < 1.0:
                raise SpecError(f"[perturbation] spread.{name} must lie in (0, 1) (a relative half-width), "
                                f"got {value!r}")
        _choice("[perturbation] case", self.case, CASE_CHOICES)


@dataclass(frozen=True)
class MapSpec:
    """``[map]``: one or two swept parameters with START:STOP:COUNT ranges, and the initial state."""

    x: str
    x_range: str
    y: str | None = None
    y_range: str | None = None
    case: str = "paper"

    def __post_init__(self) -> None:
        for key in ("x", "y"):
            name = getattr(self, key)
            if name is not None and name not in SWEEPABLE:
                raise SpecError(f"[map] {key}: {name!r} cannot be swept; choose one of {', '.join(SWEEPABLE)}")
        if (self.y is None) != (self.y_range is None):
            raise SpecError("[map] y and y_range go together: give both or neither")
        if self.y is not None and self.y == self.x:
            raise SpecError("[map] x and y must be different parameters")
        for key in ("x_range", "y_range"):
            text = getattr(self, key)
            if text is not None:
                self._values(key, text)
        _choice("[map] case", self.case, CASE_CHOICES)

    @staticmethod
    def _values(key: str, text: str) -> list[float]:
        try:
            return [float(v) for v in parse_range(text)]
        except (ValueError, TypeError) as exc:
            raise SpecError(f"[map] {key}: {exc}") from None

    def axes(self) -> tuple[list[float], list[float] | None]:
        xs = self._values("x_range", self.x_range)
        ys = None if self.y_range is None else self._values("y_range", self.y_range)
        return xs, ys

    def points(self) -> int:
        xs, ys = self.axes()
        return len(xs) * (1 if ys is None else len(ys))


@dataclass(frozen=True)
class FalsificationSpec:
    """``[falsification]``: the simulations per search, the optimiser, the checks minimised."""

    budget: int = 200
    optimiser: str = DEFAULT_OPTIMISER
    targets: tuple[str, ...] = ()

    def __post_init__(self) -> None:
        _integer("[falsification] budget", self.budget, 1, 10 ** 7)
        _choice("[falsification] optimiser", self.optimiser, OPTIMISERS)
        for t in self.targets:
            _choice("[falsification] targets", t, CHECK_NAMES)


@dataclass(frozen=True)
class CampaignSpec:
    """A whole campaign (see the module docstring); ``base`` is the folder relative gains paths start from."""

    kind: str
    design: DesignSpec
    draw: DrawSpec
    simulation: RunSettings
    batch: int = DEFAULT_BATCH_SIZE
    perturbation: PerturbationSpec | None = None
    map: MapSpec | None = None
    falsification: FalsificationSpec | None = None
    base: str = field(default=".", compare=False)

    def __post_init__(self) -> None:
        _choice("kind", self.kind, KINDS)
        _integer("batch", self.batch, 1, 100_000)
        needed = {"perturbation": "perturbation", "gain-map": "map", "falsification": "falsification"}
        for kind, table in needed.items():
            present = getattr(self, table) is not None
            if self.kind == kind and not present:
                raise SpecError(f"kind = {kind!r} needs a [{table}] table")
            if self.kind != kind and present:
                raise SpecError(f"[{table}] belongs to kind = {kind!r}, but kind = {self.kind!r}")

    @property
    def count(self) -> int:
        """How many cases: the map's points, else ``[draw] count``."""
        return self.map.points() if self.map is not None else self.draw.count

    def with_count(self, count: int) -> CampaignSpec:
        """The same campaign with another ``[draw] count`` (extending a campaign keeps its identity)."""
        if self.kind == "gain-map":
            raise SpecError("--count: a gain map's count is its number of points (set by [map])")
        return replace(self, draw=replace(self.draw, count=count))

    def with_overrides(self, overrides: Mapping[str, str]) -> CampaignSpec:
        """``--set`` overrides on top of ``[design] set`` (the command line wins)."""
        merged = dict(self.design.overrides)
        merged.update(overrides)
        return replace(self, design=replace(self.design, overrides=tuple(sorted(merged.items()))))

    def gains_path(self) -> str:
        g = self.design.gains
        if g.endswith(".toml") and not Path(g).is_absolute():
            return str(Path(self.base) / g)
        return g

    def resolved_design(self) -> Design:
        return replace(self.design, gains=self.gains_path()).resolve()

    def to_dict(self) -> dict[str, Any]:
        """The spec as written (JSON-ready; the manifest records it)."""
        out: dict[str, Any] = {
            "kind": self.kind, "batch": self.batch,
            "design": {"gains": self.design.gains, "mode": self.design.mode, "objective": self.design.objective,
                       "set": dict(self.design.overrides)},
            "draw": dict(self.draw.__dict__),
            "simulation": {k: v for k, v in self.simulation.to_dict().items() if v is not None},
        }
        if self.perturbation is not None:
            out["perturbation"] = {"spread": dict(self.perturbation.spread), "case": self.perturbation.case}
        if self.map is not None:
            out["map"] = {k: v for k, v in self.map.__dict__.items() if v is not None}
        if self.falsification is not None:
            out["falsification"] = {"budget": self.falsification.budget,
                                    "optimiser": self.falsification.optimiser,
                                    "targets": list(self.falsification.targets)}
        return out

    def identity(self, design: Design | None = None) -> dict[str, Any]:
        """What decides every case's result (module docstring): the spec without count and batch, the
        gains replaced by the resolved design's exact values."""
        d = self.resolved_design() if design is None else design
        out = self.to_dict()
        out.pop("batch")
        out["draw"].pop("count")
        if self.kind == "gain-map":
            out.pop("draw")
        out["design"] = {"mode": self.design.mode, "objective": self.design.objective,
                         "plant": {k: str(v) for k, v in d.plant.as_fractions().items()},
                         "gains": {k: str(v) for k, v in d.gains.as_fractions().items()}}
        return out

    def identity_hash(self, design: Design | None = None) -> str:
        """sha256 of the canonical JSON of :meth:`identity`, first 16 hex digits."""
        text = json.dumps(self.identity(design), sort_keys=True, separators=(",", ":"))
        return hashlib.sha256(text.encode()).hexdigest()[:16]


def _simulation(table: dict[str, Any]) -> RunSettings:
    loop = table.pop("loop", "continuous")
    _choice("[simulation] loop", loop, LOOPS)
    kwargs: dict[str, Any] = {"loop": loop}
    for key in ("t_end", "dt", "dz"):
        if key in table:
            kwargs[key] = _number(f"[simulation] {key}", table[key], positive=True)
    if "store_every" in table:
        kwargs["store_every"] = _integer("[simulation] store_every", table["store_every"], 1, 10 ** 6)
    if "omega_x" in table:
        kwargs["omega_x"] = _number("[simulation] omega_x", table["omega_x"], positive=True)
    if "controller_uses_d" in table:
        if not isinstance(table["controller_uses_d"], bool):
            raise SpecError(f"[simulation] controller_uses_d must be true or false, got {table['controller_uses_d']!r}")
        kwargs["controller_uses_d"] = table["controller_uses_d"]
    if "pddot_estimate" in table:
        kwargs["pddot_estimate"] = _choice("[simulation] pddot_estimate", table["pddot_estimate"],
                                           ("model", "difference"))
    try:
        return RunSettings(**kwargs)
    except ValueError as exc:
        raise SpecError(f"[simulation]: {exc}".replace("RunSettings.", "")) from None


def parse_spec(data: Mapping[str, Any], base: str | Path = ".") -> CampaignSpec:
    """A :class:`CampaignSpec` from parsed TOML (``base``: the folder of the spec file)."""
    top = ("kind", "batch", "design", "draw", "simulation", "perturbation", "map", "falsification")
    unknown = sorted(set(data) - set(top))
    if unknown:
        raise SpecError(f"unknown top-level key {unknown[0]!r}; allowed: {', '.join(top)}")
    if "kind" not in data:
        raise SpecError(f"kind is missing; it is one of {', '.join(KINDS)}")
    kind = _choice("kind", data["kind"], KINDS)
    batch = _integer("batch", data.get("batch", DEFAULT_BATCH_SIZE), 1, 100_000)
    d = _table(data, "design", ("gains", "mode", "objective", "set"))
    overrides = d.get("set", {})
    if not isinstance(overrides, dict):
        raise SpecError(f"[design] set must be a table of NAME = value, got {overrides!r}")
    for name, value in overrides.items():
        if isinstance(value, bool) or not isinstance(value, int | float | str):
            raise SpecError(f"[design] set.{name} must be a number, got {value!r}")
    design = DesignSpec(gains=_string("[design] gains", d.get("gains", "paper")),
                        mode=d.get("mode", "paper"), objective=d.get("objective", "decay-rate"),
                        overrides=tuple(sorted((str(k), str(v)) for k, v in overrides.items())))
    r = _table(data, "draw", ("count", "seed", "margin", "velocity_scale"))
    draw = DrawSpec(count=r.get("count", 100), seed=r.get("seed", 0),
                    margin=_number("[draw] margin", r.get("margin", 0.05), lower=0.0, upper=1.0),
                    velocity_scale=_number("[draw] velocity_scale", r.get("velocity_scale", 0.1), nonnegative=True))
    simulation = _simulation(_table(data, "simulation", ("loop", "t_end", "dt", "dz", "store_every", "omega_x",
                                                         "controller_uses_d", "pddot_estimate")))
    perturbation = None
    if "perturbation" in data:
        p = _table(data, "perturbation", ("spread", "case"))
        spread = p.get("spread", {})
        if not isinstance(spread, dict):
            raise SpecError(f"[perturbation] spread must be a table of NAME = relative half-width, got {spread!r}")
        perturbation = PerturbationSpec(
            tuple(sorted((str(k), _number(f"[perturbation] spread.{k}", v)) for k, v in spread.items())),
            p.get("case", "paper"))
    gain_map = None
    if "map" in data:
        m = _table(data, "map", ("x", "x_range", "y", "y_range", "case"))
        for key in ("x", "x_range"):
            if key not in m:
                raise SpecError(f"[map] {key} is missing")
        gain_map = MapSpec(_string("[map] x", m["x"]), _string("[map] x_range", m["x_range"]),
                           None if "y" not in m else _string("[map] y", m["y"]),
                           None if "y_range" not in m else _string("[map] y_range", m["y_range"]),
                           m.get("case", "paper"))
    falsification = None
    if "falsification" in data:
        f = _table(data, "falsification", ("budget", "optimiser", "targets"))
        targets = f.get("targets", [])
        if not isinstance(targets, list):
            raise SpecError(f"[falsification] targets must be a list of check names, got {targets!r}")
        falsification = FalsificationSpec(f.get("budget", 200), f.get("optimiser", DEFAULT_OPTIMISER),
                                          tuple(targets))
    return CampaignSpec(kind, design, draw, simulation, batch, perturbation, gain_map, falsification, str(base))


def load_spec(path: str | Path) -> CampaignSpec:
    """Read and check a spec file (module docstring); every problem is a :class:`SpecError` naming the file."""
    p = Path(path)
    if not p.is_file():
        raise SpecError(f"{str(path)!r}: no such spec file")
    try:
        data = tomllib.loads(p.read_text(encoding="utf-8"))
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise SpecError(f"{p.name}: not valid TOML: {exc}") from None
    try:
        return parse_spec(data, p.parent)
    except SpecError as exc:
        raise SpecError(f"{p.name}: {exc}") from None
