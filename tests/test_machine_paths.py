"""No tracked file records the machine that produced it: no absolute path of a checkout, an
interpreter, a Python installation, a temporary or a home folder
(``tools/strip_machine_paths.py`` rewrites them; its patterns are the ones checked here)."""

import importlib.util
import os
import subprocess
import sys

import pytest

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
SCRIPT = os.path.join(REPO, "tools", "strip_machine_paths.py")


def _load():
    spec = importlib.util.spec_from_file_location("strip_machine_paths", SCRIPT)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


strip_machine_paths = _load()


def test_no_tracked_file_holds_a_machine_path():
    found = strip_machine_paths.rewrite(REPO, check=True)
    assert found == [], (
        f"{len(found)} tracked files hold absolute machine paths (run python "
        f"tools/strip_machine_paths.py): {found[:10]}"
    )


def test_the_scan_covers_the_tracked_text_files():
    names = strip_machine_paths.tracked_text_files(REPO)
    assert "README.md" in names and "torchrl_bier/data/fixed_pid_poles.json" in names
    assert not any(n.endswith(".pt") for n in names)  # binary files are skipped


# the machine paths are spelt in two pieces, so that this file holds none itself
ROOT = "/" + "work/main/"
TMP = "/" + "tmp/"


@pytest.mark.parametrize(
    "text, expected",
    [
        (f'["{ROOT}.venv/bin/python", "-m", "x"]', '["python", "-m", "x"]'),
        ("nice -n 10 /usr/local/bin/python3 -m x", "nice -n 10 python -m x"),
        ("/usr/bin/python3.11 -c 1", "python -c 1"),
        (f'"{ROOT}docs/results/a.json"', '"docs/results/a.json"'),
        (f"--out {TMP}dwork/final.json", "--out dwork/final.json"),
        ("/" + "root/.pyenv/versions/3.11.7/lib/python3.11/m/x.py:2", "m/x.py:2"),
        ("/" + "home/ann/src/x", "~/src/x"),
        ("/" + "root/.cache/x", "~/.cache/x"),
    ],
)
def test_machine_paths_become_portable(text, expected):
    assert strip_machine_paths.strip(text) == expected
    assert strip_machine_paths.MACHINE_PATH.search(text)
    assert not strip_machine_paths.MACHINE_PATH.search(expected)
    assert (
        strip_machine_paths.strip(expected) == expected
    )  # a second run changes nothing


@pytest.mark.parametrize(
    "text",
    [
        ".venv/bin/python -m experiments.study",
        "$(VENV)/bin/python -m pytest",
        "runs/tmp/a and docs/work/x",
        "https://example.org/tmp/x",
        "a/root/b",
    ],
)
def test_relative_paths_urls_and_variables_are_left_alone(text):
    assert strip_machine_paths.strip(text) == text
    assert not strip_machine_paths.MACHINE_PATH.search(text)


def test_the_script_runs_from_the_repository_root():
    out = subprocess.run(
        [sys.executable, SCRIPT, "--check"], cwd=REPO, capture_output=True, text=True
    )
    assert out.returncode == 0, out.stdout + out.stderr
    assert "0 tracked files hold machine paths" in out.stderr
