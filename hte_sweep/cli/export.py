"""``hte-sweep export``: a results store as a tidy CSV or Parquet table, or a NetCDF file.

Internal: not part of the public API (see :mod:`hte_sweep`).
"""

from __future__ import annotations

import os

import click

from hte_sweep.cli.analysis import at_options, open_store, parse_at, resolve_at
from hte_sweep.cli.base import UserError, say
from hte_sweep.errors import hint
from hte_sweep.study.paths import check_out_file, write_failure


@click.command("export")
@click.argument("store")
@at_options
@click.option(
    "--format",
    "output_format",
    default="csv",
    show_default=True,
    metavar="csv|parquet|netcdf",
    help="csv: one row per case, every result variable, the energy input and D_K as columns; parquet: the "
    "same table, typed (needs pyarrow); netcdf: the whole dataset",
)
@click.option(
    "--out",
    "out_path",
    metavar="FILE",
    help="the file to write (default: beside STORE, its name ending in .csv, .parquet or .nc)",
)
def export_command(store, more_at, at, output_format, out_path):
    """Write the results of STORE as a tidy table (CSV or Parquet, one row per case) or a NetCDF file.

    The table has the grid dims (and each model's label), then a column per
    result variable, per kind of energy and per point of reduction, each
    name ending in its units (energy_inertia_J), the energy input
    (energy_input_J) and D_K of the row's model over model 1 (dk_..._percent).
    Cases not computed yet have empty cells. --at keeps the grid points it
    names (each dim it names at that value), every other case of the store
    otherwise.
    """
    from hte_sweep.outputs.export import FORMATS, default_path, write_csv, write_netcdf, write_parquet

    if output_format not in FORMATS:
        raise UserError(
            f"--format: unknown {output_format!r}" + hint(output_format, FORMATS, f"choose one of {', '.join(FORMATS)}")
        )
    check_out_file(out_path)
    point = parse_at(at + more_at)
    ds = open_store(store)
    if point:
        from hte_sweep.analysis.ratios import match_point

        ds = ds.sel({dim: [value] for dim, value in resolve_at(match_point, ds, point).items()})
    path = out_path or str(default_path(store, output_format))
    if os.path.abspath(path) == os.path.abspath(os.path.normpath(store)):
        raise UserError(f"--out: {path}: is the store itself")
    try:
        if output_format == "csv":
            write_csv(ds, path)
            say(f"wrote {path} ({ds['status'].size:,} rows)")
        elif output_format == "parquet":
            write_parquet(ds, path)
            say(f"wrote {path} (Parquet, {ds['status'].size:,} rows)")
        else:
            _, engine = write_netcdf(ds, path)
            say(f"wrote {path} (NetCDF, {engine} engine)")
    except OSError as exc:
        raise write_failure(exc, path) from None
