"""What every command shares: user errors as one line and exit status 2, environment failures exit 1,
and a bug's traceback with a line asking to report it.

Internal: not part of the public API (see :mod:`hte_sweep`).
"""

from __future__ import annotations

import io
import re
import sys
import traceback

import click

from hte_sweep import __version__
from hte_sweep.errors import EnvironmentFailure, InputError

EXIT_USAGE = 2
EXIT_ENVIRONMENT = 1
EXIT_BUG = 1
# The arguments that the library's messages name and the command line takes as options: a message's
# key or reference ``out`` is shown as ``--out`` (a study key keeps its name: it is the config's key).
FLAGS = {name: f"--{name}" for name in ("out", "overwrite", "format", "at", "scheduler", "every")}


# Options that several commands share, declared once.
models_option = click.option(
    "--models",
    multiple=True,
    metavar="NAME[,NAME...]",
    help="models (built-in or from --model-file); default: both ISO 10068:2012 models",
)
model_file_option = click.option(
    "--model-file",
    "model_files",
    multiple=True,
    metavar="PATH",
    help="a model file of the form of hte_sweep/study/data/iso10068_2012.yaml (repeatable)",
)


def quiet() -> bool:
    """Whether the command runs under ``hte-sweep --quiet``."""
    ctx = click.get_current_context(silent=True)
    root = ctx.find_root() if ctx is not None else None
    return bool(root is not None and isinstance(root.obj, dict) and root.obj.get("quiet"))


def say(message: str = "", err: bool = False) -> None:
    """A line about the work (``wrote ...``, ``running on ...``, a note, progress): printed unless
    ``--quiet``. Results, warnings and errors are printed with ``click.echo`` whatever it says."""
    if not quiet():
        click.echo(message, err=err)


class SilentProgress:
    """The progress of a run under ``--quiet``: nothing shown."""

    def __init__(self, *args, **kwargs):
        pass

    def update(self, cases: int, work: int) -> None:
        pass

    def close(self) -> None:
        pass


class UserError(Exception):
    """An error to show as ``error: <message>`` with exit status 2."""


def fail(message: str, status: int = EXIT_USAGE):
    click.echo(f"error: {message}", err=True)
    sys.exit(status)


def report_bug() -> None:
    """The traceback of the exception being handled, then a line asking to report it; exit status 1."""
    traceback.print_exc()
    click.echo(
        f"hte-sweep {__version__}: this is a bug; please report it with the command and config that gave it", err=True
    )
    sys.exit(EXIT_BUG)


class Group(click.Group):
    """A command group that turns :class:`UserError` and :class:`~hte_sweep.errors.InputError` (bad
    input, exit status 2) and :class:`~hte_sweep.errors.EnvironmentFailure` (exit status 1) into one
    line; any other exception, a plain ValueError included, is a bug (:func:`report_bug`)."""

    def main(self, *args, **kwargs):
        if not kwargs.pop("standalone_mode", True):
            return super().main(*args, standalone_mode=False, **kwargs)
        try:
            code = super().main(*args, standalone_mode=False, **kwargs)
        except click.ClickException as exc:  # click's own usage errors, in the words of every other
            shown = io.StringIO()
            exc.show(file=shown)
            click.echo(re.sub(r"^Error: ", "error: ", shown.getvalue(), flags=re.M), err=True, nl=False)
            sys.exit(exc.exit_code)
        except click.Abort:
            click.echo("Aborted!", err=True)
            sys.exit(EXIT_ENVIRONMENT)
        except UserError as exc:
            fail(str(exc))
        except InputError as exc:
            fail(exc.worded(FLAGS))
        except EnvironmentFailure as exc:
            fail(exc.worded(FLAGS), EXIT_ENVIRONMENT)
        except Exception:  # anything else is a bug (KeyboardInterrupt and SystemExit are not Exceptions)
            report_bug()
        sys.exit(code if isinstance(code, int) else 0)  # an exit status of --help, --version, ctx.exit()
