"""The wheel (tools/wheel): built without the tests, repaired to a manylinux tag, installed
into a fresh venv without the network, and run where the Debian libraries it was built
against cannot be seen (a private mount namespace with each of them covered by an empty
file): `densort-engine --help`, the engine in-process, the README's model block.

Offline: the wheel's base dependencies come from the wheelhouse tools/setup fills
(.venv/wheelhouse), pip runs with --no-index."""

from __future__ import annotations

import email
import json
import os
import re
import subprocess
import sys
import time
import zipfile
from pathlib import Path

import pytest

import densort
from doc_blocks import blocks

ROOT = Path(__file__).resolve().parents[2]
VENV_BIN = Path(sys.executable).parent
WHEELHOUSE = ROOT / ".venv" / "wheelhouse"

pytestmark = [pytest.mark.process, pytest.mark.slow]

# what the wheel may not pull with the base install: the extras' heavy packages
HEAVY = ("torch", "ray", "cvxpy", "pyarrow", "matplotlib", "scipy", "aiohttp")


def _run(cmd, timeout=900, **kw):
    r = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout, **kw)
    assert r.returncode == 0, f"{cmd}\n{r.stdout[-4000:]}\n{r.stderr[-4000:]}"
    return r.stdout


@pytest.fixture(scope="module")
def wheels():
    """(repaired wheel in dist/, the unrepaired one in build/wheel-raw), built by tools/wheel now."""
    out = _run([str(ROOT / "tools" / "wheel")], timeout=3600)
    (repaired,) = (ROOT / "dist").glob("densort-*.whl")
    (raw,) = (ROOT / "build" / "wheel-raw").glob("densort-*.whl")
    assert repaired.name in out
    return repaired, raw


def _policy(tag: str) -> dict:
    """auditwheel's manylinux policy for `tag` (its libraries allowed from the system)."""
    import auditwheel

    pol = json.loads((Path(auditwheel.__file__).parent / "policy" / "manylinux-policy.json").read_text())
    name = tag.removesuffix("_x86_64")  # the policies are named without the architecture
    for p in pol:
        if p["name"] == name or name in p.get("aliases", []):
            return p
    raise AssertionError(f"no auditwheel policy named {tag}")


def _tag(wheel: Path) -> str:
    m = re.search(r"-(manylinux_\d+_\d+_x86_64)", wheel.name)
    assert m, f"{wheel.name}: not a manylinux tag"
    return m.group(1)


def test_the_wheel_carries_the_package_and_the_binaries_and_no_tests(wheels):
    repaired, _ = wheels
    v = densort.__version__
    assert repaired.name.startswith(f"densort-{v}-cp3") and _tag(repaired)
    names = zipfile.ZipFile(repaired).namelist()
    base = {Path(n).name for n in names}
    assert any(re.fullmatch(r"densort/_core\.cpython-.*\.so", n) for n in names)
    assert {"densort-engine", "densort-rc7m-emu"} <= base, sorted(base)
    assert "densort/data/vp6242.urdf" in names and "densort/lcmtypes/status_t.py" in names
    assert not [n for n in names if re.search(r"densort_tests|densort_bench|\.a$|/include/|gtest", n)]
    # the build that made it left the tests and benchmarks out: no GoogleTest was looked for
    cache = (ROOT / "build" / "wheel" / "CMakeCache.txt").read_text()
    assert "DENSORT_BUILD_TESTS:BOOL=OFF" in cache and "DENSORT_BUILD_BENCH:BOOL=OFF" in cache
    assert "GTest_DIR" not in cache
    meta = email.message_from_bytes(zipfile.ZipFile(repaired).read(f"densort-{v}.dist-info/METADATA"))
    requires = meta.get_all("Requires-Dist")
    base_reqs = [r for r in requires if "extra ==" not in r]
    assert sorted(re.split(r"[<>=!~ ]", r)[0].lower() for r in base_reqs) == ["lcm", "numpy", "pyyaml"]
    for heavy in HEAVY:
        assert not any(r.lower().startswith(heavy) for r in base_reqs), heavy
    assert any(r.startswith("torch==2.13.0") and 'extra == "nn"' in r for r in requires), requires
    assert any(r.startswith("ray") and 'extra == "sweep"' in r for r in requires), requires
    assert meta["License-Expression"] == "Apache-2.0" and meta["Version"] == v
    assert set(meta.get_all("Provides-Extra")) >= {"design", "nn", "sweep", "viz", "test", "all"}
    ep = zipfile.ZipFile(repaired).read(f"densort-{v}.dist-info/entry_points.txt").decode()
    assert "densort = densort.cli:main" in ep


