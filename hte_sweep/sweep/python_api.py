"""``run``: a sweep from a config into its zarr store, from a notebook or a script.

Internal: not part of the public API (see :mod:`hte_sweep`).
"""

from __future__ import annotations

import math
import sys
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from hte_sweep.errors import EnvironmentFailure, InputError, word
from hte_sweep.study import config as configs

TEXT_NAME = "sweep"  # the default store of config text or a mapping: results/sweep.zarr
# How run() names what the library's messages call ``out`` and ``overwrite``: as its arguments.
ARGUMENT_KEYS = {"out": "store"}
ARGUMENTS = {"out": "store=", "overwrite": "overwrite=True"}


def run(config, store=None, *, client=None, progress: bool = True, overwrite: bool = False, verbose: bool = False):
    """Run the sweep of ``config`` into its zarr store, resuming it, and return the store opened lazily.

    ``config`` is one of:

    - a :class:`pathlib.Path`, or a ``str`` without a newline: the path of a
      YAML config file, as ``hte-sweep run CONFIG`` takes it (relative paths
      inside it are taken from the file's directory, the default store is
      ``results/<file name>.zarr``);
    - a ``str`` with a newline: YAML config text;
    - a mapping: the keys of a config, as the YAML would give them (lists,
      numbers, strings; tuples and numpy numbers are taken too).

    For text and a mapping, relative paths (``model_files``, waveform files)
    are taken from the current directory and the default store is
    ``results/sweep.zarr``. ``store`` overrides the config's ``output``.

    The sweep runs on ``client``, a connected :class:`distributed.Client`,
    which is used as it is and left open; without one, on the config's
    ``cluster`` (a scheduler address, or a local cluster started and closed
    here). Everything is checked before anything is written, and a bad
    config is one ``ValueError("<key>: <what is wrong>")``, the line that
    ``hte-sweep run`` prints as ``error: ...``. A store of the same config is
    resumed (only what is missing is computed, nothing if it is complete);
    one of another config is refused unless ``overwrite=True``.

    ``progress`` shows a bar of the cases done: a notebook widget in Jupyter,
    else what ``hte-sweep run`` shows on stderr. Besides it, nothing is
    printed but notes on a store being repaired or a lock taken over;
    ``verbose=True`` prints the command's lines too (the grid, the cluster,
    the summary). An interrupted run (the kernel's interrupt, Ctrl-C) raises
    KeyboardInterrupt with the summary; calling again resumes it.

    >>> import hte_sweep
    >>> from distributed import Client
    >>> client = Client(processes=False)                          # doctest: +SKIP
    >>> ds = hte_sweep.run("configs/seed.yaml", "results/seed.zarr",
    ...                    client=client)                         # doctest: +SKIP
    >>> float(hte_sweep.dk(ds).sel(direction="total", kind="all"))     # doctest: +SKIP
    """
    from hte_sweep.store.layout import open_results
    from hte_sweep.sweep import runner

    try:
        sweep = load_sweep(config, store)
        if sweep.sensitivity is not None:
            raise InputError(
                "sensitivity: the config is a sensitivity study; run it with hte_sweep.sensitivity(config) "
                "or hte-sweep sensitivity CONFIG"
            )
        summary = runner.run_sweep(
            sweep, client=client, overwrite=overwrite, progress=progress_bar(progress), echo=echo(verbose)
        )
    except (InputError, EnvironmentFailure) as exc:
        raise type(exc)(exc.worded(ARGUMENT_KEYS, ARGUMENTS)) from None
    if summary.interrupted:
        raise KeyboardInterrupt(f"interrupted: {summary.describe()}; call run again to resume")
    if verbose:
        print(f"done: {summary.describe()}")
    return open_results(sweep.output)


