"""``hte-sweep run`` and ``hte-sweep validate``: sweeps from a YAML config.

Internal: not part of the public API (see :mod:`hte_sweep`).
"""

from __future__ import annotations

import signal
import sys
from pathlib import Path

import click

from hte_sweep.cli.base import FLAGS, SilentProgress, quiet, say
from hte_sweep.errors import InputError, word

EXIT_INTERRUPTED = 130  # the shell's code for a command stopped by Ctrl-C (128 + SIGINT)
EXIT_TERMINATED = 143  # ... and by SIGTERM (128 + 15)

config_argument = click.argument("config", type=click.Path(dir_okay=False, path_type=Path))
out_option = click.option(
    "--out", type=click.Path(path_type=Path), metavar="PATH", help="Zarr store to write; overrides the config's output."
)
scheduler_option = click.option(
    "--scheduler", metavar="ADDRESS", help="Run on the dask scheduler at ADDRESS; overrides the config's cluster."
)
overwrite_option = click.option("--overwrite", is_flag=True, help="Replace a store made from a different config.")
steady_state_option = click.option(
    "--steady-state",
    type=click.Choice(["auto", "off"]),
    default=None,
    help="auto: stop stepping a case once it is periodic (the default); off: step through "
    "the whole duration. Overrides the config's steady_state.",
)


@click.command("run")
@config_argument
@out_option
@scheduler_option
@overwrite_option
@click.option(
    "--no-amplitude-scaling", is_flag=True, help="Run every amplitude instead of scaling one per combination by F0^2."
)
@steady_state_option
def run_command(config: Path, out, scheduler, overwrite, no_amplitude_scaling, steady_state):
    """Run the sweep of CONFIG into its zarr store; run again to resume an interrupted sweep."""
    from hte_sweep.study.config import load
    from hte_sweep.sweep.runner import run_sweep

    sweep = load(config, out=out, steady_state=steady_state)
    if sweep.sensitivity is not None:
        raise InputError(f"sensitivity: {config} is a sensitivity study; run it with hte-sweep sensitivity {config}")
    summary = run_sweep(
        sweep,
        scheduler=scheduler,
        overwrite=overwrite,
        amplitude_scaling=not no_amplitude_scaling,
        echo=say,
        progress=SilentProgress if quiet() else None,
    )
    if summary.interrupted:
        terminated = summary.stopped_by == signal.SIGTERM
        what = "terminated (SIGTERM)" if terminated else "interrupted"
        click.echo(f"{what}: {summary.describe()}; run the same command again to resume", err=True)
        sys.exit(EXIT_TERMINATED if terminated else EXIT_INTERRUPTED)
    say(f"done: {summary.describe()}")


@click.command("validate")
@config_argument
@out_option
def validate_command(config: Path, out):
    """Check CONFIG and print its cases, work and estimated run time, without running it."""
    from hte_sweep.study.config import load
    from hte_sweep.sweep.estimate import describe

    sweep = load(config, out=out)
    click.echo(f"{config}: valid")
    for line in describe(sweep):
        click.echo(f"  {word(line, FLAGS)}")
