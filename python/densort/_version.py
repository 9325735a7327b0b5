"""densort's version: the installed distribution's, whose one source is pyproject.toml (CMake reads it too)."""

from importlib import metadata as _metadata

__version__ = _metadata.version("densort")
