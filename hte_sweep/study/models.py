"""Human-tool models as data, and their assembly into M, C, K.

Internal: not part of the public API (see :mod:`hte_sweep`).

A model defines, per direction, a chain of points of reduction (masses)
joined by spring-damper elements. The assembler adds the tool mass to the
tool point and returns the matrices of ``M u'' + C u' + K u = F(t) e_force``.

Every coefficient of a chain has a name: the masses ``m1, m2, ...`` in the
order of the points (each mass of a point's list counts, so model 2's tool
point holds ``m3`` and ``m4``), the elements' stiffness and damping ``k1, c1,
k2, c2, ...`` in element order, unless the model file names them (``name:``
on a point or an element). :meth:`Chain.scaled` multiplies named
coefficients by factors; a factor of 1.0 leaves every number as it is.

>>> lib = builtin_library()
>>> system = lib.system("iso10068_2012_model1", "z", tool_mass=5.0)
>>> system.mass
array([1.2458, 5.0742])
>>> system.stiffness
array([[ 51000., -50000.],
       [-50000.,  50000.]])
>>> [c.name for c in lib.chain("iso10068_2012_model2", "z").coefficients()]
['m1', 'm2', 'm3', 'm4', 'k1', 'c1', 'k2', 'c2', 'k3', 'c3', 'k4', 'c4']
>>> float(lib.system("iso10068_2012_model1", "z", 5.0, {"k2": 1.3}).stiffness[1, 1])
65000.0
"""

from __future__ import annotations

import math
import os
import re
from collections.abc import Mapping
from dataclasses import dataclass, field
from functools import lru_cache
from importlib import resources
from pathlib import Path

import numpy as np

from hte_sweep.engine.names import check_name
from hte_sweep.errors import InputError, hint
from hte_sweep.study import yamlio
from hte_sweep.study.yamlio import brief

DIRECTIONS = ("x", "y", "z")
MODEL_FIELDS = ("directions", "description", "label")  # of a model in a model file
BUILTIN_FILE = "iso10068_2012.yaml"
#: The pair of models whose ratio D_K compares by default: model 2 over model 1.
DEFAULT_NUMERATOR = "iso10068_2012_model2"
DEFAULT_DENOMINATOR = "iso10068_2012_model1"
# Most points of reduction in one direction of a model. A kernel is straight-line code whose
# length grows as the square of the point count, and numba's compile time faster still: on a
# 2-core Xeon (README, "Models") 12 points compile in 15 s (rk4) to 28 s (exact), 16 points in
# 29 s to 125 s, 20 points in 76 s and more; 200 points exceed Python's parser.
MAX_POINTS = 12
NAME_PATTERN = re.compile(r"[A-Za-z][A-Za-z0-9_]*")  # a coefficient's name: safe in keys and dataset dims
COEFFICIENT_UNITS = {"mass": "kg", "stiffness": "N/m", "damping": "N s/m"}  # kind of coefficient -> units


class ModelError(InputError):
    """A model definition is malformed; the message names model, direction and field."""


@dataclass(frozen=True)
class Element:
    """A spring-damper pair between points ``i`` and ``j`` (0-based; ``j = -1`` is ground)."""

    i: int
    j: int
    k: float
    c: float
    k_name: str = ""
    c_name: str = ""


@dataclass(frozen=True)
class Coefficient:
    """A named coefficient of a chain: a mass, or an element's stiffness or damping."""

    name: str
    kind: str  # "mass", "stiffness" or "damping"
    value: float
    where: str  # "point 3", or the element's ends: "ground-1", "1-2"

    @property
    def units(self) -> str:
        return COEFFICIENT_UNITS[self.kind]


