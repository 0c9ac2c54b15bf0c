"""The YAML config of a sweep: read, validate as a whole, resolve into a :class:`Sweep`.

Internal: not part of the public API (see :mod:`hte_sweep`).

Its keys are those of the study schema (:mod:`hte_sweep.study.schema`, docs/config.md):
the config model here is made from it and checks the keys and the forms of
their values; what the values mean together is checked where ``simulate()``
checks it too, by :func:`hte_sweep.study.build.build`. Every problem is raised as one
``ValueError("<key>: <what is wrong>")`` before anything runs or is
written; the command line prints it as ``error: ...``.

>>> sweep = parse('''
... models: [iso10068_2012_model1]
... directions: [z]
... frequency: {third_octave: [25, 40]}
... amplitude: {start: 100, stop: 200, num: 3}
... tool_mass: 5
... duration: 1
... ''', name="demo")
>>> sweep.grid.frequency.tolist(), sweep.grid.amplitude.tolist()
([25.0, 31.5, 40.0], [100.0, 150.0, 200.0])
>>> str(sweep.output)
'results/demo.zarr'
"""

from __future__ import annotations

import hashlib
import json
import math
import os
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from pydantic import ValidationError, create_model

from hte_sweep import __version__
from hte_sweep.engine.numerics import NUMERICS_VERSION
from hte_sweep.errors import InputError, close_match, hint
from hte_sweep.study import build as study
from hte_sweep.study import paths, schema, yamlio
from hte_sweep.study.cases import NUMERIC_DIMS, Grid
from hte_sweep.study.models import ModelLibrary, library
from hte_sweep.study.schema import FORMS, Cluster, Strict, axis_values

DEFAULT_OUTPUT_DIR = "results"

# The keys of a config file and the forms of their values, from the study schema; :func:`resolve`
# checks what the values mean.
# A model built at run time: its attributes are the schema's keys, which a type checker cannot see.
Config: Any = create_model(  # type: ignore[call-overload]  # its fields are the schema's, made at run time
    "Config", __base__=Strict, __module__=__name__, **schema.config_fields()
)
Config.__doc__ = "The keys of a config file and the forms of their values; :func:`resolve` checks the values."


@dataclass(frozen=True)
class Sweep:
    """A validated sweep: the study to compute, where to store it and where to run it."""

    config: Any  # a Config
    text: str
    name: str
    study: study.Study
    output: Path
    config_hash: str
    output_key: str = "output"  # what gave the output: the config's key or the argument out
    extension_hash: str = ""  # the hash without the grid: a store of the same one may be extended to this grid
    sensitivity: Any = None  # the checked ``sensitivity`` section (hte_sweep.study.sensitivity.Sensitivity), or None

    @property
    def grid(self) -> Grid:
        return self.study.grid

    @property
    def library(self) -> ModelLibrary:
        return self.study.library

    @property
    def steps(self) -> np.ndarray:
        """Time steps of every case, shape grid.shape (1 per case for a steady-state method)."""
        return np.broadcast_to(self.study.steps, self.grid.shape)

    @property
    def n_point(self) -> int:
        return self.study.n_point

    @property
    def duration(self) -> float:
        return self.study.duration

    @property
    def dt(self):
        return self.study.dt


def load(path, out=None, steady_state=None) -> Sweep:
    """Read and validate the config file at ``path``; ``out`` overrides its ``output`` and
    ``steady_state`` its ``steady_state``; messages about ``out`` have the key ``out``."""
    path = Path(path)
    text = yamlio.read_file(path, "config")
    return parse(text, name=path.stem, base=path.parent, out=out, steady_state=steady_state)


def parse(text: str, name: str, base: Path = Path("."), out=None, steady_state=None) -> Sweep:
    """Validate config ``text``; ``name`` gives the default output, ``base`` anchors ``model_files``."""
    data = yamlio.load(text, "config")
    if data is None:
        raise InputError("config: the file is empty; expected a mapping of keys")
    if not isinstance(data, dict):
        raise InputError(f"config: expected a mapping of keys, got {type(data).__name__}")
    try:
        config = Config.model_validate(data)
    except ValidationError as exc:
        raise InputError(_first_error(exc)) from None
    return resolve(config, text, name, base, out, steady_state)


