"""The front door: one validated specification of what to compute, with its steps planned once.

Internal: not part of the public API (see :mod:`hte_sweep`).

:func:`build` checks every input and returns a :class:`Study`: the grid of
cases, the models, the integrator and forcing, the duration, and the time
steps of every case. ``simulate()`` builds one from its arguments and the
YAML config from its keys (:mod:`hte_sweep.study.config`), so both refuse the
same inputs with the same messages (``InputError("<key>: <what is
wrong>")``; the keys and their checks of single values are the study schema's,
:mod:`hte_sweep.study.schema`), and the sweep's workers receive the planned steps rather than
planning them again.

>>> study = build(models="iso10068_2012_model1", directions="z", frequency=[30.0, 60.0],
...               amplitude=200.0, tool_mass=5.0, duration=1.0)
>>> study.grid.shape, study.integrator.name
((1, 1, 1, 2, 1, 1), 'rk4')
>>> study.case_steps().tolist()  # 30 and 60 whole periods of 128 steps
[3840, 7680]

``parameters`` maps keys ``COEF``, ``MODEL:COEF`` or ``MODEL:DIRECTION:COEF``
to scale factors; each key becomes a scale dim of the grid, after
``tool_mass``:

>>> study = build(models="iso10068_2012_model1", directions="z", duration=1.0, integrator="harmonic",
...               parameters={"k2": [0.8, 1.0, 1.25]})
>>> study.grid.dims[-1], study.grid.shape
('scale_k2', (1, 1, 1, 1, 1, 1, 3))
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from hte_sweep.engine import forcing as forcings
from hte_sweep.engine import integrators
from hte_sweep.engine.forcing import MAX_HARMONIC
from hte_sweep.engine.integrators import SteadyState, TimeStepping
from hte_sweep.engine.integrators.base import DEFAULT_FREQUENCY, MAX_STEPS, StepCountError, explicit_dt_note
from hte_sweep.engine.periodic import CHECK_PERIODS, STEADY_TOLERANCE, whole_periods
from hte_sweep.errors import InputError, hint
from hte_sweep.study import schema
from hte_sweep.study.cases import (
    GRID_DIMS,
    SAMPLE_DIM,
    Cases,
    Grid,
    ScaleAxis,
    Target,
    axis_values,
    scale_dim,
)
from hte_sweep.study.gloves import BARE_HAND, Glove, gloved
from hte_sweep.study.models import (
    DIRECTIONS,
    NAME_PATTERN,
    Chain,
    ModelLibrary,
    System,
    assemble,
    assemble_stack,
    eigenvalues_stack,
)
from hte_sweep.study.models import library as load_library
from hte_sweep.study.schema import BUILTIN_MODELS  # noqa: F401  (callers and doctests name it here)
from hte_sweep.study.yamlio import brief

AMPLITUDE_AXIS = GRID_DIMS.index("amplitude")
# Bounds that keep a typo from asking for more memory than any machine has.
MAX_CASES = 100_000_000
MAX_SCALE_KEYS = 30  # scaled coefficients of a study (parameters and sensitivity together)
MAX_CASE_STEPS = 10**18  # steps summed over every case: within int64
# ISO 10068:2012 states its models for 10 to 500 Hz; outside, they run but are not validated.
ISO10068_RANGE = (10.0, 500.0)
ISO10068_PREFIX = "iso10068_"


class ValidityRangeWarning(UserWarning):
    """A study drives an ISO 10068 model at frequencies outside the standard's range of validity, 10-500 Hz.

    Only a warning: the models run there, but the standard does not vouch for them.
    """


class PlausibilityWarning(UserWarning):
    """A study's value lies where a physical input rarely does, which hints at a unit mistake: a tool mass
    above :data:`MAX_PLAUSIBLE_TOOL_MASS` (grams given as kilograms), a duration shorter than
    :data:`MIN_PLAUSIBLE_PERIODS` periods of the lowest frequency (milliseconds given as seconds).

    Only a warning: the study runs as given.
    """


MAX_PLAUSIBLE_TOOL_MASS = 50.0  # kg: more than any hand-held power tool weighs
MIN_PLAUSIBLE_PERIODS = 3  # of the lowest frequency: fewer hold little beyond the start-up


@dataclass(frozen=True)
class StepPlan:
    """The steps of cases (arrays of one shape).

    ``period_steps`` > 0: the force is periodic with ``period`` [s] and a
    case runs whole periods of that many steps (dt = period / period_steps),
    then the rest of the duration in ``period_steps`` shorter steps; 0: it
    runs the duration in ``steps`` equal steps. ``steps`` are those of the
    whole duration, ``work`` those expected with the periodic steady state.
    """

    steps: np.ndarray
    period_steps: np.ndarray
    period: np.ndarray
    work: np.ndarray

    def map(self, f) -> StepPlan:
        return StepPlan(*(f(a) for a in (self.steps, self.period_steps, self.period, self.work)))


@dataclass(frozen=True)
class Study:
    """A validated specification: what to compute and with how many steps per case."""

    grid: Grid
    library: ModelLibrary
    integrator: integrators.Integrator
    duration: float
    dt: str | float  # the setting: "auto" or seconds
    check_stability: bool
    n_point: int  # the point axis of the results: the largest point count of the models
    steady_state: str
    plan: StepPlan | None  # arrays of grid shape with the amplitude axis of length 1
    warning: str | None = None  # of a ValidityRangeWarning, for the caller to give once every check passed
    implausible: tuple[str, ...] = ()  # of PlausibilityWarnings, likewise
    settle: float = 0.0  # start-up time [s] run before the duration and not counted (time-stepping)

    def warn(self) -> None:
        """Give the study's :class:`ValidityRangeWarning` and :class:`PlausibilityWarning`, if it has them."""
        if self.warning:
            warnings.warn(self.warning, ValidityRangeWarning, stacklevel=3)
        for message in self.implausible:
            warnings.warn(message, PlausibilityWarning, stacklevel=3)

    def cases(self, index=None) -> Cases:
        return self.grid.cases(index)

    def case_plan(self, index=None) -> StepPlan:
        """The plan of the cases at flat C-order ``index`` (default: every case), flat."""

        def flat(a):
            full = np.broadcast_to(a, self.grid.shape).reshape(-1)
            return full if index is None else full[np.asarray(index, dtype=np.int64)]

        assert self.plan is not None, "a study without its step plan has no case plan"
        return self.plan.map(flat)

    def case_steps(self, index=None) -> np.ndarray:
        """Steps of the whole duration of the cases at flat C-order ``index`` (default: every case)."""
        return self.case_plan(index).steps

    @property
    def steps(self) -> np.ndarray:
        """Steps of the whole duration of every case, grid shape (a broadcast view)."""
        assert self.plan is not None, "a study without its step plan has no steps"
        return np.broadcast_to(self.plan.steps, self.grid.shape)

    @property
    def work(self) -> np.ndarray:
        """Expected steps of every case with the steady state, grid shape (a broadcast view)."""
        assert self.plan is not None, "a study without its step plan has no work"
        return np.broadcast_to(self.plan.work, self.grid.shape)

    def chain(self, model: str, direction: str, glove: str = BARE_HAND) -> Chain:
        """The chain of (model, direction) with the grid's glove of that name (:func:`~hte_sweep.study.gloves.gloved`)."""
        return gloved(self.library.chain(model, direction), self.grid.glove(glove))

    def chains(self):
        """(model, direction, glove name, chain) of every chain of the grid, the gloved ones included."""
        names = [name for name, _ in self.grid.gloves] or [BARE_HAND]
        for m in self.grid.models:
            for d in self.grid.directions:
                for g in names:
                    yield m, d, g, self.chain(m, d, g)

    def system(self, model: str, direction: str, glove: str, tool_mass: float, scales=None) -> System:
        """The assembled system of a case: its chain scaled by ``scales``, then its glove put in, with
        the tool's mass at the tool point (the handle, with a glove); without a glove, the model's
        system as :meth:`ModelLibrary.system` gives it, bitwise."""
        item = self.grid.glove(glove)
        if item is None:
            return self.library.system(model, direction, tool_mass, scales)
        chain = self.library.chain(model, direction)
        return assemble(gloved(chain.scaled(scales) if scales else chain, item), tool_mass)

    def points(self) -> np.ndarray:
        """Point count of every case's chain, grid shape (a broadcast view)."""
        names = [name for name, _ in self.grid.gloves] or [BARE_HAND]
        per_chain = np.array(
            [[[self.chain(m, d, g).n_points for g in names] for d in self.grid.directions] for m in self.grid.models]
        )
        shape = [1] * len(self.grid.shape)
        shape[0], shape[1] = per_chain.shape[:2]
        if self.grid.gloves:
            shape[len(GRID_DIMS)] = len(names)
        return np.broadcast_to(per_chain.reshape(shape), self.grid.shape)

    def dt_note(self) -> str | None:
        """The note of :func:`~hte_sweep.engine.integrators.base.explicit_dt_note` for a time-stepping study."""
        if not isinstance(self.integrator, TimeStepping):
            return None
        return explicit_dt_note(self.dt, self.duration)

    def without_steps(self) -> Study:
        """This study without its step plan: what a sweep's worker needs besides its batch's plan."""
        return replace(self, plan=None)


