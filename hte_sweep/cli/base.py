"""What every command shares: user errors as one line and exit status 2.

Internal: not part of the public API (see :mod:`hte_sweep`).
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
    """A command group that turns :class:`UserError` and ValueError (bad input) into one line."""

    def main(self, *args, **kwargs):
        kwargs.setdefault("standalone_mode", True)
        try:
            return super().main(*args, **kwargs)
        except (UserError, ValueError) as exc:
            fail(str(exc))
