"""The forcing kind ``file``: a waveform's components from a CSV file.

Internal: not part of the public API (see :mod:`hte_sweep`).

``{file: name.csv}``, relative to the config file: a header row and the
columns ``ratio`` or ``hz``, ``amplitude`` and optionally ``phase``, one row
per component. A problem names the file, and its line and column.

:func:`read_text`, :func:`csv_rows` and :data:`NUMBER` are the bounded
reading of any CSV file of the input (``hte-sweep fit`` reads its
measured records with them): a regular file only, of at most a size,
UTF-8 with or without a byte order mark, cells that are plain decimal
numbers.
"""

from __future__ import annotations

import csv
import io
import math
import os
import re
import stat
from pathlib import Path

from hte_sweep.engine.forcing.base import ForcingKind
from hte_sweep.engine.forcing.components import component
from hte_sweep.engine.forcing.sinusoids import MAX_COMPONENTS, Component, Sinusoids, check_count
from hte_sweep.errors import InputError

CSV_COLUMNS = ("ratio", "hz", "amplitude", "phase")
MAX_FILE_BYTES = 1_000_000  # of a file read, before its rows are counted against MAX_COMPONENTS
QUOTE_CHARS = 60  # of a value of the file quoted in a message
# A cell is a plain decimal number: float() also takes "1_0", other digits than ASCII ones and spaces
# inside. "inf" and "nan" are numbers that the component's checks refuse by name.
NUMBER = re.compile(r"[+-]?(?:[0-9]+\.?[0-9]*|\.[0-9]+)(?:[eE][+-]?[0-9]+)?|[+-]?(?:inf|infinity|nan)", re.IGNORECASE)
FILE_TYPES = (
    (stat.S_ISDIR, "directory"),
    (stat.S_ISCHR, "character device"),
    (stat.S_ISBLK, "block device"),
    (stat.S_ISFIFO, "FIFO"),
    (stat.S_ISSOCK, "socket"),
)
EXPECTED = "the columns ratio or hz, amplitude and optionally phase"


def quote(text: str) -> str:
    """``repr(text)`` cut to about :data:`QUOTE_CHARS` characters: a file's content in a message."""
    shown = repr(text)
    return shown if len(shown) <= QUOTE_CHARS else f"{shown[: QUOTE_CHARS - 4]}... ({len(text):,} characters)"


def read_text(path, where: str, max_bytes: int | None = None) -> str:
    """The text of the regular file ``path``, at most ``max_bytes`` (default :data:`MAX_FILE_BYTES`)
    of it: a device, a FIFO (which would block) or a file larger than that is refused before or while
    it is read."""
    max_bytes = MAX_FILE_BYTES if max_bytes is None else max_bytes
    shown = repr(str(path))
    if "\0" in str(path):
        raise InputError(f"{where}: cannot read {shown}: the path holds a NUL byte")
    try:
        mode = os.stat(path).st_mode
        kind = next((what for test, what in FILE_TYPES if test(mode)), None)
        if kind is not None or not stat.S_ISREG(mode):
            raise InputError(f"{where}: {shown} is a {kind or 'special file'}, not a regular file; give a CSV file")
        # Not blocking: a file swapped for a FIFO after the check is then refused, not waited for.
        fd = os.open(path, os.O_RDONLY | getattr(os, "O_NONBLOCK", 0) | getattr(os, "O_CLOEXEC", 0))
        with os.fdopen(fd, "rb") as handle:
            if not stat.S_ISREG(os.fstat(handle.fileno()).st_mode):
                raise InputError(f"{where}: {shown} is not a regular file; give a CSV file")
            # Read to one byte past the cap: a file of /proc says it has 0 bytes, whatever it holds.
            data = handle.read(max_bytes + 1)
    except OSError as exc:
        raise InputError(f"{where}: cannot read {shown}: {exc.strerror or exc}") from None
    if len(data) > max_bytes:
        raise InputError(f"{where}: {shown} is larger than {max_bytes:,} bytes")
    if b"\0" in data:
        raise InputError(f"{where}: {shown} is not a text file (it holds NUL bytes); give a CSV file")
    try:
        return data.decode("utf-8-sig")  # the byte order mark that Excel writes, if any
    except UnicodeDecodeError as exc:
        line = data.count(b"\n", 0, exc.start) + 1
        raise InputError(
            f"{where}: {shown} line {line}: not UTF-8 text (byte 0x{data[exc.start]:02x}); save it as UTF-8"
        ) from None