def build(
    *,
    single_forcing: bool = False,
    base: Path = Path("."),
    library: ModelLibrary | None = None,
    samples: ScaleAxis | None = None,
    **keys,
) -> Study:
    """Check every input and plan the steps; see the module docstring.

    ``keys`` are the study keys of :mod:`hte_sweep.study.schema` (``models``,
    ``directions``, ``frequency``, ``amplitude``, ``tool_mass``, ``duration``,
    ``integrator``, ``dt``, ``check_stability``, ``forcing``,
    ``steady_state``, ``parameters``, ``model_files``), each at its default
    when not given. ``forcing`` is a mapping of waveform names to
    definitions (docs, "Waveforms"; None: the sine alone); with
    ``single_forcing`` it may also be one definition. Its files are found
    relative to ``base``. ``library`` replaces the models of
    ``model_files`` (a config has loaded them already). ``parameters`` maps
    scale keys to scale factors (:func:`scale_axes`); ``samples`` is the
    sample axis of a sensitivity study (:mod:`hte_sweep.study.sensitivity`),
    the last grid dim.
    """
    keys = schema.call(keys)
    method = integrators.get(keys["integrator"])
    duration, dt, steady_state = keys["duration"], keys["dt"], keys["steady_state"]
    check_stability, parameters = keys["check_stability"], keys["parameters"]
    lib = library if library is not None else load_library(keys["model_files"])
    settle = keys["settle"] if isinstance(method, TimeStepping) else 0.0
    waveforms = tuple(
        w.for_duration(duration, settle) for w in forcings.parse(keys["forcing"], base, single=single_forcing)
    )
    gloves = keys["glove"]
    realisations = check_random(waveforms, keys["frequency"], method)
    grid = Grid(
        keys["models"],
        keys["directions"],
        keys["frequency"],
        keys["amplitude"],
        keys["tool_mass"],
        waveforms,
        gloves=gloves,
        realisations=realisations,
    )
    check_models(grid.models, grid.directions, lib)
    check_gloves_fit(gloves or {}, grid.models, grid.directions, lib)
    axes = scale_axes(parameters, lib, grid.models, grid.directions)
    if samples is not None:
        axes += (samples,)
    check_scales(axes)
    if axes:
        grid = Grid(
            grid.models,
            grid.directions,
            grid.frequency,
            grid.amplitude,
            grid.tool_mass,
            waveforms,
            axes,
            gloves=gloves,
            realisations=realisations,
        )
    if grid.size > MAX_CASES:
        raise InputError(
            f"grid: {grid.size:,} cases ({' x '.join(map(str, grid.shape))}); a sweep holds at most {MAX_CASES:,}"
        )
    grid = replace(grid, model_labels=tuple((m, lib.label(m)) for m in grid.models))  # for the dataset's attributes
    if isinstance(method, SteadyState):
        (_check_spectra if method.forces == "random" else _check_periodic)(grid, method)
    n_point = max(lib.n_points(m) for m in grid.models)
    if gloves:  # the handle, and the fingers of a split contact
        n_point = max(
            gloved(lib.chain(m, d), g).n_points for m in grid.models for d in grid.directions for g in gloves.values()
        )
        n_point = max(n_point, max(lib.n_points(m) for m in grid.models))
    study = Study(
        grid,
        lib,
        method,
        duration,
        dt,
        check_stability,
        n_point,
        steady_state,
        None,
        validity_warning(grid),
        implausible_values(grid, duration),
        settle,
    )
    try:
        plan = plan_steps(study)
    except InputError as exc:
        raise _keyed_by_component(exc, grid) from None
    total = float(np.sum(plan.steps, dtype=float)) * grid.shape[AMPLITUDE_AXIS]
    if total > MAX_CASE_STEPS:
        raise InputError(
            f"grid: {total:.3g} steps in all over {grid.size:,} cases; a sweep takes at most {MAX_CASE_STEPS:.0e}"
        )
    return replace(study, plan=plan)


