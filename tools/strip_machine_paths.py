"""Rewrites the absolute paths of the machine that produced a tracked file into portable ones.

Every text file ``git ls-files`` lists is read, and each absolute path of this kind of machine
is replaced, in place, by what it means anywhere:

- a Python interpreter (``/work/main/.venv/bin/python``, ``/usr/local/bin/python3``, ...):
  ``python``;
- a file of a Python installation (``/root/.pyenv/versions/3.11.7/lib/python3.11/x.py``, a
  ``site-packages`` file): its path inside the installation (``x.py``);
- a file of a checkout of the repository (``/work/<checkout>/docs/x.json``, or under this
  checkout's own root): its path relative to the repository (``docs/x.json``);
- a temporary folder's file (``/tmp/c/hopper``): its path inside it (``c/hopper``);
- a home folder's file (``/root/x``, ``/home/<user>/x``): ``~/x``.

Nothing else in a file changes, so ``git diff`` shows paths only. A second run changes nothing
(the rewritten text holds no such path). ``tests/test_machine_paths.py`` fails while a tracked
file holds one (the patterns are :data:`MACHINE_PATH`, which it imports).

Usage (from the repository root)::

    python tools/strip_machine_paths.py          # rewrite, print the files changed
    python tools/strip_machine_paths.py --check  # only list them; exit 1 if any
"""

from __future__ import annotations

import argparse
import os
import re
import subprocess
import sys

#: What a path is preceded by: not a character of a path nor a variable (so ``a/tmp/b`` and
#: ``$(VENV)/bin/python`` are no match).
_START = r"(?<![\w.~/+)}-])"
#: A path's folders, each followed by ``/``.
_DIRS = r"(?:[\w.+-]+/)*"
#: Python interpreters: ``/.../bin/python``, ``python3``, ``python3.11``.
_PYTHON = re.compile(_START + "/" + _DIRS + r"bin/python(?:\d+(?:\.\d+)?)?(?![\w./-])")
#: The prefix of a file inside a Python installation (its standard library or packages).
_PYTHON_LIB = re.compile(
    _START + "/" + _DIRS + r"lib/python\d+\.\d+/(?:site-packages/)?"
)
#: The root of a checkout of the repository on the machines that produced the records.
_CHECKOUT = re.compile(_START + r"/work/[\w.-]+/")
#: The root of a temporary folder.
_TEMP = re.compile(_START + r"/(?:var/)?tmp/")
#: The root of a home folder.
_HOME = re.compile(_START + r"/(?:root|home/[\w.-]+)/")

#: What ``tests/test_machine_paths.py`` refuses in a tracked file: any of the above.
MACHINE_PATH = re.compile(
    "|".join(p.pattern for p in (_PYTHON, _PYTHON_LIB, _CHECKOUT, _TEMP, _HOME))
)

#: This file and its test name the patterns themselves.
SELF = ("tools/strip_machine_paths.py", "tests/test_machine_paths.py")


def strip(text: str, *, repo_root: str | None = None) -> str:
    """``text`` with its machine paths rewritten (see the module docstring).

    Args:
        text: a file's contents.
        repo_root: this checkout's absolute root; a path under it becomes relative too.

    Examples:
        >>> strip('["/work/main/.venv/bin/python", "-m", "torchrl_bier.cli"]')
        '["python", "-m", "torchrl_bier.cli"]'
        >>> strip("see /work/main/docs/results/oracle-pid/s6.json and /tmp/c/hopper")
        'see docs/results/oracle-pid/s6.json and c/hopper'
        >>> strip("/root/.pyenv/versions/3.11.7/lib/python3.11/multiprocessing/x.py:254")
        'multiprocessing/x.py:254'
        >>> strip("runs/tmp/a and .venv/bin/python stay")
        'runs/tmp/a and .venv/bin/python stay'
    """
    text = _PYTHON.sub("python", text)
    text = _PYTHON_LIB.sub("", text)
    if repo_root:
        text = text.replace(repo_root.rstrip("/") + "/", "")
    text = _CHECKOUT.sub("", text)
    text = _TEMP.sub("", text)
    return _HOME.sub("~/", text)


def tracked_text_files(repo_root: str) -> list[str]:
    """The repository's tracked files (relative paths) that are text (UTF-8, no NUL byte),
    except :data:`SELF`."""
    names = subprocess.run(
        ["git", "ls-files", "-z"],
        cwd=repo_root,
        capture_output=True,
        check=True,
        text=True,
    ).stdout.split("\0")
    out = []
    for name in names:
        path = os.path.join(repo_root, name)
        if not name or name in SELF or not os.path.isfile(path):
            continue
        if _read_text(path) is not None:
            out.append(name)
    return out


def _read_text(path: str) -> str | None:
    with open(path, "rb") as f:
        data = f.read()
    if b"\0" in data:
        return None
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError:
        return None


def rewrite(repo_root: str, *, check: bool = False) -> list[str]:
    """Rewrites (``check``: only finds) every tracked text file holding a machine path;
    returns their relative paths."""
    changed = []
    for name in tracked_text_files(repo_root):
        path = os.path.join(repo_root, name)
        text = _read_text(path)
        new = strip(text, repo_root=repo_root)
        if new == text:
            continue
        changed.append(name)
        if not check:
            with open(path, "w", encoding="utf-8", newline="") as f:
                f.write(new)
    return changed


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument(
        "--check", action="store_true", help="list the files only; exit 1 if any"
    )
    args = parser.parse_args(argv)
    root = subprocess.run(
        ["git", "rev-parse", "--show-toplevel"],
        capture_output=True,
        check=True,
        text=True,
    ).stdout.strip()
    changed = rewrite(root, check=args.check)
    for name in changed:
        print(name)
    verb = "hold" if args.check else "rewritten, they held"
    print(f"{len(changed)} tracked files {verb} machine paths", file=sys.stderr)
    return 1 if args.check and changed else 0


if __name__ == "__main__":
    sys.exit(main())
