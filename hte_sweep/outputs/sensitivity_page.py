"""A sensitivity store's report as one self-contained HTML page: the drivers, the indices, the figures.

Internal: not part of the public API (see :mod:`hte_sweep`); ``hte-sweep report --format html`` writes it.
"""

from __future__ import annotations

import base64
import tempfile
from pathlib import Path

import xarray as xr

from hte_sweep.outputs import sensitivity_report
from hte_sweep.outputs.report import HTML_STYLE, html_table, html_text
from hte_sweep.outputs.sensitivity_plots import write_figures


def render_html(report: dict, indices: xr.Dataset, figures: bool = True, dpi: float = 110) -> str:
    """The report as one self-contained HTML page, as ``hte-sweep report --format html`` writes a sweep's:
    the drivers first, the tables, the bar charts of the indices (embedded), the provenance."""
    sections = list(sensitivity_report.sections(report))
    drivers_title, drivers_header, drivers_rows = sections[1]
    tables = "".join(
        f"<h3>{html_text(title)}</h3>{html_table(header, rows)}" for title, header, rows in sections[:1] + sections[2:]
    )
    blocks = []
    if figures:
        with tempfile.TemporaryDirectory() as tmp:
            files, _ = write_figures(indices, tmp, ("png",), dpi, **report["point"])
            for number, path in enumerate(sorted(files), start=1):
                data = base64.b64encode(Path(path).read_bytes()).decode("ascii")
                stem = Path(path).stem
                blocks.append(
                    f'<figure id="{html_text(stem)}"><img src="data:image/png;base64,{data}" alt="Figure {number}: '
                    f"Sobol indices S1 and ST per parameter ({html_text(stem)}), bars with their confidence "
                    f'intervals"><figcaption><b>Figure {number}</b> ({html_text(stem)}): first-order (S1) and total '
                    "(ST) indices per parameter, with the half-widths of their confidence intervals.</figcaption></figure>"
                )
    parts = [
        ("summary", "Drivers", f"<p>{html_text(drivers_title)}</p>{html_table(drivers_header, drivers_rows)}"),
        ("tables", "Indices", tables),
        ("figures", "Figures", "\n".join(blocks) or "<p>No figures.</p>"),
        (
            "provenance",
            "Provenance",
            html_table(
                ["", "value"],
                [
                    [key, str(indices.attrs[key])]
                    for key in ("hte_sweep_version", "created", "Conventions")
                    if key in indices.attrs
                ],
            ),
        ),
    ]
    lines = "".join(
        f"<b>{html_text(label)}:</b> {html_text(text)}<br>" for label, text in sensitivity_report.heading(report)
    )
    notes = "".join(f"<li>{html_text(note)}</li>" for note in report["notes"])
    body = "\n".join(
        f'<section id="{key}"><h2>{i}. {html_text(title)}</h2>\n{content}</section>'
        for i, (key, title, content) in enumerate(parts, start=1)
    )
    return (
        f'<!DOCTYPE html>\n<html lang="en">\n<head>\n<meta charset="utf-8">\n'
        f'<meta name="viewport" content="width=device-width, initial-scale=1">\n'
        f"<title>hte-sweep sensitivity report: {html_text(report['source'])}</title>\n<style>{HTML_STYLE}</style>\n"
        f"</head>\n<body>\n<h1>Sensitivity of the energy flow: {html_text(report['source'])}</h1>\n"
        f'<p class="meta">{lines}</p>{f"<ul>{notes}</ul>" if notes else ""}\n{body}\n</body>\n</html>\n'
    )
