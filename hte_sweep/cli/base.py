"""What every command shares: user errors as one line and exit status 2, environment failures exit 1.

Internal: not part of the public API (see :mod:`hte_sweep`).
"""

from __future__ import annotations

import sys

import click

from ..errors import EnvironmentFailure

EXIT_USAGE = 2
EXIT_ENVIRONMENT = 1


class UserError(Exception):
    """An error to show as ``error: <message>`` with exit status 2."""


def fail(message: str, status: int = EXIT_USAGE):
    click.echo(f"error: {message}", err=True)
    sys.exit(status)


class Group(click.Group):
    """A command group that turns :class:`UserError` and ValueError (bad input, exit status 2) and
    :class:`~hte_sweep.errors.EnvironmentFailure` (exit status 1) into one line."""

    def main(self, *args, **kwargs):
        kwargs.setdefault("standalone_mode", True)
        try:
            return super().main(*args, **kwargs)
        except (UserError, ValueError) as exc:
            fail(str(exc))
        except EnvironmentFailure as exc:
            fail(str(exc), EXIT_ENVIRONMENT)
