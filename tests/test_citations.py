"""Every document the code, the docs and the report cite is in the repository, and every
section, equation and principle they cite by number exists in it."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
SOURCES = [*sorted((ROOT / "src").rglob("*.py")), *sorted((ROOT / "docs").glob("*.md")),
           ROOT / "README.md", *sorted((ROOT / "benchmarks").glob("*.py"))]
# Files a run writes (not part of the repository).
GENERATED = {"results.md"}

MD_REF = re.compile(r"\b([A-Za-z_][A-Za-z0-9_.-]*\.md)\b")
METHOD_SECTION = re.compile(r"method\.md,?\s+sections?\s+(\d+)(?:\s*[-,]\s*(\d+))?")
METHOD_EQ = re.compile(r"method\.md,?\s+eqs?\.?\s*\(?(\d+)")
DESIGN_PRINCIPLE = re.compile(r"design\.md,?\s+principles?\s+(\d+)")


def _texts():
    for path in SOURCES:
        yield path, path.read_text(encoding="utf-8")


def _repo_markdown() -> set[str]:
    return {p.name.lower() for p in ROOT.rglob("*.md") if ".git" not in p.parts}


def test_cited_documents_exist():
    have = _repo_markdown()
    dangling = []
    for path, text in _texts():
        for m in MD_REF.finditer(text):
            name = Path(m.group(1)).name.lower()
            if name not in have and name not in GENERATED:
                line = text.count("\n", 0, m.start()) + 1
                dangling.append(f"{path.relative_to(ROOT)}:{line}: {m.group(1)}")
    assert not dangling, "citations of files that are not in the repository:\n" + "\n".join(
        dangling)


def _headings(doc: str) -> set[int]:
    return {int(m.group(1)) for m in re.finditer(r"^#+\s+(\d+)\.", doc, re.MULTILINE)}


def test_cited_sections_equations_and_principles_exist():
    method = (ROOT / "docs" / "method.md").read_text(encoding="utf-8")
    design = (ROOT / "docs" / "design.md").read_text(encoding="utf-8")
    sections = _headings(method)
    equations = {int(m.group(1)) for m in re.finditer(r"\((\d+)[a-z']*\)\s*$", method,
                                                      re.MULTILINE)}
    equations |= {int(m.group(1)) for m in re.finditer(r"eqs? (\d+)-(\d+)", method)}
    for m in re.finditer(r"eqs (\d+)-(\d+)", method):
        equations |= set(range(int(m.group(1)), int(m.group(2)) + 1))
    principles = {int(m.group(1)) for m in re.finditer(r"^(\d+)\.\s+\*\*", design,
                                                       re.MULTILINE)}
    assert {1, 2, 3, 4, 5, 6, 7} <= sections and {1, 6, 7, 8, 9, 10} <= equations
    bad = []
    for path, text in _texts():
        where = path.relative_to(ROOT)
        for m in METHOD_SECTION.finditer(text):
            lo = int(m.group(1))
            hi = int(m.group(2) or lo)
            bad += [f"{where}: method.md section {k}" for k in range(lo, hi + 1)
                    if k not in sections]
        bad += [f"{where}: method.md eq ({m.group(1)})" for m in METHOD_EQ.finditer(text)
                if int(m.group(1)) not in equations]
        bad += [f"{where}: design.md principle {m.group(1)}"
                for m in DESIGN_PRINCIPLE.finditer(text) if int(m.group(1)) not in principles]
    assert not bad, "citations of parts that do not exist:\n" + "\n".join(bad)


@pytest.mark.parametrize("bad", ["see METHOD_MISSING.md section 2"])
def test_the_check_catches_a_dangling_citation(bad, tmp_path):
    # The regular expression finds the reference and the repository does not have it.
    m = MD_REF.search(bad)
    assert m is not None and m.group(1).lower() not in _repo_markdown()
