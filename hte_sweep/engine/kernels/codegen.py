"""Generate the batch kernels: one flat numba loop per integrator, forcing and point count.

Internal: not part of the public API (see :mod:`hte_sweep`).

A kernel advances every case (lane) of a batch by whole steps. Lanes come
in tiles of :data:`TILE`; a tile is a block of rows, each row ``TILE``
contiguous lanes, and tiles follow each other in one flat float64 buffer.
The rows (:class:`Layout`) are the per-case parameters (the system's, the
forcing's, the integrator's and the step constants: every lane has a step
of its own), the state at the current node (u, v, a of every point and the
forcing's own state) and the energy sums. The loop
body is written out as straight-line scalar code, with every row at a
constant offset: LLVM then sees that no two rows overlap, keeps a lane's
numbers in registers and vectorises across the lanes of a tile with no
scalar remainder. Trajectories never leave the kernel.

The body of a step is composed of three blocks of lines: the forcing's
(:meth:`~hte_sweep.engine.forcing.Forcing.step_lines`), the integrator's
(:meth:`~hte_sweep.engine.integrators.TimeStepping.step_lines`) and the energy
sums (:func:`.energy.step_lines`). A parameter row is read under its own
name (the step constants of the integrator and the energy sums among
them), a node row as its name at node n and written from its name at node
n + 1, an energy sum read and written under its own name. Every
line is checked before anything is compiled: a name that no row, constant
or earlier line defines, or a result a block must give and does not, is a
:class:`KernelSourceError` that names the block, the line and the name.

Every kernel has the signature ``kernel(buf, sig, n_tiles, n_start, n_steps)``:
steps ``n_start .. n_start + n_steps - 1`` of every lane's own dt, ``sig``
the sampled records of a sampled forcing (:mod:`hte_sweep.engine.forcing.sampled`;
any array of at least 4 values for the others), read-only. Lines may read the
step's index ``n``. At step 0
it sets the forcing's state and the acceleration that the state and F(0)
give. (Code between steps, even a rare copy of the sums, keeps LLVM from
vectorising the step: callers that need the sums at some step stop there.)
"""

from __future__ import annotations

import ast
import hashlib
import importlib.util
import os
import sys
import threading
import uuid
from dataclasses import dataclass
from functools import cached_property, lru_cache
from pathlib import Path

import numpy as np

from hte_sweep.engine.forcing import FORCE_NAMES
from hte_sweep.engine.kernels import energy, intrinsics, terms

RESYNC = 1024  # steps between exact re-evaluations of the forcing's state
TILE = 8  # lanes per tile: one 512-bit vector; a tile stays in L1 through all steps
KERNEL_NAMES = {"abs", "fma", "int", "math", "min", "sig"}  # what the kernel module provides, and its records


class KernelSourceError(Exception):
    """The lines of an integrator, forcing or the energy sums do not make a kernel."""


@dataclass(frozen=True)
class Layout:
    """The rows of a tile: parameters, node state as (row, name at node n, at node n + 1), sums, and
    the forcing's scratch rows (written before each step, read by it: nothing carried)."""

    params: tuple[str, ...]
    nodes: tuple[tuple[str, str, str], ...]
    sums: tuple[str, ...]
    scratch: tuple[str, ...] = ()

    @cached_property
    def rows(self) -> tuple[str, ...]:
        return self.params + tuple(row for row, _, _ in self.nodes) + self.sums + self.scratch

    @property
    def state_rows(self) -> tuple[str, ...]:
        """The node rows and the sums: what a lane carries from one run to the next."""
        return self.rows[len(self.params) : len(self.rows) - len(self.scratch)]

    @cached_property
    def index(self) -> dict[str, int]:
        return {name: k for k, name in enumerate(self.rows)}

    @property
    def n_params(self) -> int:
        return len(self.params)

    @cached_property
    def read_as(self) -> dict[str, str]:
        """Row -> the name under which the kernel reads it."""
        named = self.params + self.sums + self.scratch
        return {**{r: r for r in named}, **{row: at_n for row, at_n, _ in self.nodes}}

    @cached_property
    def written_from(self) -> dict[str, str]:
        """State row -> the name whose value the kernel stores in it after a step."""
        return {**{row: at_next for row, _, at_next in self.nodes}, **{r: r for r in self.sums}}


_LAYOUTS: dict[tuple, Layout] = {}


def layout(integrator, forcing, p: int) -> Layout:
    """Rows of a tile for ``integrator`` and ``forcing`` on ``p`` points."""
    key = (integrator.name, forcing.kernel_key(), p)
    if key not in _LAYOUTS:
        _LAYOUTS[key] = _layout(integrator, forcing, p)
    return _LAYOUTS[key]


def _layout(integrator, forcing, p: int) -> Layout:
    params = terms.system_rows(p) + forcing.param_rows() + integrator.param_rows(p, forcing)
    lay = Layout(
        tuple(params + constant_names(integrator)),
        tuple(terms.node_rows(p) + forcing.node_rows()),
        tuple(energy.sum_rows(p)),
        tuple(forcing.scratch_rows()),
    )
    seen = set()
    for name in lay.rows:
        if name in seen:
            raise KernelSourceError(
                f"integrator {integrator.name}, forcing {forcing.name}: row {name!r} is declared twice"
            )
        seen.add(name)
    return lay