def resolve(config: Any, text: str, name: str, base: Path, out=None, steady_state=None) -> Sweep:
    """Check the keys against each other, the model library, the step size and the output."""
    model_paths = [Path(p) if Path(p).is_absolute() else base / p for p in config.model_files]
    try:
        lib = library(model_paths)
    except ValueError as exc:
        msg = str(exc)
        raise InputError(msg if msg.startswith("model_files:") else f"model_files: {msg}") from None
    parameters = {key: axis_values(axis) for key, axis in config.parameters.items()}
    spec_sensitivity = samples = None
    if config.sensitivity is not None:
        from hte_sweep.study import sensitivity

        study.check_models(config.models, config.directions, lib)
        spec_sensitivity = sensitivity.parse(config.sensitivity, lib, config.models, config.directions)
        # The grid's size from the numbers (at least one waveform), before the sample is drawn.
        points = math.prod(
            [
                len(set(config.models)),
                len(set(config.directions)),
                *(len(axis_values(getattr(config, dim))) for dim in NUMERIC_DIMS),
                *(len(values) for values in parameters.values()),
            ]
        )
        if spec_sensitivity.n_rows * points > study.MAX_CASES:
            raise InputError(
                f"grid: {spec_sensitivity.n_rows * points:,} cases or more ({spec_sensitivity.n_rows:,} "
                f"samples x {points:,} grid points); a sweep holds at most {study.MAX_CASES:,}"
            )
        samples = spec_sensitivity.axis()
    keys = {name: getattr(config, name) for name in schema.signature("build")}
    keys.update({dim: axis_values(keys[dim]) for dim in NUMERIC_DIMS}, parameters=parameters)
    if steady_state is not None:
        keys["steady_state"] = steady_state
    spec = study.build(**keys, base=base, library=lib, samples=samples)
    grid = spec.grid
    output = Path(out) if out is not None else Path(config.output or f"{DEFAULT_OUTPUT_DIR}/{name}.zarr")
    output_key = "out" if out is not None else "output"
    _check_writable(output, output_key)
    # HASH_IGNORES: check_stability decides whether a config runs, never what it computes.
    material = {
        "grid": {dim: np.asarray(values).tolist() for dim, values in grid.axes.items()},
        "duration": spec.duration,
        "integrator": spec.integrator.name,
        "dt": spec.dt,
        "batch_size": config.batch_size,
        "model_files": [p.read_text() for p in model_paths],
        "forcing": {w.name: w.definition() for w in grid.forcings},
        "steady_state": spec.steady_state,
        "numerics_version": NUMERICS_VERSION,
    }
    if grid.scales:  # a config without them hashes as before
        material["scales"] = [
            {
                "dim": a.dim,
                "keys": list(a.keys),
                "factors": hashlib.sha256(np.ascontiguousarray(a.factors).tobytes()).hexdigest(),
                "targets": [[t.label() for t in ts] for ts in a.targets],
            }
            for a in grid.scales
        ]
    if spec.settle:  # likewise
        material["settle"] = spec.settle
    if grid.gloves:  # a config without them hashes as before
        material["gloves"] = [[name, None if g is None else vars(g)] for name, g in grid.gloves]
    digest = hashlib.sha256(json.dumps(material, sort_keys=True).encode()).hexdigest()
    rest = {key: value for key, value in material.items() if key != "grid"}
    rest["grid_dims"] = list(grid.dims)
    extension_digest = hashlib.sha256(json.dumps(rest, sort_keys=True).encode()).hexdigest()
    spec.warn()  # every check has passed
    return Sweep(config, text, name, spec, output, digest, output_key, extension_digest, spec_sensitivity)


# Keys of a config that its hash leaves out: where it runs, where it writes, whether it may run.
HASH_IGNORES = ("check_stability", "cluster", "output")