def csv_rows(text: str, shown: str, where: str) -> list[tuple[int, list[str]]]:
    """The rows of ``text`` (the file ``shown``) that hold something, with the line each ends on."""
    reader = csv.reader(io.StringIO(text))
    rows = []
    try:
        for row in reader:
            if any(cell.strip() for cell in row):
                rows.append((reader.line_num, row))
    except csv.Error as exc:  # an unclosed quote runs to the end, past the field size limit
        raise InputError(
            f"{where}: {shown} line {reader.line_num}: not CSV ({exc}); is a quote left unclosed?"
        ) from None
    return rows


def number_columns(
    path: Path, where: str, columns: tuple[str, ...], row: str, max_bytes: int | None = None
) -> tuple[str, dict[str, list[float]], list[int]]:
    """(the file as messages show it, the finite numbers of each of ``columns``, the line of every data
    row) of the CSV file ``path``: a header row of exactly ``columns`` (any order, any case) and a row
    per ``row`` (a word for messages)."""
    shown = repr(str(path))
    rows = csv_rows(read_text(path, where, max_bytes), shown, where)
    if not rows:
        raise InputError(f"{where}: {shown} is empty; expected a header row {', '.join(columns)} and a row per {row}")
    line, header = rows[0]
    header = [cell.strip().lower() for cell in header]
    if sorted(header) != sorted(columns):
        raise InputError(
            f"{where}: {shown} line {line}: expected the columns {' and '.join(columns)}, got {', '.join(header)}"
        )
    values: dict[str, list[float]] = {column: [] for column in columns}
    lines = []
    for line, cells in rows[1:]:
        if len(cells) != len(header):
            raise InputError(f"{where}: {shown} line {line}: expected {len(header)} cells, got {len(cells)}")
        for column, cell in zip(header, cells):
            text = cell.strip()
            if not NUMBER.fullmatch(text) or not math.isfinite(float(text)):
                raise InputError(
                    f"{where}: {shown} line {line}, column {column}: expected a finite number, got {quote(text)}"
                )
            values[column].append(float(text))
        lines.append(line)
    return shown, values, lines


def csv_components(path: Path, where: str) -> list[Component]:
    """The components of the CSV file ``path``."""
    shown = repr(str(path))
    rows = csv_rows(read_text(path, where), shown, where)
    if not rows:
        raise InputError(f"{where}: {shown} is empty; expected a header row and one row per component")
    line, header = rows[0]
    header = [cell.strip().lower() for cell in header]  # "Ratio", as a spreadsheet may write it
    unknown = [h for h in header if h not in CSV_COLUMNS]
    if unknown:
        if all(NUMBER.fullmatch(h) for h in header):
            what = "has no header row; expected"
        elif len(unknown) == len(header):  # quoting it would show any file's first line
            what = f"line {line} is no header of"
        else:
            what = f"line {line}: unknown column {quote(unknown[0])}; expected"
        raise InputError(f"{where}: {shown} {what} {EXPECTED}")
    if "amplitude" not in header or ("ratio" in header) == ("hz" in header) or len(set(header)) != len(header):
        raise InputError(f"{where}: {shown} line {line}: expected {EXPECTED}, got {', '.join(header)}")
    check_count(len(rows) - 1, where, f"{shown} has ")  # before any row is read: a row is a component
    components = []
    for line, row in rows[1:]:
        if len(row) != len(header):
            raise InputError(f"{where}: {shown} line {line}: expected {len(header)} cells, got {len(row)}")
        values = {}
        for column, cell in zip(header, row):
            if not NUMBER.fullmatch(cell.strip()):
                raise InputError(
                    f"{where}: {shown} line {line}, column {column}: expected a number, got {quote(cell.strip())}"
                )
            values[column] = float(cell)
        at = f"{where}: {shown} line {line}"
        components.append(component(values, at, lambda name, at=at: f"{at}, column {name}"))
    if not components:
        raise InputError(f"{where}: {shown} has a header but no components")
    return components


class File(ForcingKind):
    name = "file"
    summary = (
        "a CSV file, relative to the config file, with a header row and the columns `ratio` or `hz`, "
        f"`amplitude` and optionally `phase`, a row per component (at most {MAX_COMPONENTS})"
    )

    def parse(self, name: str, value, where: str, base_dir: Path) -> Sinusoids:
        if not isinstance(value, str) or not value:
            raise InputError(f"{where}: expected a file name, got {value!r}")
        path = Path(value)
        return Sinusoids(name, tuple(csv_components(path if path.is_absolute() else base_dir / path, where)))
