"""``hte-sweep fit``: a hand-arm model fitted to measured driving-point mechanical impedance.

Internal: not part of the public API (see :mod:`hte_sweep`).
"""

from __future__ import annotations

import os

import click

from hte_sweep.cli.base import UserError, say

# The keys of the library's messages and the options that give them.
OPTIONS = {
    "free": "--free",
    "bounds": "--bounds",
    "name": "--name",
    "regularisation": "--regularisation",
    "direction": "--direction",
    "directions": "--direction",
    "models": "--model",
    "model_files": "--model-file",
}
FIGURE_FORMATS = (".png", ".svg", ".pdf")


def _option_error(exc: ValueError) -> UserError:
    key, sep, rest = str(exc).partition(":")
    return UserError(f"{OPTIONS[key]}:{rest}" if sep and key in OPTIONS else str(exc))


@click.command("fit")
@click.argument("measured", nargs=-1, required=True, metavar="MEASURED.csv [MORE.csv ...]")
@click.option("--model", default="iso10068_2012_model2", show_default=True, help="the starting model")
@click.option("--direction", required=True, metavar="x|y|z", help="the direction the records are of")
@click.option("--name", required=True, help="the fitted model's name (NAME_SUBJECT per subject)")
@click.option("--out", "out", required=True, metavar="FILE.yaml", help="the model file to write")
@click.option("--free", default=None, metavar="C[,C...]", help="coefficients to fit; default: all of the direction")
@click.option(
    "--bounds", default="0.1,10", show_default=True, metavar="LOW,HIGH", help="factors on the starting values"
)
@click.option(
    "--regularisation", default="0", show_default=True, metavar="W", help="pull toward the starting model, >= 0"
)
@click.option("--figure", default=None, metavar="FILE.png", help="|Z| and phase: measured, start and fit")
@click.option(
    "--model-file",
    "model_files",
    multiple=True,
    metavar="PATH",
    help="a model file holding the starting model (repeatable)",
)
def fit_command(measured, model, direction, name, out, free, bounds, regularisation, figure, model_files):
    """Fit one direction of a model to measured DPMI and write it as a model file.

    MEASURED.csv has a header and the columns frequency [Hz], real and imag
    [N s/m] (or magnitude [N s/m] and phase [degrees]), and optionally
    subject. Several files, or a subject column, give one fit per subject
    (NAME_SUBJECT) and one of their mean (NAME): the complex mean of Z per
    frequency. The model file defines the fitted models, the fitted direction
    and the starting model's others; `--model-file FILE.yaml` loads them into
    `impedance`, `simulate` and sweeps.
    """
    from hte_sweep.analysis.fit import (
        MEAN,
        check_bounds,
        check_free,
        check_name,
        fit_impedance,
        mean_record,
        read_measured,
        write_models,
    )
    from hte_sweep.study.models import library

    try:
        w = float(regularisation)
    except ValueError:
        raise UserError(f"--regularisation: expected a number, got {regularisation!r}") from None
    try:
        check_bounds(bounds)
        lib = library(list(model_files))
        if direction not in ("x", "y", "z"):
            raise UserError(f"--direction: expected x, y or z, got {direction!r}")
        chain = lib.chain(model, direction)
        n_free = len(check_free(chain, free))
        check_name(name, lib.models)
    except ValueError as exc:
        raise _option_error(exc) from None
    suffix = os.path.splitext(figure)[1].lower() if figure else ""
    if figure and suffix not in FIGURE_FORMATS:
        raise UserError(f"--figure: {figure!r}: the suffix names the format, one of png, svg, pdf")
    for option, path in (("--out", out), ("--figure", figure)):
        if path and os.path.isdir(path):
            raise UserError(f"{option}: {path}: a directory")
        if path and not os.path.isdir(os.path.dirname(os.path.abspath(path))):
            raise UserError(f"{option}: {path}: its directory does not exist")
    records = read_measured(list(measured))  # InputError naming the file and line
    for subject, record in records.items():
        if len(record.frequency) < n_free:
            of = f" subject {subject!r}" if subject != MEAN else ""
            raise UserError(
                f"measured: {record.source!r}{of}: {len(record.frequency)} frequencies for {n_free} free "
                "coefficients; give at least as many frequencies"
            )
    jobs = [(name, record) for subject, record in records.items() if subject == MEAN]
    if not jobs:
        mean = mean_record(records)
        jobs = [(f"{name}_{subject}", record) for subject, record in records.items()] + [(name, mean)]
    try:
        for fitted_name, _ in jobs:
            check_name(fitted_name, lib.models)
    except ValueError as exc:
        raise _option_error(exc) from None
    results = []
    for fitted_name, record in jobs:
        try:
            results.append(
                fit_impedance(
                    record,
                    model,
                    direction,
                    name=fitted_name,
                    free=free,
                    bounds=bounds,
                    regularisation=w,
                    model_files=list(model_files),
                )
            )
        except ValueError as exc:
            raise _option_error(exc) from None
    for r in results:
        click.echo(f"{r.name}: {r.model}, direction {r.direction}, fitted to {r.measured.source}")
        click.echo(r.table())
        click.echo()
    if len(results) > 1:
        click.echo(f"{name}: fitted to the complex mean of Z per frequency over {len(results) - 1} subjects")
    write_models(out, results)
    say(f"wrote {out}")
    if figure:
        from hte_sweep.outputs.fit_plots import write_fit_figure

        say(f"wrote {write_fit_figure(results, figure)}")
