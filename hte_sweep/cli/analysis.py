"""``hte-sweep report`` and ``hte-sweep plot``: the comparison of models in a results store.

Internal: not part of the public API (see :mod:`hte_sweep`).
"""

from __future__ import annotations

import math
import os
import re
import warnings
from pathlib import Path
from typing import TYPE_CHECKING

import click

from hte_sweep.cli.base import UserError, say
from hte_sweep.errors import EnvironmentFailure, hint
from hte_sweep.results.variables import validate
from hte_sweep.study.cases import GRID_DIMS, NUMERIC_DIMS, REALISATION_DIM, SAMPLE_DIM, SCALE_PREFIX
from hte_sweep.study.gloves import GLOVE_DIM
from hte_sweep.study.paths import check_out_file, check_output_path, check_outside_stores, write_failure, written_whole
from hte_sweep.study.yamlio import brief

if TYPE_CHECKING:
    import xarray as xr

# What the report and the figures read; checked against the registry of variables.
REQUIRED_VARIABLES = ("energy", "status")
AT_HELP = (
    "grid point as KEY=VALUE pairs, KEY one of frequency [Hz], amplitude [N], tool_mass [kg], "
    "glove (a glove's name; the bare hand 'none' by default) or a scale dim (scale_<key>); "
    "several pairs may follow one --at (--at frequency=30 amplitude=200 tool_mass=5); "
    "values match the nearest grid value within 0.5 %"
)


def open_store(path: str, dask: bool = True) -> xr.Dataset:
    """The results store at ``path``, opened lazily; UserError naming STORE if it is not one.

    With ``dask`` false the variables are lazy arrays that read what is indexed (no dask graph):
    faster for the few reads of a report or figures, which need no parallel compute.

    >>> open_store("no/such/store.zarr")
    Traceback (most recent call last):
    ...
    hte_sweep.cli.base.UserError: STORE: no/such/store.zarr: no such file or directory
    """
    if "\0" in path:
        raise UserError(f"STORE: {path!r} holds a NUL byte, which no file name may hold")
    if not os.path.exists(path):
        raise UserError(f"STORE: {path}: no such file or directory")
    try:
        with warnings.catch_warnings():
            # A store written without consolidated metadata opens fine; xarray's warning is noise here.
            warnings.filterwarnings("ignore", message=".*consolidated metadata.*", category=RuntimeWarning)
            from hte_sweep.store.layout import open_results  # here: ``hte-sweep run`` needs no xarray

            ds = open_results(path, dask)
    except Exception as exc:  # zarr raises many types for "not a store"; all mean the same to a user
        damage = _damage(path) if isinstance(exc, (ValueError, RuntimeError)) or os.path.isdir(path) else None
        if damage is not None:  # a damaged coordinate or root metadata file, named
            raise damage from None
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
    from hte_sweep.analysis.ratios import status_notes
    from hte_sweep.analysis.sensitivity_study import read_indices

    indices = read_indices(store)
    if indices is None:
        notes = status_notes(ds)
        why = f" ({notes[0].split(':')[0]})" if notes else ""
        raise UserError(
            f"STORE: {store}: the sensitivity indices are not in the store yet{why}; run "
            "hte-sweep sensitivity CONFIG again to finish it"
        )
    return indices


def parse_at(values) -> dict[str, float | str]:
    """KEY=VALUE tokens (each may hold several, separated by commas or spaces) as a dict; the values
    are numbers, but a glove's name for ``glove``.

    >>> parse_at(["frequency=30", "amplitude=200,tool_mass=5", "glove=soft"])
    {'frequency': 30.0, 'amplitude': 200.0, 'tool_mass': 5.0, 'glove': 'soft'}
    """
    at: dict[str, float | str] = {}
    for token in (t for value in values for t in re.split(r"[,\s]+", value.strip()) if t):
        key, sep, text = token.partition("=")
        if not sep:
            raise UserError(f"--at: expected KEY=VALUE, got {brief(token)}")
        if key not in NUMERIC_DIMS and key not in (GLOVE_DIM, REALISATION_DIM) and not key.startswith(SCALE_PREFIX):
            known = (*NUMERIC_DIMS, GLOVE_DIM, REALISATION_DIM)
            raise UserError(
                f"--at: unknown key {brief(key)}"
                + hint(key, known, f"use {', '.join(known)} or a scale dim ({SCALE_PREFIX}<key>)")
            )
        if key in at:
            raise UserError(f"--at: {key} given twice")
        if key == GLOVE_DIM:  # a glove's name
            at[key] = text
            continue
        try:
            number = float(text)
        except ValueError:
            raise UserError(f"--at: {key}: expected a number, got {brief(text)}") from None
        at[key] = number
        if not math.isfinite(number):  # nan would match the first grid value
            raise UserError(f"--at: {key}: expected a finite number, got {brief(text)}")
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


