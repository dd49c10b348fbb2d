"""Report sections that draw on the proof audit, the simulator and the validation."""

from __future__ import annotations
