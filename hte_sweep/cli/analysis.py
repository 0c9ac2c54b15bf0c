"""``hte-sweep report`` and ``hte-sweep plot``: the comparison of models in a results store.

Internal: not part of the public API (see :mod:`hte_sweep`).
"""

from __future__ import annotations

import math
import os
import re
import warnings

import click
import xarray as xr

from ..cases import GRID_DIMS, NUMERIC_DIMS, SAMPLE_DIM, SCALE_PREFIX
from ..variables import validate
from .base import UserError

# What the report and the figures read; checked against the registry of variables.
REQUIRED_VARIABLES = ("energy", "status")
AT_HELP = ("grid point as KEY=VALUE pairs, KEY one of frequency [Hz], amplitude [N], tool_mass [kg] "
           "or a scale dim (scale_<key>); "
           "several pairs may follow one --at (--at frequency=30 amplitude=200 tool_mass=5); "
           "values match the nearest grid value within 0.5 %")


def open_store(path: str) -> xr.Dataset:
    """The results store at ``path``, opened lazily; UserError naming STORE if it is not one.

    >>> open_store("no/such/store.zarr")
    Traceback (most recent call last):
    ...
    hte_sweep.cli.base.UserError: STORE: no/such/store.zarr: no such file or directory
    """
    if not os.path.exists(path):
        raise UserError(f"STORE: {path}: no such file or directory")
    try:
        with warnings.catch_warnings():
            # A store written without consolidated metadata opens fine; xarray's warning is noise here.
            warnings.filterwarnings("ignore", message=".*consolidated metadata.*", category=RuntimeWarning)
            ds = xr.open_zarr(path)
    except Exception as exc:  # zarr raises many types for "not a store"; all mean the same to a user
        reason = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        raise UserError(f"STORE: {path}: not a zarr store ({reason})") from exc
    missing = [d for d in (*GRID_DIMS, "kind") if d not in ds.dims]
    if missing:
        raise UserError(f"STORE: {path}: not an hte-sweep results store (no {', '.join(missing)})")
    try:
        validate(ds, REQUIRED_VARIABLES)
    except ValueError as exc:
        raise UserError(f"STORE: {path}: not an hte-sweep results store ({exc})") from None
    return ds


def _sensitivity_indices(store: str, ds: xr.Dataset) -> xr.Dataset:
    """The Sobol indices of the sensitivity store at ``store``; UserError where they are not there yet."""
    from ..analysis import status_notes
    from ..sensitivity import read_indices

    indices = read_indices(store)
    if indices is None:
        notes = status_notes(ds)
        why = f" ({notes[0].split(':')[0]})" if notes else ""
        raise UserError(f"STORE: {store}: the sensitivity indices are not in the store yet{why}; run "
                        "hte-sweep sensitivity CONFIG again to finish it")
    return indices


def parse_at(values) -> dict[str, float]:
    """KEY=VALUE tokens (each may hold several, separated by commas or spaces) as a dict.

    >>> parse_at(["frequency=30", "amplitude=200,tool_mass=5"])
    {'frequency': 30.0, 'amplitude': 200.0, 'tool_mass': 5.0}
    """
    at: dict[str, float] = {}
    for token in (t for value in values for t in re.split(r"[,\s]+", value.strip()) if t):
        key, sep, text = token.partition("=")
        if not sep:
            raise UserError(f"--at: expected KEY=VALUE, got {token!r}")
        if key not in NUMERIC_DIMS and not key.startswith(SCALE_PREFIX):
            raise UserError(f"--at: unknown key {key!r}; use {', '.join(NUMERIC_DIMS)} or a scale dim "
                            f"({SCALE_PREFIX}<key>)")
        if key in at:
            raise UserError(f"--at: {key} given twice")
        try:
            at[key] = float(text)
        except ValueError:
            raise UserError(f"--at: {key}: expected a number, got {text!r}") from None
    return at


