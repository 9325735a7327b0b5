"""The C++ library as a CMake package: installed from the development build (component
devel), found by find_package(densort) from a program outside the tree
(examples/cpp_downstream), which loads the URDF, computes a torque and runs ten engine
cycles in-process."""

from __future__ import annotations

import re
import shutil
import subprocess
import sys
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np
import pytest

import densort

ROOT = Path(__file__).resolve().parents[2]
BUILD = ROOT / "build" / "py"
CMAKE = str(Path(sys.executable).parent / "cmake")

pytestmark = [pytest.mark.process, pytest.mark.slow]

# private headers (cpp/src, cpp/apps): none of them may be installed
PRIVATE = {p.name for d in ("cpp/src", "cpp/apps") for p in (ROOT / d).rglob("*.hpp")}


def _run(cmd, **kw):
    r = subprocess.run(cmd, capture_output=True, text=True, timeout=kw.pop("timeout", 900), **kw)
    assert r.returncode == 0, f"{cmd}\n{r.stdout[-4000:]}\n{r.stderr[-4000:]}"
    return r.stdout


@pytest.fixture(scope="module")
def prefix(tmp_path_factory):
    p = tmp_path_factory.mktemp("densort-prefix")
    _run([CMAKE, "--install", str(BUILD), "--component", "devel", "--prefix", str(p)])
    return p


def test_the_install_layout(prefix):
    headers = sorted(str(h.relative_to(prefix)) for h in (prefix / "include").rglob("*") if h.is_file())
    assert headers and all(h.startswith("include/densort/") and h.endswith(".hpp") for h in headers), headers
    public = sorted(str(h.relative_to(ROOT / "cpp" / "include")) for h in (ROOT / "cpp/include").rglob("*.hpp"))
    assert sorted(h[len("include/") :] for h in headers) == sorted([*public, "densort/version.hpp"])
    assert not PRIVATE & {Path(h).name for h in headers}
    cmake_dir = prefix / "lib" / "cmake" / "densort"
    names = {p.name for p in cmake_dir.iterdir()}
    assert {"densortConfig.cmake", "densortConfigVersion.cmake", "densortTargets.cmake"} <= names
    assert {p.name for p in (prefix / "lib").glob("*.a")} == {"libdensort_core.a", "libdensort_engine.a"}
    assert (prefix / "bin" / "densort-engine").is_file() and (prefix / "bin" / "densort-rc7m-emu").is_file()
    assert (prefix / "share" / "densort" / "vp6242.urdf").is_file()
    assert (prefix / "share" / "densort" / "engine" / "thesis.yaml").is_file()
    targets = (cmake_dir / "densortTargets.cmake").read_text()
    assert "add_library(densort::core STATIC IMPORTED)" in targets
    assert "add_library(densort::engine STATIC IMPORTED)" in targets
    # the installed targets point into the prefix, never into the source or build tree
    assert str(ROOT) not in targets


def test_every_public_header_compiles_alone_from_the_installed_tree(prefix, tmp_path):
    """No public header includes a private one (cpp/src is not on the path) or needs another first."""
    eigen = _run(["pkg-config", "--cflags-only-I", "eigen3"]).split()
    tu = []
    for h in sorted((prefix / "include").rglob("*.hpp")):
        src = tmp_path / (h.stem + ".cpp")
        src.write_text(f"#include <{h.relative_to(prefix / 'include')}>\n")
        tu.append(str(src))
    cmd = ["c++", "-std=c++17", "-fsyntax-only", "-I", str(prefix / "include"), *eigen]
    with ThreadPoolExecutor(2) as pool:  # one compiler call per header: each must stand alone; 2 cores
        list(pool.map(lambda src: _run([*cmd, src], timeout=300), tu))


def test_a_downstream_program_finds_the_package_and_runs(prefix, tmp_path):
    out = tmp_path / "build"
    gen = ["-G", "Ninja"] if shutil.which("ninja") or (Path(sys.executable).parent / "ninja").exists() else []
    env_path = f"{Path(sys.executable).parent}:/usr/bin:/bin"
    _run(
        [CMAKE, "-S", str(ROOT / "examples" / "cpp_downstream"), "-B", str(out), *gen, f"-DCMAKE_PREFIX_PATH={prefix}"],
        env={"PATH": env_path},
    )
    _run([CMAKE, "--build", str(out), "-j2"], env={"PATH": env_path})
    # it links the installed libraries, not the build tree's
    link = next(out.rglob("link.txt"), None) or out / "build.ninja"
    text = link.read_text()
    assert f"{prefix}/lib/libdensort_engine.a" in text and f"{prefix}/lib/libdensort_core.a" in text
    assert str(BUILD) not in text
    got = _run([str(out / "downstream")])
    m = re.search(r"^G\(q\) \[N m\]: (.*)$", got, re.M)
    assert got.startswith(f"densort {densort.__version__}\n") and m, got
    tau = np.array(m.group(1).split(), float)
    # the same torque as the Python module's build of the library, on the same files
    q = np.radians([0, 0, 90, 0, 0, 0])
    ref = densort.Dynamics(densort.vp6242()).inverse_dynamics(q, np.zeros(6), np.zeros(6))
    np.testing.assert_allclose(tau, ref, rtol=0, atol=1e-5)  # printed to 6 decimals
    assert np.abs(tau[1:3]).min() > 1.0  # gravity loads the shoulder and elbow [N m]
    c = re.search(r"^cycles (\d+) samples (\d+) state (\d+) tau_cmd\[1\] (\S+)$", got, re.M)
    assert c and int(c.group(1)) == 10 and int(c.group(2)) == 10, got
    assert int(c.group(3)) == int(densort.State.HOLDING), got  # at rest, no fault
    # holding the start pose, CT + PID commands about the gravity torque on joint 2
    assert abs(float(c.group(4)) - ref[1]) < 0.05 * abs(ref[1]) + 1.0, (got, ref)


def test_the_version_file_accepts_the_same_minor_only(prefix, tmp_path):
    v = densort.__version__
    major, minor, _patch = (int(x) for x in v.split("."))
    cfg = prefix / "lib" / "cmake" / "densort" / "densortConfigVersion.cmake"
    script = tmp_path / "check.cmake"
    answers = {}
    for want in (v, f"{major}.{minor}", f"{major}.{minor + 1}", f"{major + 1}.0"):
        script.write_text(
            f'set(PACKAGE_FIND_VERSION "{want}")\n'
            f'string(REPLACE "." ";" _v "{want}.0.0")\n'
            "list(GET _v 0 PACKAGE_FIND_VERSION_MAJOR)\nlist(GET _v 1 PACKAGE_FIND_VERSION_MINOR)\n"
            f'set(CMAKE_SIZEOF_VOID_P 8)\ninclude("{cfg}")\n'
            'message("${PACKAGE_VERSION} ${PACKAGE_VERSION_COMPATIBLE}")\n'
        )
        r = subprocess.run([CMAKE, "-P", str(script)], capture_output=True, text=True, timeout=60)
        answers[want] = r.stderr.strip()
    assert answers[v] == f"{v} TRUE" and answers[f"{major}.{minor}"] == f"{v} TRUE", answers
    assert answers[f"{major}.{minor + 1}"] == f"{v} FALSE" and answers[f"{major + 1}.0"] == f"{v} FALSE", answers
