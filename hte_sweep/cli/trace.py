"""``hte-sweep trace``: one case of a sweep config over time, written as a zarr store and a figure.

Internal: not part of the public API (see :mod:`hte_sweep`).
"""

from __future__ import annotations

import math
import re
import warnings
from pathlib import Path

import click
import numpy as np

from hte_sweep.cli.base import UserError, quiet, say
from hte_sweep.errors import hint
from hte_sweep.study.cases import is_scale_dim
from hte_sweep.study.paths import check_output_path, write_failure

CASE_KEYS = ("model", "direction", "forcing", "frequency", "amplitude", "tool_mass", "realisation")


def parse_case(text: str, option: str = "--at") -> dict[str, str]:
    """``model=...,direction=...,...`` (pairs separated by commas or spaces) as a dict of strings;
    ``option`` names the option in an error.

    >>> parse_case("model=iso10068_2012_model1, direction=z,frequency=31.5")
    {'model': 'iso10068_2012_model1', 'direction': 'z', 'frequency': '31.5'}
    """
    case = {}
    for token in (t for t in re.split(r"[,\s]+", text.strip()) if t):
        key, sep, value = token.partition("=")
        if not sep or not value:
            raise UserError(f"{option}: expected KEY=VALUE, got {token!r}")
        if key not in CASE_KEYS and not is_scale_dim(key):
            raise UserError(
                f"{option}: unknown key {key!r}"
                + hint(key, CASE_KEYS, f"use {', '.join(CASE_KEYS)} or a scale dim of the config (scale_<key>, sample)")
            )
        if key in case:
            raise UserError(f"{option}: {key} given twice")
        case[key] = value
    return case


def parse_window(text: str | None) -> tuple[float | None, float | None] | None:
    """``START:END`` in seconds, either may be empty.

    >>> parse_window("290:"), parse_window(":0.5"), parse_window(None)
    ((290.0, None), (None, 0.5), None)
    """
    if text is None:
        return None
    start, sep, end = text.partition(":")
    if not sep:
        raise UserError(f"--window: expected START:END in seconds, got {text!r}")
    try:
        span = tuple(float(x) if x.strip() else None for x in (start, end))
    except ValueError:
        raise UserError(f"--window: expected START:END in seconds, got {text!r}") from None
    if any(x is not None and not math.isfinite(x) for x in span):
        raise UserError(f"--window: expected finite seconds, got {text!r}")
    return span  # type: ignore[return-value]


def _progress_bar():
    """A progress bar of the trace's steps on stderr when it is a terminal (none with --quiet)."""
    if quiet():
        return None
    from tqdm import tqdm

    bar: dict = {}

    def update(done: int, total: int) -> None:
        if "bar" not in bar:
            bar["bar"] = tqdm(total=total, unit="steps", unit_scale=True, desc="trace", leave=False, disable=None)
        bar["bar"].update(done - bar["bar"].n)
        if done >= total:
            bar["bar"].close()

    return update


def _pick(name: str, given: str | None, choices, option: str) -> str:
    choices = [str(c) for c in choices]
    if given is None:
        if len(choices) == 1:
            return choices[0]
        raise UserError(f"{option}: {name}: the config has several; choose one of {', '.join(choices)}")
    if given not in choices:
        raise UserError(
            f"{option}: {name}={given}: not in the config" + hint(given, choices, f"choose one of {', '.join(choices)}")
        )
    return given


def _number(name: str, given: str | None, values, option: str) -> float:
    values = [float(v) for v in values]
    if given is None:
        if len(values) == 1:
            return values[0]
        raise UserError(
            f"{option}: {name}: the config has several; choose one of {', '.join(f'{v:g}' for v in values)}"
        )
    try:
        value = float(given)
    except ValueError:
        raise UserError(f"{option}: {name}: expected a number, got {given!r}") from None
    if not math.isfinite(value):  # inf is within 0.5 % of inf, and would match the first grid value
        raise UserError(f"{option}: {name}: expected a finite number, got {given!r}")
    nearest = min(values, key=lambda v: abs(v - value))
    if not abs(nearest - value) <= 5e-3 * max(abs(value), abs(nearest)) + 1e-12:
        raise UserError(
            f"{option}: {name}={given}: not a value of the config (within 0.5 %); "
            f"choose one of {', '.join(f'{v:g}' for v in values)}"
        )
    return nearest