# Debian's kdl_parser (libkdl-parser-dev, linked by robot_model.cpp) is ROS 1's: it pulls
# rosconsole, roscpp, log4cxx, ICU, boost and, through librospack, libpython3.11.so, which
# no manylinux wheel may link (auditwheel drops it from densort's own files, not from the
# copied librospack, which needs _Py_NoneStruct at load time). Until libdensort converts
# the URDF to KDL without kdl_parser, the wheel needs the system's libpython3.11.so.
KDL_PARSER_LIBPYTHON = "libpython3.11.so.1.0"


@pytest.mark.xfail(
    strict=True,
    reason="the copied librospack (Debian kdl_parser's ROS chain) links libpython3.11.so: "
    "auditwheel show reports linux_x86_64 until libdensort drops kdl_parser",
)
def test_auditwheel_finds_no_external_library_beyond_the_policy(wheels):
    repaired, raw = wheels
    show = _run(
        [str(VENV_BIN / "auditwheel"), "show", str(repaired)], env={**os.environ, "PATH": f"{VENV_BIN}:/usr/bin:/bin"}
    )
    text = " ".join(show.split())
    assert f'is consistent with the following platform tag: "{_tag(repaired)}"' in text, show
    assert "The wheel requires no external shared libraries" in text or "no external shared libraries" in text, show
    # and the unrepaired wheel did need them: what the repair copied in
    show_raw = " ".join(_run([str(VENV_BIN / "auditwheel"), "show", str(raw)]).split())
    for lib in ("liborocos-kdl", "liburdfdom_model", "libyaml-cpp", "libsodium", "libkdl_parser"):
        assert lib in show_raw, (lib, show_raw)


def _elf_files(root: Path):
    for p in root.rglob("*"):
        if p.is_file() and not p.is_symlink() and p.open("rb").read(4) == b"\x7fELF":
            yield p


def _ldd(path: Path) -> dict:
    """soname -> resolved path (None: not found), as the loader resolves it now."""
    r = subprocess.run(["ldd", str(path)], capture_output=True, text=True, timeout=60)
    out = {}
    for line in r.stdout.splitlines():
        m = re.match(r"\s*(\S+) => (not found|(\S+) \(0x)", line)
        if m:
            out[m.group(1)] = None if m.group(2) == "not found" else m.group(3)
    return out


def _system_libraries(raw: Path, tmp: Path, allowed: set) -> list:
    """The Debian libraries the unrepaired wheel's binaries load, the policy's own and their
    dependencies left out: what the namespace hides."""
    ex = tmp / "raw"
    zipfile.ZipFile(raw).extractall(ex)
    seen = {}
    for f in _elf_files(ex):
        seen.update(_ldd(f))
    base_deps = set()
    for so, path in seen.items():
        if so in allowed and path:
            base_deps |= set(_ldd(Path(path)))  # glib's own (pcre2): the system's glib brings them
    hide = sorted({os.path.realpath(p) for so, p in seen.items() if p and so not in allowed | base_deps})
    return hide, base_deps


