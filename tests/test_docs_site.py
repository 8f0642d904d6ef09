"""The documentation site (``make docs``, issue 36): built here in-process from ``docs/`` with
warnings as errors, then read back as HTML.

* the build passes with ``-W`` (a docstring that does not render, a Markdown link or a
  ``:guide:`` pointer to a missing page or heading anchor is a warning);
* every local ``href`` and ``src`` of every page points to a file of the built site and, with
  a ``#fragment``, to an ``id`` of that file (an independent check of Sphinx's and MyST's);
* no page shows a ``design-notes.md#`` pointer as text (the viewcode listings under
  ``_modules/``, the source as written, excepted);
* the landing page links to getting started, every guide and every reference section, and
  every page carries the version and the licence;
* every module of the package has its reference page, listed in a section of ``docs/api/``.

The build takes about a minute on one free core (a few on a loaded one); it writes
autosummary's pages into ``docs/api/generated`` (git-ignored), as ``make docs`` does.
"""

from __future__ import annotations

import pkgutil
import re
from html.parser import HTMLParser
from pathlib import Path
from urllib.parse import unquote, urlsplit

import pytest

import torchrl_bier

# one build, in one xdist worker (make test runs --dist loadgroup): the build writes
# docs/api/generated
pytestmark = pytest.mark.xdist_group("docs_site")

ROOT = Path(__file__).resolve().parents[1]
DOCS = ROOT / "docs"

#: The guides: the repository's Markdown pages, each a page of the site.
GUIDES = (
    "fidelity",
    "paper",
    "rexrov2",
    "design-notes",
    "reliability",
    "results",
    "REPRODUCTION",
    "benchmarks",
    "experiments",
)
#: The reference's sections, by concept.
REFERENCE = ("replay-buffers", "environments", "agents", "training", "cli")


class _Page(HTMLParser):
    """The ids and the local link targets of one HTML page."""

    def __init__(self):
        super().__init__(convert_charrefs=True)
        self.ids: set[str] = set()
        self.links: list[str] = []
        self.text: list[str] = []

    def handle_starttag(self, tag, attrs):
        attrs = dict(attrs)
        for key in ("id", "name") if tag == "a" else ("id",):
            if attrs.get(key):
                self.ids.add(attrs[key])
        for key in ("href", "src"):
            value = attrs.get(key)
            if value is None or tag == "link" and attrs.get("rel") == "canonical":
                continue
            parts = urlsplit(value)
            if not (parts.scheme or parts.netloc):  # a page or file of the site
                self.links.append(value)

    def handle_data(self, data):
        self.text.append(data)


def _parse(path: Path) -> _Page:
    page = _Page()
    page.feed(path.read_text(encoding="utf-8"))
    return page


@pytest.fixture(scope="module")
def site(tmp_path_factory) -> Path:
    """The site, built from ``docs/`` as ``make docs`` builds it (``-W --keep-going``)."""
    from sphinx.cmd.build import build_main

    out = tmp_path_factory.mktemp("site")
    args = ["-b", "html", "-q", "-W", "--keep-going", "-d", str(out / ".doctrees")]
    status = build_main([*args, str(DOCS), str(out / "html")])
    assert status == 0, "the site does not build with warnings as errors (see stderr)"
    return out / "html"


@pytest.fixture(scope="module")
def pages(site) -> dict[Path, _Page]:
    return {p: _parse(p) for p in site.rglob("*.html")}


def broken_links(site: Path, pages: dict[Path, _Page]) -> list[str]:
    """``page: link (why)`` for every local link that does not resolve."""
    bad = []
    for path, page in pages.items():
        for link in page.links:
            parts = urlsplit(link)
            target = path
            if parts.path:
                target = (path.parent / unquote(parts.path)).resolve()
                if not target.is_relative_to(site.resolve()):
                    bad.append(f"{path.relative_to(site)}: {link} (outside the site)")
                    continue
                if target.is_dir():
                    target = target / "index.html"
                if not target.is_file():
                    bad.append(f"{path.relative_to(site)}: {link} (no such file)")
                    continue
            fragment = unquote(parts.fragment)
            if fragment and target.suffix == ".html":
                ids = pages[target].ids if target in pages else _parse(target).ids
                if fragment not in ids:
                    bad.append(f"{path.relative_to(site)}: {link} (no id #{fragment})")
    return bad


