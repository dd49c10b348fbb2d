"""Tiny campaign specs for the tests (t_end 0.05 s, dz 0.1: a case takes milliseconds)."""

from __future__ import annotations

from pathlib import Path

from stabcheck.campaign.spec import CampaignSpec, parse_spec

TINY = {"kind": "validation", "batch": 3, "design": {"gains": "paper", "mode": "sharpened"},
        "draw": {"count": 14, "seed": 7}, "simulation": {"t_end": 0.05, "dz": 0.1}}


def tiny_spec(**changes: object) -> CampaignSpec:
    data = {k: (dict(v) if isinstance(v, dict) else v) for k, v in TINY.items()}
    for key, value in changes.items():
        table, _, name = key.partition("__")
        if name:
            data.setdefault(table, {})[name] = value  # type: ignore[index]
        else:
            data[table] = value
    return parse_spec(data)


def write_spec(path: Path, text: str) -> Path:
    path.write_text(text, encoding="utf-8")
    return path
