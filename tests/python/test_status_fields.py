"""The status record's one field list (DENSORT_STATUS_FIELDS, cpp/include/densort/status.hpp)
against lcm_types/densort/status_t.lcm: every field, its type and its array size, in
order. The list generates the record, its fill, the outbox's status_t and the numpy
logs, so the in-process engine's log has every field of status_t but the MAC."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest

import densort
from densort import _core

ROOT = Path(__file__).resolve().parents[2]
LCM = ROOT / "lcm_types" / "densort" / "status_t.lcm"


def lcm_fields(text: str) -> list[tuple[str, str, int]]:
    """(name, type, size) of every field of the .lcm struct (size 1 for a scalar)."""
    body = re.sub(r"//[^\n]*", "", text.split("{", 1)[1].rsplit("}", 1)[0])
    out = []
    for decl in filter(None, (d.strip() for d in body.split(";"))):
        m = re.fullmatch(r"(\w+)\s+(\w+)\s*(?:\[\s*(\d+)\s*\])?", decl)
        assert m, f"not a field declaration: {decl!r}"
        out.append((m.group(2), m.group(1), int(m.group(3) or 1)))
    return out


def listed(fields) -> list[tuple[str, str, int]]:
    return [(f["name"], f["lcm_type"], f["count"]) for f in fields if f["origin"] != "local"]


def test_the_field_list_is_status_t():
    lcm = lcm_fields(LCM.read_text())
    assert len(lcm) > 50
    assert listed(_core.status_fields()) == lcm


def test_the_check_sees_a_changed_field():
    """Positive control: a field dropped, retyped or resized in the .lcm is seen."""
    text = LCM.read_text()
    fields = _core.status_fields()
    for change in (
        ("    double  qd_ref[6];", ""),
        ("int32_t drive_misses;", "int64_t drive_misses;"),
        ("double  tau_meas[6];", "double  tau_meas[7];"),
    ):
        assert change[0] in text, change
        assert listed(fields) != lcm_fields(text.replace(*change)), change


def test_every_field_is_documented_and_typed_once():
    fields = _core.status_fields()
    names = [f["name"] for f in fields]
    assert len(names) == len(set(names))
    assert all(f["doc"] for f in fields)
    assert {f["origin"] for f in fields} == {"cycle", "wire", "seal", "local"}
    assert all(f["count"] == 6 for f in fields if f["per_joint"])


@pytest.fixture(scope="module")
def engine_log():
    with densort.Engine() as eng:
        eng.run(0.05)
        eng.move([0, 0, 90, 0, 0, 5], 0.2, degrees=True)
        return eng.log()


def test_the_in_process_log_has_every_status_field(engine_log):
    fields = {f["name"]: f for f in _core.status_fields()}
    want = {f["name"] for f in fields.values() if f["origin"] != "seal"}
    assert set(engine_log) == want, set(engine_log) ^ want
    n = len(engine_log["cycle"])
    dtype = {"double": np.float64, "int64_t": np.int64, "int32_t": np.int32, "int8_t": np.int8, "boolean": np.bool_}
    for name, a in engine_log.items():
        f = fields[name]
        assert a.shape == ((n, 6) if f["per_joint"] else (n,)), name
        assert a.dtype == dtype[f["lcm_type"]], (name, a.dtype)
    # the seven fields the log once lacked carry the engine's values
    assert (engine_log["drive_stamp_us"] == -1).all()  # the simulated drive has no clock of its own
    assert (engine_log["drive_received"] == 0).all() and (engine_log["drive_foreign"] == 0).all()
    assert engine_log["lease_left_ms"].max() > 0  # the local client holds the lease
    assert (engine_log["njoints"] == 6).all() and engine_log["authenticated"].all()
    assert engine_log["accepted"][0] == 0 and engine_log["accepted"][-1] == 1  # the setpoint
    assert engine_log["last_setpoint_seq"][-1] > 0 and engine_log["moving"].any()


def test_a_simulation_log_has_the_status_fields_with_their_status_meaning():
    """q is measured (quantised encoders), q_true the plant's: one meaning per name."""
    sc = _core.load_scenario(str(densort.data_path("scenarios/thesis.yaml")))
    pid, vs, _ = _core.load_gains(str(densort.data_path("gains/certified.yaml")))
    sim = _core.Simulation(sc, _core.ControllerKind.CTPID, pid, vs)
    q0 = np.radians([0, 0, 90, 0, 0, 0])
    sim.reset(q0, q0)
    log = sim.run([(0.1, q0 + 0.3, 1.0)], 0.6)
    cycle = {f["name"] for f in _core.status_fields() if f["origin"] in ("cycle", "local")}
    assert cycle <= set(log)
    quantum = np.radians(1.0) / np.array([d.encoder_counts_per_deg for d in sc.plant.drives])
    assert np.allclose(np.round(log["q"] / quantum) * quantum, log["q"], rtol=0, atol=1e-12)  # encoder counts
    assert 0 < np.abs(log["q"] - log["q_true"]).max() <= quantum.max()
    np.testing.assert_array_equal(log["e"], log["q"] - log["q_ref"])
    assert (np.diff(log["cycle"]) == 1).all() and (log["state"] == 2).any()  # TRACKING while it moves