@click.command("trace")
@click.argument("config", type=click.Path(dir_okay=False, path_type=Path))
@click.option(
    "--at",
    "at",
    multiple=True,
    metavar="KEY=VALUE",
    help="the case as KEY=VALUE pairs, KEY one of model, direction, forcing, frequency [Hz], amplitude [N], "
    "tool_mass [kg], realisation (of a random force) or a scale dim of the config (scale_<key>, sample); several pairs may follow one --at, "
    "separated by spaces or commas (--at model=iso10068_2012_model2 direction=z); a key with one value "
    "in the config may be left out",
)
@click.argument("more_at", nargs=-1, metavar="[KEY=VALUE]...")
@click.option("--case", "case_text", metavar="KEY=VALUE,...", help="the same as --at, pairs separated by commas")
@click.option(
    "--out",
    "out_dir",
    required=True,
    metavar="DIR",
    type=click.Path(file_okay=False, path_type=Path),
    help="directory for the trace (zarr) and its figure (PNG)",
)
@click.option("--every", default=16, show_default=True, type=click.IntRange(min=1), help="steps between samples")
@click.option(
    "--window",
    metavar="START:END",
    help="keep the samples from START to END seconds (either may be left out: 290: is the last 10 s of 300 s); "
    "the case still runs from rest",
)
def trace_command(config: Path, at, more_at, case_text: str | None, out_dir: Path, every: int, window):
    """One case of CONFIG over time: u, v, a, the force, powers and cumulative energies."""
    from hte_sweep.outputs.trace_figure import trace_figure
    from hte_sweep.study.config import load
    from hte_sweep.tracing import trace

    check_output_path(out_dir, "--out", what="a directory")
    span = parse_window(window)
    window_tag = "" if span is None else "_t" + "-".join("" if x is None else f"{x:g}" for x in span) + "s"
    sweep = load(config)
    grid = sweep.grid
    if case_text is not None and (at or more_at):
        raise UserError("--case: give the case with --at or with --case, not both")
    option = "--case" if case_text is not None else "--at"
    case = parse_case(case_text if case_text is not None else " ".join((*at, *more_at)), option)
    model = _pick("model", case.get("model"), grid.models, option)
    direction = _pick("direction", case.get("direction"), grid.directions, option)
    forcing_name = _pick("forcing", case.get("forcing"), [f.name for f in grid.forcings], option)
    waveform = next(f for f in grid.forcings if f.name == forcing_name)
    point = {
        dim: _number(dim, case.get(dim), getattr(grid, dim), option) for dim in ("frequency", "amplitude", "tool_mass")
    }
    unknown = [k for k in case if is_scale_dim(k) and k not in (a.dim for a in grid.scales)]
    if unknown:
        dims = [a.dim for a in grid.scales]
        raise UserError(
            f"{option}: {unknown[0]}: not a scale dim of the config"
            + hint(unknown[0], dims, f"it has {', '.join(dims) or 'none'}")
        )
    parameters, tag = {}, ""
    realisation = 0
    if waveform.realisations:
        records = list(range(waveform.realisations))
        realisation = int(
            _number("realisation", case.get("realisation", "0" if len(records) == 1 else None), records, option)
        )
        tag += f"_realisation{realisation}"
    elif "realisation" in case:
        raise UserError(f"{option}: realisation: forcing {forcing_name} is no random force; it has no realisations")
    for axis in grid.scales:  # the factors of the chosen coordinate of every scale dim
        value = _number(axis.dim, case.get(axis.dim), axis.coordinate, option)
        row = int(np.argmin(np.abs(axis.coordinate - value)))
        parameters.update(
            {
                key: float(axis.factors[row, q])
                for q, key in enumerate(axis.keys)
                if any((t.model, t.direction) == (model, direction) for t in axis.targets[q])
            }
        )
        tag += f"_sample{value:g}" if axis.dim == "sample" else f"_{axis.dim.removeprefix('scale_')}x{value:g}"
    model_files = [Path(p) if Path(p).is_absolute() else config.parent / p for p in sweep.config.model_files]
    ds = trace(
        model,
        direction,
        duration=sweep.duration,
        integrator=sweep.study.integrator.name,
        dt=sweep.dt,
        forcing={waveform.name: waveform.definition()},
        model_files=model_files,
        every=every,
        parameters=parameters or None,
        frequency=point["frequency"],
        amplitude=point["amplitude"],
        tool_mass=point["tool_mass"],
        realisation=realisation,
        window=span,
        progress=_progress_bar(),
    )
    stem = (
        f"trace_{model}_{direction}_{forcing_name}_f{point['frequency']:g}Hz_F{point['amplitude']:g}N_"
        f"m{point['tool_mass']:g}kg{tag}{window_tag}"
    )
    store = out_dir / f"{stem}.zarr"
    figure = out_dir / f"{stem}.png"
    writing = out_dir
    try:
        out_dir.mkdir(parents=True, exist_ok=True)
        writing = store
        with warnings.catch_warnings():
            # zarr's note that consolidated metadata is not in the format 3 specification yet.
            warnings.filterwarnings("ignore", message="Consolidated metadata is currently not part")
            ds.to_zarr(store, mode="w", zarr_format=3, consolidated=True)
        writing = figure
        trace_figure(ds).savefig(figure)
    except OSError as exc:  # a full disk or a directory that cannot be written
        raise write_failure(exc, writing) from None
    say(f"wrote {store}")
    say(f"wrote {figure}")
