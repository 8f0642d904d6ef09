"""Every ``Examples:`` block of the package runs and prints what it claims.

Collects every module of ``torchrl_bier`` (so a new module is covered without editing this file).
"""

import doctest
import importlib
import pkgutil

import pytest

import torchrl_bier

MODULES = sorted(
    m.name for m in pkgutil.walk_packages(torchrl_bier.__path__, "torchrl_bier.")
)
# Modules whose docstrings hold only shell examples (not Python).
SHELL_ONLY = {"torchrl_bier.cli"}


@pytest.mark.filterwarnings("ignore:No target network updater")
@pytest.mark.parametrize("name", [m for m in MODULES if m not in SHELL_ONLY])
def test_docstring_examples(name, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)  # examples that write files write them here
    module = importlib.import_module(name)
    result = doctest.testmod(
        module, optionflags=doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE
    )
    assert result.failed == 0, result


def test_the_examples_cover_the_package():
    """Most modules carry runnable examples (a module without any is an exception, not the rule)."""
    attempted = {}
    for name in MODULES:
        if name in SHELL_ONLY:
            continue
        finder = doctest.DocTestFinder()
        attempted[name] = sum(
            len(t.examples) for t in finder.find(importlib.import_module(name))
        )
    without = sorted(
        n for n, k in attempted.items() if k == 0 and not n.endswith("__init__")
    )
    assert len(without) <= len(attempted) // 4, without