def parse_hours(text: str) -> float:
    """The ``--hours`` of a report: a positive, finite number of hours.

    >>> parse_hours("2.5")
    2.5
    >>> parse_hours("0")
    Traceback (most recent call last):
    ...
    hte_sweep.cli.base.UserError: --hours: must be a positive, finite number of hours, got '0'
    """
    try:
        hours = float(text)
    except ValueError:
        raise UserError(f"--hours: expected a number of hours, got {text!r}") from None
    if not math.isfinite(hours) or hours <= 0:
        raise UserError(f"--hours: must be a positive, finite number of hours, got {text!r}")
    return hours


def _at_options(command):
    command = click.option("--at", "at", multiple=True, metavar="KEY=VALUE", help=AT_HELP)(command)
    return click.argument("more_at", nargs=-1, metavar="[KEY=VALUE]...")(command)


def _resolve_at(resolve, ds: xr.Dataset, at: dict[str, float]) -> dict[str, float]:
    """``resolve(ds, **at)`` (a grid-point function of :mod:`.analysis`), its ValueError as ``--at:``."""
    try:
        return resolve(ds, **at)
    except ValueError as exc:
        raise UserError(f"--at: {exc}") from exc


@click.command()
@click.argument("store")
@_at_options
@click.option("--format", "output_format", default="text", show_default=True,
              metavar="text|markdown|csv|json", help="output format")
@click.option("--hours", "hours_text", default="8", show_default=True, metavar="H",
              help="daily exposure time of A(8) [h]")
def report(store, more_at, at, output_format, hours_text):
    """The article's tables at one grid point of STORE: energies [J] and D_K [%], and the vibration measures.

    For every pair of models, Table 1 gives the energies of inertia,
    dissipation and elasticity per model and direction, the energy input
    per direction and the totals; Table 2 gives D_K per kind and direction,
    per direction and of the total. Then, per model, the tool point's rms
    and W_h-weighted acceleration a_hw and the absorbed power per direction,
    and the vibration total value a_hv, the daily exposure A(8) for --hours
    hours a day and the hours to the EU action and limit values. Missing
    cases are listed and shown as n/a.
    """
    from ..analysis import grid_point
    from ..report import FORMATS, build_report, render

    if output_format not in FORMATS:
        raise UserError(f"--format: unknown {output_format!r}; choose one of {', '.join(FORMATS)}")
    hours = parse_hours(hours_text)
    point = parse_at(at + more_at)
    ds = open_store(store)
    if SAMPLE_DIM in ds.dims:  # a sensitivity study: its indices
        from .. import sensitivity_report

        indices = _sensitivity_indices(store, ds)
        click.echo(sensitivity_report.render(sensitivity_report.build(
            indices, store, **_resolve_at(grid_point, indices, point)), output_format), nl=False)
        return
    result = build_report(ds, store, hours=hours, **_resolve_at(grid_point, ds, point))
    if output_format == "csv":
        for note in result.notes:
            click.echo(f"note: {note}", err=True)
    click.echo(render(result, output_format), nl=False)


@click.command()
@click.argument("store")
@_at_options
@click.option("--out", "out_dir", metavar="DIR", help="directory for the PNG and SVG files (created if needed)")
def plot(store, more_at, at, out_dir):
    """Figures of D_K and energies of STORE, as PNG and SVG in DIR.

    Bar charts of D_K at one grid point (per kind and direction; of the
    energy input per direction), and D_K and energies versus frequency for
    each amplitude and tool mass, or the ones chosen with --at.
    """
    from ..analysis import match_point
    from ..plots import write_figures

    if not out_dir:
        raise UserError("--out: required; the directory to write the figures to")
    if os.path.exists(out_dir) and not os.path.isdir(out_dir):
        raise UserError(f"--out: {out_dir}: not a directory")
    point = parse_at(at + more_at)
    ds = open_store(store)
    if SAMPLE_DIM in ds.dims:  # a sensitivity study: its indices
        from ..sensitivity_plots import write_figures as write_sensitivity_figures

        indices = _sensitivity_indices(store, ds)
        files, notes = write_sensitivity_figures(indices, out_dir, **_resolve_at(match_point, indices, point))
    else:
        files, notes = write_figures(ds, out_dir, **_resolve_at(match_point, ds, point))
    for note in notes:
        click.echo(f"note: {note}", err=True)
    for path in files:
        click.echo(f"wrote {path}")