@dataclass(frozen=True)
class Chain:
    """One direction of one model: masses, elements, tool and force points (0-based).

    ``masses`` is each point's mass (the sum of its list), ``point_masses``
    the masses as listed, ``mass_names`` their names.
    """

    model: str
    direction: str
    masses: np.ndarray
    elements: tuple[Element, ...]
    tool_point: int
    force_point: int
    point_masses: tuple[tuple[float, ...], ...] = ()
    mass_names: tuple[tuple[str, ...], ...] = ()

    @property
    def n_points(self) -> int:
        return len(self.masses)

    def coefficients(self) -> tuple[Coefficient, ...]:
        """Every coefficient: the masses in point order, then k and c of each element in turn."""
        out = [
            Coefficient(name, "mass", value, f"point {p + 1}")
            for p, (names, values) in enumerate(zip(self.mass_names, self.point_masses))
            for name, value in zip(names, values)
        ]
        for e in self.elements:
            where = f"ground-{e.i + 1}" if e.j < 0 else f"{e.i + 1}-{e.j + 1}"
            out += [Coefficient(e.k_name, "stiffness", e.k, where), Coefficient(e.c_name, "damping", e.c, where)]
        return tuple(out)

    def scaled(self, scales: Mapping[str, float]) -> Chain:
        """This chain with the coefficients named in ``scales`` multiplied by their factors.

        A point's mass is the sum of its scaled masses, added in the order of
        the model file as when it was read, so a factor of 1.0 (or none)
        gives the same numbers bitwise, and a factor s gives those of a model
        file whose value is ``value * s``. ValueError for an unknown name, a
        factor that is negative or not finite, or a mass factor of 0.
        """
        if not scales:
            return self
        masses = {name for names in self.mass_names for name in names}
        for name, factor in scales.items():
            if name in masses and math.isfinite(factor) and factor > 0:
                continue
            if (
                name not in masses
                and math.isfinite(factor)
                and factor >= 0
                and any(name in (e.k_name, e.c_name) for e in self.elements)
            ):
                continue
            where = f"model {self.model!r}, direction {self.direction!r}, {name}"
            known = [c.name for c in self.coefficients()]
            if name not in known:
                raise InputError(f"{where}: no such coefficient" + hint(name, known, f"it has {', '.join(known)}"))
            must = "positive (a mass)" if name in masses else "zero or positive"
            raise InputError(f"{where}: a scale factor must be {must}, got {factor!r}")

        def scale(name, value):
            return value * scales[name] if name in scales else value

        point_masses = tuple(
            tuple(scale(n, m) for n, m in zip(names, parts)) for names, parts in zip(self.mass_names, self.point_masses)
        )
        elements = tuple(
            Element(e.i, e.j, scale(e.k_name, e.k), scale(e.c_name, e.c), e.k_name, e.c_name) for e in self.elements
        )
        return Chain(
            self.model,
            self.direction,
            np.array([sum(parts) for parts in point_masses]),
            elements,
            self.tool_point,
            self.force_point,
            point_masses,
            self.mass_names,
        )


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


def assemble(chain: Chain, tool_mass: float, scales: Mapping[str, float] | None = None) -> System:
    """Build M, C, K of ``chain`` with a rigid tool of ``tool_mass`` kg at its tool point, its
    coefficients named in ``scales`` multiplied by their factors (:meth:`Chain.scaled`)."""
    if scales:
        chain = chain.scaled(scales)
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


def assemble_stack(chain: Chain, tool_mass: float, scales: Mapping[str, np.ndarray], n_systems: int):
    """(mass (S, n), damping (S, n, n), stiffness (S, n, n)) of ``n_systems`` scalings of ``chain`` at
    once, ``scales`` giving each named coefficient's factor per system: the numbers of
    :func:`assemble` of each, bitwise, computed in the same order."""

    def scale(name, value):
        return value * np.asarray(scales[name], dtype=float) if name in scales else value

    n = chain.n_points
    mass = np.empty((n_systems, n))
    for p, (names, parts) in enumerate(zip(chain.mass_names, chain.point_masses)):
        total = 0
        for name, value in zip(names, parts):
            total = total + scale(name, value)
        mass[:, p] = total
    mass[:, chain.tool_point] += tool_mass
    c = np.zeros((n_systems, n, n))
    k = np.zeros((n_systems, n, n))
    for e in chain.elements:
        ec, ek = scale(e.c_name, e.c), scale(e.k_name, e.k)
        c[:, e.i, e.i] += ec
        k[:, e.i, e.i] += ek
        if e.j >= 0:
            c[:, e.j, e.j] += ec
            k[:, e.j, e.j] += ek
            c[:, e.i, e.j] -= ec
            c[:, e.j, e.i] -= ec
            k[:, e.i, e.j] -= ek
            k[:, e.j, e.i] -= ek
    return mass, c, k


