"""The ``hte-sweep`` command line: run, validate, report, plot.

Every expected failure (bad config, bad store, bad option) is reported as
one line ``error: <key>: <what is wrong>`` on stderr with exit status 2.
"""

from __future__ import annotations

import sys

import click

EXIT_USAGE = 2


class UserError(Exception):
    """An error to show as ``error: <message>`` with exit status 2."""


def fail(message: str):
    click.echo(f"error: {message}", err=True)
    sys.exit(EXIT_USAGE)


class Group(click.Group):
    def main(self, *args, **kwargs):
        kwargs.setdefault("standalone_mode", True)
        try:
            return super().main(*args, **kwargs)
        except (UserError, ValueError) as exc:
            fail(str(exc))


@click.group(cls=Group)
@click.version_option(package_name="hte-sweep")
def main():
    """Batch parameter sweeps of energy flow in ISO 10068:2012 human-tool systems."""

from . import cli_analysis  # noqa: E402,F401  (registers report and plot)

from . import cli_sweep  # noqa: E402,F401  (registers run and validate)
