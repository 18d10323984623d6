"""The documentation's links and file references resolve.

For README.md and every docs/*.md:

* every relative markdown link ``[text](path)``, ``[text](path#anchor)`` and ``[text](#anchor)``
  (images too) points at a file or directory of the repository, and its ``#anchor`` is the
  slug of a heading of the target file, by GitHub's rule: lowercase, punctuation dropped
  except ``-``, ``_`` and spaces, spaces to ``-``, a repeated slug numbered ``-1``, ``-2``...;
* every repository path written in backticks (``gcs/...``, ``sitl/...``, ``contract/...``,
  ``docs/...``, ``missions/...``, ``tests/...``, ``tools/...``) exists: this is what catches a
  module reference left behind by a move;
* every table has as many cells in each row as in its header.

And for the code: a docstring or comment that names a doc section, ``docs/x.md, "Section"``
(or ``docs/x.md, section "Section"``, or ``docs/x.md#anchor``), names a heading that exists.

Fenced code blocks are not prose: links and paths inside them are not checked. Pure text
processing, no network, no imports of the project.
"""
from __future__ import annotations

import re
import sys
import unicodedata
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
DOCS = [ROOT / "README.md"] + sorted((ROOT / "docs").glob("*.md"))

# Docs whose backticked paths another branch is fixing: a strict xfail of the path check, so
# the suite says so (XPASS) once they are whole and the entry must go. Their links are checked.
PENDING_PATHS: dict[str, str] = {}
# Code comments naming an architecture.md section that is not there under that name (neither
# the code nor architecture.md is this test's to change): (file, section) pairs, strict xfail.
PENDING_SECTIONS: set[tuple[str, str]] = set()

FENCE = re.compile(r"^\s*(```|~~~)")
HEADING = re.compile(r"^\s{0,3}(#{1,6})\s+(.*?)\s*#*\s*$")
LINK = re.compile(r"!?\[(?:[^\]\\]|\\.)*\]\(\s*<?([^)\s>]+)>?(?:\s+\"[^\"]*\")?\s*\)")
CODE_SPAN = re.compile(r"(`+)(.+?)\1")
CELL_SEP = re.compile(r"(?<!\\)\|")                    # an unescaped pipe
CODE_DIRS = ("gcs", "sitl", "contract", "tests", "tools")
DOC_REF = re.compile(r"docs/([\w-]+\.md)(?:#([\w-]+)|,?\s+(?:section\s+)?\"([^\"]+)\")?")
REPO_PATH = re.compile(r"^(?:gcs|sitl|contract|docs|missions|tests|tools)/[\w./*-]*$")
EXTERNAL = re.compile(r"^[a-zA-Z][a-zA-Z0-9+.-]*:")   # http:, https:, mailto:, ...


def prose_lines(text: str) -> list[tuple[int, str]]:
    """(line number, line) outside fenced code blocks."""
    out, fenced = [], False
    for n, line in enumerate(text.splitlines(), 1):
        if FENCE.match(line):
            fenced = not fenced
            continue
        if not fenced:
            out.append((n, line))
    return out


def slug(heading: str) -> str:
    """GitHub's anchor for a heading's text."""
    text = re.sub(r"!?\[([^\]]*)\]\([^)]*\)", r"\1", heading)     # a link's text only
    text = text.lower()
    text = "".join(ch for ch in text
                   if ch in "-_ " or unicodedata.category(ch)[0] in "LNM")
    return text.replace(" ", "-")


def anchors(path: Path) -> set[str]:
    seen: dict[str, int] = {}
    out = set()
    for _, line in prose_lines(path.read_text(encoding="utf-8")):
        m = HEADING.match(line)
        if not m:
            continue
        s = slug(m.group(2))
        k = seen.get(s, 0)
        seen[s] = k + 1
        out.add(s if k == 0 else f"{s}-{k}")
    return out


def without_code_spans(line: str) -> str:
    return CODE_SPAN.sub(lambda m: " " * len(m.group(0)), line)


