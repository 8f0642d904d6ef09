"""How the report writes a number, a variant's name and a table: the layer every table and
claim shares (it imports nothing of the report)."""

from __future__ import annotations

from collections.abc import Iterable, Sequence

DISPLAY = {
    "bier": "BIER",
    "cer": "CER",
    "uniform": "uniform",
    "b1": "B1 alone",
    "b2": "B2 alone",
    "b1-seq4": "B1, sequences of 4",
    "b1-seq8": "B1, sequences of 8",
    "b1-seq16": "B1, sequences of 16",
    "b1-ere": "B1, ERE",
    "b1-exponential": "B1, exponential",
    "b1-uniform": "B1, uniform",
    "terminate-absolute": "terminate, absolute poles",
    "continue-absolute": "continue, absolute poles",
    "terminal-value-absolute": "terminal_value, absolute poles",
    "continue-residual": "continue, residual poles",
    "terminal-value-residual": "terminal_value, residual poles",
    "terminal-value-residual-k-ln1.5": "terminal_value, residual poles, kappa ln 1.5",
}


def display(variant: str) -> str:
    return DISPLAY.get(variant, variant)


def fmt(x: float | None, digits: int = 3) -> str:
    """A score as the tables print it: thousands grouped, fewer decimals as it grows,
    ``—`` when missing.

    Examples:
        >>> fmt(9356.7), fmt(143.62), fmt(61.317), fmt(0.79412), fmt(float("nan")), fmt(None)
        ('9,357', '143.6', '61.32', '0.794', '—', '—')
    """
    if x is None or x != x:
        return "—"
    if abs(x) >= 1000:
        return f"{x:,.0f}"
    if abs(x) >= 100:
        return f"{x:.1f}"
    if abs(x) >= 10:  # returns of a collapsed MuJoCo policy: no spurious precision
        return f"{x:.2f}"
    return f"{x:.{digits}f}"


def fmt_ci(p: float, lo: float, hi: float, digits: int = 3) -> str:
    """``point [lo, hi]``; ``point [—]`` when the CI is undefined (NaN bounds: too few seeds).

    Examples:
        >>> fmt_ci(-0.0132, -0.0291, 0.0021), fmt_ci(1.5, float("nan"), float("nan"))
        ('-0.013 [-0.029, 0.002]', '1.500 [—]')
    """
    if lo != lo or hi != hi:
        return f"{fmt(p, digits)} [—]"
    return f"{fmt(p, digits)} [{fmt(lo, digits)}, {fmt(hi, digits)}]"


def md_table(head: Sequence[str], rows: Iterable[Sequence[str]]) -> str:
    """A GitHub Markdown table.

    Examples:
        >>> print(md_table(["a", "b"], [[1, "x"]]))
        | a | b |
        |---|---|
        | 1 | x |
    """
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    lines += ["| " + " | ".join(str(c) for c in row) + " |" for row in rows]
    return "\n".join(lines)


SCORE_LABELS = {
    "final_eval": "final evaluation",
    "late_eval": "last 3 evaluations (mean)",
    "auc_eval": "evaluation AUC (mean over points)",
    "early_eval": "early evaluation (first third after the warm-up)",
    "final_train": "last {w} training episodes",
    "auc_train": "all training episodes (AUC)",
}
