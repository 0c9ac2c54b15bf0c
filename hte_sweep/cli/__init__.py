"""The ``hte-sweep`` command line: run, validate, sensitivity, report, plot, export, compare, impedance, fit, glove,
models, schema, trace.

Internal: not part of the public API (see :mod:`hte_sweep`).

Every expected failure (bad config, bad store, bad option) is reported as
one line ``error: <key>: <what is wrong>`` on stderr with exit status 2, a
failure of the environment likewise with exit status 1, and anything else,
a bug, as its traceback and a line asking to report it, exit status 1; a
warning about the study (frequencies outside ISO 10068's range of
validity) as one line ``warning: <what>``, and the command goes on.
The commands import what they use when they run: every dask worker process
of a local cluster imports this package (as part of the ``hte-sweep``
script) and needs none of it.
"""

from __future__ import annotations

import atexit
import os
import sys
import warnings

import click

from hte_sweep.cli.analysis import plot, report
from hte_sweep.cli.base import Group
from hte_sweep.cli.compare import compare_command
from hte_sweep.cli.export import export_command
from hte_sweep.cli.fit import fit_command
from hte_sweep.cli.glove import glove_command
from hte_sweep.cli.measures import impedance_command
from hte_sweep.cli.models import models_command
from hte_sweep.cli.schema import schema_command
from hte_sweep.cli.sensitivity import sensitivity_command
from hte_sweep.cli.sweep import run_command, validate_command
from hte_sweep.cli.trace import trace_command


class _Main(Group):
    """The group, with the study's warnings as ``warning: ...`` lines on stderr."""

    def invoke(self, ctx):
        with warnings.catch_warnings():  # restores the previous showwarning afterwards
            previous = warnings.showwarning

            def show(message, category, filename, lineno, file=None, line=None):
                from hte_sweep.study.build import PlausibilityWarning, ValidityRangeWarning

                if issubclass(category, (ValidityRangeWarning, PlausibilityWarning)):
                    click.echo(f"warning: {message}", err=True)
                else:
                    previous(message, category, filename, lineno, file, line)

            warnings.showwarning = show
            return super().invoke(ctx)


@click.group(cls=_Main, context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(package_name="hte-sweep", prog_name="hte-sweep", message="%(prog)s %(version)s")
@click.option(
    "-q",
    "--quiet",
    is_flag=True,
    help="Print results, warnings and errors only: no progress, no 'wrote' or 'running on' lines, no notes.",
)
@click.pass_context
def main(ctx, quiet):
    """Batch parameter sweeps of energy flow in ISO 10068:2012 human-tool systems.

    Shell completion: eval "$(_HTE_SWEEP_COMPLETE=bash_source hte-sweep)" in ~/.bashrc
    (zsh_source in ~/.zshrc, fish_source for fish).
    """
    ctx.obj = {"quiet": quiet}


for command in (
    run_command,
    validate_command,
    sensitivity_command,
    report,
    plot,
    export_command,
    compare_command,
    impedance_command,
    fit_command,
    glove_command,
    models_command,
    schema_command,
    trace_command,
):
    main.add_command(command)


def entry():
    """The ``hte-sweep`` script: :func:`main`, then an exit that skips the interpreter's teardown.

    Once a command has ended, every store is written and closed; tearing down numba, LLVM and
    dask's thread pools would still take about a second. The exit handlers run as usual.
    """
    try:
        main()
        code = 0
    except SystemExit as exc:
        code = exc.code
    if code is None:
        code = 0
    elif not isinstance(code, int):
        print(code, file=sys.stderr)
        code = 1
    sys.stdout.flush()
    sys.stderr.flush()
    atexit._run_exitfuncs()
    os._exit(code)
