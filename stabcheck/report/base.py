"""What every report section shares: the run's settings, the section record, table and number formatting."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from stabcheck.model.params import Design


@dataclass(frozen=True)
class ReportSettings:
    """What the run computes: ``quick`` shortens horizons and samples, never drops a section."""

    out: Path
    quick: bool = False
    command: str = "python -m stabcheck report --out docs/"

    @property
    def figures(self) -> Path:
        return self.out / "figures"

    # sizes
    @property
    def k1_samples(self) -> int:
        return 25 if self.quick else 100

    @property
    def map_shape(self) -> tuple[int, int]:
        return (12, 8) if self.quick else (60, 40)

    @property
    def t_end(self) -> float:
        return 2.0 if self.quick else 20.0

    @property
    def search_evaluations(self) -> int:
        return 6 if self.quick else 60

    @property
    def design_budget(self) -> int:
        """Evaluations of the co-design search (``python -m stabcheck design --budget``)."""
        return 8 if self.quick else 120

    @property
    def examples(self) -> int:
        return 3 if self.quick else 50


@dataclass
class Section:
    title: str
    body: str
    numbers: dict[str, Any] = field(default_factory=dict)
    figures: list[str] = field(default_factory=list)


@dataclass
class Context:
    settings: ReportSettings
    design: Design
    progress: Callable[[str], None]
    results: dict[str, Any] = field(default_factory=dict)


def _fmt(x: Any, digits: int = 6) -> str:
    if x is None:
        return "—"
    if isinstance(x, bool):
        return "yes" if x else "no"
    try:
        return f"{float(x):.{digits}g}"
    except (TypeError, ValueError):
        return str(x)


def _cell(value: Any) -> str:
    """A markdown table cell: pipes escaped (once), no line breaks."""
    return str(value).replace("\\|", "|").replace("|", "\\|").replace("\n", " ")


def _table(header: list[str], rows: list[list[Any]]) -> str:
    lines = ["| " + " | ".join(_cell(h) for h in header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(_cell(c) for c in row) + " |" for row in rows]
    return "\n".join(lines)