def link_problems(doc: Path) -> list[str]:
    problems = []
    rel = doc.relative_to(ROOT)
    for n, line in prose_lines(doc.read_text(encoding="utf-8")):
        for m in LINK.finditer(without_code_spans(line)):
            target = m.group(1)
            if EXTERNAL.match(target):
                continue
            path_part, _, anchor = target.partition("#")
            dest = (doc.parent / path_part).resolve() if path_part else doc
            if not dest.exists():
                problems.append(f"{rel}:{n}: link to missing file {target!r}")
                continue
            if anchor:
                if dest.is_dir() or dest.suffix != ".md":
                    problems.append(f"{rel}:{n}: anchor on a non-markdown target {target!r}")
                elif anchor not in anchors(dest):
                    problems.append(f"{rel}:{n}: no heading #{anchor} in {dest.relative_to(ROOT)}")
    return problems


def path_problems(doc: Path) -> list[str]:
    problems = []
    rel = doc.relative_to(ROOT)
    for n, line in prose_lines(doc.read_text(encoding="utf-8")):
        for m in CODE_SPAN.finditer(line):
            text = m.group(2).strip()
            text = re.split(r"::|:(?=\d)", text)[0]          # tests/x.py::test_y, gcs/x.py:12
            if not REPO_PATH.match(text):
                continue
            hits = list(ROOT.glob(text)) if "*" in text else [ROOT / text]
            if not any(p.exists() for p in hits):
                problems.append(f"{rel}:{n}: `{m.group(2)}` does not exist")
    return problems


def table_problems(doc: Path) -> list[str]:
    problems = []
    rel = doc.relative_to(ROOT)
    block: list[tuple[int, str]] = []
    for n, line in prose_lines(doc.read_text(encoding="utf-8")) + [(-1, "")]:
        if line.lstrip().startswith("|"):
            block.append((n, line))
            continue
        if block:
            width = [len(CELL_SEP.split(row.strip().removeprefix("|").removesuffix("|"))) for _, row in block]
            for (m, _), w in zip(block, width):
                if w != width[0]:
                    problems.append(f"{rel}:{m}: {w} cells, the header at line {block[0][0]} has {width[0]}")
            block = []
    return problems


def headings(path: Path) -> set[str]:
    return {HEADING.match(line).group(2).strip().lower()
            for _, line in prose_lines(path.read_text(encoding="utf-8")) if HEADING.match(line)}


def code_doc_refs() -> list[tuple[str, int, str, str | None, str | None]]:
    """(file, line, doc, anchor, section name) for every docs/x.md reference in the code."""
    refs = []
    for d in CODE_DIRS:
        for py in sorted((ROOT / d).rglob("*.py")):
            if py == Path(__file__).resolve():
                continue
            text = py.read_text(encoding="utf-8")
            for m in DOC_REF.finditer(text):
                line = text.count("\n", 0, m.start()) + 1
                refs.append((str(py.relative_to(ROOT)), line, m.group(1), m.group(2), m.group(3)))
    return refs


def doc_ref_problem(doc: str, anchor: str | None, section: str | None) -> str | None:
    target = ROOT / "docs" / doc
    if not target.exists():
        return f"docs/{doc} does not exist"
    if anchor and anchor not in anchors(target):
        return f"no heading #{anchor} in docs/{doc}"
    if section and " ".join(section.split()).lower() not in headings(target):
        return f"no heading {section!r} in docs/{doc}"
    return None


def _param(doc: Path, pending: dict[str, str] | None = None):
    rel = str(doc.relative_to(ROOT))
    marks = [pytest.mark.xfail(strict=True, reason=pending[rel])] if pending and rel in pending else []
    return pytest.param(doc, id=rel, marks=marks)


@pytest.mark.parametrize("doc", [_param(d) for d in DOCS])
def test_links_resolve(doc):
    assert link_problems(doc) == []


@pytest.mark.parametrize("doc", [_param(d, PENDING_PATHS) for d in DOCS])
def test_backticked_repo_paths_exist(doc):
    assert path_problems(doc) == []


@pytest.mark.parametrize("doc", [_param(d) for d in DOCS])
def test_tables_have_one_value_per_column(doc):
    assert table_problems(doc) == []


def test_code_points_at_doc_sections_that_exist():
    refs = code_doc_refs()
    assert any(sec for *_, sec in refs), "the docs/x.md reference pattern no longer matches anything"
    problems = [f"{f}:{n}: {p}" for f, n, doc, anchor, sec in refs
                if (p := doc_ref_problem(doc, anchor, sec)) and (f, sec) not in PENDING_SECTIONS]
    assert problems == []


