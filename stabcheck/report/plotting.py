"""How the package's figures are drawn and written: matplotlib on the Agg backend, saved atomically, closed.

Every renderer of ``stabcheck`` takes ``pyplot`` from here and writes with :func:`save_and_close`
(:func:`stabcheck.files.save_figure`, then ``plt.close``).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from stabcheck.files import save_figure

__all__ = ["pyplot", "save_and_close"]


def pyplot() -> Any:
    """``matplotlib.pyplot`` with the Agg backend."""
    import matplotlib  # deferred on purpose: the results are usable without a plotting backend

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def save_and_close(fig: Any, path: str | Path, dpi: int = 120) -> Path:
    """Write ``fig`` to ``path`` (laid out tight, atomically) and close it; returns the path written."""
    written = save_figure(fig, path, dpi=dpi)
    pyplot().close(fig)
    return written
