"""``hte-sweep impedance``: the driving-point mechanical impedance of the hand-arm models.

Internal: not part of the public API (see :mod:`hte_sweep`).
"""

from __future__ import annotations

import math
import os
import re

import click

from hte_sweep.cli.base import UserError, model_file_option, models_option, say
from hte_sweep.errors import hint
from hte_sweep.study.paths import check_output_path, write_failure, written_whole

DEFAULT_MODELS = ("iso10068_2012_model1", "iso10068_2012_model2")
DEFAULT_FREQUENCY = "10:500"  # Hz: the range ISO 10068:2012 states its models for
DEFAULT_POINTS = 200
MAX_POINTS = 100_000
FORMATS = ("figures", "csv")


def split_names(values, default) -> list[str]:
    """Names given as repeated options, each of which may hold several separated by commas or spaces.

    >>> split_names(["iso10068_2012_model1,iso10068_2012_model2"], ())
    ['iso10068_2012_model1', 'iso10068_2012_model2']
    >>> split_names([], ("x", "y", "z"))
    ['x', 'y', 'z']
    """
    names = [name for value in values for name in re.split(r"[,\s]+", value.strip()) if name]
    return names if values else list(default)


def parse_frequency(text: str, points_text: str):
    """``LO:HI`` as ``points`` log-spaced frequencies from LO to HI [Hz] inclusive, or one frequency.

    >>> parse_frequency("10:1000", "3").tolist()
    [10.0, 100.0, 1000.0]
    >>> parse_frequency("0:100", "3")
    Traceback (most recent call last):
    ...
    hte_sweep.cli.base.UserError: --frequency: LO must be a positive number of Hz, got '0'
    """
    import numpy as np

    try:
        points = int(points_text)
    except ValueError:
        raise UserError(f"--points: expected a whole number, got {points_text!r}") from None
    if not 2 <= points <= MAX_POINTS:
        raise UserError(f"--points: must be 2 to {MAX_POINTS}, got {points}")
    parts = text.split(":")
    if len(parts) > 2:
        raise UserError(f"--frequency: expected LO:HI or one frequency [Hz], got {text!r}")
    values = []
    for name, part in zip(("LO", "HI") if len(parts) == 2 else ("",), parts):
        label = f"{name} " if name else ""
        try:
            value = float(part)
        except ValueError:
            raise UserError(f"--frequency: {label}expected a number of Hz, got {part.strip()!r}") from None
        if not math.isfinite(value) or value <= 0:
            raise UserError(f"--frequency: {label}must be a positive number of Hz, got {part.strip()!r}")
        values.append(value)
    from hte_sweep.analysis.impedance import FREQUENCY_RANGE

    for name, value, part in zip(("LO", "HI") if len(parts) == 2 else ("",), values, parts):
        if not FREQUENCY_RANGE[0] <= value <= FREQUENCY_RANGE[1]:
            label = f"{name} " if name else ""
            raise UserError(
                f"--frequency: {label}must be within {FREQUENCY_RANGE[0]:g} to {FREQUENCY_RANGE[1]:g} Hz, "
                f"got {part.strip()!r}"
            )
    if len(values) == 1:
        return np.array(values)
    low, high = values
    if not low < high:
        raise UserError(f"--frequency: LO must be below HI, got {text!r}")
    return np.geomspace(low, high, points)


@click.command("impedance")
@models_option
@click.option("--directions", multiple=True, metavar="D[,D...]", help="directions x, y, z; default: all three")
@click.option(
    "--frequency",
    default=DEFAULT_FREQUENCY,
    show_default=True,
    metavar="LO:HI",
    help="frequency range [Hz], log-spaced, or one frequency",
)
@click.option(
    "--points", "points", default=str(DEFAULT_POINTS), show_default=True, metavar="N", help="frequencies in LO:HI"
)
@model_file_option
@click.option(
    "--format",
    "output_format",
    default="figures",
    show_default=True,
    metavar="figures|csv",
    help="figures: dpmi_<direction>.png and .svg in DIR; csv: the table, on stdout or as DIR/dpmi.csv",
)
@click.option("--out", "out_dir", metavar="DIR", help="directory for the files (created if needed)")
def impedance_command(models, directions, frequency, points, model_files, output_format, out_dir):
    """Driving-point mechanical impedance Z = F / v of the hand-arm chains alone.

    At the tool point, without a tool (ISO 10068:2012 specifies its models
    by this quantity): figures of |Z| and its phase versus frequency, one
    per direction with every model on one axis, or a CSV table of Z, |Z|,
    its phase and the apparent mass.
    """
    from hte_sweep.analysis.impedance import impedance
    from hte_sweep.outputs.measures_plots import impedance_csv, impedance_figures

    if output_format not in FORMATS:
        raise UserError(
            f"--format: unknown {output_format!r}" + hint(output_format, FORMATS, f"choose one of {', '.join(FORMATS)}")
        )
    if out_dir:
        check_output_path(out_dir, "--out", what="a directory")
    if out_dir and os.path.exists(out_dir) and not os.path.isdir(out_dir):
        raise UserError(f"--out: {out_dir}: not a directory")
    names = split_names(models, DEFAULT_MODELS)
    axes = split_names(directions, ("x", "y", "z"))
    f = parse_frequency(frequency, points)
    try:
        ds = impedance(names, axes, f, model_files=list(model_files))
    except ValueError as exc:  # "models: ...", "directions: ...", "model_files: ..." or a model file's error
        message = str(exc)
        option = {
            "models": "--models",
            "directions": "--directions",
            "model_files": "--model-file",
            "frequency": "--frequency",
        }.get(message.split(":", 1)[0])
        raise UserError(f"{option}:{message.split(':', 1)[1]}" if option else f"--model-file: {message}") from None
    if output_format == "figures" and not out_dir:
        raise UserError("--out: required for figures; the directory to write them to (or use --format csv)")
    if output_format == "csv":
        text = impedance_csv(ds)
        if not out_dir:
            click.echo(text, nl=False)
            return
        path = os.path.join(out_dir, "dpmi.csv")
        try:
            os.makedirs(out_dir, exist_ok=True)
            with written_whole(path) as tmp:
                tmp.write_text(text, encoding="utf-8")
        except OSError as exc:
            raise write_failure(exc, path) from None
        say(f"wrote {path}")
        return
    try:
        written = impedance_figures(ds, out_dir, formats=("png", "svg"))
    except OSError as exc:
        raise write_failure(exc, exc.filename or out_dir) from None
    for path in written:
        say(f"wrote {path}")
