"""The study schema: the one place where a study key is declared.

Internal: not part of the public API (see :mod:`hte_sweep`).

Each :class:`Key` names a key, its forms in a YAML config (a pydantic
annotation whose validators raise ``InputError("<key>: <what is wrong>")``),
its default, its units, what it means, and the front doors that take it:
``build`` (:func:`hte_sweep.study.build.build`), ``simulate``, ``trace`` and
``config``. From :data:`KEYS` come the study keys of the config model
(:mod:`hte_sweep.study.config`), the keyword arguments and defaults of
``build`` (:func:`call`), the arguments of ``simulate`` and ``trace``
(:func:`arguments`; their signatures are written out for readers and
editors, and a test holds them to :func:`signature`) and the config
reference of docs/config.md (:func:`reference_table`).

>>> [key.name for key in KEYS if "trace" not in key.doors and "build" in key.doors]
['settle', 'steady_state']
>>> signature("trace")["model"] is REQUIRED, signature("trace")["duration"], signature("simulate")["duration"]
(True, 1.0, 300.0)
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Annotated, Any, Literal, Union

import numpy as np
from pydantic import BaseModel, ConfigDict, Discriminator, Field, PlainValidator, Tag, field_validator, model_validator

from hte_sweep.engine import integrators
from hte_sweep.errors import InputError, close_match
from hte_sweep.study.gloves import check_study_gloves
from hte_sweep.study.models import DIRECTIONS
from hte_sweep.study.yamlio import brief

BUILTIN_MODELS = ("iso10068_2012_model1", "iso10068_2012_model2")
STEADY_STATE = ("auto", "off")
DEFAULT_BATCH_SIZE = 256
# A bound that keeps a typo from asking for more memory than any machine has.
MAX_RANGE_NUM = 1_000_000
# Nominal 1/3-octave band centres of IEC 61260-1 / ISO 266, per decade.
THIRD_OCTAVE_MANTISSAS = ("1", "1.25", "1.6", "2", "2.5", "3.15", "4", "5", "6.3", "8")
DOORS = ("build", "simulate", "trace", "config")


class _Required:
    def __repr__(self) -> str:
        return "REQUIRED"


REQUIRED = _Required()  # a key without a default (at one front door)


# --- the checks of single values, shared by every front door ----------------------------------


def _is_number(value) -> bool:
    return not isinstance(value, bool) and isinstance(value, (int, float, np.integer, np.floating))


def check_duration(duration) -> float:
    """``duration`` as seconds; InputError unless a positive finite number.

    >>> check_duration(0)
    Traceback (most recent call last):
    ...
    hte_sweep.errors.InputError: duration: must be a positive number of seconds, got 0
    """
    if not _is_number(duration):
        raise InputError("duration", f"expected a number of seconds, got {brief(duration)}")
    if not math.isfinite(duration) or duration <= 0:
        raise InputError("duration", f"must be a positive number of seconds, got {brief(duration)}")
    return float(duration)


def check_settle(settle) -> float:
    """Seconds >= 0; InputError otherwise.

    >>> check_settle(-1)
    Traceback (most recent call last):
    ...
    hte_sweep.errors.InputError: settle: must be zero or a positive number of seconds, got -1
    """
    if not _is_number(settle):
        raise InputError("settle", f"expected a number of seconds, got {brief(settle)}")
    if not math.isfinite(settle) or settle < 0:
        raise InputError("settle", f"must be zero or a positive number of seconds, got {brief(settle)}")
    return float(settle)


def check_dt(dt) -> str | float:
    """``"auto"`` or a step in seconds; InputError otherwise."""
    if isinstance(dt, str):
        if dt != "auto":
            raise InputError("dt", f"expected a number of seconds or 'auto', got {brief(dt)}")
        return dt
    if not _is_number(dt):
        raise InputError("dt", f"expected a number of seconds or 'auto', got {brief(dt)}")
    if not math.isfinite(dt) or dt <= 0:
        raise InputError("dt", f"must be a positive number of seconds or 'auto', got {brief(dt)}")
    return float(dt)


def check_steady_state(value) -> str:
    if value not in STEADY_STATE:
        raise InputError(
            "steady_state",
            f"expected 'auto' or 'off', got {value!r}"
            + ("" if (match := close_match(value, STEADY_STATE)) is None else f"; did you mean {match!r}?"),
        )
    return value


def check_stability(value) -> bool:
    if not isinstance(value, bool):
        raise InputError("check_stability", f"expected true or false, got {brief(value)}")
    return value


def check_integrator(name) -> str:
    """The name of a registered integrator (InputError naming the choices otherwise)."""
    return integrators.get(name).name


def _checked_later(value):
    """A key whose value needs more than itself to be checked (the config's directory, its models):
    :func:`hte_sweep.study.build.build` checks it, for the config and ``simulate()`` alike."""
    return value


# --- the forms of a config's values -------------------------------------------------------------


def third_octave_centres(low: float, high: float) -> np.ndarray:
    """Preferred 1/3-octave band centres [Hz] from ``low`` to ``high``, both inclusive.

    >>> third_octave_centres(10, 50).tolist()
    [10.0, 12.5, 16.0, 20.0, 25.0, 31.5, 40.0, 50.0]
    """
    decades = range(math.floor(math.log10(low)), math.floor(math.log10(high)) + 1)
    # Parsing "3.15e1" gives the double nearest 31.5; 3.15 * 10 would not.
    centres = [float(f"{m}e{k}") for k in decades for m in THIRD_OCTAVE_MANTISSAS]
    return np.array([f for f in centres if low <= f <= high])


class Strict(BaseModel):
    """A section of a config: no unknown key, no conversion of a value's type."""

    model_config = ConfigDict(extra="forbid", strict=True, frozen=True)


Number = Annotated[float, Field(allow_inf_nan=False)]
Count = Annotated[int, Field(ge=1)]


class Range(Strict):
    """``{start, stop, num, spacing}``: ``num`` values from start to stop inclusive."""

    start: Number
    stop: Number
    num: Annotated[int, Field(ge=1, le=MAX_RANGE_NUM)]
    spacing: Literal["linear", "log"] = "linear"

    @field_validator("num")
    @classmethod
    def _one_value_needs_one_limit(cls, num, info):
        start, stop = info.data.get("start"), info.data.get("stop")
        if num == 1 and start is not None and stop is not None and start != stop:
            raise InputError(
                f"1 value from start {start:g} to stop {stop:g} would be start alone; "
                "give num of at least 2, or a single number"
            )
        return num

    @model_validator(mode="after")
    def _log_needs_positive_limits(self):
        if self.spacing == "log" and (self.start <= 0 or self.stop <= 0):
            raise InputError(f"log spacing needs positive start and stop, got {self.start:g} and {self.stop:g}")
        return self

    def values(self) -> np.ndarray:
        space = np.geomspace if self.spacing == "log" else np.linspace
        return space(self.start, self.stop, self.num)


class ThirdOctave(Strict):
    """``{third_octave: [low, high]}``: the preferred band centres between two limits."""

    third_octave: Annotated[list[Annotated[float, Field(gt=0, allow_inf_nan=False)]], Field(min_length=2, max_length=2)]

    @model_validator(mode="after")
    def _some_centre_between(self):
        low, high = self.third_octave
        if low > high:
            raise InputError(f"low limit {low:g} Hz is above high limit {high:g} Hz")
        if third_octave_centres(low, high).size == 0:
            raise InputError(f"no preferred 1/3-octave band centre between {low:g} and {high:g} Hz")
        return self

    def values(self) -> np.ndarray:
        return third_octave_centres(*self.third_octave)


def _axis_form(value) -> str:
    if isinstance(value, dict):
        return "third_octave" if "third_octave" in value else "range"
    return "list" if isinstance(value, list) else "number"


def _numeric_axis_form(value) -> str:
    form = _axis_form(value)
    return "range" if form == "third_octave" else form  # reported as an unknown range key


AXIS_FORMS = (
    Annotated[Number, Tag("number")],
    Annotated[list[Number], Field(min_length=1), Tag("list")],
    Annotated[Range, Tag("range")],
)
# A Union of a tuple of forms has no ``|`` spelling; a type checker cannot follow it either.
Axis = Annotated[Union[AXIS_FORMS], Discriminator(_numeric_axis_form)]  # noqa: UP007  # type: ignore[valid-type]
FrequencyAxis = Annotated[  # type: ignore[valid-type]
    Union[AXIS_FORMS + (Annotated[ThirdOctave, Tag("third_octave")],)],  # noqa: UP007
    Discriminator(_axis_form),
]
FORMS = {"range": Range, "third_octave": ThirdOctave}  # the mapping forms of an axis, by their tag


def axis_values(axis) -> np.ndarray:
    """The values of a config's axis (a number, a list, a :class:`Range` or a :class:`ThirdOctave`)."""
    return axis.values() if isinstance(axis, (Range, ThirdOctave)) else np.atleast_1d(axis)


class Cluster(Strict):
    """``{workers, threads_per_worker}`` of the local cluster, or ``{address}`` of a scheduler."""

    workers: Count | None = None
    threads_per_worker: Count | None = None
    address: Annotated[str, Field(min_length=1)] | None = None

    @model_validator(mode="after")
    def _address_or_local(self):
        if self.address is not None and (self.workers is not None or self.threads_per_worker is not None):
            raise InputError(
                "give either address (an existing scheduler) or workers and "
                "threads_per_worker (a local cluster), not both"
            )
        return self


# A waveform definition as forcing.parse takes it ({components: [...]} or {file: ...}).
Definition = Mapping[str, object]


def _fewest_steps() -> str:
    """``10 for rk4 and exact, 40 for newmark``: each time-stepping integrator's fewest steps per period."""
    by_count: dict[int, list[str]] = {}
    for name, method in integrators.INTEGRATORS.items():
        if isinstance(method, integrators.TimeStepping):
            by_count.setdefault(method.min_steps_per_period, []).append(f"`{name}`")
    return ", ".join(f"{n} for {' and '.join(names)}" for n, names in sorted(by_count.items()))


# --- the keys ----------------------------------------------------------------------------------


@dataclass(frozen=True)
class SubKey:
    """A row of the reference table under its key (``forcing.NAME.file``); its section checks it."""

    name: str
    meaning: str
    form: str
    default: str


@dataclass(frozen=True)
class Key:
    """One key of a study or of its config.

    ``default`` is that of ``build`` and ``simulate``; ``config_default`` that of a config
    (``REQUIRED``: a config must give the key; None: the same as ``default``); ``trace`` renames
    the argument or changes its default at ``trace`` (``{"name": "model", "default": REQUIRED}``).
    ``annotation`` is the config's form of the value, ``check`` the check that the Python front
    doors share with it (the config's annotation calls it too).
    """

    name: str
    annotation: object
    default: object
    meaning: str
    form: str
    units: str | None = None
    doors: tuple[str, ...] = DOORS
    config_default: object = None
    default_text: str | None = None  # the reference table's default, where the value does not say it
    trace: Mapping[str, Any] = field(default_factory=dict)
    check: Callable | None = None
    subkeys: tuple[SubKey, ...] | Callable[[], tuple[SubKey, ...]] = ()  # a callable reads a registry

    def name_at(self, door: str) -> str:
        return self.trace.get("name", self.name) if door == "trace" else self.name

    def default_at(self, door: str):
        if door == "config":
            return self.default if self.config_default is None else self.config_default
        return self.trace.get("default", self.default) if door == "trace" else self.default


def _checked(annotation, check):
    return Annotated[annotation, PlainValidator(check)]


def _integrator_names() -> str:
    names = [f"`{name}`" for name in integrators.INTEGRATORS]
    return ", ".join(names[:-1]) + f" or {names[-1]}"


AXIS_FORM = "a number, a list or a range"
KEYS: tuple[Key, ...] = (
    Key(
        "models",
        Annotated[list[str], Field(min_length=1)],
        BUILTIN_MODELS,
        "the models of the hand-arm system",
        "list of model names: the built-in `iso10068_2012_model1`, `iso10068_2012_model2`, or models defined in "
        "`model_files`",
        config_default=REQUIRED,
        trace={"name": "model", "default": REQUIRED},
    ),
    Key(
        "model_files",
        list[str],
        (),
        "files that define more models",
        "list of model files of the form of `hte_sweep/study/data/iso10068_2012.yaml`; relative paths are taken "
        "from the config's directory",
        config_default=[],
    ),
    Key(
        "directions",
        Annotated[list[str], Field(min_length=1)],
        DIRECTIONS,
        "the directions of excitation",
        "list of `x`, `y`, `z`",
        config_default=REQUIRED,
        trace={"name": "direction", "default": REQUIRED},
    ),
    Key(
        "frequency",
        FrequencyAxis,
        30.0,
        "the forcing frequency, each waveform's fundamental",
        "a number, a list, a range `{start, stop, num, spacing: linear\\|log}` (both ends included), or "
        "`{third_octave: [low, high]}`: the nominal 1/3-octave band centres of IEC 61260-1 / ISO 266 (10, 12.5, "
        "16, 20, 25, 31.5, 40, 50, 63, 80, 100, ... Hz) from low to high inclusive",
        units="Hz",
        config_default=REQUIRED,
    ),
    Key(
        "amplitude",
        Axis,
        200.0,
        "the force amplitude F0",
        f"{AXIS_FORM}; 0 is allowed",
        units="N",
        config_default=REQUIRED,
    ),
    Key("tool_mass", Axis, 5.0, "the mass of the tool", AXIS_FORM, units="kg", config_default=REQUIRED),
    Key(
        "duration",
        _checked(float, check_duration),
        300.0,
        "the simulated time from rest",
        "a number > 0",
        units="s",
        config_default=REQUIRED,
        trace={"default": 1.0},
        check=check_duration,
    ),
    Key(
        "settle",
        _checked(float, check_settle),
        0.0,
        "start-up time run before the duration and not counted",
        "a number >= 0, rounded up to whole steps; the energies are those of the `duration` after it (the "
        "start-up transient left out, as the steady-state integrators leave it out), `stored_energy` the change "
        "over that time; the steady-state integrators, which have no start-up, ignore it",
        units="s",
        doors=("build", "simulate", "config"),
        check=check_settle,
    ),
    Key(
        "integrator",
        _checked(str, check_integrator),
        integrators.DEFAULT,
        "the integrator (see [Integrators and step size](integrators.md))",
        _integrator_names(),
        check=check_integrator,
    ),
    Key(
        "dt",
        _checked(float | Literal["auto"], check_dt),
        "auto",
        "the time step",
        "a step in seconds, or `auto`; an explicit step must give at least the integrator's fewest steps per "
        f"period of the highest frequency ({_fewest_steps()}: within 1 % of the converged energies, see "
        "[Integrators](integrators.md))",
        check=check_dt,
    ),
    Key(
        "check_stability",
        _checked(bool, check_stability),
        True,
        "whether an explicit `dt` outside the integrator's stability region is refused",
        "`true` or `false`; `false` lets an explicit `rk4` step outside the stability region run: the cases it "
        "makes diverge get `status` 1 (non-finite, NaN energies) or 2 (energy balance residual above 0.1), the "
        "others are computed as usual",
        check=check_stability,
    ),
    Key(
        "forcing",
        _checked(Mapping[str, Definition] | None, _checked_later),
        None,
        "the waveforms that drive the cases; each is one value of the dataset's `forcing` dimension",
        "a mapping of waveform names to definitions (see [Waveforms](waveforms.md))",
        default_text="`{sine: {components: [{ratio: 1}]}}`",
        subkeys=lambda: _forcing_kinds(),
    ),
    Key(
        "steady_state",
        _checked(Literal["auto", "off"], check_steady_state),
        "auto",
        "whether a case stops stepping once it is periodic",
        "`auto`: a case stops stepping once it is periodic and its remaining whole periods are added; `off`: "
        "every period is stepped (see [Periodic steady state](steady-state.md)); `--steady-state` overrides it",
        doors=("build", "simulate", "config"),
        check=check_steady_state,
    ),
    Key(
        "parameters",
        dict[str, Axis],
        None,
        "scale factors of model coefficients, each a dim `scale_<key>`",
        "a mapping of coefficient keys (`COEF`, `MODEL:COEF` or `MODEL:DIRECTION:COEF`) to scale factors "
        f"({AXIS_FORM}) (see [Coefficient scales and sensitivity](sensitivity.md))",
        config_default={},
        default_text="none",
    ),
    Key(
        "glove",
        _checked(Mapping[str, object] | None, _checked_later),
        None,
        "gloves between the tool's handle and the hand, each a value of the dim `glove` after the bare hand `none`",
        "a mapping of glove names to `{stiffness: N/m, damping: N s/m, mass: kg, contact: single\\|split}` (mass 0 "
        "and contact `single` unless given), or one such mapping, named `glove`; the tool's mass is then the "
        "handle's (see [Gloves](gloves.md#energies-with-a-glove))",
        default_text="none",
        check=check_study_gloves,
    ),
    Key(
        "sensitivity",
        _checked(Mapping[str, object] | None, _checked_later),
        None,
        "a Sobol sensitivity study, run with `hte-sweep sensitivity`",
        "a mapping of the keys below (see [Coefficient scales and sensitivity](sensitivity.md))",
        doors=("config",),
        default_text="none",
        subkeys=(
            SubKey(
                "sensitivity.parameters",
                "the parameters of the study",
                "a mapping of coefficient keys, as for `parameters`, to `[low, high]`: the bounds of a uniform "
                "scale factor",
                "required",
            ),
            SubKey(
                "sensitivity.samples",
                "N, the base sample count",
                "a power of two, at least 16; the study runs N (2D + 2) samples for D parameters",
                "required",
            ),
            SubKey(
                "sensitivity.seed",
                "the seed of the sample (and, plus 1, of the bootstrap of the confidence intervals)",
                "an integer",
                "0",
            ),
            SubKey(
                "sensitivity.outputs",
                "the quantities whose indices are computed",
                "a list of `energy_inertia`, `energy_dissipation`, `energy_elasticity`, `energy_all`, "
                "`input_energy`, `absorbed_power`, `dk_inertia`, `dk_dissipation`, `dk_elasticity`, `dk_all`",
                "all that the study has",
            ),
            SubKey(
                "sensitivity.pair",
                "D_K's numerator and denominator model",
                "a list of two model names",
                "`[iso10068_2012_model2, iso10068_2012_model1]`",
            ),
        ),
    ),
    Key(
        "output",
        Annotated[str, Field(min_length=1)] | None,
        None,
        "the zarr store of the results",
        "a path, relative to the working directory; `--out PATH` overrides it",
        doors=("config",),
        default_text="`results/<config file name>.zarr`",
    ),
    Key(
        "cluster",
        Cluster,
        Cluster(),
        "where the sweep runs",
        "`{workers: N, threads_per_worker: M}` for the local cluster of worker processes, or "
        '`{address: "tcp://host:port"}` of a running dask scheduler; `--scheduler ADDRESS` overrides it',
        doors=("config",),
        default_text="2 workers x 1 thread (1 in-process worker x 2 threads for at most 10^10 case-steps)",
    ),
    Key(
        "batch_size",
        Count,
        DEFAULT_BATCH_SIZE,
        "cases per task on average (see [Running](sweeps.md#running))",
        "a whole number >= 1",
        doors=("config",),
    ),
)
BY_NAME = {key.name: key for key in KEYS}


def keys_of(door: str) -> tuple[Key, ...]:
    return tuple(key for key in KEYS if door in key.doors)


def config_fields() -> dict[str, tuple]:
    """The fields of the config model: ``{name: (annotation, default or ...)}``."""
    return {
        key.name: (key.annotation, ... if key.default_at("config") is REQUIRED else key.default_at("config"))
        for key in keys_of("config")
    }


def signature(door: str) -> dict[str, object]:
    """The arguments of a front door that are study keys, by the door's names, with their defaults."""
    return {key.name_at(door): key.default_at(door) for key in keys_of(door)}


def arguments(door: str, given: Mapping[str, Any]) -> dict[str, Any]:
    """The study keys among the arguments ``given`` to front door ``door`` (its ``locals()``), by
    their schema names: what it passes to :func:`hte_sweep.study.build.build`."""
    return {key.name: given[key.name_at(door)] for key in keys_of(door)}


def call(given: Mapping[str, Any]) -> dict[str, Any]:
    """The study keys of a call of ``build``, each checked that has a check of its own and every key
    not given at its default; TypeError for a name that is not a study key (a caller's bug)."""
    unknown = [name for name in given if name not in BY_NAME or "build" not in BY_NAME[name].doors]
    if unknown:
        raise TypeError(f"build() got an unexpected keyword argument {unknown[0]!r}")
    values: dict[str, Any] = {}
    for key in keys_of("build"):
        value = given.get(key.name, key.default)
        values[key.name] = key.check(value) if key.check is not None else value
    return values


def _forcing_kinds() -> tuple[SubKey, ...]:
    """A row per kind of the forcing registry: a new kind documents itself."""
    from hte_sweep.engine import forcing as forcings

    kinds = forcings.names()
    one_of = "one kind: " + ", ".join(f"`{k}`" for k in kinds[:-1]) + f" or `{kinds[-1]}`"
    return tuple(
        SubKey(f"forcing.NAME.{name}", f"waveform NAME as `{name}`", kind.summary, one_of)
        for name, kind in forcings.FORCING_KINDS.items()
    )


def reference_table() -> str:
    """The config reference of docs/config.md: one row per key of a config, then its sub-keys.

    >>> print(reference_table().splitlines()[0])
    | key | meaning | value | default |
    """

    def shown(key: Key) -> str:
        if key.default_text is not None:
            return key.default_text
        value = key.default_at("config")
        if value is REQUIRED:
            return "required"
        if isinstance(value, bool):
            return f"`{str(value).lower()}`"
        if isinstance(value, str):
            return f"`{value}`"
        return f"`{value}`" if isinstance(value, list) else str(value)

    lines = ["| key | meaning | value | default |", "|---|---|---|---|"]
    for key in keys_of("config"):
        name = f"`{key.name}`" + (f" [{key.units}]" if key.units else "")
        lines.append(f"| {name} | {key.meaning} | {key.form} | {shown(key)} |")
        subkeys = key.subkeys() if callable(key.subkeys) else key.subkeys
        lines += [f"| `{sub.name}` | {sub.meaning} | {sub.form} | {sub.default} |" for sub in subkeys]
    return "\n".join(lines)
