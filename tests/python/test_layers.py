"""The package's layers (docs/architecture.md, "Modules"): every import in python/densort,
at the top of a module and inside its functions alike, goes to the module's own layer
or a lower one, and no modules import each other in a circle.

Measured from the source by Python's ast, so an import hidden in a function counts as
much as one at the top. Positive controls show that an upward import and a cycle fail."""

from __future__ import annotations

import ast
from pathlib import Path
from typing import Dict, Iterator, List, Optional, Set, Tuple

import pytest

from densort._compat import MOVED

ROOT = Path(__file__).resolve().parents[2]
PACKAGE = ROOT / "python" / "densort"

# The layers, lowest first. A module may import its own layer and the layers before it,
# never one after it. The first entry that a module's dotted name starts with is its layer.
LAYERS: Tuple[Tuple[str, Tuple[str, ...]], ...] = (
    # the bound C++ library, the generated LCM types, the exception root, and the helpers every layer uses
    (
        "foundation",
        (
            "densort._core",
            "densort.lcmtypes",
            "densort.errors",
            "densort._version",
            "densort._figures",
            "densort._extras",
        ),
    ),
    ("model", ("densort.model",)),  # robots, the data path, the kinematic chain
    ("control", ("densort.control",)),  # laws, states and reasons, gains, set-point schedules
    ("sim", ("densort.sim",)),  # the engine in-process, scenarios, the lock-step simulation, metrics
    ("link", ("densort.link",)),  # the engine process over LCM: client, key, tools, logs, export
    ("design", ("densort.design",)),  # LMI design and certificates, the loop's Lyapunov check
    ("ident", ("densort.ident",)),  # identification: excitation, runs, processing, estimation, report
    ("nn", ("densort.nn",)),  # neural inverse dynamics: data, training, export
    ("study", ("densort.study",)),  # the dissertation's experiments, exact runs, figures, sweeps
    ("viz", ("densort.viz",)),  # figures from logs, dashboard, run and model reports
    ("cli", ("densort.cli",)),  # the one verb table (argparse only here)
    # the package's face (densort/__init__.py) and the old paths kept one release (densort._compat):
    # these names exactly, not what starts with them
    ("facade", ("densort", "densort._compat", *MOVED)),
)
FACADE = len(LAYERS) - 1


def layer_of(module: str) -> Optional[int]:
    """The index in LAYERS of a densort module's layer (None: not densort's)."""
    for i, (_, prefixes) in enumerate(LAYERS):
        for p in prefixes:
            if module == p or (i != FACADE and module.startswith(p + ".")):
                return i
    return None