def check_random(waveforms, frequency, method) -> np.ndarray:
    """The realisation dim's coordinates of a study of ``waveforms`` (empty without random forces); an
    InputError for what such a study cannot hold.

    Sampled forces (random, recorded) do not depend on the case's frequency: their study takes one
    value of it. The realisation dim belongs to random forces: a study holds random forces of one
    count of realisations and no deterministic waveform beside them, and the ``spectral``
    integrator, whose expected values have no realisation, has no realisation dim.
    """
    sampled = [w for w in waveforms if w.sampled]
    random = [w for w in waveforms if w.realisations]
    if sampled and np.size(frequency) > 1:
        raise InputError(
            f"frequency: forcing.{sampled[0].name} does not depend on the frequency; a study with a random or "
            f"recorded force takes one value, got {np.size(frequency)}"
        )
    if not random:
        return np.empty(0, dtype=np.int64)
    other = [w for w in waveforms if not w.realisations]
    if other:
        raise InputError(
            f"forcing.{other[0].name}: a study of random forces (forcing.{random[0].name}) holds no deterministic "
            "waveform beside them (its cases would repeat along the realisation dim); run it in a study of its own"
        )
    counts = {w.realisations for w in random}
    if len(counts) > 1:
        odd = next(w for w in random if w.realisations != random[0].realisations)
        raise InputError(
            f"forcing.{odd.name}.random.realisations: {odd.realisations} differs from the "
            f"{random[0].realisations} of forcing.{random[0].name}; the random forces of a study share the realisation dim"
        )
    if isinstance(method, SteadyState):
        return np.empty(0, dtype=np.int64)
    for w in random:
        if w.line_count() == 0:
            raise InputError(
                f"forcing.{w.name}.random: its spectrum ({w.shape.lowest:g}-{w.shape.highest:g} Hz) holds no line of a "
                f"record of the duration (lines every {1 / w.period:.3g} Hz); widen it or lengthen the duration"
            )
    return np.arange(random[0].realisations)


