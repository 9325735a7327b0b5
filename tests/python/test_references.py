"""docs/references.md indexes every equation and section of the dissertation that the code
cites: an equation "(3.5)", "eq. 2.14", "eqs. 2.4-2.12", "(2.10)-(2.11)" (en dash or hyphen), "(C9)", or a
section "§7.3.1", cited in the code, its tests or the docs, is a row of its tables. A citation
with another author's name just before it ("Craig eq. 6.59", "Featherstone 2008, §6.2") is
that author's, not the dissertation's."""

from __future__ import annotations

import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
PAGE = ROOT / "docs" / "references.md"
SCANNED = ("python", "cpp", "bench", "lcm_types", "tools", "examples", "tests", "docs")
SUFFIXES = {".py", ".cpp", ".hpp", ".h", ".lcm", ".yaml", ".md"}
SKIP = {"python/densort/_core.pyi", "tests/python/test_references.py"}  # the stubs; this file's own examples

# another author's citation: the name within a few characters before the number
_OTHER = re.compile(
    r"(Craig|Featherstone|Khalil|Dombre|Swevers|Gautier|Wensing|Siciliano|Spong|Corke|Covacic|Lewis|Murray"
    r"|Table|Fig\.?|Figure|RFC)[^;\n]{0,20}$"  # "Siciliano et al. 2009, §2.12": 20 characters
)
_N = r"([2-7])\.(\d{1,2})"
# "(2.1)" not after a word or bracket (a call like f(2.0) is code), "eq. 2.14", ranges, "(C9)"
_EQ = re.compile(
    rf"(?<![\w\])])\({_N}\)(?:\s*[\u2013-]\s*\({_N}\))?|\beqs?\.\s*{_N}(?:\s*[\u2013-]\s*{_N})?|(?<![\w\])])\(([CD])(\d{{1,2}})\)"
)
_SEC = re.compile(r"§\s?(\d(?:\.\d+)*)")


def cited(text: str) -> tuple[set[str], set[str]]:
    """The dissertation's equations and sections that `text` cites."""
    eqs, secs = set(), set()
    for line in text.splitlines():
        for m in _EQ.finditer(line):
            if _OTHER.search(line[: m.start()]):
                continue
            g = m.groups()
            if g[8]:
                eqs.add(f"({g[8]}{g[9]})")
                continue
            ch, a, ch2, b = g[0:4] if g[0] else g[4:8]
            last = int(b) if b and ch2 == ch else int(a)
            eqs.update(f"({ch}.{k})" for k in range(int(a), last + 1))
        for m in _SEC.finditer(line):
            if not _OTHER.search(line[: m.start()]):
                secs.add("§" + m.group(1))
    return eqs, secs


def indexed() -> tuple[set[str], set[str]]:
    """The items of the page's two tables (their first cells; a range "(2.4)-(2.9)" is each)."""
    eqs, secs = set(), set()
    for line in PAGE.read_text().splitlines():
        m = re.match(r"\| ([^|]+) \|", line)
        if not m or m.group(1).strip() in ("item", "---"):
            continue
        cell = m.group(1)
        e, s = cited(cell.replace("(", " (").replace("§", " §"))
        eqs |= e
        secs |= s
    return eqs, secs


def _files():
    for d in SCANNED:
        for f in sorted((ROOT / d).rglob("*")):
            rel = f.relative_to(ROOT).as_posix()
            if f.suffix in SUFFIXES and f.is_file() and rel not in SKIP and f != PAGE and "__pycache__" not in rel:
                yield rel, f


def test_the_scanner_finds_the_forms_the_code_uses():
    eqs, secs = cited(
        "tau = f_hat(x, u)   (3.5); eqs. 2.4\u20132.6 (Craig 6.45\u20136.47); (2.10)\u2013(2.12); q(2.0); (C9)\n"
        "Craig eq. 6.59; dissertation eq. 2.13; Featherstone (2008) eq. 2.63; §7.3.1; Craig 2005 §6.5"
    )
    assert eqs == {"(3.5)", "(2.4)", "(2.5)", "(2.6)", "(2.10)", "(2.11)", "(2.12)", "(C9)", "(2.13)"}, eqs
    assert secs == {"§7.3.1"}, secs


def test_every_equation_and_section_the_code_cites_is_in_the_index():
    eqs, secs = indexed()
    assert {"(2.1)", "(3.5)", "(4.10)", "(C9)"} <= eqs and {"§7.2", "§7.3.1"} <= secs  # the tables were read
    missing = {}
    for rel, f in _files():
        e, s = cited(f.read_text(errors="replace"))
        for item in (e - eqs) | (s - secs):
            missing.setdefault(item, []).append(rel)
    assert not missing, "cited but not in docs/references.md (a wrong number, or a row to add): " + "; ".join(
        f"{k} in {', '.join(v)}" for k, v in sorted(missing.items())
    )


def test_a_citation_missing_from_the_index_is_caught(tmp_path):
    """Positive control: an equation the dissertation does not have is not in the index."""
    eqs, _ = indexed()
    e, _ = cited("the gravity of the dissertation's (2.40)")
    assert e == {"(2.40)"} and not e <= eqs