def module_name(path: Path, package: Path) -> str:
    rel = path.relative_to(package.parent).with_suffix("")
    parts = list(rel.parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def _resolve(module: str, is_package: bool, level: int, target: Optional[str]) -> str:
    """The absolute name of a relative import `from ..target import x` in `module`."""
    base = module.split(".") if is_package else module.split(".")[:-1]
    if level > 1:
        base = base[: len(base) - (level - 1)]
    return ".".join(base + ([target] if target else []))


def imports_of(path: Path, package: Path, known: Set[str]) -> Iterator[Tuple[str, int]]:
    """(imported densort module, line) for every import statement anywhere in the file:
    ``from a.b import c`` names the module a.b.c where that is a module, else a.b."""
    me = module_name(path, package)
    is_package = path.name == "__init__.py"
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            for a in node.names:
                yield a.name, node.lineno
        elif isinstance(node, ast.ImportFrom):
            base = _resolve(me, is_package, node.level, node.module) if node.level else node.module or ""
            for a in node.names:
                sub = f"{base}.{a.name}"
                yield (sub if sub in known else base), node.lineno


def graph(package: Path) -> Dict[str, List[Tuple[str, int]]]:
    """{module: [(densort module it imports, line)]} over every .py file of the package."""
    files = sorted(package.rglob("*.py"))
    known = {module_name(p, package) for p in files} | {"densort._core", "densort.lcmtypes"}
    root = package.name
    out: Dict[str, List[Tuple[str, int]]] = {}
    for p in files:
        edges = [(m, ln) for m, ln in imports_of(p, package, known) if m == root or m.startswith(root + ".")]
        out[module_name(p, package)] = edges
    return out


def upward_imports(g: Dict[str, List[Tuple[str, int]]]) -> List[str]:
    bad = []
    for mod, edges in g.items():
        mine = layer_of(mod)
        assert mine is not None, f"{mod} is in no layer: add it to LAYERS (and docs/architecture.md)"
        for target, line in edges:
            theirs = layer_of(target)
            assert theirs is not None, f"{mod}:{line} imports {target}, which is in no layer"
            if theirs > mine:
                bad.append(f"{mod}:{line} ({LAYERS[mine][0]}) imports {target} ({LAYERS[theirs][0]})")
    return bad


def cycles(g: Dict[str, List[Tuple[str, int]]]) -> List[List[str]]:
    """The strongly connected components of more than one module, or of one that imports itself (Tarjan)."""
    index: Dict[str, int] = {}
    low: Dict[str, int] = {}
    stack: List[str] = []
    on: Set[str] = set()
    found: List[List[str]] = []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        on.add(v)
        for w, _ in g.get(v, ()):
            if w not in g:
                continue  # the extension and the generated types: they import nothing of ours
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1 or any(w == v for w, _ in g.get(v, ())):
                found.append(sorted(comp))

    for v in sorted(g):
        if v not in index:
            visit(v)
    return found


# ---------------------------------------------------------------- the package
def test_every_import_goes_down_the_layers():
    g = graph(PACKAGE)
    assert len(g) > 60 and sum(len(e) for e in g.values()) > 200  # it saw the package
    bad = upward_imports(g)
    assert not bad, "imports of a higher layer (docs/architecture.md, 'Modules'):\n" + "\n".join(bad)


def test_no_modules_import_each_other_in_a_circle():
    found = cycles(graph(PACKAGE))
    assert not found, f"import cycles: {found}"


def test_the_architecture_page_draws_these_layers():
    text = (ROOT / "docs" / "architecture.md").read_text()
    section = text[text.index("## Modules") :]
    section = section[section.index("```") : section.index("```", section.index("```") + 3)]  # the first drawing
    for name, prefixes in LAYERS:
        if name in ("foundation", "facade"):
            continue
        assert prefixes[0] in section, f"docs/architecture.md's 'Modules' section does not draw {prefixes[0]}"
    order = [section.index(prefixes[0] + " ") for name, prefixes in LAYERS[1:-1]]
    assert order == sorted(order, reverse=True), "the drawing puts the layers in another order (highest on top)"


# ---------------------------------------------------------------- positive controls
def _package(tmp_path: Path, files: Dict[str, str]) -> Path:
    pkg = tmp_path / "densort"
    for rel, text in {"__init__.py": "", **files}.items():
        p = pkg / rel
        p.parent.mkdir(parents=True, exist_ok=True)
        p.write_text(text)
    return pkg


def test_an_upward_import_inside_a_function_is_caught(tmp_path):
    pkg = _package(
        tmp_path,
        {
            "model/__init__.py": "",
            "model/robots.py": "def f():\n    from ..study import experiments\n    return experiments\n",
            "study/__init__.py": "",
            "study/experiments.py": "from densort.model import robots\n",
        },
    )
    bad = upward_imports(graph(pkg))
    assert bad == ["densort.model.robots:2 (model) imports densort.study.experiments (study)"], bad


def test_an_import_of_the_facade_from_a_layer_is_caught(tmp_path):
    pkg = _package(tmp_path, {"sim/__init__.py": "", "sim/engine.py": "import densort\n"})
    assert upward_imports(graph(pkg)) == ["densort.sim.engine:1 (sim) imports densort (facade)"]


def test_a_cycle_within_a_layer_is_caught(tmp_path):
    pkg = _package(
        tmp_path,
        {
            "study/__init__.py": "",
            "study/sweep.py": "def cli():\n    from densort.study import sweep_tune\n",
            "study/sweep_tune.py": "from . import sweep as sw\n",
        },
    )
    g = graph(pkg)
    assert not upward_imports(g)
    assert cycles(g) == [["densort.study.sweep", "densort.study.sweep_tune"]]


def test_a_module_outside_every_layer_is_refused(tmp_path):
    pkg = _package(tmp_path, {"vision/__init__.py": "", "vision/camera.py": "from densort.model import data\n"})
    with pytest.raises(AssertionError, match="in no layer"):
        upward_imports(graph(pkg))