def _reading(path: str, action):
    """``action()``, which reads the store at ``path``; a chunk that fails its checksum (a damaged
    file) becomes one line naming the variable and the chunk (exit status 1)."""
    try:
        return action()
    except (ValueError, RuntimeError):  # what zarr's crc32c codec and the decompressors raise
        damage = _damage(path)
        if damage is None:
            raise
        raise damage from None


def _damage(path: str) -> EnvironmentFailure | None:
    """The failure to report if chunks of the store at ``path`` fail their checksum or its root metadata
    file is damaged, else None."""
    from hte_sweep.store.integrity import (
        damaged_chunks,
        describe_damage,
        describe_root_damage,
        is_sweep_store,
        root_metadata,
    )

    path_ = Path(path)
    sweep_store = is_sweep_store(path_)
    if sweep_store and root_metadata(path_) is None:
        return EnvironmentFailure(f"STORE: {path}: {describe_root_damage(path_)}")
    if not sweep_store and not (path_ / "zarr.json").is_file():
        return None  # a folder, perhaps of stores: not one to check chunk by chunk
    damaged = damaged_chunks(path_)
    if not damaged:
        return None
    return EnvironmentFailure(
        f"STORE: {path}: {describe_damage(damaged)} fails its checksum (a damaged "
        "file); running the store's sweep again computes it anew"
    )


def at_options(command):
    command = click.option("--at", "at", multiple=True, metavar="KEY=VALUE", help=AT_HELP)(command)
    return click.argument("more_at", nargs=-1, metavar="[KEY=VALUE]...")(command)


def resolve_at(resolve, ds: xr.Dataset, at: dict[str, float]) -> dict[str, float]:
    """``resolve(ds, **at)`` (a grid-point function of :mod:`.analysis`), its ValueError as ``--at:``."""
    try:
        return resolve(ds, **at)
    except ValueError as exc:
        raise UserError(f"--at: {exc}") from exc


def write_out(text: str, path: str | None) -> None:
    """``text`` to the file ``path`` (:func:`~hte_sweep.paths.written_whole`), or to stdout."""
    if path is None:
        click.echo(text, nl=False)
        return
    try:
        with written_whole(path) as tmp:
            tmp.write_text(text, encoding="utf-8")
    except OSError as exc:
        raise write_failure(exc, path) from None
    say(f"wrote {path}")


@click.command()
@click.argument("store")
@at_options
@click.option(
    "--format",
    "output_format",
    default="text",
    show_default=True,
    metavar="text|markdown|csv|json|html",
    help="output format",
)
@click.option(
    "--hours", "hours_text", default="8", show_default=True, metavar="H", help="daily exposure time of A(8) [h]"
)
@click.option("--out", "out_path", metavar="FILE", help="write the report to FILE instead of stdout")
def report(store, more_at, at, output_format, hours_text, out_path):
    """The article's tables at one grid point of STORE: energies [J] and D_K [%], and the vibration measures.

    For every pair of models, Table 1 gives the energies of inertia,
    dissipation and elasticity per model and direction, their sum (the
    energy input) per direction and the totals; Table 2 gives D_K per kind
    and direction, per direction and of the total. Then, per model, the
    tool point's rms and W_h-weighted acceleration a_hw and the absorbed
    power per direction, and the vibration total value a_hv, the daily
    exposure A(8) for --hours hours a day and the hours to the EU action
    and limit values. Missing cases are listed and shown as n/a. With
    --format html: one self-contained page (figures embedded) with the
    study's definition, these tables, the figures, the failures and the
    provenance.
    """
    from hte_sweep.analysis.ratios import grid_point, match_point
    from hte_sweep.outputs.report import FORMATS, build_report, render, render_html

    if output_format not in FORMATS:
        raise UserError(
            f"--format: unknown {output_format!r}" + hint(output_format, FORMATS, f"choose one of {', '.join(FORMATS)}")
        )
    hours = parse_hours(hours_text)
    point = parse_at(at + more_at)
    check_out_file(out_path)
    ds = open_store(store, dask=False)
    if SAMPLE_DIM in ds.dims:  # a sensitivity study: its indices
        from hte_sweep.outputs import sensitivity_report

        indices = _sensitivity_indices(store, ds)
        if output_format not in sensitivity_report.FORMATS:
            raise UserError(
                f"--format: a sensitivity store reports as {', '.join(sensitivity_report.FORMATS)}, not {output_format}"
            )
        built = sensitivity_report.build(indices, store, **resolve_at(grid_point, indices, point))
        if output_format == "html":
            from hte_sweep.outputs.sensitivity_page import render_html as sensitivity_html

            write_out(sensitivity_html(built, indices), out_path)
        else:
            write_out(sensitivity_report.render(built, output_format), out_path)
        return
    result = _reading(store, lambda: build_report(ds, store, hours=hours, **resolve_at(match_point, ds, point)))
    if output_format in ("csv", "html"):
        for note in result.notes:
            say(f"note: {note}", err=True)
    text = render_html(result, ds) if output_format == "html" else render(result, output_format)
    write_out(text, out_path)