def _constants(integrator, dt) -> dict:
    merged = {"dt": dt}
    for owner, values in (
        (f"integrator {integrator.name}", integrator.step_constants(dt)),
        ("energy sums", energy.step_constants(dt)),
    ):
        for name, value in values.items():
            if name in merged and np.any(merged[name] != value):
                raise KernelSourceError(f"{owner}: step constant {name!r} clashes with another of the same name")
            merged[name] = value
    return merged


def constant_names(integrator) -> list[str]:
    """Names of the step constants, rows of every lane (``dt`` first)."""
    return list(_constants(integrator, 1.0))


def constants(integrator, dt) -> dict[str, np.ndarray]:
    """The step constants of steps ``dt`` (one per lane), by name."""
    return {
        name: np.asarray(value, dtype=np.float64)
        for name, value in _constants(integrator, np.asarray(dt, dtype=np.float64)).items()
    }


def _statement(owner: str, line: str) -> tuple[set[str], set[str]]:
    """(names read, names assigned) of one kernel line."""
    try:
        tree = ast.parse(line)
    except SyntaxError as exc:
        raise KernelSourceError(f"{owner}: line {line!r} is not valid Python ({exc.msg})") from None
    if len(tree.body) != 1 or not isinstance(tree.body[0], (ast.Assign, ast.AugAssign)):
        raise KernelSourceError(f"{owner}: line {line!r} is not one assignment")
    stmt = tree.body[0]
    targets = stmt.targets if isinstance(stmt, ast.Assign) else [stmt.target]
    if not all(isinstance(t, ast.Name) for t in targets):
        raise KernelSourceError(f"{owner}: line {line!r} must assign to plain names")
    reads = {n.id for n in ast.walk(stmt.value) if isinstance(n, ast.Name)}
    assigned = {t.id for t in targets if isinstance(t, ast.Name)}  # all are, checked above
    if isinstance(stmt, ast.AugAssign):
        reads |= assigned
    return reads, assigned


def check_blocks(blocks, available: set[str], read_only: set[str]) -> set[str]:
    """Check ``blocks`` of ``(owner, lines, names it must define)`` in order; returns every name read.

    ``available`` are the names defined before the first line; ``read_only``
    those no line may assign (the parameter rows and the state at node n).
    """
    defined = set(available) | KERNEL_NAMES
    read = set()
    for owner, lines, required in blocks:
        for line in lines:
            reads, assigned = _statement(owner, line)
            missing = sorted(reads - defined)
            if missing:
                raise KernelSourceError(
                    f"{owner}: {missing[0]!r} in line {line!r} is neither a row, a "
                    "step constant nor defined by an earlier line"
                )
            clobbered = sorted(assigned & read_only)
            if clobbered:
                raise KernelSourceError(f"{owner}: line {line!r} assigns {clobbered[0]!r}, which it may only read")
            read |= reads
            defined |= assigned
        absent = [name for name in required if name not in defined]
        if absent:
            raise KernelSourceError(f"{owner}: its lines do not define {absent[0]!r}")
    return read


def _access(lay: Layout, row: str) -> str:
    return f"buf[o + {lay.index[row] * TILE} + b]"