def test_installs_offline_into_a_fresh_venv_and_runs_without_the_debian_libraries(wheels, tmp_path):
    repaired, raw = wheels
    allowed = set(_policy(_tag(repaired))["lib_whitelist"]) | {"linux-vdso.so.1", "ld-linux-x86-64.so.2"}
    hide, base_deps = _system_libraries(raw, tmp_path, allowed)
    # the one left visible, and named: see KDL_PARSER_LIBPYTHON
    libpython = [h for h in hide if Path(h).name.startswith("libpython3")]
    assert libpython, "the wheel no longer needs libpython: hide it too, and drop the xfail above"
    hide = [h for h in hide if h not in libpython]
    base_deps = base_deps | {KDL_PARSER_LIBPYTHON}
    names = " ".join(Path(h).name for h in hide)
    for lib in ("liborocos-kdl", "liburdfdom_model", "libyaml-cpp", "libsodium", "libkdl_parser"):
        assert lib in names, (lib, names)

    venv = tmp_path / "venv"
    _run([getattr(sys, "_base_executable", sys.executable), "-m", "venv", str(venv)])
    py = venv / "bin" / "python"
    t0 = time.monotonic()
    _run(
        [
            str(py),
            "-m",
            "pip",
            "install",
            "-q",
            "--no-index",
            "--no-cache-dir",
            "--find-links",
            str(WHEELHOUSE),
            str(repaired),
        ],
        env={"PATH": f"{venv / 'bin'}:/usr/bin:/bin", "HOME": str(tmp_path)},
    )
    print(f"install: {time.monotonic() - t0:.1f} s")
    present = _run([str(py), "-c", f"import importlib.util as u; print([m for m in {HEAVY!r} if u.find_spec(m)])"])
    assert present.strip() == "[]", present

    model_block = next(b.code for b in blocks((ROOT / "README.md").read_text()) if "densort.vp6242()" in b.code)
    (tmp_path / "model_block.py").write_text(model_block)
    engine = (
        "import numpy as np, densort\n"
        "e = densort.Engine()\n"
        "e.move([10, 0, 90, 0, 0, 0], 0.5, degrees=True)\n"
        "e.run(0.2)\n"
        "q = np.degrees(e.log()['q_ref'][-1])\n"
        "print('engine', e.state, np.round(q, 2))\n"
    )
    (tmp_path / "engine.py").write_text(engine)
    site = next((venv / "lib").glob("python3*/site-packages"))
    elfs = [str(p) for d in site.glob("densort*") for p in _elf_files(d)]
    assert elfs, "no binary in the installed wheel"
    script = tmp_path / "in_namespace.sh"
    script.write_text(
        "set -eu\n"
        + "".join(f"mount --bind /dev/null '{h}'\n" for h in hide)
        + "for f in "
        + " ".join(f"'{e}'" for e in elfs)
        + '; do echo "== $f"; ldd "$f"; done\n'
        + "echo '== run'\n"
        + f"'{venv}/bin/densort-engine' --help | head -1\n"
        + f"'{venv}/bin/densort-engine' --version\n"
        + f"'{venv}/bin/densort-rc7m-emu' --version\n"
        + f"'{venv}/bin/densort' --version\n"
        + f"'{venv}/bin/densort' --help > /dev/null && echo 'densort --help: ok'\n"
        + f"cd '{tmp_path}' && '{py}' model_block.py && '{py}' engine.py\n"
        + f"test ! -s '{hide[0]}' && echo 'hidden: {len(hide)}'\n"
    )
    env = {"PATH": f"{venv / 'bin'}:/usr/bin:/bin", "HOME": str(tmp_path), "DENSORT_KEY_FILE": str(tmp_path / "key")}
    r = subprocess.run(
        ["unshare", "--mount", "--propagation", "private", "bash", str(script)],
        capture_output=True,
        text=True,
        timeout=600,
        env=env,
    )
    out = r.stdout
    assert r.returncode == 0, f"{out[-6000:]}\n{r.stderr[-4000:]}"
    ldd_part, run_part = out.split("== run\n", 1)
    # every library a binary of the wheel loads is the wheel's own or one the policy allows
    for line in ldd_part.splitlines():
        if line.startswith("== ") or not line.strip():
            continue
        assert "not found" not in line and "error" not in line, line
        m = re.match(r"\s*(\S+) => (\S+) \(0x", line)
        if m:
            so, path = m.groups()
            assert path.startswith(str(venv)) or so in allowed | base_deps, line
            assert os.path.realpath(path) not in hide, line
    v = densort.__version__
    assert "densort-engine: the densort real-time engine" in run_part
    for name in ("densort-engine", "densort-rc7m-emu", "densort"):
        assert f"{name} {v}\n" in run_part, run_part
    assert "densort --help: ok" in run_part and f"hidden: {len(hide)}" in run_part
    assert "G(q) [N m]:" in run_part
    m = re.search(r"^engine (\w+) \[(.*)\]$", run_part, re.M)
    assert m, run_part
    assert m.group(1) == "HOLDING"
    q = [float(x) for x in m.group(2).split()]
    # the move's reference reached its target (the arm follows it: the thesis plant's model is 15-20 % off)
    assert abs(q[0] - 10) < 0.01 and abs(q[2] - 90) < 0.01, q