def load_sweep(config, store) -> configs.Sweep:
    """The checked sweep of ``config`` (a path, YAML text or a mapping; see :func:`run`)."""
    if isinstance(config, Path) or (isinstance(config, str) and "\n" not in config):
        try:
            return configs.load(config, out=store)
        except InputError as exc:
            if isinstance(config, str) and ": " in config and not Path(config).exists():
                raise InputError(
                    f"{exc} (a str without a newline is the path of a config file; YAML text needs a newline)"
                ) from None
            raise
    if isinstance(config, str):
        return configs.parse(config, name=TEXT_NAME, base=Path.cwd(), out=store)
    if isinstance(config, Mapping):
        return configs.parse(_yaml_text(config), name=TEXT_NAME, base=Path.cwd(), out=store)
    raise InputError(f"config: expected the path of a config file, YAML text or a mapping, got {type(config).__name__}")


def _yaml_text(mapping: Mapping) -> str:
    """The YAML text of a config mapping, which the store keeps as its ``config_text``.

    >>> print(_yaml_text({"models": ("m",), "frequency": {"start": 10, "stop": 20, "num": 3}}), end="")
    models:
    - m
    frequency:
      start: 10
      stop: 20
      num: 3
    """
    import json

    import yaml

    from hte_sweep.study import yamlio

    data = _plain(mapping, "config")
    text = yaml.safe_dump(data, sort_keys=False, allow_unicode=True)
    try:
        same = yamlio.load(text, "config") == data
    except InputError:
        same = False
    if not same:
        # PyYAML quotes for YAML 1.1, which the configs are not read as (``0o17`` is a number in 1.2):
        # JSON is YAML 1.2 that reads back as written.
        text = json.dumps(data, indent=2, ensure_ascii=False) + "\n"
    return text


def _plain(value, key: str):
    """``value`` with mappings, tuples and numpy values as the dicts, lists and scalars YAML writes."""
    import numpy as np

    if isinstance(value, Mapping):
        plain = {}
        for k, v in value.items():
            if not isinstance(k, str):
                raise InputError(f"{key}: keys must be strings, got {k!r}")
            plain[k] = _plain(v, k if key == "config" else f"{key}.{k}")
        return plain
    if isinstance(value, (list, tuple, np.ndarray)):
        return [_plain(v, f"{key}[{i}]") for i, v in enumerate(value)]
    if isinstance(value, np.generic):
        value = value.item()
    if isinstance(value, Path):
        return str(value)
    if isinstance(value, float) and not math.isfinite(value):
        raise InputError(f"{key}: must be finite, got {value!r}")
    if value is None or isinstance(value, (bool, int, float, str)):
        return value
    raise InputError(f"{key}: expected a number, a string, a list or a mapping, got {type(value).__name__}")


def progress_bar(progress: bool) -> Any:
    """What the runner shows progress with: nothing, a notebook's bar, or (None) the command's."""
    if not progress:
        return _NoProgress()
    return _NotebookProgress if _in_notebook() else None


def echo(verbose: bool):
    """The runner's ``echo`` for a Python caller: the command's lines in its words with ``verbose``,
    else only notes, on stderr."""

    def show(line: str) -> None:
        line = word(line, ARGUMENTS)
        if verbose:
            print(line)
        elif line.startswith("note:"):  # a store repaired or a lock taken over: worth knowing
            print(line, file=sys.stderr)

    return show


def _in_notebook() -> bool:
    """Whether this runs in a Jupyter kernel (where a widget shows progress)."""
    shell = sys.modules.get("IPython")
    try:
        return shell is not None and "IPKernelApp" in shell.get_ipython().config
    except AttributeError:  # IPython imported, but no shell running
        return False


class _NoProgress:
    def update(self, cases: int, work: int) -> None:
        pass

    def close(self) -> None:
        pass


class _NotebookProgress:
    """The cases done as a :mod:`tqdm.auto` bar: a widget where ipywidgets is installed, else text."""

    def __init__(self, total_cases: int, total_work: int, done_cases: int = 0, done_work: int = 0):
        from importlib.util import find_spec

        if find_spec("ipywidgets") is not None:
            from tqdm.auto import tqdm
        else:  # tqdm.auto would warn, then fall back to the same text bar
            from tqdm import tqdm

        self.bar = tqdm(total=total_cases, initial=done_cases, unit="cases", desc="sweep")

    def update(self, cases: int, work: int) -> None:
        self.bar.update(cases)

    def close(self) -> None:
        self.bar.close()