def differences(attrs, sweep: Sweep) -> str:
    """What makes the config of a store (its attributes ``attrs``: ``config_text``, the
    ``steady_state`` it ran with, ``hte_sweep_version``) hash differently from ``sweep``'s:
    ``"differs in: duration, frequency"``, in the keys that the hash covers, compared after their
    defaults and ranges are resolved.

    >>> sweep = parse("models: [iso10068_2012_model1]\\ndirections: [z]\\nfrequency: [10, 20]\\n"
    ...               "amplitude: 1\\ntool_mass: 5\\nduration: 1\\ncluster: {workers: 2}\\n", name="p")
    >>> differences({"config_text": "models: [iso10068_2012_model1]\\ndirections: [z]\\nduration: 2\\n"
    ...              "frequency: {start: 10, stop: 20, num: 2}\\namplitude: 1\\ntool_mass: 5\\n"}, sweep)
    'differs in: duration'
    """
    parts = []
    stored_text, stored_version = attrs.get("config_text"), attrs.get("hte_sweep_version")
    stored_numerics = attrs.get("numerics_version")
    if stored_text is None:
        parts.append("the store keeps no config text to compare")
    else:
        before, now = _hashed_content(stored_text), _hashed_content(sweep.text)
        resolved = before is not None and now is not None
        if not resolved:  # a config that no longer validates is compared as written
            before, now = _hashed_content(stored_text, resolve=False), _hashed_content(sweep.text, resolve=False)
        if before is not None and now is not None and (resolved or "steady_state" in attrs):
            # --steady-state may have overridden the config's key, in either run
            before["steady_state"] = attrs.get("steady_state", before.get("steady_state"))
            now["steady_state"] = sweep.study.steady_state
        keys = _differing(before, now) if before is not None and now is not None else []
        if keys:
            parts.append("differs in: " + ", ".join(keys))
    if stored_numerics is not None and stored_numerics != NUMERICS_VERSION:
        by = f"hte-sweep {stored_version}" if stored_version is not None else "another release"
        parts.append(
            f"made by {by}, whose numbers differ from this release's ({__version__}, numerics version "
            f"{NUMERICS_VERSION})"
        )
    elif stored_numerics is None and stored_version is not None and stored_version != __version__:
        parts.append(f"made by hte-sweep {stored_version}, this is {__version__}")
    if not parts and (files := _changed_forcing_files(attrs, sweep)):
        parts.append(f"no key differs; the contents of {', '.join(files)} do")
    if not parts:
        parts.append(
            "no key differs; the contents of its model files do"
            if sweep.config.model_files
            else f"no key differs; config_hash {str(attrs.get('config_hash', '?'))[:12]} in the store, "
            f"{sweep.config_hash[:12]} now"
        )
    return "; ".join(parts)


def _changed_forcing_files(attrs, sweep: Sweep) -> list[str]:
    """``the file 'w.csv' of forcing perc`` for each waveform read from a file whose components differ
    from those the store records (``forcing_components``)."""
    try:
        stored = json.loads(attrs.get("forcing_components") or "{}")
    except ValueError:
        return []
    given = sweep.config.forcing if isinstance(sweep.config.forcing, dict) else {}
    return [
        f"the file {spec['file']!r} of forcing {w.name}"
        for w in sweep.grid.forcings
        if isinstance(spec := given.get(w.name), dict)
        and isinstance(spec.get("file"), str)
        and stored.get(w.name) != json.loads(json.dumps(w.definition()))
    ]


def _hashed_content(text: str, resolve: bool = True):
    """The mapping of config ``text`` as the hash sees it (with ``resolve``: defaults filled in, axes
    as their values), or None if it is not a mapping or, with ``resolve``, does not validate."""
    try:
        data = yamlio.load(text, "config")
    except ValueError:
        return None
    if not isinstance(data, dict):
        return None
    if not resolve:
        return {key: value for key, value in data.items() if key not in HASH_IGNORES}
    try:
        config: Any = Config.model_validate(data)
    except ValidationError:
        return None
    content = config.model_dump(mode="json", exclude={*HASH_IGNORES, *NUMERIC_DIMS, "parameters"})
    for dim in NUMERIC_DIMS:
        content[dim] = axis_values(getattr(config, dim)).tolist()
    content["parameters"] = {key: axis_values(axis).tolist() for key, axis in config.parameters.items()}
    return content