def validity_warning(grid: Grid) -> str | None:
    """What of ``grid`` lies outside ISO 10068's 10-500 Hz for its ISO 10068 models, in one line; None if nothing.

    The frequencies of the grid are checked, and the components of each waveform at them.

    >>> grid = Grid(["iso10068_2012_model1"], ["z"], [5.0, 30.0, 630.0, 800.0], [1.0], [5.0])
    >>> print(validity_warning(grid))
    frequencies outside 10-500 Hz, ISO 10068:2012's range of validity: frequency 5, 630, 800 Hz. The models (iso10068_2012_model1) run there, but are not validated
    """
    iso = [m for m in grid.models if m.startswith(ISO10068_PREFIX)]
    if not iso:
        return None
    low, high = ISO10068_RANGE
    tolerance = 1e-9
    parts = []
    fundamentals = [float(f) for f in grid.frequency if not low * (1 - tolerance) <= f <= high * (1 + tolerance)]
    if fundamentals:
        shown, count = [f"{f:g}" for f in fundamentals], ""
        if len(shown) > 8:
            shown, count = shown[:6] + ["..."] + shown[-2:], f" ({len(fundamentals)} values)"
        parts.append(f"frequency {', '.join(shown)} Hz{count}")
    for waveform in grid.forcings:
        # Components beyond the fundamentals named already: harmonics above 500 Hz, an absolute frequency.
        component_freqs = np.array(
            [span for f in grid.frequency for span in waveform.frequency_span(float(f))], dtype=float
        )
        inside = (component_freqs >= low * (1 - tolerance)) & (component_freqs <= high * (1 + tolerance))
        named = np.isclose(component_freqs[:, None], np.array(fundamentals + [np.nan])[None, :], rtol=tolerance).any(
            axis=1
        )
        spread = component_freqs[~inside & ~named]
        if spread.size:
            where = (
                f"from {spread.min():.4g} to {spread.max():.4g} Hz"
                if spread.min() != spread.max()
                else f"at {spread.min():.4g} Hz"
            )
            parts.append(f"forcing.{waveform.name} components {where}")
    if not parts:
        return None
    return (
        f"frequencies outside {low:g}-{high:g} Hz, ISO 10068:2012's range of validity: {'; '.join(parts)}. "
        f"The models ({', '.join(iso)}) run there, but are not validated"
    )


def implausible_values(grid: Grid, duration: float) -> tuple[str, ...]:
    """A line for each value of the study that hints at a unit mistake (see :class:`PlausibilityWarning`).

    >>> grid = Grid(["iso10068_2012_model1"], ["z"], [10.0, 30.0], [100.0], [5.0, 5000.0])
    >>> for line in implausible_values(grid, 0.1):
    ...     print(line)
    tool_mass: 5000 kg is above 50 kg, more than a hand-held tool weighs; a mass in grams is 1000 times too large
    duration: 0.1 s is under 3 periods of the lowest frequency, 10 Hz (0.3 s); a duration in milliseconds is 1000 times too small
    """
    lines = []
    heaviest = float(np.max(grid.tool_mass))
    if heaviest > MAX_PLAUSIBLE_TOOL_MASS:
        lines.append(
            f"tool_mass: {heaviest:g} kg is above {MAX_PLAUSIBLE_TOOL_MASS:g} kg, more than a hand-held tool weighs; "
            "a mass in grams is 1000 times too large"
        )
    lowest = float(np.min(grid.frequency))
    if all(w.sampled for w in grid.forcings):  # the frequency means nothing to them
        lowest = 0.0
    if lowest > 0 and duration * lowest < MIN_PLAUSIBLE_PERIODS:
        lines.append(
            f"duration: {duration:g} s is under {MIN_PLAUSIBLE_PERIODS} periods of the lowest frequency, "
            f"{lowest:g} Hz ({MIN_PLAUSIBLE_PERIODS / lowest:.3g} s); a duration in milliseconds is 1000 times too small"
        )
    return tuple(lines)


def check_models(models, directions, lib: ModelLibrary) -> None:
    """Every model is in ``lib`` and has every direction (ValueError naming ``models`` or ``directions``)."""
    for m in models:
        if m not in lib.models:
            raise InputError(
                f"models: unknown model {brief(m)}" + hint(m, lib.names(), f"known: {', '.join(lib.names())}")
            )
        for d in directions:
            if d not in DIRECTIONS:
                raise InputError(
                    f"directions: unknown direction {brief(d)}" + hint(d, DIRECTIONS, f"use {', '.join(DIRECTIONS)}")
                )
            lib.chain(m, d)


