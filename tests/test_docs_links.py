"""The README's and docs/' links between pages land: every relative link names a file that exists
and, with ``#anchor``, a heading of that file as GitHub spells its anchor."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PAGES = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]
LINK = re.compile(r"\[(?:[^\]]|\][^(])*?\]\(([^)\s]+)\)")
FENCE = re.compile(r"^(```|~~~)")


def _prose(text: str) -> list[tuple[int, str]]:
    """(line number, line) of the page's lines outside fenced code blocks."""
    out, fenced = [], False
    for number, line in enumerate(text.splitlines(), 1):
        if FENCE.match(line.strip()):
            fenced = not fenced
            continue
        if not fenced:
            out.append((number, line))
    return out


def slug(heading: str) -> str:
    """GitHub's anchor for a heading: lower case, punctuation dropped (hyphens and underscores
    kept), each space a hyphen."""
    text = re.sub(r"`", "", heading.strip().lower())
    text = re.sub(r"[^\w\- ]", "", text)
    return text.replace(" ", "-")


def anchors(path: Path) -> set[str]:
    """Every heading anchor of a Markdown page, repeated headings numbered as GitHub numbers them."""
    seen: dict[str, int] = {}
    found = set()
    for _, line in _prose(path.read_text(encoding="utf-8")):
        m = re.match(r"^#{1,6}\s+(.*?)\s*#*\s*$", line)
        if not m:
            continue
        base = slug(m.group(1))
        n = seen.get(base, 0)
        seen[base] = n + 1
        found.add(base if n == 0 else f"{base}-{n}")
    return found


def links(path: Path) -> list[tuple[int, str]]:
    """(line number, target) of each Markdown link in the page's prose."""
    out = []
    for number, line in _prose(path.read_text(encoding="utf-8")):
        line = re.sub(r"`[^`]*`", "", line)  # code spans hold brackets that are not links
        out.extend((number, m.group(1)) for m in LINK.finditer(line))
    return out


def test_the_slug_follows_githubs_rule():
    assert slug("Exploring the plume's open edges") == "exploring-the-plumes-open-edges"
    assert slug("`CloseContour` at the finer levels: a fix, and what it moved") == \
        "closecontour-at-the-finer-levels-a-fix-and-what-it-moved"
    assert slug("200 worlds, seed 2: the paper's tree") == "200-worlds-seed-2-the-papers-tree"


@pytest.mark.parametrize("page", PAGES, ids=lambda p: p.name)
def test_every_link_between_pages_lands(page):
    broken = []
    for number, target in links(page):
        if re.match(r"^[a-z][a-z0-9+.-]*:", target):  # http:, mailto: ... are not checked here
            continue
        file_part, _, anchor = target.partition("#")
        dest = (page.parent / file_part).resolve() if file_part else page
        if not dest.exists():
            broken.append(f"{page.name}:{number}: {target} (no such file)")
        elif anchor and dest.suffix == ".md" and anchor not in anchors(dest):
            broken.append(f"{page.name}:{number}: {target} (no heading with that anchor)")
    assert not broken, "\n".join(broken)


@pytest.mark.parametrize("name", ["benchmark.md", "robust-search-log.md"])
def test_the_long_pages_contents_list_every_section_in_order(name: str):
    page = ROOT / "docs" / name
    lines = _prose(page.read_text(encoding="utf-8"))
    headings = [slug(m.group(2)) for _, line in lines if (m := re.match(r"^(#{2,3})\s+(.*)$", line))]
    listed = [t[1:] for _, line in lines if re.match(r"^\s*- \[", line)
              for t in [LINK.search(line).group(1)] if t.startswith("#")]  # type: ignore[union-attr]
    contents = listed[:len(headings)]
    assert contents == headings, f"docs/{name}: the contents at the top and the sections differ"
