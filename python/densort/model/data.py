"""The files densort ships in ``densort/data``: URDF, drive, DH, scenario, gains, engine config
and network files (docs/model.md)."""

from __future__ import annotations

from importlib import resources
from pathlib import Path

__all__ = ["data_path"]


def data_path(name: str = "") -> Path:
    """Path of a file shipped in ``densort/data`` (URDF, drive and scenario files)."""
    return Path(str(resources.files("densort") / "data")) / name