def _differing(before, now, prefix: str = "") -> list[str]:
    """The dotted key paths at which two mappings differ (a list compares as one value)."""
    if not (isinstance(before, dict) and isinstance(now, dict)):
        return [] if before == now else [prefix or "config"]
    out = []
    for key in list(before) + [k for k in now if k not in before]:
        path = f"{prefix}.{key}" if prefix else str(key)
        if key not in before or key not in now:
            out.append(path)
        else:
            out += _differing(before[key], now[key], path)
    return out


def _check_writable(output: Path, key: str) -> None:
    paths.check_output_path(output, key)
    if output.exists():
        if not output.is_dir():
            raise InputError(f"{key}: {str(output)!r} exists and is not a directory (a zarr store)")
        if not os.access(output, os.W_OK | os.X_OK):
            raise InputError(f"{key}: {str(output)!r} is not writable")
        return
    parent = output.absolute().parent
    while not parent.exists():
        parent = parent.parent
    if not parent.is_dir() or not os.access(parent, os.W_OK | os.X_OK):
        raise InputError(f"{key}: cannot create {str(output)!r}: {str(parent)!r} is not a writable directory")


# --- one line per validation error ----------------------------------------------

FIELDS_AT = {(): Config, ("cluster",): Cluster}
ARTICLE = {
    "float": "a number",
    "int": "an integer",
    "bool": "true or false",
    "string": "a string",
    "list": "a list",
    "dict": "a mapping",
    "model": "a mapping",
    "model_attributes": "a mapping",
}


def _first_error(exc: ValidationError) -> str:
    """``<key>: <what is wrong>`` for the most telling error (an unknown key comes first)."""
    errors = sorted(exc.errors(), key=lambda e: e["type"] != "extra_forbidden")
    err = errors[0]
    error = err.get("ctx", {}).get("error")
    if isinstance(error, InputError) and error.key is not None:  # a check of the schema: it names its key
        return str(error)
    loc: tuple = tuple(err["loc"])
    parent = FIELDS_AT.get(tuple(loc[:-1]))  # the model that holds the key, for "allowed: ..."
    if loc and loc[0] in NUMERIC_DIMS and len(loc) > 1:
        parent = FORMS.get(loc[1]) if len(loc) == 3 else None
        loc = (loc[0],) + loc[2:]  # drop the form tag (number, list, range, third_octave)
    elif loc and loc[0] == "parameters" and len(loc) > 2:
        parent = FORMS.get(loc[2]) if len(loc) == 4 else None
        loc = loc[:2] + loc[3:]
    key = ""
    for part in loc:
        key += f"[{part}]" if isinstance(part, int) else (f".{part}" if key else str(part))
    return f"{key or 'config'}: {_describe(err, parent)}"


def _describe(err: Any, parent) -> str:  # a pydantic ErrorDetails
    kind, ctx, got = err["type"], err.get("ctx", {}), yamlio.brief(err.get("input"))
    if kind == "missing":
        return "missing (a required key)"
    if kind == "extra_forbidden":
        if parent is None:
            return "unknown key"
        return "unknown key" + hint(err["loc"][-1], parent.model_fields, f"allowed: {', '.join(parent.model_fields)}")
    if kind == "value_error":
        error = ctx.get("error")
        return str(err["msg"] if error is None else error.detail if isinstance(error, InputError) else error)
    if kind.endswith("_type") and kind[: -len("_type")] in ARTICLE:
        return f"expected {ARTICLE[kind[: -len('_type')]]}, got {got}"
    if kind == "literal_error":
        match = close_match(err.get("input"), re.findall(r"'([^']*)'", str(ctx["expected"])))
        return f"expected {ctx['expected']}, got {got}" + (f"; did you mean {match!r}?" if match else "")
    if kind == "greater_than":
        return f"must be greater than {ctx['gt']}, got {got}"
    if kind == "greater_than_equal":
        return f"must be at least {ctx['ge']}, got {got}"
    if kind == "finite_number":
        return f"must be finite, got {got}"
    if kind == "too_short" and ctx.get("min_length") == 1:
        return "must not be empty"
    if kind in ("too_short", "too_long"):
        return f"expected {ctx.get('min_length', ctx.get('max_length'))} values, got {got}"
    return f"{err['msg'][0].lower()}{err['msg'][1:]}, got {got}"