def eigenvalues_stack(mass: np.ndarray, damping: np.ndarray, stiffness: np.ndarray) -> np.ndarray:
    """:meth:`System.eigenvalues` of a stack of systems (S, 2n)."""
    s, n = mass.shape
    a = np.zeros((s, 2 * n, 2 * n))
    a[:, :n, n:] = np.eye(n)
    a[:, n:, :n] = -stiffness / mass[:, :, None]
    a[:, n:, n:] = -damping / mass[:, :, None]
    return np.linalg.eigvals(a)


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
            raise InputError(
                f"models: unknown model {brief(model)}" + hint(model, self.models, f"known: {', '.join(self.models)}")
            )
        dirs = self.models[model]
        if direction not in dirs:
            raise InputError(
                f"directions: model {brief(model)} has no direction {brief(direction)}"
                + hint(direction, dirs, f"it has {', '.join(dirs)}")
            )
        return dirs[direction]

    def system(self, model: str, direction: str, tool_mass: float, scales: Mapping[str, float] | None = None) -> System:
        return assemble(self.chain(model, direction), tool_mass, scales)

    def n_points(self, model: str) -> int:
        return max(ch.n_points for ch in self.models[model].values())

    def merged(self, other: ModelLibrary) -> ModelLibrary:
        clash = set(self.models) & set(other.models)
        if clash:
            raise ModelError(f"model {brief(sorted(clash)[0])}: defined twice")
        return ModelLibrary(
            {**self.models, **other.models},
            {**self.descriptions, **other.descriptions},
            {**self.labels, **other.labels},
        )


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
            raise ModelError(
                f"{where}, {key}: unknown field" + hint(key, sorted(allowed), f"allowed: {', '.join(sorted(allowed))}")
            )
    for key in sorted(allowed):
        if key not in spec:
            raise ModelError(f"{where}, {key}: missing")
    points = spec["points"]
    if not isinstance(points, list) or not points:
        raise ModelError(f"{where}, points: expected a non-empty list of points")
    if len(points) > MAX_POINTS:
        raise ModelError(
            f"{where}, points: {len(points)} points; a direction may have at most {MAX_POINTS} "
            f"(its kernels' generation and compile time grow steeply with the point count)"
        )
    masses, point_masses, mass_names = [], [], []
    names = _Names()
    for p, point in enumerate(points, start=1):
        pw = f"{where}, points[{p}].mass"
        if not isinstance(point, dict) or "mass" not in point or not set(point) <= {"mass", "name"}:
            raise ModelError(
                f"{where}, points[{p}]: expected {{mass: <kg>}} or {{mass: <kg>, name: <name>}}, got {brief(point)}"
            )
        parts = point["mass"] if isinstance(point["mass"], list) else [point["mass"]]
        if not parts:
            raise ModelError(f"{pw}: empty list")
        values = tuple(_number(m, pw, positive=True) for m in parts)
        given = point.get("name")
        if given is not None and not isinstance(point["mass"], list):
            given = [given]
        if given is not None and (not isinstance(given, list) or len(given) != len(values)):
            raise ModelError(
                f"{where}, points[{p}].name: expected one name per mass ({len(values)}), got {point['name']!r}"
            )
        owners = (
            [f"points[{p}].mass"] if len(values) == 1 else [f"points[{p}].mass[{q}]" for q in range(1, len(values) + 1)]
        )
        mass_names.append(
            tuple(
                names.take(
                    f"m{names.masses + 1}",
                    None if given is None else given[q],
                    f"{where}, points[{p}].name",
                    owners[q],
                    mass=True,
                )
                for q in range(len(values))
            )
        )
        point_masses.append(values)
        masses.append(sum(values))
    n = len(masses)
    elements_spec = spec["elements"]
    if not isinstance(elements_spec, list) or not elements_spec:
        raise ModelError(f"{where}, elements: expected a non-empty list of elements")
    elements = []
    for e, el in enumerate(elements_spec, start=1):
        ew = f"{where}, elements[{e}]"
        if not isinstance(el, dict) or not {"between", "k", "c"} <= set(el) <= {"between", "k", "c", "name"}:
            raise ModelError(
                f"{ew}: expected {{between: [a, b], k: <N/m>, c: <N s/m>}} and optionally "
                f"name: {{k: <name>, c: <name>}}, got {brief(el)}"
            )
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
        given = el.get("name", {})
        if not isinstance(given, dict) or not set(given) <= {"k", "c"}:
            raise ModelError(f"{ew}.name: expected {{k: <name>, c: <name>}} (either may be left out), got {given!r}")
        k_name = names.take(f"k{e}", given.get("k"), f"{ew}.name.k", f"elements[{e}].k")
        c_name = names.take(f"c{e}", given.get("c"), f"{ew}.name.c", f"elements[{e}].c")
        elements.append(Element(a, b, k, c, k_name, c_name))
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
    chain = Chain(
        model, direction, np.array(masses), tuple(elements), tool, force, tuple(point_masses), tuple(mass_names)
    )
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
                raise ModelError(
                    f"{where}, elements: the {name} of the elements at point {point} sum to more "
                    f"than float64 holds ({unit})"
                )
            ratio = matrix / system.mass[:, None]
            if not np.all(np.isfinite(ratio)):
                point = int(np.argmin(np.all(np.isfinite(ratio), axis=1)))
                raise ModelError(
                    f"{where}, points[{point + 1}].mass: {system.mass[point]:g} kg against "
                    f"{name} = {np.abs(matrix[point]).max():g} {unit}: {name} / mass is not "
                    "representable as a float64"
                )
        try:
            finite = bool(np.all(np.isfinite(system.eigenvalues())))
        except np.linalg.LinAlgError:
            finite = False
    if not finite:
        raise ModelError(
            f"{where}, elements: the eigenvalues of the chain are not representable as float64 "
            "(stiffness and damping far too large for its masses)"
        )