def check_gloves_fit(gloves: dict[str, Glove], models, directions, lib: ModelLibrary) -> None:
    """Every glove can be put into every chain: a ``split`` contact needs a tool point of two masses
    joined by two elements (InputError naming the glove's ``contact``)."""
    for name, glove in gloves.items():
        for m in models:
            for d in directions:
                try:
                    gloved(lib.chain(m, d), glove)
                except InputError as exc:
                    detail = str(exc).removeprefix("contact: ")
                    raise InputError(f"glove[{name!r}].contact: {detail}") from None


def resolve_targets(key, lib: ModelLibrary, models, directions, where: str = "parameters") -> tuple[Target, ...]:
    """The coefficients that a scale key names among the study's models and directions.

    ``COEF`` names that coefficient of every model and direction that has
    it, ``MODEL:COEF`` those of one model, ``MODEL:DIRECTION:COEF`` one.
    ValueError (``<where>.<key>: ...``) for a key of another form, an
    unknown model or direction, one the study does not have, or a
    coefficient that none of the chains named has.

    >>> lib = load_library()
    >>> [t.label() for t in resolve_targets("m4", lib, BUILTIN_MODELS, ("x", "z"))]
    ['iso10068_2012_model2:x:m4', 'iso10068_2012_model2:z:m4']
    >>> resolve_targets("iso10068_2012_model1:m4", lib, BUILTIN_MODELS, ("z",))
    Traceback (most recent call last):
    ...
    hte_sweep.errors.InputError: parameters.iso10068_2012_model1:m4: model iso10068_2012_model1 has no coefficient 'm4' (in z); it has m1, m2, k1, c1, k2, c2
    """
    at = f"{where}.{key}"
    if not isinstance(key, str):
        raise InputError(f"{where}: keys are COEF, MODEL:COEF or MODEL:DIRECTION:COEF, got {key!r}")
    parts = key.split(":")
    if len(parts) > 3 or not all(parts) or not NAME_PATTERN.fullmatch(parts[-1]):
        raise InputError(
            f"{at}: expected COEF, MODEL:COEF or MODEL:DIRECTION:COEF (a coefficient name as "
            "hte-sweep models lists them)"
        )
    coefficient, chosen_models, chosen_directions = parts[-1], list(models), list(directions)
    if len(parts) >= 2:
        model = parts[0]
        if model not in lib.models:
            raise InputError(
                f"{at}: unknown model {model!r}" + hint(model, lib.names(), f"known: {', '.join(lib.names())}")
            )
        if model not in models:
            raise InputError(
                f"{at}: model {model!r} is not one of the study's models"
                + hint(model, models, f"they are {', '.join(models)}")
            )
        chosen_models = [model]
    if len(parts) == 3:
        direction = parts[1]
        if direction not in DIRECTIONS:
            raise InputError(
                f"{at}: unknown direction {direction!r}" + hint(direction, DIRECTIONS, f"use {', '.join(DIRECTIONS)}")
            )
        if direction not in directions:
            raise InputError(
                f"{at}: direction {direction!r} is not one of the study's directions ({', '.join(directions)})"
            )
        chosen_directions = [direction]
    targets = []
    for m in chosen_models:
        for d in chosen_directions:
            for c in lib.chain(m, d).coefficients():
                if c.name == coefficient:
                    targets.append(Target(m, d, c.name, c.kind, c.value))
    if not targets:
        names = list(
            dict.fromkeys(
                c.name for m in chosen_models for d in chosen_directions for c in lib.chain(m, d).coefficients()
            )
        )
        owner = f"model {chosen_models[0]}" if len(parts) >= 2 else "no model of the study"
        owner_has = "has no" if len(parts) >= 2 else "has a"
        raise InputError(
            f"{at}: {owner} {owner_has} coefficient {coefficient!r} (in {', '.join(chosen_directions)})"
            + hint(coefficient, names, f"{'it has' if len(parts) >= 2 else 'they have'} {', '.join(names)}")
        )
    return tuple(targets)


def scale_axes(parameters, lib: ModelLibrary, models, directions) -> tuple[ScaleAxis, ...]:
    """The scale dims of ``parameters`` (key -> scale factors: a number or a list of distinct,
    finite, non-negative numbers; positive where the key names a mass), in the order given."""
    if parameters is None:
        return ()
    if not isinstance(parameters, dict):
        raise InputError(
            f"parameters: expected a mapping of keys (COEF, MODEL:COEF or MODEL:DIRECTION:COEF) "
            f"to scale factors, got {parameters!r}"
        )
    axes = []
    for key, values in parameters.items():
        targets = resolve_targets(key, lib, models, directions)
        if isinstance(values, (str, bool)) or (
            isinstance(values, (list, tuple)) and any(isinstance(v, (str, bool)) for v in values)
        ):
            raise InputError(f"parameters.{key}: expected scale factors (a number, a list or a range), got {values!r}")
        try:
            factors = axis_values(f"parameters.{key}", values, allow_zero=True)
        except (TypeError, ValueError) as exc:
            message = (
                str(exc)
                if str(exc).startswith("parameters.")
                else f"parameters.{key}: expected scale factors (a number, a list or a range), got {values!r}"
            )
            raise InputError(message) from None
        axes.append(ScaleAxis.cartesian(key, factors, targets))
    return tuple(axes)


