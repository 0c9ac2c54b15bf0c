"""What every figure shares: the canvas, the formats, saving, and grid values in titles and file names.

Internal: not part of the public API (see :mod:`hte_sweep`).

Figures are drawn on Agg canvases (no display, no pyplot state).
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Literal

from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from hte_sweep.analysis.ratios import UNITS
from hte_sweep.errors import InputError, hint
from hte_sweep.study.cases import SCALE_PREFIX

DPI = 150
FORMATS = ("png", "svg", "pdf")


def new_figure(figsize, layout: Literal["constrained", "compressed", "tight"] | None = "constrained") -> Figure:
    figure = Figure(figsize=figsize, dpi=DPI, layout=layout)
    FigureCanvasAgg(figure)
    return figure


def save(figure: Figure, out_dir: Path, stem: str, formats, dpi) -> list[Path]:
    paths = [out_dir / f"{stem}.{fmt}" for fmt in formats]
    for path in paths:
        figure.savefig(path, dpi=dpi)
        # The layout found for the first file holds for the others; redoing it costs half the time.
        figure.set_layout_engine("none")
    return paths


def save_per_direction(ds, draw, out_dir, stem: str, formats) -> list[Path]:
    """``draw(ds, direction)`` for every direction of ``ds``, saved as ``<stem>_<direction>.<format>``
    in ``out_dir`` (created if needed); the files in order of direction, then format."""
    formats = check_formats(formats)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    files: list[Path] = []
    for direction in (str(d) for d in ds["direction"].values):
        files += save(draw(ds, direction), out, f"{stem}_{direction}", formats, DPI)
    return files


def check_formats(formats, key: str = "formats") -> list[str]:
    """``formats`` (a name, or names separated by commas, or a list) as a list; ValueError if unknown.

    >>> check_formats("png,svg")
    ['png', 'svg']
    """
    if isinstance(formats, str):
        formats = [f.strip() for f in formats.split(",") if f.strip()]
    formats = list(formats)
    if not formats:
        raise InputError(f"{key}: empty; choose from {', '.join(FORMATS)}")
    for fmt in formats:
        if fmt not in FORMATS:
            raise InputError(
                f"{key}: unknown {fmt!r}"
                + hint(fmt, FORMATS, f"choose from {', '.join(FORMATS)} (several separated by commas)")
            )
    return formats


def file_tag(values: Mapping[str, float | str]) -> str:
    """A file name's part for grid values: ``_f30Hz_F200N_m5kg``, a scale dim as ``_k2x1.2``, a glove
    as ``_glove-soft``, a realisation as ``_realisation-3``."""
    letters = {"frequency": "f", "amplitude": "F", "tool_mass": "m"}
    return "".join(
        f"_{d}-{v}"
        if isinstance(v, str) or d == "realisation"
        else f"_{letters[d]}{v:g}{UNITS[d]}"
        if d in letters
        else f"_{d[len(SCALE_PREFIX) :]}x{v:g}"
        for d, v in values.items()
    )


def value_text(dim: str, value: float | str) -> str:
    """A grid value in a title: ``$f$ = 30 Hz``, a scale dim as ``k2 $\\times$ 1.2``, a glove as
    ``glove soft``."""
    symbols = {"frequency": "$f$", "amplitude": "$F_0$", "tool_mass": "$m_N$"}
    if isinstance(value, str) or dim == "realisation":
        return f"{dim} {value}"
    if dim not in symbols:
        return f"{dim[len(SCALE_PREFIX) :].replace('__', ':')} $\\times$ {value:g}"
    return f"{symbols[dim]} = {value:g} {UNITS[dim]}"
