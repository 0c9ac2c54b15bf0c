"""A test hook: ``HTE_SWEEP_FAULT=<stage>[:<n>]`` kills ``hte-sweep run`` at a named stage.

Internal: not part of the public API (see :mod:`hte_sweep`).

The reliability tests kill runs with SIGKILL at moments too brief to hit
reliably from outside the process, such as halfway through laying out the
store. The run calls :func:`reached` at each of these stages. When
the variable names the stage, the process sends itself SIGKILL the n-th time
it gets there (the first time if n is not given), just as ``kill -9`` would.
When the variable is not set, :func:`reached` does nothing.

Stages:

- ``layout``: the new store is half built: its arrays exist, its completion
  flags do not, and it has not been moved into place.
- ``write``: a batch's results are in the store but its flag is not set.
- ``finish``: every batch is recorded and the run has not ended yet.
- ``remove``: ``--overwrite`` has moved the old store aside and is deleting it.
"""

from __future__ import annotations

import os
import signal
import time

FAULT_VARIABLE = "HTE_SWEEP_FAULT"
# ``HTE_SWEEP_PAUSE=<stage>:<path>`` holds the run at the stage until a file exists at <path>,
# for tests that need a run to be at a known point while they act.
PAUSE_VARIABLE = "HTE_SWEEP_PAUSE"

_times_reached: dict[str, int] = {}


def reached(stage: str) -> None:
    """Kill this process with SIGKILL if ``HTE_SWEEP_FAULT`` names ``stage`` and its count is up;
    wait at ``stage`` while ``HTE_SWEEP_PAUSE`` names it and its file does not exist."""
    pause = os.environ.get(PAUSE_VARIABLE)
    if pause:
        name, _, release = pause.partition(":")
        while name == stage and not os.path.exists(release):
            time.sleep(0.02)
    spec = os.environ.get(FAULT_VARIABLE)
    if not spec:
        return
    name, _, nth = spec.partition(":")
    if name != stage:
        return
    _times_reached[stage] = _times_reached.get(stage, 0) + 1
    if _times_reached[stage] == (int(nth) if nth.isdigit() else 1):
        os.kill(os.getpid(), signal.SIGKILL)
