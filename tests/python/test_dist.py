"""One version, one licence, and extras that keep the base light (pyproject.toml, CHANGELOG.md,
CITATION.cff, LICENSE; README.md "Only the package").

The version has one source, pyproject.toml's [project] version: CMake reads it
(cmake/densortVersion.cmake) for project(VERSION), densort/version.hpp and the binaries'
--version; densort.__version__ is the installed distribution's. Every place that says a
version must say that one."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import pytest

import densort
from densort._extras import MissingExtra, require
from densort.errors import DensortError

ROOT = Path(__file__).resolve().parents[2]
BIN = Path(sys.executable).parent

try:
    import tomllib
except ImportError:  # Python < 3.11
    tomllib = None


def _pyproject() -> dict:
    if tomllib is None:
        pytest.fail("tomllib is Python 3.11's; the set-up's venv is 3.11")
    return tomllib.loads((ROOT / "pyproject.toml").read_text())


def _version_out(cmd) -> str:
    r = subprocess.run(cmd, capture_output=True, text=True, timeout=60)
    assert r.returncode == 0, (cmd, r.stdout, r.stderr)
    return r.stdout.strip()


@pytest.mark.process  # runs the three programs with --version
def test_every_place_says_the_one_version():
    v = _pyproject()["project"]["version"]
    assert re.fullmatch(r"\d+\.\d+\.\d+", v), v
    assert densort.__version__ == v
    assert _version_out([str(BIN / "densort"), "--version"]) == f"densort {v}"
    assert _version_out([str(BIN / "densort-engine"), "--version"]) == f"densort-engine {v}"
    assert _version_out([str(BIN / "densort-rc7m-emu"), "--version"]) == f"densort-rc7m-emu {v}"
    # what CMake generated for the C++ headers and the CMake package, in the development build
    hpp = (ROOT / "build" / "py" / "generated" / "include" / "densort" / "version.hpp").read_text()
    assert f'#define DENSORT_VERSION_STRING "{v}"' in hpp
    major, _minor, patch = v.split(".")
    assert f"#define DENSORT_VERSION_MAJOR {major}\n" in hpp and f"#define DENSORT_VERSION_PATCH {patch}\n" in hpp
    cfg = (ROOT / "build" / "py" / "densortConfigVersion.cmake").read_text()
    assert f'set(PACKAGE_VERSION "{v}")' in cfg
    # the latest release in the changelog, and the software's citation
    releases = re.findall(r"^## \[(\d+\.\d+\.\d+)\] - \d{4}-\d{2}-\d{2}$", (ROOT / "CHANGELOG.md").read_text(), re.M)
    assert releases and releases[0] == v, releases
    cff = (ROOT / "CITATION.cff").read_text()
    assert re.search(rf'^version: "?{re.escape(v)}"?$', cff, re.M), "CITATION.cff's version"


def test_one_licence_everywhere():
    lic = _pyproject()["project"]["license"]
    assert lic == "Apache-2.0"
    text = (ROOT / "LICENSE").read_text()
    assert text.lstrip().startswith("Apache License") and "Version 2.0, January 2004" in text
    assert re.search(r"^license: Apache-2.0$", (ROOT / "CITATION.cff").read_text(), re.M)
    from importlib.metadata import metadata

    assert metadata("densort")["License-Expression"] == "Apache-2.0"


def test_citation_cites_densort_and_the_dissertation():
    cff = (ROOT / "CITATION.cff").read_text()
    assert re.search(r"^cff-version: 1\.2\.0$", cff, re.M) and re.search(r"^title: densort", cff, re.M)
    import yaml

    d = yaml.safe_load(cff)
    assert d["type"] == "software" and d["license"] == "Apache-2.0"
    (thesis,) = [r for r in d["references"] if r["type"] == "thesis"]
    assert thesis["authors"] == [{"family-names": "Figueiredo Marques", "given-names": "Mairon"}]
    assert thesis["institution"]["name"] == "Universidade Estadual de Londrina" and thesis["year"] == 2018
    pref = cff[cff.index("references:") :]
    assert "type: thesis" in pref and "thesis-type: Master's dissertation" in pref
    assert "Controle por estrutura variável e modos deslizantes de dispositivo robótico" in pref
    assert "Denso VP6242" in pref and "Universidade Estadual de Londrina" in pref and "year: 2018" in pref


def test_the_base_pulls_neither_torch_nor_ray_and_every_extra_is_in_all():
    proj = _pyproject()["project"]
    base = " ".join(proj["dependencies"]).lower()
    for heavy in ("torch", "ray", "cvxpy", "matplotlib", "pyarrow", "aiohttp"):
        assert heavy not in base, heavy
    assert {"numpy", "pyyaml", "lcm"} <= {re.split(r"[<>=!~; \[]", d)[0].lower() for d in proj["dependencies"]}
    extras = proj["optional-dependencies"]
    assert set(extras) >= {"design", "nn", "sweep", "viz", "test", "all", "plot", "lmi", "view", "lcm"}
    assert extras["nn"][0] == "torch==2.13.0"  # any other spec pulls a multi-GB CUDA build here
    assert any(d.startswith("ray") for d in extras["sweep"]) and any(d.startswith("pyarrow") for d in extras["sweep"])
    assert {d.split(">")[0] for d in extras["design"]} >= {"cvxpy", "clarabel", "scipy"}
    assert {d.split(">")[0] for d in extras["viz"]} >= {"matplotlib", "aiohttp", "mcap", "foxglove-sdk"}
    (all_,) = extras["all"]
    assert set(re.fullmatch(r"densort\[(.*)\]", all_).group(1).split(",")) == {"design", "nn", "sweep", "viz", "test"}
    # the 0.1.0 names, aliases for one release
    assert extras["plot"] == extras["view"] == ["densort[viz]"] and extras["lmi"] == ["densort[design]"]


def test_a_missing_extra_is_named(monkeypatch):
    with pytest.raises(MissingExtra) as e:
        require("densort_no_such_module", "viz")
    assert "pip install 'densort[viz]'" in str(e.value) and e.value.extra == "viz"
    assert isinstance(e.value, ImportError) and isinstance(e.value, DensortError)
    assert e.value.name == "densort_no_such_module"
    # the two uses: torch for densort.nn, ray for the sweeps (None in sys.modules: "not installed")
    from densort import nn, sweep

    monkeypatch.setitem(sys.modules, "torch", None)
    with pytest.raises(MissingExtra, match=r"pip install 'densort\[nn\]'"):
        nn._torch()
    monkeypatch.setitem(sys.modules, "ray", None)
    with pytest.raises(MissingExtra, match=r"pip install 'densort\[sweep\]'"):
        sweep.run_sweep(None, "unused")


def test_an_import_error_inside_an_installed_package_is_not_a_missing_extra(tmp_path, monkeypatch):
    # a package that is installed but whose own import fails keeps its own error
    (tmp_path / "densort_broken_pkg.py").write_text("import densort_broken_dependency_of_it\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    with pytest.raises(ModuleNotFoundError) as e:
        require("densort_broken_pkg", "viz")
    assert not isinstance(e.value, MissingExtra) and e.value.name == "densort_broken_dependency_of_it"