def check_scales(axes) -> None:
    """Refuse a mass scaled by a factor that is not positive, a coefficient that two keys scale,
    two keys with one dim name, and more scale keys than :data:`MAX_SCALE_KEYS`."""
    owner: dict[tuple, str] = {}
    dims: dict[str, str] = {}
    where = {a.dim: ("sensitivity.parameters" if a.dim == SAMPLE_DIM else "parameters") for a in axes}
    n_keys = sum(len(a.keys) for a in axes)
    if n_keys > MAX_SCALE_KEYS:
        raise InputError(f"parameters: {n_keys} coefficients scaled; at most {MAX_SCALE_KEYS}")
    for axis in axes:
        for q, (key, targets) in enumerate(zip(axis.keys, axis.targets)):
            at = f"{where[axis.dim]}.{key}"
            if axis.dim != SAMPLE_DIM:
                dim = scale_dim(key)
                if dim in dims:
                    raise InputError(
                        f"{at}: its dim {dim} is that of {dims[dim]} as well; name one of them another way"
                    )
                dims[dim] = key
            masses = [t for t in targets if t.kind == "mass"]
            low = float(np.min(axis.factors[:, q])) if len(axis) else 1.0
            if masses and low <= 0:
                raise InputError(
                    f"{at}: scales a mass ({masses[0].label()}): its scale factors must be positive, got {low:g}"
                )
            for t in targets:
                name = (t.model, t.direction, t.coefficient)
                if name in owner:
                    raise InputError(
                        f"{at}: scales {t.label()}, which {owner[name]} scales already; a coefficient takes one key"
                    )
                owner[name] = at


def _keyed_by_component(exc: InputError, grid: Grid) -> InputError:
    """``exc`` refusing the highest forcing frequency under ``frequency``, named by the ratio or hz of
    the component that gives it when that, not the case's frequency, is out of the way."""
    if exc.key != "frequency":
        return exc
    found = [
        (float(c.frequency(float(f))), c, float(f))
        for w in grid.forcings
        for c in getattr(w, "components", ())
        for f in grid.frequency
    ]
    if not found:
        return exc
    _, c, f = max(found, key=lambda item: item[0])
    if c.hz is not None:
        return InputError(f"{c.frequency_key}: {exc.detail}")
    if c.ratio == 1 or abs(math.log10(c.ratio)) <= abs(math.log10(f / DEFAULT_FREQUENCY)):
        return exc
    return InputError(f"{c.frequency_key}: {c.ratio:g} x {f:g} Hz = {exc.detail}")


def _check_spectra(grid: Grid, method) -> None:
    """A method of random responses needs every force a stationary random one, of a spectrum."""
    for waveform in grid.forcings:
        if waveform.spectrum() is None:
            raise InputError(
                f"forcing.{waveform.name}: integrator {method.name} takes random forces (the random forcing kind); "
                f"{next(iter(waveform.definition()))} is none: use harmonic or a time-stepping integrator"
            )


def _check_periodic(grid: Grid, method) -> None:
    """A steady-state method needs every force periodic: components at multiples of one fundamental."""
    for waveform in grid.forcings:
        if waveform.sampled:
            alternative = "spectral (for random forces) or " if waveform.spectrum() is not None else ""
            raise InputError(
                f"forcing.{waveform.name}: a {next(iter(waveform.definition()))} force is not periodic; integrator "
                f"{method.name} needs a periodic force: use {alternative}a time-stepping integrator"
            )
        for f in grid.frequency:
            if waveform.harmonics(float(f)) is None:
                raise InputError(
                    f"forcing.{waveform.name}: its components have no common period at frequency {f:g} Hz "
                    f"(their frequencies are not whole multiples, at most {MAX_HARMONIC}, of one fundamental); "
                    f"integrator {method.name} needs a periodic force: use a time-stepping integrator"
                )


def _highest(grid: Grid):
    """The highest forcing frequency of every (forcing, frequency), and where the highest of all is."""
    table = np.array([np.atleast_1d(w.highest_frequency(grid.frequency)) for w in grid.forcings], dtype=float)
    w, f = np.unravel_index(int(np.argmax(table)), table.shape)
    waveform, fundamental = grid.forcings[w], float(grid.frequency[f])
    component_freqs = [float(c) for c, _ in waveform.steady_components(fundamental, 1.0)]
    k = int(np.argmax(component_freqs)) if component_freqs else 0
    where = f" (forcing {waveform.name}, component {k + 1})" if len(component_freqs) > 1 else ""
    if waveform.sampled:
        where = f" (forcing {waveform.name})"
    return table, float(table.max()), where


