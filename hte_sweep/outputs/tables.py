"""Plain-text tables of the reports.

Internal: not part of the public API (see :mod:`hte_sweep`).
"""

from __future__ import annotations


def label_columns(header: list[str]) -> int:
    """Number of leading label columns (those without units), left-aligned."""
    return sum(not h.endswith("]") for h in header)


def text_table(header: list[str], rows: list[list[str]]) -> list[str]:
    """The lines of a plain-text table: label columns left-aligned, numbers right-aligned.

    >>> text_table(["model", "E [J]"], [["m1", "1.5"], ["model2", "10"]])
    ['model   E [J]', 'm1        1.5', 'model2     10']
    """
    n_labels = label_columns(header)
    widths = [max(len(r[c]) for r in [header] + rows) for c in range(len(header))]

    def line(cells):
        return "  ".join(
            cell.ljust(w) if c < n_labels else cell.rjust(w) for c, (cell, w) in enumerate(zip(cells, widths))
        ).rstrip()

    return [line(header)] + [line(r) for r in rows]
