"""Human-tool models as data, and their assembly into M, C, K.

Internal: not part of the public API (see :mod:`hte_sweep`).

A model defines, per direction, a chain of points of reduction (masses)
joined by spring-damper elements. The assembler adds the tool mass to the
tool point and returns the matrices of ``M u'' + C u' + K u = F(t) e_force``.

>>> lib = builtin_library()
>>> system = lib.system("iso10068_2012_model1", "z", tool_mass=5.0)
>>> system.mass
array([1.2458, 5.0742])
>>> system.stiffness
array([[ 51000., -50000.],
       [-50000.,  50000.]])
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass, field
from functools import lru_cache
from importlib import resources
from pathlib import Path

import numpy as np

from . import yamlio
from .yamlio import brief

DIRECTIONS = ("x", "y", "z")
BUILTIN_FILE = "iso10068_2012.yaml"
# Most points of reduction in one direction of a model. A kernel is straight-line code whose
# length grows as the square of the point count, and numba's compile time faster still: on a
# 2-core Xeon (README, "Models") 12 points compile in 15 s (rk4) to 28 s (exact), 16 points in
# 29 s to 125 s, 20 points in 76 s and more; 200 points exceed Python's parser.
MAX_POINTS = 12


class ModelError(ValueError):
    """A model definition is malformed; the message names model, direction and field."""


@dataclass(frozen=True)
class Element:
    """A spring-damper pair between points ``i`` and ``j`` (0-based; ``j = -1`` is ground)."""

    i: int
    j: int
    k: float
    c: float


@dataclass(frozen=True)
class Chain:
    """One direction of one model: masses, elements, tool and force points (0-based)."""

    model: str
    direction: str
    masses: np.ndarray
    elements: tuple[Element, ...]
    tool_point: int
    force_point: int

    @property
    def n_points(self) -> int:
        return len(self.masses)


@dataclass(frozen=True)
class System:
    """Assembled matrices of one chain with a tool: diagonal mass, C, K, force and tool points (0-based)."""

    mass: np.ndarray
    damping: np.ndarray
    stiffness: np.ndarray
    force_point: int
    elements: tuple[Element, ...]
    tool_point: int

    @property
    def n_points(self) -> int:
        return len(self.mass)

    def eigenvalues(self) -> np.ndarray:
        """Eigenvalues of the first-order system matrix [[0, I], [-M^-1 K, -M^-1 C]]."""
        n = self.n_points
        a = np.zeros((2 * n, 2 * n))
        a[:n, n:] = np.eye(n)
        a[n:, :n] = -self.stiffness / self.mass[:, None]
        a[n:, n:] = -self.damping / self.mass[:, None]
        return np.linalg.eigvals(a)


def assemble(chain: Chain, tool_mass: float) -> System:
    """Build M, C, K of ``chain`` with a rigid tool of ``tool_mass`` kg at its tool point."""
    n = chain.n_points
    mass = np.array(chain.masses, dtype=float)
    mass[chain.tool_point] += tool_mass
    c = np.zeros((n, n))
    k = np.zeros((n, n))
    for e in chain.elements:
        c[e.i, e.i] += e.c
        k[e.i, e.i] += e.k
        if e.j >= 0:
            c[e.j, e.j] += e.c
            k[e.j, e.j] += e.k
            c[e.i, e.j] -= e.c
            c[e.j, e.i] -= e.c
            k[e.i, e.j] -= e.k
            k[e.j, e.i] -= e.k
    return System(mass, c, k, chain.force_point, chain.elements, chain.tool_point)


@dataclass
class ModelLibrary:
    """Named models, each a mapping direction -> :class:`Chain`."""

    models: dict[str, dict[str, Chain]] = field(default_factory=dict)
    descriptions: dict[str, str] = field(default_factory=dict)
    labels: dict[str, str] = field(default_factory=dict)  # the `label` field, where a model has one

    def names(self) -> list[str]:
        return list(self.models)

    def label(self, model: str) -> str:
        """The model's name for figures and reports: its ``label``, else its ``description``, else the name.

        >>> builtin_library().label("iso10068_2012_model2")
        'ISO 10068:2012 model 2'
        """
        return self.labels.get(model) or self.descriptions.get(model) or model

    def chain(self, model: str, direction: str) -> Chain:
        if model not in self.models:
            raise ValueError(f"models: unknown model {brief(model)}; known: {', '.join(self.models)}")
        dirs = self.models[model]
        if direction not in dirs:
            raise ValueError(
                f"directions: model {brief(model)} has no direction {brief(direction)}; it has {', '.join(dirs)}"
            )
        return dirs[direction]

    def system(self, model: str, direction: str, tool_mass: float) -> System:
        return assemble(self.chain(model, direction), tool_mass)

    def eigenvalues(self, model: str, direction: str, tool_masses) -> np.ndarray:
        """Eigenvalues of the systems of ``model`` and ``direction`` with each of ``tool_masses``,
        shape (len(tool_masses), 2 n): :meth:`System.eigenvalues` of each, in one batched call."""
        chain = self.chain(model, direction)
        base = assemble(chain, 0.0)
        n = chain.n_points
        masses = np.repeat(base.mass[None, :], len(tool_masses), axis=0)
        masses[:, chain.tool_point] += np.asarray(tool_masses, dtype=float)
        a = np.zeros((len(tool_masses), 2 * n, 2 * n))
        a[:, :n, n:] = np.eye(n)
        a[:, n:, :n] = -base.stiffness[None] / masses[:, :, None]
        a[:, n:, n:] = -base.damping[None] / masses[:, :, None]
        return np.linalg.eigvals(a)

    def n_points(self, model: str) -> int:
        return max(ch.n_points for ch in self.models[model].values())

    def merged(self, other: "ModelLibrary") -> "ModelLibrary":
        clash = set(self.models) & set(other.models)
        if clash:
            raise ModelError(f"model {brief(sorted(clash)[0])}: defined twice")
        return ModelLibrary({**self.models, **other.models}, {**self.descriptions, **other.descriptions},
                            {**self.labels, **other.labels})


def _number(value, where: str, *, positive: bool) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ModelError(f"{where}: expected a number, got {brief(value)}")
    x = float(value)
    if not math.isfinite(x):
        raise ModelError(f"{where}: must be finite, got {brief(value)}")
    if positive and x <= 0:
        raise ModelError(f"{where}: must be positive, got {brief(value)}")
    if not positive and x < 0:
        raise ModelError(f"{where}: must be non-negative, got {brief(value)}")
    return x


def _point_index(value, n: int, where: str, *, allow_ground: bool) -> int:
    if allow_ground and value == "ground":
        return -1
    if isinstance(value, bool) or not isinstance(value, int) or not 1 <= value <= n:
        choices = f"1..{n}" + (" or 'ground'" if allow_ground else "")
        raise ModelError(f"{where}: expected a point {choices}, got {brief(value)}")
    return value - 1


def _parse_chain(model: str, direction: str, spec) -> Chain:
    where = f"model {brief(model)}, direction {brief(direction)}"
    if not isinstance(spec, dict):
        raise ModelError(f"{where}: expected a mapping, got {type(spec).__name__}")
    allowed = {"points", "elements", "tool_point", "force_point"}
    for key in spec:
        if key not in allowed:
            raise ModelError(f"{where}, {key}: unknown field; allowed: {', '.join(sorted(allowed))}")
    for key in sorted(allowed):
        if key not in spec:
            raise ModelError(f"{where}, {key}: missing")
    points = spec["points"]
    if not isinstance(points, list) or not points:
        raise ModelError(f"{where}, points: expected a non-empty list of points")
    if len(points) > MAX_POINTS:
        raise ModelError(f"{where}, points: {len(points)} points; a direction may have at most {MAX_POINTS} "
                         f"(its kernels' generation and compile time grow steeply with the point count)")
    masses = []
    for p, point in enumerate(points, start=1):
        pw = f"{where}, points[{p}].mass"
        if not isinstance(point, dict) or set(point) != {"mass"}:
            raise ModelError(f"{where}, points[{p}]: expected {{mass: <kg>}}, got {brief(point)}")
        parts = point["mass"] if isinstance(point["mass"], list) else [point["mass"]]
        if not parts:
            raise ModelError(f"{pw}: empty list")
        masses.append(sum(_number(m, pw, positive=True) for m in parts))
    n = len(masses)
    elements_spec = spec["elements"]
    if not isinstance(elements_spec, list) or not elements_spec:
        raise ModelError(f"{where}, elements: expected a non-empty list of elements")
    elements = []
    for e, el in enumerate(elements_spec, start=1):
        ew = f"{where}, elements[{e}]"
        if not isinstance(el, dict) or set(el) != {"between", "k", "c"}:
            raise ModelError(f"{ew}: expected {{between: [a, b], k: <N/m>, c: <N s/m>}}, got {brief(el)}")
        between = el["between"]
        if not isinstance(between, list) or len(between) != 2:
            raise ModelError(f"{ew}.between: expected two points, got {brief(between)}")
        a = _point_index(between[0], n, f"{ew}.between", allow_ground=True)
        b = _point_index(between[1], n, f"{ew}.between", allow_ground=True)
        if a == b:
            raise ModelError(f"{ew}.between: joins a point to itself: {brief(between)}")
        if a < 0:
            a, b = b, a
        k = _number(el["k"], f"{ew}.k", positive=False)
        c = _number(el["c"], f"{ew}.c", positive=False)
        elements.append(Element(a, b, k, c))
    tool = _point_index(spec["tool_point"], n, f"{where}, tool_point", allow_ground=False)
    force = _point_index(spec["force_point"], n, f"{where}, force_point", allow_ground=False)
    # Every point must reach ground through elements that carry k or c;
    # otherwise the chain floats and its response grows without bound.
    grounded = {-1}
    changed = True
    while changed:
        changed = False
        for el in elements:
            if el.k == 0 and el.c == 0:
                continue
            if (el.i in grounded) != (el.j in grounded):
                grounded |= {el.i, el.j}
                changed = True
    floating = [p + 1 for p in range(n) if p not in grounded]
    if floating:
        raise ModelError(f"{where}, elements: point {floating[0]} has no path to ground")
    chain = Chain(model, direction, np.array(masses), tuple(elements), tool, force)
    _check_representable(chain, where)
    return chain


def _check_representable(chain: Chain, where: str) -> None:
    """Refuse a chain whose matrices (M^-1 K, M^-1 C, without a tool: a tool only makes M larger)
    or eigenvalues float64 cannot hold, naming the point or field."""
    with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
        system = assemble(chain, 0.0)
        for name, matrix, unit in (("k", system.stiffness, "N/m"), ("c", system.damping, "N s/m")):
            if not np.all(np.isfinite(matrix)):
                point = int(np.argmin(np.all(np.isfinite(matrix), axis=1))) + 1
                raise ModelError(f"{where}, elements: the {name} of the elements at point {point} sum to more "
                                 f"than float64 holds ({unit})")
            ratio = matrix / system.mass[:, None]
            if not np.all(np.isfinite(ratio)):
                point = int(np.argmin(np.all(np.isfinite(ratio), axis=1)))
                raise ModelError(f"{where}, points[{point + 1}].mass: {system.mass[point]:g} kg against "
                                 f"{name} = {np.abs(matrix[point]).max():g} {unit}: {name} / mass is not "
                                 "representable as a float64")
        try:
            finite = bool(np.all(np.isfinite(system.eigenvalues())))
        except np.linalg.LinAlgError:
            finite = False
    if not finite:
        raise ModelError(f"{where}, elements: the eigenvalues of the chain are not representable as float64 "
                         "(stiffness and damping far too large for its masses)")


def parse_library(data, source: str = "<data>") -> ModelLibrary:
    """Validate a parsed model file (``{models: {name: {directions: {...}}}}``)."""
    if not isinstance(data, dict) or set(data) != {"models"} or not isinstance(data["models"], dict):
        raise ModelError(f"{source}: models: expected a top-level mapping 'models: {{name: ...}}'")
    lib = ModelLibrary()
    for name, spec in data["models"].items():
        if not isinstance(name, str) or not name:
            raise ModelError(f"{source}: models: model names must be non-empty strings, got {brief(name)}")
        if not isinstance(spec, dict) or "directions" not in spec:
            raise ModelError(f"model {brief(name)}, directions: missing")
        extra = set(spec) - {"directions", "description", "label"}
        if extra:
            raise ModelError(f"model {brief(name)}, {sorted(extra)[0]}: unknown field")
        dirs = spec["directions"]
        if not isinstance(dirs, dict) or not dirs:
            raise ModelError(f"model {brief(name)}, directions: expected a mapping of x, y, z")
        chains = {}
        for d, cspec in dirs.items():
            if d not in DIRECTIONS:
                raise ModelError(f"model {brief(name)}, directions: unknown direction {brief(d)}; use x, y, z")
            chains[d] = _parse_chain(name, d, cspec)
        lib.models[name] = chains
        lib.descriptions[name] = str(spec.get("description", ""))
        if "label" in spec:
            if not isinstance(spec["label"], str) or not spec["label"].strip():
                raise ModelError(f"model {name!r}, label: expected a short non-empty text, got {spec['label']!r}")
            lib.labels[name] = spec["label"].strip()
    return lib


def load_model_file(path: str | Path) -> ModelLibrary:
    """Read and validate a user model file of the built-in file's form."""
    path = Path(path)
    try:
        text = yamlio.read_file(path, "model_files")
        data = yamlio.load(text, f"model_files: {str(path)!r}")
    except ValueError as exc:
        raise ModelError(str(exc)) from None
    return parse_library(data, source=str(path))


@lru_cache(maxsize=1)
def builtin_library() -> ModelLibrary:
    """The two ISO 10068:2012 models shipped with the package (read once; not to be changed)."""
    text = resources.files("hte_sweep").joinpath("data", BUILTIN_FILE).read_text()
    return parse_library(yamlio.load(text, BUILTIN_FILE), source=BUILTIN_FILE)


def library(model_files=()) -> ModelLibrary:
    """Built-in models plus those of ``model_files`` (a list of paths, or one path)."""
    if isinstance(model_files, (str, bytes, os.PathLike)):
        model_files = [model_files]
    lib = builtin_library()
    for path in model_files:
        lib = lib.merged(load_model_file(path))
    return lib
