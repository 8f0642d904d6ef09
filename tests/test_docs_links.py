"""Every link of the project's pages resolves from a clone (issue 27).

* every relative Markdown link of the hand-written pages (``docs/*.md`` and
  ``docs/benchmarks/*.md``; not the generated study reports under ``docs/results``)
  points to a file of the repository and, with a ``#anchor``, to a heading of that file
  (GitHub's anchor rule, :func:`github_anchor`);
* every ``docs/<page>.md`` path cited in the Python sources (docstrings, comments, report
  strings) resolves the same way, from the repository root;
* no tracked file cites the files outside the repository (the paper and its readings
  live in ``docs/paper.md`` and ``docs/rexrov2.md``).

README.md is left out while its links are rewritten (:data:`CHECK_README`): setting it to
``True`` adds it to all three checks.
"""

from __future__ import annotations

import re
import subprocess
from functools import cache
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]

#: Whether README.md is checked too (one line to flip once its links are fixed).
CHECK_README = True

#: The hand-written pages whose links are checked.
PAGES = sorted(
    [*ROOT.glob("docs/*.md"), *ROOT.glob("docs/benchmarks/*.md")]
    + ([ROOT / "README.md"] if CHECK_README else [])
)

# Built from parts so that this file does not match itself.
_OUTSIDE = re.compile(
    r"(?:\.\./)+"
    + "shared/"
    + r"|\bshared/(?:reference|paper)\b"
    + r"|\bpaper-"
    + "spec"
    + r"\b"
    + r"|\bspec "
    + r"section \d"
)
_FENCE = re.compile(r"^\s*(```|~~~)")
_HEADING = re.compile(r"^ {0,3}(#{1,6})\s+(.*?)\s*#*\s*$")
_INLINE_LINK = re.compile(
    r"!?\[(?:[^\[\]]|\[[^\]]*\])*\]\(\s*<?([^)\s>]+)>?(?:\s+[\"'(][^)]*)?\)"
)
_REF_LINK = re.compile(r"^ {0,3}\[[^\]]+\]:\s*<?(\S+?)>?(?:\s+.*)?$")
_CODE_SPAN = re.compile(r"`+[^`]*`+")
_DOCS_PATH = re.compile(r"(?<![\w/.-])(docs/[\w./-]+\.md)(#[\w-]+)?")


def github_anchor(heading: str) -> str:
    """GitHub's anchor of a heading: link syntax and markup dropped, lower-case,
    punctuation dropped (letters, digits, ``_``, ``-`` and spaces stay), spaces to ``-``.

    Examples:
        >>> github_anchor("1. BIER (section IV): two memories")
        '1-bier-section-iv-two-memories'
        >>> github_anchor("`envs-task` — the reward")
        'envs-task--the-reward'
    """
    text = re.sub(r"!?\[([^\]]*)\]\([^)]*\)", r"\1", heading)
    text = re.sub(r"<[^>]+>", "", text).lower()
    text = "".join(c for c in text if c.isalnum() or c in "_- ")
    return text.replace(" ", "-")


def _prose_lines(text: str):
    """(line number, line) of the lines outside fenced code blocks."""
    fenced = False
    for n, line in enumerate(text.splitlines(), 1):
        if _FENCE.match(line):
            fenced = not fenced
            continue
        if not fenced:
            yield n, line


@cache
def anchors(path: Path) -> frozenset[str]:
    """The anchors of a Markdown file's headings (repeats get ``-1``, ``-2``, ...)."""
    seen: dict[str, int] = {}
    out = set()
    for _, line in _prose_lines(path.read_text(encoding="utf-8")):
        m = _HEADING.match(line)
        if not m:
            continue
        slug = github_anchor(m.group(2))
        k = seen.get(slug, 0)
        seen[slug] = k + 1
        out.add(slug if k == 0 else f"{slug}-{k}")
    return frozenset(out)