def plan_steps(study: Study) -> StepPlan:
    """The steps of every case, grid shape with the amplitude axis of length 1 (they do not depend on F0).

    With dt="auto" a time-stepping integrator runs a periodic force in
    whole periods (see :class:`StepPlan`); an explicit dt, a force that is
    not periodic and a steady-state method run the duration in equal steps.
    Eigenvalues and stability limits are computed once per system (model,
    direction, tool mass and the scale factors that apply to the chain). Refuses an explicit dt that gives fewer than
    the integrator's ``min_steps_per_period`` steps per period of
    the highest forcing frequency, or that lies outside the integrator's
    stability region.
    """
    grid, method, dt = study.grid, study.integrator, study.dt
    highest, top, where = _highest(grid)
    if dt != "auto" and isinstance(method, TimeStepping):
        per_period = 1.0 / (dt * top)
        fewest = method.min_steps_per_period
        if per_period < fewest * (1 - 1e-9):
            raise InputError(
                f"dt: {dt:g} s gives {per_period:.3g} steps per period at {top:g} Hz, the "
                f"highest frequency{where}; an explicit dt must give at least {fewest} for "
                f"{method.name} (dt <= {1 / (fewest * top):.4g} s)"
            )
    shape = list(grid.shape)
    shape[AMPLITUDE_AXIS] = 1
    steps, period_steps = np.empty(shape, dtype=np.int64), np.zeros(shape, dtype=np.int64)
    period, work = np.zeros(shape), np.empty(shape)
    # The common period of every (forcing, frequency); 0 where there is none or it is not used.
    # A settling time runs the whole duration in equal steps: the counted time starts after it.
    periodic = dt == "auto" and isinstance(method, TimeStepping) and study.settle == 0
    periods = np.zeros(highest.shape)
    if periodic:
        for w, waveform in enumerate(grid.forcings):
            for f, fundamental in enumerate(grid.frequency):
                found = waveform.harmonics(float(fundamental))
                periods[w, f] = 0.0 if found is None else 1.0 / found[0]
    whole = None  # more whole periods than MAX_STEPS: the steps of the first system are refused below
    if np.any(periods > 0) and study.duration / periods[periods > 0].min() <= MAX_STEPS:
        whole = whole_periods(study.duration, periods[periods > 0])
    n_fixed = len(grid.fixed_dims)
    names = [name for name, _ in grid.gloves] or [BARE_HAND]
    time_stepping = isinstance(method, TimeStepping)
    for i, model in enumerate(grid.models):
        for j, direction in enumerate(grid.directions):
            # The scale dims that change this chain (a steady-state method's steps depend on no system).
            varying = grid.scaled_dims(model, direction) if time_stepping else ()
            shape_varying = tuple(grid.shape[d] for d in varying)
            combos = list(np.ndindex(*shape_varying))
            rows = np.zeros((len(combos), len(grid.scale_keys)))
            if combos and varying:
                at_dim = np.unravel_index(np.arange(len(combos)), shape_varying)
                column = np.cumsum([0] + [len(a.keys) for a in grid.scales])
                for d, index in zip(varying, at_dim):
                    n_axis = d - n_fixed
                    rows[:, column[n_axis] : column[n_axis + 1]] = grid.scales[n_axis].factors[index]
            scales = {name: rows[:, c] for c, name in grid.applied_columns(model, direction)}
            # Where the results of the combinations go: the grid's scale dims, 1 where they do not apply.
            placed = [1] * len(grid.scales)
            for d in varying:
                placed[d - n_fixed] = grid.shape[d]
            for g, glove in enumerate(names):
                chain = study.chain(model, direction, glove)
                at_glove: tuple[int | slice, ...] = (g,) if grid.gloves else ()
                at_glove += (slice(None),) if grid.realisations.size else ()  # steps are alike in every record
                along = (1,) if grid.realisations.size else ()
                for k, tool_mass in enumerate(grid.tool_mass):
                    at: tuple[int | slice, ...] = (i, j, slice(None), slice(None), 0, k, *at_glove)
                    eigenvalues = None
                    if time_stepping:
                        eigenvalues = eigenvalues_stack(*assemble_stack(chain, float(tool_mass), scales, len(combos)))
                    results = _systems_steps(
                        study, chain, float(tool_mass), scales, eigenvalues, highest, periods, periodic, whole, glove
                    )
                    for target, values in zip((steps, period_steps, work), results):
                        # (combinations, forcing, frequency) -> (forcing, frequency, scale dims)
                        target[at] = np.moveaxis(values, 0, -1).reshape(highest.shape + along + tuple(placed))
                    m = np.moveaxis(results[1], 0, -1).reshape(highest.shape + along + tuple(placed))
                    period[at] = np.where(m > 0, periods.reshape(highest.shape + along + (1,) * len(placed)), 0.0)
    return StepPlan(steps, period_steps, period, work)


