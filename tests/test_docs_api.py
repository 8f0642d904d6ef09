"""The API reference's set-up: ``make docs`` builds docs/api with autodoc and napoleon,
warnings as errors, and CI runs it after the tests (the build itself is CI's ``make docs``)."""

import os
import re

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def _read(*parts: str) -> str:
    with open(os.path.join(REPO, *parts)) as f:
        return f.read()


def test_the_sources_document_the_whole_package_from_its_docstrings():
    conf = _read("docs", "api", "conf.py")
    for ext in ("sphinx.ext.autodoc", "sphinx.ext.napoleon", "sphinx.ext.autosummary"):
        assert f'"{ext}"' in conf
    index = _read("docs", "api", "index.rst")
    assert re.search(r":recursive:\s*\n\s*\n\s*torchrl_bier\s*$", index)  # every module
    template = _read("docs", "api", "_templates", "autosummary", "module.rst")
    assert ".. automodule:: {{ fullname }}" in template and ":recursive:" in template


def test_make_docs_fails_on_a_warning_and_ci_runs_it_after_the_tests():
    makefile = _read("Makefile")
    assert "SPHINXOPTS ?= -W --keep-going" in makefile
    assert re.search(
        r"sphinx -b html .*\$\(SPHINXOPTS\) docs/api build/docs/api", makefile
    )
    assert '-e ".[docs]"' in makefile
    steps = [line.strip() for line in _read(".ci", "run").splitlines()]
    assert steps.index("make docs") > steps.index("make test")
    assert "sphinx" in _read("pyproject.toml").split("docs = [", 1)[1].split("]", 1)[0]
