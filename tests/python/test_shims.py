"""The old flat module paths, kept for one release (densort._compat): each still imports,
warns with a DeprecationWarning that names the new path, and is the module that replaced
it (so that patching it patches the one module); and `import densort` stays light."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from densort._compat import MERGED, MOVED

PACKAGE = Path(__file__).resolve().parents[2] / "python" / "densort"

PROBE = r"""
import importlib, json, sys, warnings
from densort._compat import MERGED, MOVED
out = {}
for old, new in MOVED.items():
    with warnings.catch_warnings(record=True) as w:
        warnings.simplefilter("always")
        mod = importlib.import_module(old)
    msgs = [str(x.message) for x in w if issubclass(x.category, DeprecationWarning)]
    target = importlib.import_module(new)
    parts = [importlib.import_module(p) for p in MERGED.get(old, ())]
    public = lambda m: {k for k in vars(m) if not k.startswith("_")}
    out[old] = {
        "warned": msgs,
        "is_new": mod is target,
        "has_all": all(public(p) <= set(vars(mod)) for p in [target, *parts]),
    }
print(json.dumps(out))
"""


@pytest.mark.process  # a fresh interpreter
def test_every_old_path_warns_and_is_the_new_module():
    r = subprocess.run([sys.executable, "-c", PROBE], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    got = json.loads(r.stdout)
    assert set(got) == set(MOVED) and len(MOVED) >= 26
    for old, new in MOVED.items():
        g = got[old]
        assert len(g["warned"]) == 1 and new in g["warned"][0] and old in g["warned"][0], (old, g)
        assert g["has_all"], old
        if old not in MERGED:
            assert g["is_new"], f"{old} should be {new} itself"


def test_each_shim_file_is_in_the_table():
    shims = {f"densort.{p.stem}" for p in PACKAGE.glob("*.py") if "densort._compat import moved" in p.read_text()}
    assert shims == set(MOVED)


@pytest.mark.process  # a fresh interpreter
def test_a_patch_through_an_old_path_reaches_the_new_module():
    code = (
        "import warnings; warnings.simplefilter('ignore')\n"
        "import densort.lmi as old, densort.design.lmi as new\n"
        "old.verify = 'patched'\n"
        "print(new.verify == 'patched' and old is new)\n"
    )
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert r.stdout.strip() == "True", r.stderr


@pytest.mark.process  # a fresh interpreter
def test_import_densort_stays_light():
    code = (
        "import sys, densort\n"
        "heavy = [m for m in ('torch', 'cvxpy', 'ray', 'matplotlib', 'scipy', 'lcm', 'aiohttp', 'mcap', 'foxglove')"
        " if m in sys.modules]\n"
        "print(heavy, sorted(m for m in sys.modules if m.startswith('densort.')))\n"
    )
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert r.returncode == 0, r.stderr
    assert r.stdout.startswith("[] "), r.stdout
    # the face loads the model and control layers only, not the others
    assert "densort.model" in r.stdout and "densort.link" not in r.stdout and "densort.design" not in r.stdout
