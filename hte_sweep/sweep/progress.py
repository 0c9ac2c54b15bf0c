"""Progress of a sweep: one bar on a terminal, a plain line now and then otherwise.

Internal: not part of the public API (see :mod:`hte_sweep`).

Both count cases and estimate the time left from the work (case-steps)
done so far, since batches of cheap and expensive cases run at very
different rates of cases per second.
"""

from __future__ import annotations

import os
import shutil
import sys
import time
from typing import Any

from tqdm import tqdm

# The size of a terminal that reports none (0 x 0: a serial console, some containers' ttys),
# where tqdm's dynamic width would draw nothing.
FALLBACK_SIZE = (80, 24)


def terminal_size(stream) -> tuple[int, int]:
    """Columns and lines that the terminal of ``stream`` reports (0 where it reports none)."""
    try:
        columns, lines = os.get_terminal_size(stream.fileno())
        return columns, lines
    except (AttributeError, OSError, ValueError):  # no file descriptor, or not a terminal's
        columns, lines = shutil.get_terminal_size((0, 0))
        return columns, lines


def format_seconds(seconds: float) -> str:
    """``"42 s"``, ``"3 min 05 s"``, ``"1 h 02 min"``.

    >>> format_seconds(42.4), format_seconds(185), format_seconds(3725)
    ('42 s', '3 min 05 s', '1 h 02 min')
    """
    seconds = round(seconds)
    if seconds < 60:
        return f"{seconds} s"
    if seconds < 3600:
        return f"{seconds // 60} min {seconds % 60:02d} s"
    return f"{seconds // 3600} h {seconds % 3600 // 60:02d} min"


class Progress:
    """Cases done of ``total_cases``; ``done_cases`` and ``done_work`` were done before this run."""

    def __init__(
        self,
        total_cases: int,
        total_work: int,
        done_cases: int = 0,
        done_work: int = 0,
        stream=None,
        interval: float = 10.0,
    ):
        self.stream = stream or sys.stderr
        self.total_cases, self.total_work = total_cases, total_work
        self.cases, self.work = done_cases, done_work
        self.start_cases, self.start_work = done_cases, done_work
        self.started = self.last_line = time.monotonic()
        self.interval = interval
        self.bar = None
        if self.stream.isatty():
            # tqdm's own ETA counts cases; the postfix holds the estimate from the work.
            columns, lines = terminal_size(self.stream)
            if columns > 0 and lines > 0:
                size: dict[str, Any] = {"dynamic_ncols": True}
            else:
                size = {"ncols": columns or FALLBACK_SIZE[0], "nrows": lines or FALLBACK_SIZE[1]}
            self.bar = tqdm(
                total=total_cases,
                initial=done_cases,
                unit=" cases",
                file=self.stream,
                **size,
                bar_format="{percentage:3.0f}%|{bar}| {n_fmt}/{total_fmt} cases [{elapsed}, {rate_fmt}{postfix}]",
            )
            self.bar.set_postfix_str("ETA ?")

    def eta(self) -> str:
        done_now = self.work - self.start_work
        if done_now <= 0:
            return "?"
        rate = done_now / (time.monotonic() - self.started)
        return format_seconds((self.total_work - self.work) / rate)

    def update(self, cases: int, work: int) -> None:
        """A batch of ``cases`` cases and ``work`` case-steps is done."""
        self.cases += cases
        self.work += work
        if self.bar is not None:
            self.bar.set_postfix_str(f"ETA {self.eta()}", refresh=False)
            self.bar.update(cases)
            return
        now = time.monotonic()
        if now - self.last_line >= self.interval or self.cases == self.total_cases:
            self.last_line = now
            rate = (self.cases - self.start_cases) / max(now - self.started, 1e-9)
            print(
                f"{self.cases}/{self.total_cases} cases ({100 * self.cases / self.total_cases:.0f} %), "
                f"{rate:.1f} cases/s, ETA {self.eta()}",
                file=self.stream,
                flush=True,
            )

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()
