"""One exception root (densort.errors): every exception class of the package is a
densort.DensortError and keeps the built-in base a caller would expect, and the package
raises no bare built-in error on purpose (an ast scan of every raise)."""

from __future__ import annotations

import ast
import builtins
import importlib
import inspect
import pkgutil
from pathlib import Path

import pytest

import densort
from densort import errors
from densort._compat import MOVED

PACKAGE = Path(__file__).resolve().parents[2] / "python" / "densort"

# class -> the built-in base it keeps (what `except` clauses written before the root still catch)
EXPECTED = {
    "densort.errors.DensortError": Exception,
    "densort.errors.ConfigError": ValueError,
    "densort.errors.MissingFileError": FileNotFoundError,
    "densort.errors.RunError": RuntimeError,
    "densort.errors.WaitTimeout": TimeoutError,
    "densort.errors.DriveError": RuntimeError,
    "densort.errors.AuthError": RuntimeError,
    "densort.errors.StateError": RuntimeError,
    "densort._extras.MissingExtra": ImportError,
    "densort.control.reasons.Refused": RuntimeError,
    "densort.link.client.EngineTimeout": TimeoutError,
    "densort.link.client.LcmUnavailable": OSError,
    "densort.link.auth.KeyFileError": RuntimeError,
    "densort.design.lmi.GainsError": ValueError,
    "densort.design.lmi.CertificateError": ValueError,
    "densort.ident.parameters.IdentError": ValueError,
    "densort.study.sweep.SpecError": ValueError,
}
# built-ins a raise may still name: protocol errors of the language or a library, not densort's own
ALLOWED_BUILTINS = {"TypeError", "AttributeError", "SystemExit", "KeyboardInterrupt", "StopIteration"}
BUILTIN_ERRORS = {n for n, v in vars(builtins).items() if isinstance(v, type) and issubclass(v, BaseException)}


def _package_modules():
    for m in pkgutil.walk_packages(densort.__path__, "densort."):
        if m.name in MOVED:
            continue  # the old paths' shims: they warn, and are the new modules
        if m.name in ("densort.cli.__main__", "densort.lcmtypes") or m.name.startswith("densort.lcmtypes."):
            continue
        yield importlib.import_module(m.name)


def test_every_exception_class_is_a_densort_error_with_its_builtin_base():
    found = {}
    for mod in _package_modules():
        for name, obj in vars(mod).items():
            if inspect.isclass(obj) and issubclass(obj, BaseException) and obj.__module__ == mod.__name__:
                found[f"{mod.__name__}.{name}"] = obj
    assert set(found) == set(EXPECTED), set(found) ^ set(EXPECTED)
    for name, cls in found.items():
        assert issubclass(cls, densort.DensortError), name
        assert issubclass(cls, EXPECTED[name]), (name, EXPECTED[name])
    assert densort.DensortError is errors.DensortError and densort.ConfigError is errors.ConfigError
    assert issubclass(densort.Refused, densort.DensortError) and issubclass(densort.EngineTimeout, TimeoutError)


def _bare_raises(path: Path):
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Raise) and node.exc is not None:
            exc = node.exc.func if isinstance(node.exc, ast.Call) else node.exc
            if isinstance(exc, ast.Name) and exc.id in BUILTIN_ERRORS and exc.id not in ALLOWED_BUILTINS:
                yield f"{path.relative_to(PACKAGE.parent)}:{node.lineno} raises {exc.id}"


def test_the_package_raises_no_bare_builtin_error():
    bad = [b for p in sorted(PACKAGE.rglob("*.py")) for b in _bare_raises(p)]
    assert not bad, "raise a densort.errors class (or one derived from it) instead:\n" + "\n".join(bad)


def test_the_raise_scan_sees_a_bare_builtin(tmp_path):
    """Positive control: a bare ValueError is found, a ConfigError and a TypeError are not."""
    p = tmp_path / "densort" / "m.py"
    p.parent.mkdir()
    p.write_text(
        "def f(x):\n    if x:\n        raise ValueError('no')\n    raise ConfigError('no')\n\n"
        "def g():\n    raise TypeError(g)\n"
    )
    global PACKAGE
    saved, PACKAGE = PACKAGE, p.parent
    try:
        assert list(_bare_raises(p)) == ["densort/m.py:3 raises ValueError"]
    finally:
        PACKAGE = saved


def test_errors_imports_nothing_of_the_package():
    tree = ast.parse((PACKAGE / "errors.py").read_text())
    imports = [n for n in ast.walk(tree) if isinstance(n, (ast.Import, ast.ImportFrom))]
    assert all(isinstance(n, ast.ImportFrom) and n.module == "__future__" for n in imports), imports


@pytest.mark.parametrize(
    "call", [lambda: densort.sim.scenario_path("no_such_scenario"), lambda: densort.Engine("no/such/config.yaml")]
)
def test_a_bad_input_is_a_densort_error_and_still_its_builtin(call):
    import densort.sim

    with pytest.raises(densort.DensortError) as e:
        call()
    assert isinstance(e.value, (ValueError, FileNotFoundError))  # what callers caught before the root
