"""Code-shape figures for the structure issue: long lines, docstring share, longest functions.

Run from the repository root::

    python tools/code_stats.py torchrl_bier experiments

Prints, per tree: lines, lines over 88 characters (count and share), docstring lines and their
share of all lines, the ten longest functions (lines) and the parameter count of the functions
named on the command line with ``--params`` (default: ``task_step``, ``task_step_scalar``).
"""

from __future__ import annotations

import argparse
import ast
from pathlib import Path


def _docstring_lines(tree: ast.AST) -> int:
    total = 0
    for node in ast.walk(tree):
        if isinstance(
            node, (ast.Module, ast.ClassDef, ast.FunctionDef, ast.AsyncFunctionDef)
        ):
            body = node.body
            if (
                body
                and isinstance(body[0], ast.Expr)
                and isinstance(body[0].value, ast.Constant)
                and isinstance(body[0].value.value, str)
            ):
                total += body[0].end_lineno - body[0].lineno + 1
    return total


def tree_stats(root: Path, params: list[str]) -> dict:
    lines = long = doc = 0
    functions: list[tuple[int, str]] = []
    arity: dict[str, int] = {}
    for path in sorted(root.rglob("*.py")):
        text = path.read_text()
        rows = text.splitlines()
        lines += len(rows)
        long += sum(len(r) > 88 for r in rows)
        tree = ast.parse(text)
        doc += _docstring_lines(tree)
        for node in ast.walk(tree):
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
                functions.append(
                    (node.end_lineno - node.lineno + 1, f"{path}:{node.name}")
                )
                if node.name in params:
                    a = node.args
                    n = len(a.posonlyargs) + len(a.args) + len(a.kwonlyargs)
                    arity[f"{path}:{node.name}"] = n
    functions.sort(reverse=True)
    return {
        "lines": lines,
        "long": long,
        "doc": doc,
        "longest": functions[:10],
        "over50": sum(n > 50 for n, _ in functions),
        "arity": arity,
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("roots", nargs="+", type=Path)
    parser.add_argument(
        "--params", nargs="*", default=["task_step", "task_step_scalar"]
    )
    args = parser.parse_args()
    for root in args.roots:
        s = tree_stats(root, args.params)
        print(f"## {root}")
        print(
            f"lines {s['lines']}, over 88 chars {s['long']} "
            f"({100 * s['long'] / s['lines']:.1f} %), "
            f"docstring lines {s['doc']} ({100 * s['doc'] / s['lines']:.1f} %), "
            f"functions over 50 lines {s['over50']}"
        )
        for n, name in s["longest"]:
            print(f"  {n:5d}  {name}")
        for name, n in s["arity"].items():
            print(f"  parameters of {name}: {n}")


if __name__ == "__main__":
    main()