def parse_dpi(text: str) -> float:
    """``--dpi``: a resolution of 20 to 1200 dots per inch.

    >>> parse_dpi("300")
    300.0
    >>> parse_dpi("0")
    Traceback (most recent call last):
    ...
    hte_sweep.cli.base.UserError: --dpi: must be a number from 20 to 1200, got '0'
    """
    try:
        dpi = float(text)
    except ValueError:
        raise UserError(f"--dpi: expected a number of dots per inch, got {text!r}") from None
    if not math.isfinite(dpi) or not 20 <= dpi <= 1200:
        raise UserError(f"--dpi: must be a number from 20 to 1200, got {text!r}")
    return dpi


@click.command()
@click.argument("store")
@at_options
@click.option("--out", "out_dir", metavar="DIR", help="directory for the figures (created if needed)  [required]")
@click.option(
    "--format",
    "formats",
    default="png",
    show_default=True,
    metavar="png|svg|pdf",
    help="file format; several separated by commas (png,pdf)",
)
@click.option(
    "--dpi", "dpi_text", default="150", show_default=True, metavar="N", help="resolution of PNG files [dots per inch]"
)
@click.option(
    "--size",
    default="screen",
    show_default=True,
    metavar="screen|column|page",
    help="screen: 8-11 in wide; a journal's column (3.5 in) or page (7 in, two columns), text 8-9 pt "
    "(with --format pdf or svg for vector figures)",
)
def plot(store, more_at, at, out_dir, formats, dpi_text, size):
    """Figures of D_K, energies and vibration measures of STORE, in DIR.

    D_K versus frequency and versus tool mass and its map over both (a row
    per kind, a column per direction), the article's Figures 3 and 4 at one
    grid point, the energies of both models versus frequency and the
    weighted acceleration and absorbed power versus frequency. --at picks
    the grid point; a value it leaves open defaults to the grid's nearest
    to the article's 30 Hz, 200 N, 5 kg. D_K does not depend on the
    amplitude, so one amplitude is drawn.
    """
    from hte_sweep.analysis.ratios import match_point
    from hte_sweep.outputs.figures import check_size
    from hte_sweep.outputs.plots import check_formats, write_figures

    if not out_dir:
        raise UserError("--out: required; the directory to write the figures to")
    check_output_path(out_dir, "--out", what="a directory")
    check_outside_stores(os.path.join(out_dir, "figure"))
    if os.path.exists(out_dir) and not os.path.isdir(out_dir):
        raise UserError(f"--out: {out_dir}: not a directory")
    formats = check_formats(formats, "--format")
    check_size(size, "--size")
    dpi = parse_dpi(dpi_text)
    point = parse_at(at + more_at)
    ds = open_store(store, dask=False)
    try:
        if SAMPLE_DIM in ds.dims:  # a sensitivity study: its indices
            from hte_sweep.outputs.sensitivity_plots import write_figures as write_sensitivity_figures

            indices = _sensitivity_indices(store, ds)
            files, notes = write_sensitivity_figures(
                indices, out_dir, formats, dpi, **resolve_at(match_point, indices, point)
            )
        else:
            files, notes = _reading(
                store, lambda: write_figures(ds, out_dir, formats, dpi, size, **resolve_at(match_point, ds, point))
            )
    except OSError as exc:  # a read-only or full file system under DIR
        where = f" {exc.filename}" if exc.filename else ""
        raise UserError(f"--out: cannot write the figures to {out_dir}:{where} {exc.strerror or exc}") from None
    for note in notes:
        say(f"note: {note}", err=True)
    for path in files:
        say(f"wrote {path}")
