"""Optional dependencies: an import that needs a missing extra names it.

densort's base install (``pip install densort``) carries the model, the engine and
the client. The rest is in extras (pyproject.toml, README.md "Only the package"):
``design`` (cvxpy, clarabel, scipy: LMI design, identification), ``nn`` (torch),
``sweep`` (ray, pyarrow), ``viz`` (matplotlib, aiohttp, mcap, foxglove-sdk), ``all``.
``require(module, extra)`` imports ``module`` or raises ``MissingExtra``, whose
message says which ``pip install densort[EXTRA]`` brings it.

This module imports nothing from the package but ``errors``.
"""

from __future__ import annotations

import importlib
from types import ModuleType

from .errors import DensortError

__all__ = ["MissingExtra", "require"]


class MissingExtra(DensortError, ImportError):
    """An optional dependency is not installed; the message names the extra that installs it."""

    def __init__(self, module: str, extra: str, cause: str = ""):
        self.extra = extra
        why = f" ({cause})" if cause else ""
        super().__init__(
            f"{module} is not installed{why}: it comes with densort's '{extra}' extra: pip install 'densort[{extra}]'",
            name=module,
        )


def require(module: str, extra: str) -> ModuleType:
    """Import ``module`` (e.g. ``"torch"``), or raise MissingExtra naming ``extra`` (e.g. ``"nn"``).

    Only a missing ``module`` itself (or its own top-level package) becomes MissingExtra;
    an ImportError from inside an installed package propagates unchanged."""
    try:
        return importlib.import_module(module)
    except ModuleNotFoundError as e:
        top = module.split(".")[0]
        if e.name is None or e.name.split(".")[0] != top:
            raise
        raise MissingExtra(module, extra, str(e)) from e
