"""``hte-sweep run`` and ``hte-sweep validate``: sweeps from a YAML config.

The sweep machinery (dask, zarr, pydantic) is imported by the commands that
use it: every dask worker process of a local cluster imports this module
(as part of the ``hte-sweep`` script) and needs none of it.
"""

from __future__ import annotations

import sys
from pathlib import Path

import click

from .cli import main

EXIT_INTERRUPTED = 130  # the shell's code for a command stopped by Ctrl-C

config_argument = click.argument("config", type=click.Path(dir_okay=False, path_type=Path))
out_option = click.option("--out", type=click.Path(path_type=Path), metavar="PATH",
                          help="Zarr store to write; overrides the config's output.")


@main.command("run")
@config_argument
@out_option
@click.option("--scheduler", metavar="ADDRESS",
              help="Run on the dask scheduler at ADDRESS; overrides the config's cluster.")
@click.option("--overwrite", is_flag=True, help="Replace a store made from a different config.")
@click.option("--no-amplitude-scaling", is_flag=True,
              help="Run every amplitude instead of scaling one per combination by F0^2.")
def run_command(config: Path, out, scheduler, overwrite, no_amplitude_scaling):
    """Run the sweep of CONFIG into its zarr store; run again to resume an interrupted sweep."""
    from . import sweep as sweeps
    from .config import load

    sweep = load(config, out=out)
    summary = sweeps.run(sweep, scheduler=scheduler, overwrite=overwrite,
                         amplitude_scaling=not no_amplitude_scaling, echo=click.echo)
    if summary.interrupted:
        click.echo(f"interrupted: {summary.describe()}; run the same command again to resume", err=True)
        sys.exit(EXIT_INTERRUPTED)
    click.echo(f"done: {summary.describe()}")


@main.command("validate")
@config_argument
@out_option
def validate_command(config: Path, out):
    """Check CONFIG and print its cases, work and estimated run time, without running it."""
    from . import sweep as sweeps
    from .config import load

    sweep = load(config, out=out)
    click.echo(f"{config}: valid")
    for line in sweeps.describe(sweep):
        click.echo(f"  {line}")
