"""The ``hte-sweep`` command line: run, validate, sensitivity, report, plot, impedance, models.

Internal: not part of the public API (see :mod:`hte_sweep`).

Every expected failure (bad config, bad store, bad option) is reported as
one line ``error: <key>: <what is wrong>`` on stderr with exit status 2.
The commands import what they use when they run: every dask worker process
of a local cluster imports this package (as part of the ``hte-sweep``
script) and needs none of it.
"""

from __future__ import annotations

import click

from .analysis import plot, report
from .base import Group
from .measures import impedance_command
from .models import models_command
from .sensitivity import sensitivity_command
from .sweep import run_command, validate_command


@click.group(cls=Group)
@click.version_option(package_name="hte-sweep")
def main():
    """Batch parameter sweeps of energy flow in ISO 10068:2012 human-tool systems."""


for command in (run_command, validate_command, sensitivity_command, report, plot, impedance_command,
                models_command):
    main.add_command(command)