def markdown_links(path: Path) -> list[tuple[int, str]]:
    """The relative link targets of a page, with their line numbers (code excluded)."""
    links = []
    for n, line in _prose_lines(path.read_text(encoding="utf-8")):
        m = _REF_LINK.match(line)
        targets = [m.group(1)] if m else []
        targets += _INLINE_LINK.findall(_CODE_SPAN.sub("", line))
        for target in targets:
            if re.match(r"^[a-z][a-z0-9+.-]*:", target, re.I) or target.startswith(
                "//"
            ):
                continue  # http:, https:, mailto:, ...
            links.append((n, target))
    return links


def broken(base: Path, target: str) -> str | None:
    """Why ``target`` (relative to the directory ``base``) does not resolve, or ``None``."""
    path, _, anchor = target.partition("#")
    file = (base / path).resolve()
    if not file.exists():
        return "no such file"
    if not file.is_relative_to(ROOT):
        return "outside the repository"
    if anchor and file.suffix == ".md" and anchor.lower() not in anchors(file):
        return f"no heading #{anchor} in {file.relative_to(ROOT)}"
    return None


def _page_id(path: Path) -> str:
    return str(path.relative_to(ROOT))


@pytest.mark.parametrize("page", PAGES, ids=_page_id)
def test_page_links_resolve(page):
    bad = []
    for n, target in markdown_links(page):
        why = broken(
            page.parent, page.name + target if target.startswith("#") else target
        )
        if why:
            bad.append(f"{_page_id(page)}:{n}: ({target}) {why}")
    assert not bad, "broken links:\n" + "\n".join(bad)


@cache
def tracked_files() -> tuple[Path, ...]:
    """The repository's tracked files (git), or, outside a git checkout, its source files."""
    try:
        out = subprocess.run(
            ["git", "ls-files", "-z"],
            cwd=ROOT,
            capture_output=True,
            check=True,
            text=True,
        ).stdout
        files = [ROOT / p for p in out.split("\0") if p]
    except (OSError, subprocess.CalledProcessError):
        skip = {".git", ".venv", "build", "dist", "__pycache__", "runs"}
        files = [
            p
            for p in ROOT.rglob("*")
            if p.is_file() and not skip.intersection(p.relative_to(ROOT).parts)
        ]
    return tuple(p for p in files if p.is_file())


def test_python_sources_cite_existing_pages():
    bad = []
    sources = [p for p in tracked_files() if p.suffix == ".py"]
    assert sources, "no Python sources found"
    for src in sources:
        text = src.read_text(encoding="utf-8", errors="replace")
        for n, line in enumerate(text.splitlines(), 1):
            for path, anchor in _DOCS_PATH.findall(line):
                why = broken(ROOT, path + anchor)
                if why:
                    bad.append(f"{src.relative_to(ROOT)}:{n}: {path}{anchor}: {why}")
    assert not bad, "docs/ paths that do not resolve:\n" + "\n".join(bad)


def test_no_citation_of_files_outside_the_repository():
    bad = []
    for f in tracked_files():
        if f.name == "README.md" and f.parent == ROOT and not CHECK_README:
            continue
        text = f.read_bytes().decode("utf-8", errors="ignore")
        for n, line in enumerate(text.splitlines(), 1):
            if _OUTSIDE.search(line):
                bad.append(f"{f.relative_to(ROOT)}:{n}: {line.strip()[:120]}")
    assert not bad, (
        "citations of files outside the repository (use docs/paper.md, docs/rexrov2.md):\n"
        + "\n".join(bad)
    )


def test_github_anchor_rule():
    assert github_anchor("Design notes") == "design-notes"
    assert github_anchor("envs-task") == "envs-task"
    assert github_anchor("6. Evaluation (section VII, Table 1)") == (
        "6-evaluation-section-vii-table-1"
    )
    assert github_anchor("Fidelity to the paper") == "fidelity-to-the-paper"
    assert github_anchor("[Link](x.md) and `code`") == "link-and-code"
