"""``python experiments/<name>.py`` (and ``benchmarks/``), the habit of anyone who sees a
script: it works, or it prints one line pointing to ``python -m experiments.<name>``."""

import ast
import glob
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
def test_a_self_contained_script_imports_as_a_file(path, tmp_path):
    # its module-level imports resolve without the repository on the path (what running
    # it as a file needs); run_name keeps its __main__ block (a benchmark) from running
    code = (
        "import runpy, sys; "
        f"sys.path = [p for p in sys.path if p not in ('', {REPO!r})]; "
        f"runpy.run_path({os.path.join(REPO, path)!r}, run_name='as_a_file')"
    )
    proc = subprocess.run(
        [sys.executable, "-c", code],
        cwd=tmp_path,
        env=_env(),
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert proc.returncode == 0, proc.stderr