def test_every_local_link_and_anchor_of_the_site_resolves(site, pages):
    assert len(pages) > 100  # the guides and one page per module
    bad = broken_links(site, pages)
    assert not bad, f"{len(bad)} broken links:\n" + "\n".join(bad[:50])


def test_the_link_check_finds_a_missing_page_and_a_missing_anchor(tmp_path):
    (tmp_path / "a.html").write_text(
        '<p id="x"><a href="a.html#x">ok</a> <a href="#x">ok</a>'
        '<a href="b.html">missing</a> <a href="a.html#y">no anchor</a>'
        '<a href="https://example.org/c.html">external</a></p>'
    )
    pages = {tmp_path / "a.html": _parse(tmp_path / "a.html")}
    assert broken_links(tmp_path, pages) == [
        "a.html: b.html (no such file)",
        "a.html: a.html#y (no id #y)",
    ]


def test_no_page_shows_a_design_notes_pointer_as_text(site, pages):
    shown = [
        str(path.relative_to(site))
        for path, page in pages.items()
        if "_modules" not in path.relative_to(site).parts
        and "design-notes.md#" in "".join(page.text)
    ]
    assert not shown, f"design-notes.md# as text in: {shown}"


def _links_from(site: Path, page: _Page, base: Path) -> set[str]:
    """The pages (relative to the site, without ``.html``) that ``page`` links to."""
    out = set()
    for link in page.links:
        path = urlsplit(link).path
        if path.endswith(".html"):
            target = (base.parent / path).resolve().relative_to(site.resolve())
            out.add(str(target.with_suffix("")))
    return out


def test_the_landing_page_links_to_getting_started_every_guide_and_reference_section(
    site, pages
):
    index = site / "index.html"
    linked = _links_from(site, pages[index], index)
    expected = {"getting-started", *GUIDES, *(f"api/{s}" for s in REFERENCE)}
    assert expected <= linked, sorted(expected - linked)
    # the getting-started page is the README, included: its sections are there
    text = "".join(pages[site / "getting-started.html"].text)
    for heading in ("Install", "The buffer, as a drop-in", "The vehicle"):
        assert heading in text
    assert "make demo" in text and "make test" in text


def test_every_page_shows_the_version_and_the_licence(site, pages):
    footer = f"torchrl-bier {torchrl_bier.__version__}"
    missing = [
        str(path.relative_to(site))
        for path, page in pages.items()
        if not re.search(
            re.escape(footer) + r"\s*·\s*MIT licence",
            " ".join("".join(page.text).split()),
        )
    ]
    assert not missing, f"pages without the version and licence footer: {missing[:10]}"


def test_the_search_index_covers_guides_and_reference(site):
    index = (site / "searchindex.js").read_text(encoding="utf-8")
    for doc in ("design-notes", "results", "getting-started", "api/replay-buffers"):
        assert f'"{doc}"' in index, doc
    assert "bierreplaybuff" in index  # a term of the reference (stemmed)


def _modules() -> set[str]:
    names = {"torchrl_bier"}
    for info in pkgutil.walk_packages(torchrl_bier.__path__, "torchrl_bier."):
        names.add(info.name)
    return names


def _listed() -> list[str]:
    """The modules the reference's sections list in their autosummary tables."""
    names = []
    for rst in sorted((DOCS / "api").glob("*.rst")):
        names += re.findall(r"^ {3}(torchrl_bier[\w.]*)\s*$", rst.read_text(), re.M)
    return names


def test_every_module_of_the_package_is_in_the_reference_once():
    listed = _listed()
    assert len(listed) == len(set(listed)), "a module listed twice"
    assert set(listed) == _modules(), (
        f"not in docs/api/*.rst: {sorted(_modules() - set(listed))}; "
        f"no such module: {sorted(set(listed) - _modules())}"
    )


def test_every_module_has_its_reference_page(site):
    missing = [
        m
        for m in _modules()
        if not (site / "api" / "generated" / f"{m}.html").is_file()
    ]
    assert not missing, missing