@pytest.mark.parametrize("where,section", sorted(PENDING_SECTIONS))
@pytest.mark.xfail(strict=True, reason="a code comment names an architecture.md section that does not exist yet")
def test_pending_section_references(where, section):
    refs = [r for r in code_doc_refs() if r[0] == where and r[4] == section]
    assert refs and all(doc_ref_problem(doc, a, sec) is None for _, _, doc, a, sec in refs)


def test_docs_are_found():
    names = {str(d.relative_to(ROOT)) for d in DOCS}
    assert {"README.md", "docs/control.md", "docs/model.md", "docs/missions.md"} <= names
    assert set(PENDING_PATHS) <= names, "a PENDING_PATHS entry names a doc that no longer exists"


# ------------------------------------------------------------------ the checker itself
def test_slug_follows_github():
    assert slug("Open-loop flare (the paper's mode)") == "open-loop-flare-the-papers-mode"
    assert slug("Attitude law (onboard)") == "attitude-law-onboard"
    assert slug("`gcs run`") == "gcs-run"
    assert slug("### Choice and feasibility".lstrip("# ")) == "choice-and-feasibility"
    assert slug("Summary JSON") == "summary-json"
    assert slug("x_max and θ") == "x_max-and-θ"


def test_checker_catches_a_broken_link_anchor_and_path(tmp_path, monkeypatch):
    root = tmp_path
    (root / "docs").mkdir()
    (root / "docs" / "b.md").write_text("# Title\n\n## Closed-loop flare\n\n## Same\n\n## Same\n")
    (root / "gcs").mkdir()
    (root / "gcs" / "real.py").write_text("")
    (root / "missions").mkdir()
    (root / "missions" / "m.yaml").write_text("")
    doc = root / "docs" / "a.md"
    doc.write_text(
        "# A\n\n## Here\n\n"
        "[ok](b.md#closed-loop-flare) [ok](b.md#same-1) [ok](#here) [ok](../gcs/real.py)\n"
        "[ext](https://example.org/x#y) `gcs/real.py` `missions/*.yaml`\n"
        "[bad file](c.md) [bad anchor](b.md#open-loop-flare) [bad local](#there)\n"
        "`gcs/flare.py` `tests/test_gone.py::test_x`\n"
        "```\n[in a fence](nowhere.md) `gcs/in_fence.py`\n```\n")
    monkeypatch.setattr(sys.modules[__name__], "ROOT", root)
    assert link_problems(doc) == [
        "docs/a.md:7: link to missing file 'c.md'",
        "docs/a.md:7: no heading #open-loop-flare in docs/b.md",
        "docs/a.md:7: no heading #there in docs/a.md",
    ]
    assert path_problems(doc) == [
        "docs/a.md:8: `gcs/flare.py` does not exist",
        "docs/a.md:8: `tests/test_gone.py::test_x` does not exist",
    ]


def test_checker_catches_a_misaligned_table_and_a_dangling_code_reference(tmp_path, monkeypatch):
    root = tmp_path
    (root / "docs").mkdir()
    doc = root / "docs" / "t.md"
    doc.write_text("# T\n\n## Closed-loop flare\n\n| a | b |\n|---|---|\n| 1 | 2 |\n| 1 \\| 1 | 2 |\n"
                   "| 1 | 2 | 3 |\n\n```\n| in | a | fence |\n```\n")
    (root / "gcs").mkdir()
    (root / "gcs" / "m.py").write_text('"""See docs/t.md, "Closed-loop flare", docs/t.md, section\n'
                                      '    "Open-loop flare", docs/t.md#closed-loop-flare and docs/gone.md."""\n')
    monkeypatch.setattr(sys.modules[__name__], "ROOT", root)
    assert table_problems(doc) == ["docs/t.md:9: 3 cells, the header at line 5 has 2"]
    refs = code_doc_refs()
    assert [(r[1], r[2], r[3], r[4]) for r in refs] == [
        (1, "t.md", None, "Closed-loop flare"), (1, "t.md", None, "Open-loop flare"),
        (2, "t.md", "closed-loop-flare", None), (2, "gone.md", None, None)]
    assert [doc_ref_problem(*r[2:]) for r in refs] == [
        None, "no heading 'Open-loop flare' in docs/t.md", None, "docs/gone.md does not exist"]
