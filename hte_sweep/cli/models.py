"""``hte-sweep models``: the models, their coefficients by name and their values per direction.

Internal: not part of the public API (see :mod:`hte_sweep`).
"""

from __future__ import annotations

import csv
import io

import click

from hte_sweep.cli.base import UserError, model_file_option
from hte_sweep.errors import hint

FORMATS = ("text", "csv")


def coefficient_rows(lib, model: str) -> tuple[list[str], list[list[str]]]:
    """(directions, rows) of one model: a row per coefficient name (name, kind, where, units, a value
    per direction; "-" where a direction lacks it), in the order of the model's first direction.

    >>> from hte_sweep.study.models import builtin_library
    >>> directions, rows = coefficient_rows(builtin_library(), "iso10068_2012_model1")
    >>> directions, rows[4]
    (['x', 'y', 'z'], ['k2', 'stiffness', '1-2', 'N/m', '0', '17648', '50000'])
    """
    chains = lib.models[model]
    directions = list(chains)
    by_direction = {d: {c.name: c for c in chains[d].coefficients()} for d in directions}
    names: list[str] = []
    for d in directions:
        names += [n for n in by_direction[d] if n not in names]
    rows = []
    for name in names:
        first = next(by_direction[d][name] for d in directions if name in by_direction[d])
        values = [f"{by_direction[d][name].value:g}" if name in by_direction[d] else "-" for d in directions]
        rows.append([name, first.kind, first.where, first.units, *values])
    return directions, rows


def _text(lib, models) -> str:
    out = []
    for model in models:
        directions, rows = coefficient_rows(lib, model)
        description = lib.descriptions.get(model, "")
        out.append(f"{model}" + (f": {description}" if description else ""))
        header = ["coefficient", "kind", "where", "units", *directions]
        widths = [max(len(r[c]) for r in [header] + rows) for c in range(len(header))]
        for cells in [header] + rows:
            out.append(
                "  "
                + "  ".join(
                    cell.ljust(w) if c < 4 else cell.rjust(w) for c, (cell, w) in enumerate(zip(cells, widths))
                ).rstrip()
            )
        points: dict[str, list[str]] = {}
        for d, ch in lib.models[model].items():
            points.setdefault(f"tool point {ch.tool_point + 1}, force point {ch.force_point + 1}", []).append(d)
        text = (
            "; ".join(f"{where} ({', '.join(ds)})" for where, ds in points.items())
            if len(points) > 1
            else f"{next(iter(points))} in every direction"
        )
        out += [f"  {text}", ""]
    return "\n".join(out)


def _csv(lib, models) -> str:
    buffer = io.StringIO()
    writer = csv.writer(buffer, lineterminator="\n")
    writer.writerow(["model", "direction", "coefficient", "kind", "where", "value", "units"])
    for model in models:
        for direction, chain in lib.models[model].items():
            for c in chain.coefficients():
                writer.writerow([model, direction, c.name, c.kind, c.where, repr(c.value), c.units])
    return buffer.getvalue()


@click.command("models")
@click.argument("names", nargs=-1, metavar="[MODEL]...")
@model_file_option
@click.option(
    "--format",
    "output_format",
    default="text",
    show_default=True,
    metavar="text|csv",
    help="text: a table per model; csv: one row per model, direction and coefficient",
)
def models_command(names, model_files, output_format):
    """The models (all, or each MODEL) with their coefficients and values per direction.

    Masses are named m1, m2, ... in point order (each mass of a point's list
    counts), stiffness and damping k1, c1, k2, c2, ... in element order,
    unless a model file names them; these are the names that the config
    keys ``parameters`` and ``sensitivity`` scale.
    """
    from hte_sweep.study.models import library

    if output_format not in FORMATS:
        raise UserError(
            f"--format: unknown {output_format!r}" + hint(output_format, FORMATS, f"choose one of {', '.join(FORMATS)}")
        )
    try:
        lib = library(model_files)
    except ValueError as exc:
        message = str(exc)
        raise UserError(message if message.startswith("model_files:") else f"--model-file: {message}") from None
    for name in names:
        if name not in lib.models:
            raise UserError(
                f"MODEL: unknown model {name!r}" + hint(name, lib.names(), f"known: {', '.join(lib.names())}")
            )
    chosen = list(dict.fromkeys(names)) or lib.names()
    click.echo(_text(lib, chosen) if output_format == "text" else _csv(lib, chosen), nl=False)
