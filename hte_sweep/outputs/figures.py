"""What every figure shares: the canvas, the formats, saving, and grid values in titles and file names.

Internal: not part of the public API (see :mod:`hte_sweep`).

Figures are drawn on Agg canvases (no display, no pyplot state), at screen
sizes (8-11 in wide). :func:`for_journal` makes one a journal's: one column
(3.5 in) or two (7 in) wide, its height in proportion, every text 8-9 pt,
laid out afresh (a figure of many panels in fixed margins takes a page's
width even for a column); ``hte-sweep plot --size column|page`` and
``hte_sweep.plot(..., size=...)`` take it, with ``--format pdf`` or ``svg``
for vector output.
"""

from __future__ import annotations

from collections.abc import Mapping
from contextlib import contextmanager
from contextvars import ContextVar
from pathlib import Path
from typing import Literal

from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.text import Text

from hte_sweep.analysis.ratios import UNITS
from hte_sweep.errors import InputError, hint
from hte_sweep.study.cases import SCALE_PREFIX

DPI = 150
FORMATS = ("png", "svg", "pdf")
JOURNAL_WIDTHS = {"column": 3.5, "page": 7.0}  # inches: one column, two columns
JOURNAL_TEXT = (8.0, 9.0)  # points, smallest and largest
SIZES = ("screen", *JOURNAL_WIDTHS)


def check_size(size: str, key: str = "size") -> str:
    if size not in SIZES:
        raise InputError(f"{key}: unknown {size!r}" + hint(size, SIZES, f"choose one of {', '.join(SIZES)}"))
    return size


_SIZE: ContextVar[str] = ContextVar("figure_size", default="screen")


@contextmanager
def drawn_at(size: str):
    """Figures made in the block (:func:`new_figure`) are made at the width of ``size``, so that their
    margins fixed in inches hold there (:func:`for_journal` then sets their text)."""
    token = _SIZE.set(check_size(size))
    try:
        yield
    finally:
        _SIZE.reset(token)


def for_journal(figure: Figure, size: str) -> Figure:
    """``figure`` at the width of ``size`` (``column``: 3.5 in, ``page``: 7 in; ``screen``: as drawn), its
    height scaled alike, every text clamped to 8-9 pt, in place.

    >>> f = new_figure((11.0, 9.6)); _ = f.suptitle("title", fontsize=12); _ = f.add_subplot().set_xlabel("x", fontsize=6)
    >>> g = for_journal(f, "page")
    >>> [round(float(v), 2) for v in g.get_size_inches()], sorted({t.get_fontsize() for t in g.findobj(Text) if t.get_text()})
    ([7.0, 6.11], [8.0, 9.0])
    """
    if check_size(size) == "screen":
        return figure
    if size == "column" and figure.get_layout_engine() is None:  # laid out for a page by new_figure
        size = "page"
    figure.set_size_inches(*journal_size(tuple(figure.get_size_inches()), size))
    low, high = JOURNAL_TEXT
    for text in figure.findobj(Text):
        text.set_fontsize(min(max(text.get_fontsize(), low), high))
    for ax in figure.axes:
        ax.tick_params(labelsize=low)
    if size == "column":  # a legend of one long row, in two columns
        for legend in list(figure.legends):
            handles: list = [h for h in legend.legend_handles if h is not None]
            labels = [t.get_text() for t in legend.get_texts()][: len(handles)]
            title = legend.get_title().get_text()
            legend.remove()
            figure.legend(handles, labels, loc="outside lower center", ncols=2, fontsize=low, title=title or None)
    # Titles that a column is too narrow for, wrapped: some 0.55 em a character.
    chars = int(JOURNAL_WIDTHS[size] / (0.55 * high / 72))
    suptitle = getattr(figure, "_suptitle", None)  # matplotlib keeps the Text itself there
    titles = [suptitle] if suptitle is not None else []
    for text in titles + [ax.title for ax in figure.axes]:
        text.set_text("\n".join(wrapped(line, chars) for line in text.get_text().split("\n")))
    return figure


def journal_size(figsize: tuple[float, float], size: str) -> tuple[float, float]:
    """The (width, height) [in] of a screen figure of ``figsize`` in a journal: a page's width with the
    height in proportion; a column's width with the page's height, its text wrapped into more lines.

    >>> journal_size((8.0, 4.8), "page"), journal_size((8.0, 4.8), "column")
    ((7.0, 4.2), (3.5, 4.2))
    """
    if figsize[0] == JOURNAL_WIDTHS[size]:
        return figsize
    page = JOURNAL_WIDTHS["page"] / figsize[0]
    return JOURNAL_WIDTHS[size], figsize[1] * page


def wrapped(line: str, chars: int) -> str:
    """``line`` broken at spaces into lines of at most about ``chars`` characters, never inside ``$...$``.

    >>> print(wrapped("$D_K$ of the energy input per direction and of the total", 24))
    $D_K$ of the energy
    input per direction and
    of the total
    """
    out, current = [], ""
    for word in line.split(" "):
        candidate = f"{current} {word}" if current else word
        if current and len(candidate) > chars and current.count("$") % 2 == 0:
            out.append(current)
            current = word
        else:
            current = candidate
    return "\n".join(out + [current])


def new_figure(figsize, layout: Literal["constrained", "compressed", "tight"] | None = "constrained") -> Figure:
    size = _SIZE.get()
    if size == "column" and layout is None:  # panels in fixed margins need a page's width
        size = "page"
    if size != "screen":
        figsize = journal_size(figsize, size)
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
