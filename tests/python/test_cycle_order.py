"""The one cycle's order (docs/architecture.md, "One cycle") against the code:
the steps the page lists, in its order, are the calls of Engine::step,
Engine::run_cycle and ControlCycle::step in theirs, and engine.hpp and
control_cycle.hpp state the same order. The page cannot drift from the code."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]

# Each step of the page, as the call that does it. run_cycle and ControlCycle::step are
# expanded where Engine::step and run_cycle call them.
STEP_CALLS = {
    "requests": r"\btake_requests\(",
    "read": r"\bdrive_->read\(",
    "trajectory": r"\badvance_reference\(",
    "estimate": r"\bestimate\(",
    "law": r"\brun_law\(",
    "limits": r"\bapply_limits\(",
    "supervise": r"\bsupervise\(",
    "write": r"\bdrive_->write\(",
    "record": r"\brecord\(",
}
EXPANSIONS = {
    r"\brun_cycle\(": ("cpp/src/engine_cycle.cpp", "Engine::run_cycle"),
    r"\bcycle_->step\(": ("cpp/src/control_cycle.cpp", "ControlCycle::step"),
}


def function_body(source: str, name: str) -> str:
    """The body of the definition of `name` (e.g. "Engine::step"), by brace matching."""
    m = re.search(r"\b" + re.escape(name) + r"\([^;{]*\)\s*(const\s*)?(noexcept\s*)?\{", source)
    assert m, f"no definition of {name}"
    depth, i = 1, m.end()
    while depth:
        depth += {"{": 1, "}": -1}.get(source[i], 0)
        i += 1
    return re.sub(r"//[^\n]*", "", source[m.end() : i - 1])  # calls, not comments


def calls_in_order(body: str, read=lambda path: (ROOT / path).read_text()) -> list[str]:
    """The steps a body runs, in order, expanding the calls of EXPANSIONS."""
    found = []
    for step, pattern in STEP_CALLS.items():
        for m in re.finditer(pattern, body):
            found.append((m.start(), [step]))
    for pattern, (path, name) in EXPANSIONS.items():
        for m in re.finditer(pattern, body):
            found.append((m.start(), calls_in_order(function_body(read(path), name), read)))
    return [s for _, steps in sorted(found) for s in steps]


def code_order() -> list[str]:
    return calls_in_order(function_body((ROOT / "cpp/src/engine_cycle.cpp").read_text(), "Engine::step"))


def page_order(text: str) -> list[str]:
    """The numbered steps of the "One cycle" section's diagram."""
    section = text.split("## One cycle", 1)[1].split("\n## ", 1)[0]
    block = section.split("```", 2)[1]
    return [m.group(2) for m in re.finditer(r"^\s+(\d+)\.\s+(\w+)", block, re.M)]


def test_the_page_lists_the_cycle_the_code_runs():
    page = page_order((ROOT / "docs/architecture.md").read_text())
    assert page == list(STEP_CALLS), page  # every step, once
    assert code_order() == page


def test_the_headers_state_the_same_order():
    engine = (ROOT / "cpp/include/densort/engine.hpp").read_text().split("#pragma once")[0]
    listed = re.findall(r"^//\s{3}(\w+)\s", engine, re.M)
    assert listed == list(STEP_CALLS), listed
    cycle = (ROOT / "cpp/include/densort/control_cycle.hpp").read_text().split("#pragma once")[0]
    assert "trajectory -> estimate -> law -> limits" in cycle
    assert page_order((ROOT / "docs/architecture.md").read_text())[2:6] == ["trajectory", "estimate", "law", "limits"]


def test_the_check_sees_a_swapped_step():
    """Positive control: a cycle that supervises before its law runs is not the page's."""
    real = (ROOT / "cpp/src/engine_cycle.cpp").read_text()
    swapped = real.replace("  supervise(got);", "  @@").replace("  cycle_->step(st_, cmd_);", "  supervise(got);")
    swapped = swapped.replace("  @@", "  cycle_->step(st_, cmd_);")
    assert swapped != real

    def read(path):
        return swapped if path.endswith("engine_cycle.cpp") else (ROOT / path).read_text()

    order = calls_in_order(function_body(swapped, "Engine::step"), read)
    assert order != code_order()
    assert order.index("supervise") < order.index("law")
    with pytest.raises(AssertionError):
        assert order == page_order((ROOT / "docs/architecture.md").read_text())
