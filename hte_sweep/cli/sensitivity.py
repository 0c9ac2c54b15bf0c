"""``hte-sweep sensitivity``: a Sobol sensitivity study from a config's ``sensitivity`` section.

Internal: not part of the public API (see :mod:`hte_sweep`).
"""

from __future__ import annotations

import sys
from pathlib import Path

import click

from hte_sweep.cli.base import SilentProgress, UserError, quiet, say
from hte_sweep.cli.sweep import (
    EXIT_INTERRUPTED,
    config_argument,
    out_option,
    overwrite_option,
    scheduler_option,
    steady_state_option,
)


@click.command("sensitivity")
@config_argument
@out_option
@scheduler_option
@overwrite_option
@steady_state_option
def sensitivity_command(config: Path, out, scheduler, overwrite, steady_state):
    """Run the samples of CONFIG's sensitivity study into its store, then its Sobol indices.

    The Saltelli sample of the section's parameters is a dim ``sample`` of
    the sweep: it runs, resumes and reports progress as ``hte-sweep run``
    does. Once every sample is in the store, the first-order, total and
    second-order indices of every output are written to the store's group
    ``sensitivity``; ``hte-sweep report`` and ``hte-sweep plot`` show them.
    Run again to resume an interrupted study.
    """
    from hte_sweep.analysis.sensitivity_study import run_sensitivity
    from hte_sweep.study.config import load

    sweep = load(config, out=out, steady_state=steady_state)
    if sweep.sensitivity is None:
        raise UserError(
            "sensitivity: missing; hte-sweep sensitivity needs a config with a sensitivity section "
            "(hte-sweep run runs the others)"
        )
    say(sweep.sensitivity.describe())
    summary, _ = run_sensitivity(
        sweep, scheduler=scheduler, overwrite=overwrite, echo=say, progress=SilentProgress if quiet() else None
    )
    if summary.interrupted:
        click.echo(f"interrupted: {summary.describe()}; run the same command again to resume", err=True)
        sys.exit(EXIT_INTERRUPTED)
    say(f"done: {summary.describe()}; hte-sweep report {summary.output} prints the indices")