def _systems_steps(
    study: Study, chain, tool_mass: float, scales: dict, eigenvalues, highest, periods, periodic, whole, glove=BARE_HAND
):
    """(steps, steps per period, expected steps), each (systems, forcing, frequency), of the systems of
    ``chain`` with ``tool_mass`` and the factors of ``scales`` (name -> one per system), whose
    ``eigenvalues`` are a stack (None for a steady-state method: one system stands for all);
    ``whole`` is :func:`whole_periods` of the periods that are not 0; ``glove`` names the glove of
    ``chain``, whose bare hand has passed (it is planned first)."""
    method, dt = study.integrator, study.dt
    each: list = [None] if eigenvalues is None else list(eigenvalues)
    has = periods > 0
    with_glove = "" if glove == BARE_HAND else f", glove {glove}"

    def steps_of(c):
        try:
            return method.steps(each[c], highest, study.duration, dt)
        except StepCountError as exc:
            scaled = "".join(f", {name} x {float(f[c]):g}" for name, f in sorted(scales.items()))
            where = f"model {chain.model}, direction {chain.direction}, tool_mass {tool_mass:g} kg{scaled}: "
            # With a glove, the bare hand of this chain was planned without fault: the glove is.
            where = f"models: {where}" if glove == BARE_HAND else f"glove[{glove!r}]: in {where}"
            raise InputError(where + str(exc) if exc.stiff else str(exc)) from None

    if periodic and np.all(has):
        n = np.zeros((len(each),) + highest.shape, dtype=np.int64)  # every count comes from the periods below
    else:
        n = np.stack([steps_of(c) for c in range(len(each))])
    expected = n.astype(float)
    if dt != "auto" and study.check_stability and isinstance(method, TimeStepping):
        for c, ev in enumerate(each):
            limit = method.max_stable_dt(ev)
            if study.duration / n[c].min() > limit:
                scaled = "".join(f", {name} x {float(f[c]):g}" for name, f in sorted(scales.items()))
                raise InputError(
                    f"dt: {dt:g} s is outside the stability region of {method.name} for model "
                    f"{chain.model}, direction {chain.direction}, tool_mass {tool_mass:g} kg{scaled}{with_glove}; "
                    f"the largest stable dt is {limit:.4g} s"
                )
    m = np.zeros(n.shape, dtype=np.int64)
    if periodic and np.any(has):
        assert isinstance(method, TimeStepping)  # periodic: only a time-stepping method steps periods
        for c, ev in enumerate(each):
            with np.errstate(over="ignore", divide="ignore", invalid="ignore"):
                ideal = study.duration / method.auto_dt(ev, highest[has])
            if not np.all(ideal <= MAX_STEPS):
                steps_of(c)  # raises: names what takes too many steps
        m[:, has] = np.stack([method.period_steps(ev, highest[has], periods[has]) for ev in each])
        count, rest = whole
        last = np.where(rest > 0, m[:, has], 0)
        n[:, has] = count * m[:, has] + last
        expected[:, has] = n[:, has]
        if study.steady_state == "auto":
            settle = settling_periods(np.asarray(eigenvalues), periods[has])
            expected[:, has] = np.minimum(count, settle) * m[:, has] + last
    if study.settle and isinstance(method, TimeStepping):  # the settling steps, at the step of the duration
        expected += np.ceil(study.settle / (study.duration / np.maximum(n, 1)) - 1e-9)
    return n, m, expected


def settling_periods(eigenvalues: np.ndarray, period) -> np.ndarray:
    """The periods after which a system with ``eigenvalues`` is expected to be periodic to
    :data:`STEADY_TOLERANCE`: the slowest decay e^(-sigma t) reaches it (measured on the built-in
    systems: the per-period increments agree to 1e-10 at sigma t = 23 = ln 1e10), rounded up to a
    check; without decay, never (a very large number). ``eigenvalues`` may be a stack (systems,
    eigenvalues): then one row of periods per system."""
    stack = np.atleast_2d(eigenvalues)
    size = np.abs(stack)
    moving = size > 1e-9 * np.maximum(size.max(axis=1), 1.0)[:, None]
    slowest = np.where(moving, stack.real, -np.inf).max(axis=1)
    sigma = np.where(moving.any(axis=1), -slowest, 0.0)
    period = np.asarray(period, dtype=float)
    never = np.iinfo(np.int64).max // 4
    out = np.full((len(stack),) + period.shape, never, dtype=np.int64)
    decays = sigma > 0
    if np.any(decays):
        periods = np.ceil(np.log(1 / STEADY_TOLERANCE) / (sigma[decays].reshape((-1,) + (1,) * period.ndim) * period))
        out[decays] = (np.ceil(periods / CHECK_PERIODS) * CHECK_PERIODS).astype(np.int64)
    return out if np.ndim(eigenvalues) == 2 else out[0]
