"""The engine config's one table (cpp/src/engine_config.cpp, densort/engine_config.hpp):
it drives the parsing, the refusals and the reference page. Every number outside its
range is refused with the range the table states; an unknown key is refused; the
committed docs/reference/engine-config.md is what `densort-engine --help-config=markdown`
prints."""

from __future__ import annotations

import math
import re
import subprocess
from pathlib import Path

import pytest

import densort
from densort import _core
from densort.errors import ConfigError
from engine_procs import engine_binary

ROOT = Path(__file__).resolve().parents[2]
PAGE = ROOT / "docs" / "reference" / "engine-config.md"
KEYS = _core.engine_config_keys()


def _config(tmp_path: Path, extra: str) -> Path:
    p = tmp_path / "c.yaml"
    p.write_text(f"scenario: {densort.data_path('scenarios/thesis.yaml')}\n{extra}")
    return p


def _outside(r: dict) -> float:
    """A value just outside the range (below it where it has a finite lower end)."""
    if math.isfinite(r["lo"]):
        return r["lo"] if r["lo_open"] else r["lo"] - 1.0
    return r["hi"] if r["hi_open"] else r["hi"] + 1.0


def _yaml_for(key: str, value) -> str:
    if key.startswith("excitation."):  # the block's file is required: the engine's identification file
        leaf = key.split(".", 1)[1]
        return f"excitation: {{file: {densort.data_path('ident/identification.json')}, {leaf}: {value}}}\n"
    if "." in key:
        block, leaf = key.split(".", 1)
        return f"{block}: {{{leaf}: {value}}}\n"
    return f"{key}: {value}\n"


NUMBERS = [k for k in KEYS if k["range"] and "[]" not in k["key"]]


@pytest.mark.parametrize("key", NUMBERS, ids=[k["key"] for k in NUMBERS])
def test_a_number_outside_its_range_is_refused_with_the_tables_range(tmp_path, key):
    r = key["range"]
    bad = _outside(r)
    with pytest.raises(ConfigError, match=re.escape(f"field '{key['key']}': must be {r['text']}")):
        _core.check_engine_config(str(_config(tmp_path, _yaml_for(key["key"], bad))))
    if key["key"] != "drive.port":  # its default depends on the drive's type
        _core.check_engine_config(str(_config(tmp_path, _yaml_for(key["key"], float(key["default"])))))  # accepted


def test_the_table_has_what_the_docs_need():
    assert len(KEYS) > 40
    keys = [k["key"] for k in KEYS]
    assert len(keys) == len(set(keys))
    for k in KEYS:
        assert k["type"] and k["doc"], k["key"]
    top = {k for k in keys if "." not in k and "[" not in k}
    assert {"scenario", "gains", "controller", "drive", "blend_time", "lease_timeout_ms", "schedule"} <= top
    # the messages the tests elsewhere rely on, from the table
    ranges = {k["key"]: k["range"]["text"] for k in NUMBERS}
    assert ranges["blend_time"] == "in [0, 10] s" and ranges["hold_time"] == "in (0, 10] s"
    assert ranges["drive.port"] == "1..65535" and ranges["network_budget_us"].endswith("(the loop's period is 1000 us)")


def test_an_unknown_key_is_refused_naming_the_closest(tmp_path):
    with pytest.raises(ConfigError, match=r"field 'blend_tme': unknown field \(did you mean 'blend_time'\?\)"):
        _core.check_engine_config(str(_config(tmp_path, "blend_tme: 0.3\n")))
    with pytest.raises(ConfigError, match=r"field 'drive.prot': unknown field \(did you mean 'drive.port'\?\)"):
        _core.check_engine_config(str(_config(tmp_path, "drive: {prot: 5010}\n")))


@pytest.mark.process  # runs densort-engine --help-config=markdown
def test_the_reference_page_is_current():
    out = subprocess.run([engine_binary(), "--help-config=markdown"], capture_output=True, text=True, check=True)
    assert out.stdout == _core.engine_config_help(True)
    assert PAGE.read_text() == out.stdout, (
        "docs/reference/engine-config.md is stale: densort-engine --help-config=markdown > "
        "docs/reference/engine-config.md"
    )
    for k in KEYS:
        assert f"| `{k['key']}` |" in out.stdout
    text = subprocess.run([engine_binary(), "--help-config"], capture_output=True, text=True, check=True).stdout
    assert "blend_time (number, s; default 0.2; [0, 10])" in text
    assert "--help-config" in subprocess.run([engine_binary(), "--help"], capture_output=True, text=True).stdout
