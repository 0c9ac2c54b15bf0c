"""The forcing kind ``file``: a waveform's components from a CSV file.

Internal: not part of the public API (see :mod:`hte_sweep`).

``{file: name.csv}``, relative to the config file: a header row and the
columns ``ratio`` or ``hz``, ``amplitude`` and optionally ``phase``, one row
per component. A problem names the file, and its line and column.
"""

from __future__ import annotations

import csv
import io
from pathlib import Path

from hte_sweep.engine.forcing.base import ForcingKind
from hte_sweep.engine.forcing.components import component
from hte_sweep.engine.forcing.sinusoids import Component, Sinusoids
from hte_sweep.errors import InputError

CSV_COLUMNS = ("ratio", "hz", "amplitude", "phase")
MAX_FILE_BYTES = 1_000_000


def csv_components(path: Path, where: str) -> list[Component]:
    """The components of the CSV file ``path``."""
    try:
        if path.stat().st_size > MAX_FILE_BYTES:
            raise InputError(f"{where}: {str(path)!r} is larger than {MAX_FILE_BYTES:,} bytes")
        text = path.read_text(encoding="utf-8")
    except OSError as exc:
        raise InputError(f"{where}: cannot read {str(path)!r}: {exc.strerror or exc}") from None
    except UnicodeDecodeError:
        raise InputError(f"{where}: {str(path)!r} is not UTF-8 text") from None
    rows = [
        (n, row) for n, row in enumerate(csv.reader(io.StringIO(text)), start=1) if any(cell.strip() for cell in row)
    ]
    if not rows:
        raise InputError(f"{where}: {str(path)!r} is empty; expected a header row and one row per component")
    line, header = rows[0]
    header = [cell.strip() for cell in header]
    unknown = [h for h in header if h not in CSV_COLUMNS]
    if unknown:
        looks_numeric = all(_is_number_text(h) for h in header)
        what = "has no header row" if looks_numeric else f"line {line}: unknown column {unknown[0]!r}"
        raise InputError(
            f"{where}: {str(path)!r} {what}; expected the columns ratio or hz, amplitude and optionally phase"
        )
    if "amplitude" not in header or ("ratio" in header) == ("hz" in header) or len(set(header)) != len(header):
        raise InputError(
            f"{where}: {str(path)!r} line {line}: expected the columns ratio or hz, amplitude "
            f"and optionally phase, got {', '.join(header)}"
        )
    components = []
    for line, row in rows[1:]:
        if len(row) != len(header):
            raise InputError(f"{where}: {str(path)!r} line {line}: expected {len(header)} cells, got {len(row)}")
        values = {}
        for column, cell in zip(header, row):
            try:
                values[column] = float(cell)
            except ValueError:
                raise InputError(
                    f"{where}: {str(path)!r} line {line}, column {column}: expected a number, got {cell.strip()[:40]!r}"
                ) from None
        components.append(component(values, f"{where}: {str(path)!r} line {line}"))
    if not components:
        raise InputError(f"{where}: {str(path)!r} has a header but no components")
    return components


def _is_number_text(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True


class File(ForcingKind):
    name = "file"
    summary = (
        "a CSV file, relative to the config file, with a header row and the columns `ratio` or `hz`, "
        "`amplitude` and optionally `phase`, a row per component"
    )

    def parse(self, name: str, value, where: str, base_dir: Path) -> Sinusoids:
        if not isinstance(value, str) or not value:
            raise InputError(f"{where}: expected a file name, got {value!r}")
        path = Path(value)
        return Sinusoids(name, tuple(csv_components(path if path.is_absolute() else base_dir / path, where)))