def source(integrator, forcing, p: int, fp: int) -> str:
    """Python source of the kernel for ``integrator`` and ``forcing`` on ``p`` points, force on point ``fp``."""
    lay = layout(integrator, forcing, p)
    params = set(lay.params)
    at_n = {name for _, name, _ in lay.nodes}
    forcing_owner, integrator_owner = f"forcing {forcing.name}", f"integrator {integrator.name}"
    forcing_next = [at_next for _, _, at_next in forcing.node_rows()]
    mechanical_next = [at_next for _, _, at_next in terms.node_rows(p)]
    scratch = set(lay.scratch)
    pre = [(forcing_owner, forcing.prestep_lines(), list(lay.scratch))]
    pre_read = check_blocks(pre, params | {"n"}, params | {"n"})
    body = [
        (forcing_owner, forcing.step_lines(), forcing_next + list(FORCE_NAMES)),
        (integrator_owner, integrator.step_lines(p, fp, forcing), mechanical_next),
        ("energy sums", energy.step_lines(p, fp), []),
    ]
    read = check_blocks(body, params | at_n | set(lay.sums) | scratch | {"n"}, params | at_n | scratch | {"n"})
    forcing_at_n = [name for _, name, _ in forcing.node_rows()]
    resync = [(forcing_owner, forcing.resync_lines(), forcing_at_n)]
    resync_read = check_blocks(resync, params | {"n"}, params)
    # At step 0 the acceleration follows from the state and F(0): from rest it is zero only if F(0) is.
    mechanical = terms.node_rows(p)
    start_names = [name for row, name, _ in mechanical if row.startswith("a")]
    start = [
        (forcing_owner, forcing.node_force_lines(), ["force0"]),
        ("start", terms.accel("a0", "u0", "v0", "force0", p, fp), start_names),
    ]
    start_read = check_blocks(start, params | at_n, params | (at_n - set(start_names)))

    load = [f"{name} = {_access(lay, row)}" for row, name in lay.read_as.items() if name in read]
    store = [f"{_access(lay, row)} = {name}" for row, name in lay.written_from.items()]
    lines = load + [line for _, block, _ in body for line in block] + store
    resync_load = [
        f"{name} = {_access(lay, row)}" for row, name in lay.read_as.items() if row in params and name in resync_read
    ]
    by_name = {name: row for row, name, _ in lay.nodes}
    resync_store = [f"{_access(lay, by_name[name])} = {name}" for name in forcing_at_n]
    resync_lines = resync_load + resync[0][1] + resync_store
    start_load = [
        f"{name} = {_access(lay, row)}"
        for row, name in lay.read_as.items()
        if name in start_read and name not in start_names
    ]
    start_lines = start_load + [line for _, block, _ in start for line in block]
    start_lines += [f"{_access(lay, by_name[name])} = {name}" for name in start_names]

    def indent(block, depth):
        return "\n".join(" " * depth + line for line in block)

    # The forcing's lines that read its records come first, in a loop of their own: their reads at
    # offsets only known at run time would keep LLVM from vectorising the step across the lanes.
    pre_lines = [
        f"{name} = {_access(lay, row)}" for row, name in lay.read_as.items() if row in params and name in pre_read
    ]
    pre_lines += pre[0][1] + [f"{_access(lay, row)} = {row}" for row in lay.scratch]
    pre_loop = (
        f"""
            for b in range({TILE}):
{indent(pre_lines, 16)}"""
        if lay.scratch
        else ""
    )

    return f'''"""Generated by hte_sweep.engine.kernels.codegen: {integrator.name}, {forcing.kernel_key()}, {p} points, force on point {fp + 1}. Do not edit."""
# hte_sweep.engine.kernels.intrinsics {_intrinsics_digest()}: a change there renames this file, and numba recompiles it
import math
from numba import njit
from hte_sweep.engine.kernels.intrinsics import align_stack_to_vectors, fma, prefer_wide_vectors


@njit("void(float64[::1], float64[::1], int64, int64, int64)", nogil=True, cache=True, boundscheck=False,
      error_model="numpy")
def kernel(buf, sig, n_tiles, n_start, n_steps):
    prefer_wide_vectors()
    align_stack_to_vectors()
    for t in range(n_tiles):
        o = t * {len(lay.rows) * TILE}
        for n in range(n_start, n_start + n_steps):
            if n % {RESYNC} == 0:
                for b in range({TILE}):
{indent(resync_lines, 20)}
                    if n == 0:
{indent(start_lines, 24)}{pre_loop}
            for b in range({TILE}):
{indent(lines, 16)}
'''


@lru_cache(maxsize=1)
def _intrinsics_digest() -> str:
    return hashlib.sha256(Path(intrinsics.__file__).read_bytes()).hexdigest()[:12]


def _cache_dir() -> Path:
    root = os.environ.get("HTE_SWEEP_CACHE_DIR") or os.path.join(
        os.environ.get("XDG_CACHE_HOME", os.path.expanduser("~/.cache")), "hte-sweep"
    )
    path = Path(root) / "kernels"
    path.mkdir(parents=True, exist_ok=True)
    return path


_COMPILED: dict[tuple, object] = {}
_COMPILING = threading.Lock()


def kernel(integrator, forcing, p: int, fp: int):
    """The compiled kernel for ``integrator``, ``forcing``, ``p`` points, the force on point ``fp``
    (0-based); compiled once per process, and by numba once per machine (cached on disk)."""
    key = (integrator.name, forcing.kernel_key(), p, fp)
    kern = _COMPILED.get(key)
    if kern is None:
        with _COMPILING:  # threads of one process that need a kernel load it once
            kern = _COMPILED.get(key)
            if kern is None:
                kern = _COMPILED[key] = _load(integrator, forcing, p, fp)
    return kern


def _load(integrator, forcing, p: int, fp: int):
    text = source(integrator, forcing, p, fp)
    digest = hashlib.sha256(text.encode()).hexdigest()[:12]
    name = f"hte_kernel_{integrator.name}_{forcing.kernel_key()}_p{p}_f{fp}_{digest}"
    path = _cache_dir() / f"{name}.py"
    if not path.exists() or path.read_text() != text:
        # A temporary file of its own (processes on several hosts may share the cache), then an
        # atomic rename: concurrent workers never see half a file.
        tmp = path.with_suffix(f".{uuid.uuid4().hex}.tmp")
        tmp.write_text(text)
        os.replace(tmp, path)
    spec = importlib.util.spec_from_file_location(name, path)
    assert spec is not None and spec.loader is not None, path  # a .py file always has both
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module
    spec.loader.exec_module(module)
    return module.kernel


def clear_cache() -> None:
    """Forget the kernels compiled and the layouts made in this process (the disk cache stays)."""
    _COMPILED.clear()
    _LAYOUTS.clear()
