"""Scenario files: the plant, the controller's model of it, noise and payload
(docs/model.md); a name in densort's data/scenarios or a path."""

from __future__ import annotations

from pathlib import Path

from densort.errors import ConfigError
from densort.model.data import data_path

__all__ = ["scenario_path"]


def scenario_path(name_or_path: str) -> Path:
    """The scenario file: `name_or_path` if it is a YAML file, else data/scenarios/NAME.yaml.
    Raises ValueError naming the shipped scenarios when there is neither."""
    p = Path(name_or_path)
    if p.suffix in (".yaml", ".yml") and p.exists():
        return p
    q = data_path(f"scenarios/{name_or_path}.yaml")
    if not q.exists():
        raise ConfigError(
            f"unknown scenario '{name_or_path}' (no file {q}; give a path or one of "
            f"{sorted(x.stem for x in data_path('scenarios').glob('*.yaml'))})"
        )
    return q
