"""The code's large-scale shape (docs/architecture.md): no function longer than
80 lines, in C++ (cpp/src, cpp/apps, cpp/bindings; measured by universal-ctags'
end lines) or in the Python package (measured by Python's ast).

`_CPP_ALLOWED` and `_PY_ALLOWED` list the functions that were longer when the
limit was set. They only shrink: a new long function fails, and so does an
entry whose function has been cut down (so that the list is kept true)."""

from __future__ import annotations

import ast
import shutil
import subprocess
import textwrap
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
LIMIT = 80
CPP_DIRS = ("cpp/src", "cpp/apps", "cpp/bindings")
PY_PACKAGE = "python/densort"

# (path relative to the root, function name): longer than LIMIT when the limit was set (after the
# formatting commit in .git-blame-ignore-revs)
_CPP_ALLOWED = {
    ("cpp/bindings/bind_control.cpp", "bind_control"),
    ("cpp/bindings/bind_model.cpp", "bind_model"),
    ("cpp/bindings/bind_ident.cpp", "bind_ident"),
}
_PY_ALLOWED = {
    ("python/densort/study/thesis_exact.py", "_claims"),
    ("python/densort/nn/__init__.py", "train"),
    ("python/densort/ident/runs.py", "run_from_status"),
    ("python/densort/study/sweep_tune.py", "search"),
    ("python/densort/ident/excitation.py", "design_excitation"),
    ("python/densort/viz/dashboard.py", "take"),
    ("python/densort/ident/runs.py", "_on_stamps"),
    ("python/densort/study/thesis_figures.py", "_diagrams"),
    ("python/densort/viz/run_report.py", "write_html"),
    ("python/densort/ident/estimation.py", "estimate"),
    ("python/densort/nn/__init__.py", "_train_thesis_net"),
    ("python/densort/study/sweep.py", "load_spec"),
    ("python/densort/ident/processing.py", "process"),
    ("python/densort/link/export.py", "convert"),
}


def cpp_function_lengths(paths: list[Path]) -> dict[tuple[str, str], int]:
    """{(file, function): lines} of every C++ function definition, by universal-ctags."""
    ctags = shutil.which("ctags")
    assert ctags, "universal-ctags is needed (tools/setup installs it)"
    out = subprocess.run(
        [
            ctags,
            "--fields=+ne",
            "--kinds-C++=f",
            "--languages=C++",
            "--langmap=C++:+.hpp",
            "-x",
            "--_xformat=%F\t%N\t%n\t%{end}",
            *map(str, paths),
        ],
        check=True,
        capture_output=True,
        text=True,
    ).stdout
    lengths: dict[tuple[str, str], int] = {}
    for line in out.splitlines():
        path, name, start, end = line.split("\t")
        if end.isdigit():
            key = (path, name)
            lengths[key] = max(lengths.get(key, 0), int(end) - int(start) + 1)
    return lengths


def py_function_lengths(paths: list[Path]) -> dict[tuple[str, str], int]:
    """{(file, function): lines} of every Python function, by ast (decorators not counted)."""
    lengths: dict[tuple[str, str], int] = {}
    for p in paths:
        for node in ast.walk(ast.parse(p.read_text(), str(p))):
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
                key = (str(p), node.name)
                lengths[key] = max(lengths.get(key, 0), node.end_lineno - node.lineno + 1)
    return lengths


def _relative(lengths: dict[tuple[str, str], int]) -> dict[tuple[str, str], int]:
    return {(str(Path(f).resolve().relative_to(ROOT)), n): v for (f, n), v in lengths.items()}


def _check(lengths: dict[tuple[str, str], int], allowed: set[tuple[str, str]]) -> None:
    long = {k: v for k, v in lengths.items() if v > LIMIT}
    new = {k: v for k, v in long.items() if k not in allowed}
    assert not new, f"functions longer than {LIMIT} lines: split them: {sorted(new.items())}"
    fixed = sorted(k for k in allowed if lengths.get(k, 0) <= LIMIT)
    assert not fixed, f"no longer over {LIMIT} lines (or gone): remove them from the allowed list: {fixed}"


@pytest.mark.process
def test_no_cpp_function_is_longer_than_80_lines():
    files = sorted(p for d in CPP_DIRS for p in (ROOT / d).rglob("*") if p.suffix in (".cpp", ".hpp", ".h"))
    assert files
    _check(_relative(cpp_function_lengths(files)), _CPP_ALLOWED)


def test_no_python_function_is_longer_than_80_lines():
    files = sorted((ROOT / PY_PACKAGE).rglob("*.py"))
    assert files
    _check(_relative(py_function_lengths(files)), _PY_ALLOWED)


@pytest.mark.process
def test_the_length_checks_see_a_long_function(tmp_path):
    """Positive control: an 81-line function in each language is measured as 81 and refused."""
    body = "\n".join(f"  x += {i};" for i in range(78))
    cpp = tmp_path / "long.cpp"
    cpp.write_text(f"int long_one(int x) {{\n{body}\n  return x;\n}}\n")
    assert cpp_function_lengths([cpp]) == {(str(cpp), "long_one"): 81}
    py = tmp_path / "long.py"
    py.write_text(
        "def long_one(x):\n" + textwrap.indent("\n".join(f"x += {i}" for i in range(79)), "    ") + "\n    return x\n"
    )
    assert py_function_lengths([py]) == {(str(py), "long_one"): 81}
    with pytest.raises(AssertionError, match="longer than 80"):
        _check({("long.cpp", "long_one"): 81}, set())
    with pytest.raises(AssertionError, match="remove them"):
        _check({("long.cpp", "long_one"): 12}, {("long.cpp", "long_one")})
