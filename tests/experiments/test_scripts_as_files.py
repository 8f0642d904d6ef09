"""``python experiments/<name>.py`` (and ``benchmarks/``), the habit of anyone who sees a
script: it works, or it prints one line pointing to ``python -m experiments.<name>``."""

import ast
import glob
import importlib.util
import os
import subprocess
import sys

import pytest

REPO = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
PACKAGES = ("experiments", "benchmarks")


def _scripts():
    """The repository-relative paths of the scripts with a ``__main__`` block."""
    out = []
    for package in PACKAGES:
        for path in sorted(glob.glob(os.path.join(REPO, package, "*.py"))):
            text = open(path).read()
            if 'if __name__ == "__main__"' in text:
                out.append(os.path.relpath(path, REPO))
    return out


def _imports_a_package(path: str) -> bool:
    """Whether the script imports ``experiments``/``benchmarks`` (or relatively), anywhere."""
    tree = ast.parse(open(os.path.join(REPO, path)).read())
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom):
            if node.level or (node.module or "").split(".")[0] in PACKAGES:
                return True
        elif isinstance(node, ast.Import):
            if any(a.name.split(".")[0] in PACKAGES for a in node.names):
                return True
    return False


def _env():
    """This environment without ``PYTHONPATH``: as a shell where the repository is not on the
    path."""
    return {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}


SCRIPTS = _scripts()


def test_the_scripts_are_found():
    assert {"experiments/study.py", "benchmarks/bench_buffers.py"} <= set(SCRIPTS)


@pytest.mark.parametrize("path", [p for p in SCRIPTS if _imports_a_package(p)])
def test_a_script_that_needs_its_package_says_how_to_run_it(path, tmp_path):
    proc = subprocess.run(
        [sys.executable, os.path.join(REPO, path), "--help"],
        cwd=tmp_path,
        env=_env(),
        capture_output=True,
        text=True,
        timeout=120,
    )
    module = path[: -len(".py")].replace("/", ".")
    lines = (proc.stdout + proc.stderr).strip().splitlines()
    assert proc.returncode == 1 and len(lines) == 1, lines
    assert lines[0].endswith(f"python -m {module}")


@pytest.mark.parametrize("path", [p for p in SCRIPTS if not _imports_a_package(p)])
def test_a_self_contained_script_imports_only_installed_modules(path):
    # what running it as a file needs: every module it imports (at the top or in a
    # function) is found without the repository on the path; found, not imported, so
    # that the check stays cheap
    tree = ast.parse(open(os.path.join(REPO, path)).read())
    names = {
        a.name for n in ast.walk(tree) if isinstance(n, ast.Import) for a in n.names
    }
    names |= {n.module for n in ast.walk(tree) if isinstance(n, ast.ImportFrom)}
    tops = sorted({name.split(".")[0] for name in names})
    assert tops and not set(tops) & set(PACKAGES)
    missing = [t for t in tops if importlib.util.find_spec(t) is None]
    assert not missing, missing
