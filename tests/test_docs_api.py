"""The documentation site's set-up: ``make docs`` builds docs/ (the guides through MyST, the
reference with autodoc, autosummary and napoleon) with warnings as errors, and CI runs it
after the tests (tests/test_docs_site.py builds the site too and checks its links)."""

import os
import re

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def _read(*parts: str) -> str:
    with open(os.path.join(REPO, *parts)) as f:
        return f.read()


def test_the_sources_document_the_whole_package_from_its_docstrings():
    conf = _read("docs", "conf.py")
    for ext in (
        "myst_parser",
        "sphinx.ext.autodoc",
        "sphinx.ext.napoleon",
        "sphinx.ext.autosummary",
    ):
        assert f'"{ext}"' in conf
    assert "sphinx.ext.intersphinx" not in conf  # nothing is fetched
    assert re.search(r"^myst_heading_anchors = [1-6]$", conf, re.M)
    template = _read("docs", "_templates", "autosummary", "module.rst")
    assert ".. automodule:: {{ fullname }}" in template


def test_make_docs_fails_on_a_warning_and_ci_runs_it_after_the_tests():
    makefile = _read("Makefile")
    assert "SPHINXOPTS ?= -W --keep-going" in makefile
    assert re.search(
        r"sphinx -b html .*\$\(SPHINXOPTS\) docs build/docs/html", makefile
    )
    steps = [line.strip() for line in _read(".ci", "run").splitlines()]
    assert steps.index("make docs") > steps.index("make test")
    pyproject = _read("pyproject.toml")
    docs = pyproject.split("\ndocs = [", 1)[1].split("]", 1)[0]
    assert "sphinx" in docs and "myst-parser" in docs
    # make test installs dev, which brings the docs extra: tests/test_docs_site.py builds
    dev = pyproject.split("\ndev = [", 1)[1].split("]", 2)[:2]
    assert "docs" in "]".join(dev)
