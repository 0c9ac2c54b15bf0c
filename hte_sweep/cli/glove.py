"""``hte-sweep glove``: the transmissibility of gloves to the palm and the ISO 10819:2013 criteria.

Internal: not part of the public API (see :mod:`hte_sweep`).
"""

from __future__ import annotations

import math
import os
import re

import click

from hte_sweep.cli.base import UserError, model_file_option, models_option, say
from hte_sweep.cli.measures import split_names
from hte_sweep.engine.forcing.csvfile import NUMBER
from hte_sweep.errors import hint
from hte_sweep.study.yamlio import brief

DEFAULT_MODELS = ("iso10068_2012_model1", "iso10068_2012_model2")
GLOVE_LETTERS = {"k": "stiffness", "c": "damping", "m": "mass"}
CURVE_POINTS = 200  # frequencies of the TR(f) curves, log-spaced over the bands
A8_NOTE = (
    "note: a glove's transmissibility must not be used to lower a computed daily exposure A(8); "
    "occupational-health guidance assesses exposure at the handle and gives no credit for a glove"
)


def parse_glove(text: str) -> tuple[str, dict[str, float]]:
    """``NAME:k=K,c=C[,m=M]`` (k_g [N/m], c_g [N s/m], m_a [kg]) as (name, glove mapping).

    >>> parse_glove("soft:k=5e4,c=50")
    ('soft', {'stiffness': 50000.0, 'damping': 50.0})
    >>> parse_glove("soft:k=5e4,d=50")
    Traceback (most recent call last):
    ...
    hte_sweep.cli.base.UserError: --glove: 'soft:k=5e4,d=50': unknown 'd'; use k=N/m, c=N s/m, m=kg
    """
    name, sep, rest = text.partition(":")
    name = name.strip()
    if not sep or not name:
        raise UserError(f"--glove: expected NAME:k=N/m,c=N s/m[,m=kg], got {brief(text)}")
    spec: dict[str, float] = {}
    for part in (p.strip() for p in rest.split(",") if p.strip()):
        letter, eq, value = part.partition("=")
        letter = letter.strip()
        if letter not in GLOVE_LETTERS:
            raise UserError(
                f"--glove: {brief(text)}: unknown {brief(letter)}"
                + hint(letter, GLOVE_LETTERS, "use k=N/m, c=N s/m, m=kg")
            )
        if not NUMBER.fullmatch(value.strip()):  # float() also takes "1_0"
            raise UserError(f"--glove: {brief(text)}: {letter}: expected a number, got {brief(value.strip())}")
        number = float(value)
        if not eq or not math.isfinite(number):
            raise UserError(f"--glove: {brief(text)}: {letter}: expected a finite number, got {brief(value.strip())}")
        spec[GLOVE_LETTERS[letter]] = number
    return name, spec


def band_table(ds, model: str, direction: str) -> str:
    """|TR| per band, a column per glove, then TR_M, TR_H and whether the glove meets ISO 10819."""
    sub = ds.sel(model=model, direction=direction)
    gloves = [str(g) for g in sub["glove"].values]
    width = max(9, *(len(g) + 2 for g in gloves))
    lines = [f"{model}, direction {direction}", "band [Hz]".ljust(10) + "".join(g.rjust(width) for g in gloves)]
    values = sub["band_transmissibility"].values
    for b, band in enumerate(sub["band"].values):
        lines.append(f"{band:<10.4g}" + "".join(f"{v:{width}.3f}" for v in values[:, b]))
    lines.append("TR_M".ljust(10) + "".join(f"{v:{width}.3f}" for v in sub["tr_m"].values))
    lines.append("TR_H".ljust(10) + "".join(f"{v:{width}.3f}" for v in sub["tr_h"].values))
    lines.append("ISO 10819".ljust(10) + "".join(("yes" if v else "no").rjust(width) for v in sub["meets_iso10819"]))
    return "\n".join(lines)


@click.command("glove")
@models_option
@click.option("--directions", multiple=True, metavar="D[,D...]", help="directions x, y, z; default: z")
@click.option(
    "--glove",
    "gloves",
    multiple=True,
    metavar="NAME:k=K,c=C[,m=M]",
    help="a glove: stiffness k [N/m], damping c [N s/m], mass m on the hand side [kg] (repeatable)",
)
@click.option(
    "--contact",
    default="single",
    show_default=True,
    metavar="single|split",
    help="single: the glove before the hand's driving point; split: a layer before the palm and one before "
    "the fingers (a tool point of two masses)",
)
@model_file_option
@click.option(
    "--out",
    "out_dir",
    metavar="DIR",
    help="write glove_tr_<direction>.png and .svg and glove_tr.csv there (created if needed)",
)
def glove_command(models, directions, gloves, contact, model_files, out_dir):
    """Transmissibility of gloves to the palm, judged by ISO 10819:2013.

    Per glove, model and direction: |TR| = |a_palm / a_handle| at the
    1/3-octave band centres 25-1250 Hz, TR_M (mean over 25-200 Hz, at most
    0.90 for an anti-vibration glove) and TR_H (200-1250 Hz, at most 0.60);
    with --out, a figure of TR(f) per direction and the table as CSV. The
    bare hand is listed as the glove ``none`` (TR = 1).
    """
    import numpy as np

    from hte_sweep.analysis.transmissibility import BAND_CENTRES, transmissibility
    from hte_sweep.outputs.glove_plots import glove_csv, glove_figures

    if not gloves:
        raise UserError("--glove: required; e.g. --glove soft:k=5e4,c=50 (k [N/m], c [N s/m], m [kg])")
    spec: dict[str, dict[str, float]] = {}
    for text in gloves:
        name, one = parse_glove(text)
        if name in spec:
            raise UserError(f"--glove: {name!r} given twice")
        spec[name] = one
    if out_dir and os.path.exists(out_dir) and not os.path.isdir(out_dir):
        raise UserError(f"--out: {out_dir}: not a directory")
    names = split_names(models, DEFAULT_MODELS)
    axes = split_names(directions, ("z",))
    # The curves span the bands' edges; the band values themselves come from the true centres.
    step = 10.0 ** (1 / 20)
    f = np.geomspace(BAND_CENTRES[0] / step, BAND_CENTRES[-1] * step, CURVE_POINTS)
    try:
        ds = transmissibility(names, axes, f, glove=spec, contact=contact, model_files=list(model_files))
    except ValueError as exc:  # "glove...: ", "models: ...", "contact: ..." or a model file's error
        key, _, detail = str(exc).partition(":")
        option = {"models": "--models", "directions": "--directions", "model_files": "--model-file"}.get(key)
        named = re.fullmatch(r"glove\['(\w+)'\](?:\.(\w+))?", key)
        if named:  # glove['soft'].stiffness -> --glove soft k
            letter = {v: k for k, v in GLOVE_LETTERS.items()}.get(named[2] or "", "")
            option = f"--glove {named[1]} {letter}".rstrip()
        elif key == "glove":
            option = "--glove"
        elif key == "contact":
            option = "--contact"
        raise UserError(f"{option}:{detail}" if option else f"--model-file: {exc}") from None
    click.echo(f"contact: {contact}")
    for model in names:
        for direction in axes:
            click.echo(band_table(ds, model, direction) + "\n")
    if out_dir:
        paths = glove_figures(ds, out_dir, formats=("png", "svg"))
        path = os.path.join(out_dir, "glove_tr.csv")
        with open(path, "w") as handle:
            handle.write(glove_csv(ds))
        for p in (*paths, path):
            say(f"wrote {p}")
    click.echo(A8_NOTE)
