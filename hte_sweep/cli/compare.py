"""``hte-sweep compare A B``: which cases of two stores differ, by how much, with a figure.

Internal: not part of the public API (see :mod:`hte_sweep`).
"""

from __future__ import annotations

import math
import os

import click

from hte_sweep.cli.analysis import open_store
from hte_sweep.cli.base import UserError, say
from hte_sweep.study.paths import check_output_path, check_outside_stores, write_failure

MAX_ROWS = 10  # of the table of the largest differences


def parse_rtol(text: str) -> float:
    """``--rtol``: a relative tolerance, a finite number >= 0.

    >>> parse_rtol("1e-6")
    1e-06
    >>> parse_rtol("-1")
    Traceback (most recent call last):
    ...
    hte_sweep.cli.base.UserError: --rtol: expected a finite number >= 0, got '-1'
    """
    try:
        value = float(text)
    except ValueError:
        raise UserError(f"--rtol: expected a number, got {text!r}") from None
    if not (math.isfinite(value) and value >= 0):
        raise UserError(f"--rtol: expected a finite number >= 0, got {text!r}")
    return value


@click.command("compare")
@click.argument("store_a", metavar="A")
@click.argument("store_b", metavar="B")
@click.option("--rtol", "rtol_text", default="1e-9", show_default=True, metavar="R", help="relative tolerance")
@click.option("--out", "out_dir", metavar="DIR", help="directory for the figure of the differences (created if needed)")
def compare_command(store_a, store_b, rtol_text, out_dir):
    """Compare the results of stores A and B case by case, over the grid points they share.

    Prints, per result variable, how many values differ by more than --rtol
    (relative to the larger of the two) and the largest difference, then
    the cases that differ most; with --out, a figure of every value's
    relative difference. A failed case (NaN) equals a failed case and
    differs from any number. The exit status is 0 whether or not they
    differ; the last line says which.
    """
    from hte_sweep.analysis.compare import compare
    from hte_sweep.outputs.compare_plots import write_comparison_figure
    from hte_sweep.outputs.tables import text_table

    rtol = parse_rtol(rtol_text)
    if out_dir is not None:
        check_output_path(out_dir, "--out", what="a directory")
        check_outside_stores(os.path.join(out_dir, "figure"))
        if os.path.exists(out_dir) and not os.path.isdir(out_dir):
            raise UserError(f"--out: {out_dir}: not a directory")
    a, b = open_store(store_a, dask=False), open_store(store_b, dask=False)
    result = compare(a.load(), b.load(), rtol)
    n_a, n_b, shared = result.cases
    click.echo(f"A: {store_a} ({n_a:,} cases)")
    click.echo(f"B: {store_b} ({n_b:,} cases)")
    click.echo(f"compared: the {shared:,} cases of both (only in A: {n_a - shared:,}, only in B: {n_b - shared:,})")
    click.echo("")
    rows = [[name, f"{n:,}", f"{beyond:,}", f"{largest:.3g}"] for name, n, beyond, largest in result.summary()]
    header = ["variable", "values [n]", f"beyond {rtol:g} [n]", "largest relative difference [1]"]
    for line in text_table(header, rows):
        click.echo(line)
    worst = result.largest(a, b, MAX_ROWS)
    if worst:
        dims: list[str] = []  # every dim of the rows, in order: a variable without kind or point leaves them blank
        for row in worst:
            dims += [k for k in row if k not in ("variable", "a", "b", "relative", *dims)]
        cells = [
            [_cell(row.get(d, "")) for d in dims]
            + [row["variable"], f"{row['a']:.9g}", f"{row['b']:.9g}", f"{row['relative']:.3g}"]
            for row in worst
        ]
        click.echo("")
        click.echo(f"The {len(worst)} largest differences:")
        for line in text_table([*dims, "variable", "A [value]", "B [value]", "relative [1]"], cells):
            click.echo(line)
    if out_dir is not None:
        names = [os.path.basename(os.path.normpath(store)) for store in (store_a, store_b)]
        title = f"A {names[0]} against B {names[1]}\nrelative differences, tolerance {rtol:g}"
        try:
            for path in write_comparison_figure(result, out_dir, title):
                say(f"wrote {path}")
        except OSError as exc:
            raise write_failure(exc, out_dir) from None
    click.echo("")
    if result.agree:
        click.echo(f"A and B agree within a relative tolerance of {rtol:g}")
    else:
        click.echo(f"A and B differ by more than a relative tolerance of {rtol:g}")


def _cell(value) -> str:
    return f"{value:g}" if isinstance(value, float) else str(value)