class _Names:
    """The coefficient names of one chain as they are read: by position, unless given."""

    def __init__(self):
        self.taken: dict[str, str] = {}  # name -> the field that gave it, or the coefficient it is the default of
        self.masses = 0

    def take(self, default: str, given, field: str, owner: str, mass: bool = False) -> str:
        """The name of the coefficient ``owner`` (e.g. ``elements[2].k``): ``given``, or else ``default``."""
        self.masses += mass
        if given is not None and (not isinstance(given, str) or not NAME_PATTERN.fullmatch(given)):
            raise ModelError(f"{field}: a name is a letter followed by letters, digits or _, got {given!r}")
        name = default if given is None else given
        if name in self.taken:
            raise ModelError(f"{field}: two coefficients named {name!r}: {self.taken[name]} and {owner}")
        self.taken[name] = owner
        return name


def parse_library(data, source: str = "<data>") -> ModelLibrary:
    """Validate a parsed model file (``{models: {name: {directions: {...}}}}``)."""
    if not isinstance(data, dict) or set(data) != {"models"} or not isinstance(data["models"], dict):
        raise ModelError(f"{source}: models: expected a top-level mapping 'models: {{name: ...}}'")
    lib = ModelLibrary()
    for name, spec in data["models"].items():
        if not isinstance(name, str):
            raise ModelError(f"{source}: models: model names must be non-empty strings, got {brief(name)}")
        try:
            check_name(name, f"{source}: models: model name")
        except InputError as exc:
            raise ModelError(str(exc)) from None
        if not isinstance(spec, dict) or "directions" not in spec:
            raise ModelError(f"model {brief(name)}, directions: missing")
        extra = set(spec) - set(MODEL_FIELDS)
        if extra:
            raise ModelError(
                f"model {brief(name)}, {sorted(extra)[0]}: unknown field"
                + hint(sorted(extra)[0], MODEL_FIELDS, f"allowed: {', '.join(MODEL_FIELDS)}")
            )
        dirs = spec["directions"]
        if not isinstance(dirs, dict) or not dirs:
            raise ModelError(f"model {brief(name)}, directions: expected a mapping of x, y, z")
        chains = {}
        for d, cspec in dirs.items():
            if d not in DIRECTIONS:
                raise ModelError(
                    f"model {brief(name)}, directions: unknown direction {brief(d)}"
                    + hint(d, DIRECTIONS, "use x, y, z")
                )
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
    text = resources.files("hte_sweep.study").joinpath("data", BUILTIN_FILE).read_text()
    return parse_library(yamlio.load(text, BUILTIN_FILE), source=BUILTIN_FILE)


def library(model_files=()) -> ModelLibrary:
    """Built-in models plus those of ``model_files`` (a list of paths, or one path)."""
    if isinstance(model_files, (str, bytes, os.PathLike)):
        model_files = [model_files]
    lib = builtin_library()
    for path in model_files:
        lib = lib.merged(load_model_file(path))
    return lib
