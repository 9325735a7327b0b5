"""densort's exceptions: one root, ``DensortError``.

Every error densort raises on purpose derives from ``DensortError``, so that
``except densort.DensortError`` catches what densort means and nothing else. Each
also keeps the built-in base a caller would expect (a bad file or argument is
still a ``ValueError``, a timeout a ``TimeoutError``). The C++ library's root is
``densort::Error`` (densort/error.hpp); the bindings raise these classes for it.

This module imports nothing from the package: the C++ extension imports it while
it initialises.
"""

from __future__ import annotations

__all__ = [
    "AuthError",
    "ConfigError",
    "DensortError",
    "DriveError",
    "MissingFileError",
    "RunError",
    "StateError",
    "WaitTimeout",
]


class DensortError(Exception):
    """The root of every exception densort raises on purpose."""


class ConfigError(DensortError, ValueError):
    """A bad file, field or argument: the message names the file and the field, and what was expected."""


class MissingFileError(DensortError, FileNotFoundError):
    """A file densort was given or looks for is not there: the message names it (and where it looked)."""


class RunError(DensortError, RuntimeError):
    """A run or a tool that failed: the simulated plant faulted, a program exited, an extra is not installed."""


class WaitTimeout(DensortError, TimeoutError):
    """What was waited for did not happen in time: the message says what, and how long."""


class DriveError(DensortError, RuntimeError):
    """A drive that cannot be reached, set up or driven (densort::DriveError): its link, or the controller's
    refusal of the set-up sequence; the message names the peer."""


class AuthError(DensortError, RuntimeError):
    """A key file that cannot be read or made, or a refused authority (densort::AuthError; docs/engine.md)."""


class StateError(DensortError, RuntimeError):
    """A call in the wrong state (densort::StateError): a loop started twice, an engine used after close."""
