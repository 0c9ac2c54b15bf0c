"""The article's two tables at one grid point of a results dataset.

Internal: not part of the public API (see :mod:`hte_sweep`).

For every waveform of the forcing and every pair of models (see
:func:`hte_sweep.analysis.ratios.model_pairs`): Table 1, the energies [J] of
inertia, dissipation and elasticity per model and direction, with the
energy input of each direction (the sum of the three kinds, column "sum of
kinds"; not the variable ``input_energy``, the integral of |F v|) and the
totals over directions; Table 2, D_K [%] per kind and direction, per
direction (sum of kinds) and of the total. Then, per waveform and model,
the vibration measures of the tool point (rms and W_h-weighted
acceleration a_hw, absorbed power) per direction and the daily exposure
(a_hv, A(8) for the hours of exposure a day, the hours to the action and
limit values; see :func:`hte_sweep.exposure`). With several waveforms, a
last table compares D_K of the energy input across them. :func:`render` gives
text, markdown, csv or json; :func:`render_html` one self-contained HTML
page with the study's definition, the tables, the figures (embedded PNG),
the failures and the provenance.

>>> import hte_sweep
>>> ds = hte_sweep.simulate(integrator="harmonic")
>>> report = build_report(ds)
>>> round(report.dk[0].values.sel(forcing="sine", direction="total", kind="all").item(), 2)
146.85
>>> print(render(report, "text").split("Table 2.")[1].splitlines()[5])
total            98.42           146.31          346.25            146.85
>>> round(report.exposure.vibration_total_value.sel(forcing="sine", model="iso10068_2012_model2").item(), 3)
24.732
"""

from __future__ import annotations

import csv
import io
import json
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import xarray as xr

from hte_sweep.analysis.ensemble import DEFAULT_CONFIDENCE, ensemble, mean_and_half_width
from hte_sweep.analysis.exposure import ACTION_VALUE, EXPOSURE_VARIABLES, LIMIT_VALUE, REFERENCE_HOURS, exposure
from hte_sweep.analysis.ratios import (
    ALL_KINDS,
    INPUT_ENERGY_TEXT,
    SUM_OF_KINDS,
    SUM_OF_KINDS_SHORT,
    TOTAL_DIRECTION,
    Coordinate,
    default_point,
    dk,
    energy_with_sums,
    format_values,
    match_point,
    model_labels,
    model_pairs,
    point_dims,
    point_label,
    status_notes,
    units,
)
from hte_sweep.errors import InputError, hint
from hte_sweep.outputs.tables import label_columns, text_table
from hte_sweep.results.measures import MEASURES
from hte_sweep.results.variables import STATUS_NOT_COMPUTED, VARIABLES
from hte_sweep.study.cases import REALISATION_DIM, on_grid_dims
from hte_sweep.study.checks import check_hours
from hte_sweep.study.gloves import GLOVE_DIM
from hte_sweep.study.models import DIRECTIONS

FORMATS = ("text", "markdown", "csv", "json", "html")

# Table column and row labels; "sum of kinds" is the article's "energy input" (kind "all").
KIND_LABELS = {
    "inertia": "inertia",
    "dissipation": "dissipation",
    "elasticity": "elasticity",
    ALL_KINDS: SUM_OF_KINDS_SHORT,
}
FOOTNOTE = (
    f"{SUM_OF_KINDS_SHORT} = inertia + dissipation + elasticity, the energy input (kind 'all'; not "
    f"the variable input_energy, the {INPUT_ENERGY_TEXT}); total = sum over the directions"
)
MEASURES_FOOTNOTE = (
    "a_rms, a_hw: rms and ISO 5349-1 W_h-weighted rms acceleration of the tool point; "
    "absorbed power: mean power dissipated in all the dampers (not dissipation / T); "
    "all from the periodic steady state"
)
MEASURE_LABELS = {
    "tool_acceleration_rms": "a_rms [m/s^2]",
    "weighted_acceleration": "a_hw [m/s^2]",
    "absorbed_power": "absorbed power [W]",
}
EXPOSURE_LABELS = {
    "vibration_total_value": "a_hv [m/s^2]",
    "daily_exposure": "A(8) [m/s^2]",
    "hours_to_action_value": f"time to {ACTION_VALUE:g} m/s^2",
    "hours_to_limit_value": f"time to {LIMIT_VALUE:g} m/s^2",
}
POINT_NOTE = "tables at the grid point nearest"  # the start of the note of a grid point chosen by default
EXPOSURE_UNITS = {
    "vibration_total_value": "m/s^2",
    "daily_exposure": "m/s^2",
    "hours_to_action_value": "h",
    "hours_to_limit_value": "h",
}


@dataclass
class PairDK:
    """D_K [%] of one pair of models at the report's grid point, dims (forcing, direction, kind)."""

    numerator: str
    denominator: str
    values: xr.DataArray


@dataclass
class Report:
    """Numbers of a report, computed; ``energy`` has dims (forcing, model, direction, kind) [J]."""

    source: str
    point: dict[str, Coordinate]
    attrs: dict
    energy: xr.DataArray
    dk: list[PairDK] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)
    waveforms: dict[str, str] = field(default_factory=dict)  # forcing name -> its definition in words
    measures: xr.Dataset | None = None  # MEASURES, dims (forcing, model, direction); None: not in the store
    exposure: xr.Dataset | None = None  # EXPOSURE_VARIABLES, dims (forcing, model); None: not computable
    hours: float = REFERENCE_HOURS  # daily exposure time of ``exposure`` [h]
    failures: list[str] = field(default_factory=list)  # the cases not computed or failed (also in notes)
    # Under random forces: the half-width of the 95 % confidence interval of each energy (dims of
    # ``energy``, whose values are then ensemble means), and the realisations they are over.
    energy_ci: xr.DataArray | None = None
    realisations: int = 0

    @property
    def forcings(self) -> list[str]:
        return [str(f) for f in self.energy.forcing.values]

    def waveform(self, forcing: str) -> Report:
        """The report of one waveform (dims without ``forcing``)."""
        return Report(
            self.source,
            self.point,
            self.attrs,
            self.energy.sel(forcing=forcing),
            [PairDK(p.numerator, p.denominator, p.values.sel(forcing=forcing)) for p in self.dk],
            self.notes,
            self.waveforms,
            None if self.measures is None else self.measures.sel(forcing=forcing),
            None if self.exposure is None else self.exposure.sel(forcing=forcing),
            self.hours,
            self.failures,
            None if self.energy_ci is None else self.energy_ci.sel(forcing=forcing),
            self.realisations,
        )


@on_grid_dims
def build_report(ds: xr.Dataset, source: str = "", hours: float = REFERENCE_HOURS, **at: Coordinate) -> Report:
    """Compute the report's numbers at the grid point ``at``, a dim it leaves open at the grid's value
    nearest the article's 30 Hz, 200 N, 5 kg (as ``plot`` picks it,
    :func:`~hte_sweep.analysis.ratios.default_point`, with a note saying so), the daily exposure for
    ``hours`` of exposure a day.

    Only that grid point of the energies and measures is read from a lazy dataset.
    """
    hours = check_hours(hours)
    point, defaulted = default_point(ds, **at)
    at_point = ds.sel(point)
    energy = energy_with_sums(at_point)
    energy_ci, realisations = None, 0
    if REALISATION_DIM in at_point.dims:  # random forces: the ensemble means and their intervals
        realisations = at_point.sizes[REALISATION_DIM]
        energy, energy_ci, _ = mean_and_half_width(energy.compute())
        energy_ci = energy_ci.transpose("forcing", "model", "direction", "kind")
    energy = energy.transpose("forcing", "model", "direction", "kind").compute()
    pairs = [
        PairDK(num, den, dk(at_point, num, den).transpose("forcing", "direction", "kind").compute())
        for num, den in model_pairs(ds)
    ]
    failures = status_notes(ds)
    notes = list(failures)
    if defaulted:
        bare = "; the bare hand" if GLOVE_DIM in ds.dims else ""
        notes.append(
            f"{POINT_NOTE} the article's (30 Hz, 200 N, 5 kg{bare}): "
            f"{point_label({d: point[d] for d in defaulted})}; choose another with --at"
        )
    if not pairs:
        notes.append("D_K needs two models; the store has one")
    attrs = {key: ds.attrs[key] for key in ("integrator", "duration") if key in ds.attrs}
    waveforms = waveform_texts(ds)
    if realisations:
        notes.append(
            f"random forces: every value is the mean over {realisations} realisations, energies "
            f"+- the half-width of their {DEFAULT_CONFIDENCE:.0%} Student-t confidence interval; D_K of the means "
            "(choose one realisation with --at realisation=N)"
        )
        at_point = ensemble(at_point)
    measures, exposures = _measures(at_point, hours, notes)
    return Report(
        source,
        point,
        attrs,
        energy,
        pairs,
        notes,
        waveforms,
        measures,
        exposures,
        hours,
        failures,
        energy_ci,
        realisations,
    )


def _measures(at_point: xr.Dataset, hours: float, notes: list[str]):
    """The vibration measures and the daily exposure at one grid point, or None (with a note why)."""
    missing = [name for name in MEASURES if name not in at_point.data_vars]
    if missing:
        notes.append(
            f"vibration measures skipped: the store has no {', '.join(missing)} (written before hte-sweep had them)"
        )
        return None, None
    values = at_point[list(MEASURES)]
    if "status" in at_point:
        # They do not depend on the integration: only a case not computed yet has none.
        values = values.where(at_point["status"] != STATUS_NOT_COMPUTED)
    values = values.transpose("forcing", "model", "direction").compute()
    directions = [str(d) for d in values.direction.values]
    if not all(d in directions for d in DIRECTIONS):
        notes.append(
            f"a_hv and A(8) skipped: they need the directions x, y and z; the store has {', '.join(directions)}"
        )
        return values, None
    return values, exposure(values, hours).transpose("forcing", "model").compute()


@on_grid_dims
def waveform_texts(ds: xr.Dataset) -> dict[str, str]:
    """Each waveform of ``ds`` in words, from the dataset's ``forcing_components`` attribute.

    >>> import hte_sweep
    >>> waveform_texts(hte_sweep.simulate(directions="z", integrator="harmonic"))
    {'sine': 'F0 sin(2 pi f t)'}
    """
    definitions = json.loads(ds.attrs.get("forcing_components", "{}"))
    texts = {}
    for name in (str(f) for f in ds.indexes["forcing"]):
        definition = definitions.get(name, {})
        if "random" in definition or "recording" in definition:
            texts[name] = sampled_text(definition)
            continue
        components = definition.get("components")
        if not components:
            texts[name] = "(definition not recorded)"
            continue
        terms = []
        for c in components:
            freq = f"{c['ratio']:g} f" if "ratio" in c else f"{c['hz']:g} Hz"
            freq = "f" if freq == "1 f" else freq
            amp = "" if c["amplitude"] == 1 else f"{c['amplitude']:g} "
            phase = f" + {c['phase']:g} deg" if c["phase"] else ""
            terms.append(f"{amp}sin(2 pi {freq} t{phase})")
        texts[name] = "F0 " + (terms[0] if len(terms) == 1 else "(" + " + ".join(terms) + ")")
    return texts


def sampled_text(definition: dict) -> str:
    """A random or recorded force's definition in words.

    >>> sampled_text({"random": {"band": [25, 200], "realisations": 16, "seed": 1}})
    'Gaussian random force, flat 25-200 Hz, rms 0.707107 F0, 16 realisations of seed 1'
    >>> sampled_text({"recording": {"file": "/data/drill.csv", "sha256": "ab"}})
    'F0 times the recording drill.csv'
    """
    if "recording" in definition:
        return f"F0 times the recording {Path(definition['recording']['file']).name}"
    spec = definition["random"]
    if "band" in spec:
        shape = f"flat {spec['band'][0]:g}-{spec['band'][1]:g} Hz"
    elif "third_octaves" in spec:
        centres = [float(c) for c in spec["third_octaves"]]
        shape = f"1/3-octave bands {min(centres):g}-{max(centres):g} Hz"
    else:
        hz = spec["spectrum"]["hz"]
        shape = f"PSD of {len(hz)} points over {hz[0]:g}-{hz[-1]:g} Hz"
    count = spec.get("realisations", 1)
    return (
        f"Gaussian random force, {shape}, rms {spec.get('rms', 1 / math.sqrt(2)):g} F0, "
        f"{count} realisation{'s' if count != 1 else ''} of seed {spec.get('seed', 0)}"
    )


@on_grid_dims
def report(ds: xr.Dataset, format: str = "text", hours: float = REFERENCE_HOURS, **at: Coordinate) -> str:
    """The report of ``hte-sweep report`` for a results dataset (from ``simulate`` or a store) at one grid
    point, as text, markdown, csv, json or one self-contained HTML page.

    ``at`` picks the grid point as ``report`` and ``plot`` do (a dim left open takes the value nearest the
    article's 30 Hz, 200 N, 5 kg, with a note);
    ``hours`` is the daily exposure time of A(8).

    >>> import hte_sweep
    >>> ds = hte_sweep.simulate(integrator="harmonic")
    >>> print(hte_sweep.report(ds, "markdown").splitlines()[1])
    - **Grid point:** frequency = 30 Hz, amplitude = 200 N, tool_mass = 5 kg
    """
    if format not in FORMATS:
        raise InputError(f"format: unknown {format!r}" + hint(format, FORMATS, f"choose one of {', '.join(FORMATS)}"))
    source = str(ds.encoding.get("source", "")) or "a dataset in memory"
    numbers = build_report(ds, source, hours=hours, **match_point(ds, **at))
    return render_html(numbers, ds) if format == "html" else render(numbers, format)


def render(report: Report, output_format: str = "text") -> str:
    """The report as text, markdown, csv or json (html: :func:`render_html`, which needs the dataset)."""
    renderers = {"text": _render_text, "markdown": _render_markdown, "csv": _render_csv, "json": _render_json}
    if output_format == "html":
        raise ValueError("render: html needs the dataset; use render_html(report, ds)")
    if output_format not in renderers:
        raise InputError(
            f"format: unknown {output_format!r}" + hint(output_format, FORMATS, f"choose one of {', '.join(FORMATS)}")
        )
    return renderers[output_format](report)


def _decimals(values: np.ndarray, significant: int = 6) -> int:
    """Decimals of a table: two, or more so that its largest value has ``significant`` digits."""
    finite = np.abs(values[np.isfinite(values)])
    largest = finite.max() if finite.size else 0.0
    if largest == 0:
        return 2
    return max(2, significant - 1 - math.floor(math.log10(largest)))


def _number(value: float, decimals: int) -> str:
    return f"{value:.{decimals}f}" if math.isfinite(value) else "n/a"


def exposure_time(hours: float) -> str:
    """A daily exposure time as people write it: seconds, minutes, or hours and minutes.

    An infinite time reads "never" (an exposure value that a zero force never reaches).

    >>> [exposure_time(h) for h in (0.004, 0.08782, 1.5, 22.2222, 23.999, 310.4, math.inf, math.nan)]
    ['14 s', '5 min', '1 h 30 min', '22 h 13 min', '24 h 00 min', '310 h', 'never', 'n/a']
    """
    if hours == math.inf:
        return "never"
    if not math.isfinite(hours):
        return "n/a"
    if hours < 1 / 60:
        return f"{hours * 3600:.0f} s"
    if hours < 1:
        return f"{hours * 60:.0f} min"
    if hours < 100:
        whole, minutes = divmod(round(hours * 60), 60)
        return f"{whole} h {minutes:02d} min"
    return f"{hours:.0f} h"


def _columns(columns: list[np.ndarray], times: tuple[int, ...] = ()) -> list[list[str]]:
    """Rows of cells from columns of numbers, each column with its own decimals (:func:`_decimals`);
    the columns of ``times`` are hours, written as :func:`exposure_time` writes them."""
    texts = []
    for c, values in enumerate(columns):
        if c in times:
            texts.append([exposure_time(float(v)) for v in values])
        else:
            decimals = _decimals(np.asarray(values, dtype=float), 6)
            texts.append([_number(v, decimals) for v in values])
    return [list(row) for row in zip(*texts)]


def _table_models(report: Report) -> list[list[str]]:
    """Models shown in each Table 1: those of each pair, or the one model."""
    if report.dk:
        return [[p.denominator, p.numerator] for p in report.dk]
    return [[str(m) for m in report.energy.model.values]]


def _energy_rows(report: Report, models: list[str]) -> tuple[list[str], list[list[str]]]:
    energy = report.energy.sel(model=models)
    decimals = _decimals(energy.values)
    header = ["model", "direction"] + [f"{KIND_LABELS[k]} [J]" for k in energy.kind.values]

    def cells(model, direction):
        values = energy.sel(model=model, direction=direction).values
        if report.energy_ci is None:
            return [_number(v, decimals) for v in values]
        half = report.energy_ci.sel(model=model, direction=direction).values
        return [f"{_number(v, decimals)} +- {_number(h, decimals)}" for v, h in zip(values, half)]

    rows = [[model, direction] + cells(model, direction) for model in models for direction in energy.direction.values]
    return header, rows


def _dk_rows(pair: PairDK) -> tuple[list[str], list[list[str]]]:
    header = ["direction"] + [f"{KIND_LABELS[k]} [%]" for k in pair.values.kind.values]
    rows = [
        [direction] + [_number(v, 2) for v in pair.values.sel(direction=direction).values]
        for direction in pair.values.direction.values
    ]
    return header, rows


def _dk_title(pair: PairDK) -> str:
    return f"D_K = E({pair.numerator}) / E({pair.denominator}) * 100 [%]"


def _sections(report: Report):
    """(title, header, rows) of every table in order: per waveform, then their comparison."""
    several = len(report.forcings) > 1
    for forcing in report.forcings:
        one = report.waveform(forcing)
        suffix = f" (forcing {forcing})" if several else ""
        for i, models in enumerate(_table_models(one)):
            mean = (
                f", mean of {report.realisations} realisations +- {DEFAULT_CONFIDENCE:.0%} interval"
                if report.realisations
                else ""
            )
            yield (f"Table 1. Energy [J]{mean}: {' and '.join(models)}{suffix}", *_energy_rows(one, models))
            if one.dk:
                yield (f"Table 2. {_dk_title(one.dk[i])}{suffix}", *_dk_rows(one.dk[i]))
        if one.measures is not None:
            yield (f"Vibration measures of the tool point (ISO 5349-1){suffix}", *_measure_rows(one))
        if one.exposure is not None:
            yield (
                f"Daily exposure for {report.hours:g} h a day (a_hv: x, y and z at once){suffix}",
                *_exposure_rows(one),
            )
    if several:
        for pair in report.dk:
            yield (f"Table 3. {_dk_title(pair)}, {SUM_OF_KINDS} per waveform", *_waveform_rows(pair))


def _measure_rows(report: Report) -> tuple[list[str], list[list[str]]]:
    """Per model and direction of one waveform: a_rms, a_hw and the absorbed power."""
    m = report.measures
    assert m is not None  # only a report with measures has these rows
    labels = [(str(model), str(direction)) for model in m.model.values for direction in m.direction.values]
    columns = [np.array([m[name].sel(model=a, direction=b).item() for a, b in labels]) for name in MEASURES]
    header = ["model", "direction"] + [MEASURE_LABELS[name] for name in MEASURES]
    return header, [list(label) + row for label, row in zip(labels, _columns(columns))]


def _exposure_rows(report: Report) -> tuple[list[str], list[list[str]]]:
    """Per model of one waveform: a_hv, A(8) and the hours to the action and limit values."""
    e = report.exposure
    assert e is not None  # only a report with an exposure has these rows
    models = [str(model) for model in e.model.values]
    columns = [np.array([e[name].sel(model=model).item() for model in models]) for name in EXPOSURE_VARIABLES]
    header = ["model"] + [EXPOSURE_LABELS[name] for name in EXPOSURE_VARIABLES]
    return header, [[model] + row for model, row in zip(models, _columns(columns, times=(2, 3)))]


def _waveform_rows(pair: PairDK) -> tuple[list[str], list[list[str]]]:
    values = pair.values.sel(kind=ALL_KINDS)
    header = ["forcing"] + [f"{d} [%]" for d in values.direction.values]
    rows = [[str(f)] + [_number(v, 2) for v in values.sel(forcing=f).values] for f in values.forcing.values]
    return header, rows


def _run_lines(report: Report) -> list[tuple[str, str]]:
    """(label, text) lines that head a report: the store, its run and the grid point."""
    run = ", ".join(
        f"{k} {v:g} s" if k == "duration" and isinstance(v, (int, float)) else f"{k} {v}"
        for k, v in report.attrs.items()
    )
    return [
        ("Store", report.source + (f" ({run})" if run else "")),
        ("Grid point", point_label(report.point)),
        ("Forcing", "; ".join(f"{name} = {text}" for name, text in report.waveforms.items())),
    ]


def _render_text(report: Report) -> str:
    out = [f"{label}: {text}" for label, text in _run_lines(report)]
    out += [f"Note: {note}" for note in report.notes]
    for title, header, rows in _sections(report):
        out += ["", title] + text_table(header, rows)
    return "\n".join(out + ["", *_footnotes(report)]) + "\n"


def _footnotes(report: Report) -> list[str]:
    return [FOOTNOTE] + ([MEASURES_FOOTNOTE] if report.measures is not None else [])


def _render_markdown(report: Report) -> str:
    out = [f"- **{label}:** {text}" for label, text in _run_lines(report)]
    out += [f"- **Note:** {note}" for note in report.notes]
    for title, header, rows in _sections(report):
        n_labels = label_columns(header)
        out += [
            "",
            f"### {title}",
            "",
            "| " + " | ".join(header) + " |",
            "|" + "|".join(":---" if c < n_labels else "---:" for c in range(len(header))) + "|",
        ]
        out += ["| " + " | ".join(r) + " |" for r in rows]
    return "\n".join(out + ["", *_footnotes(report)]) + "\n"


def _csv_value(value: float) -> str:
    if value == math.inf:
        return "inf"  # the hours to an exposure value that a zero force never reaches
    return repr(float(value)) if math.isfinite(value) else ""


def _render_csv(report: Report) -> str:
    """Tidy rows: energies of every model once, then D_K of every pair."""
    buffer = io.StringIO()
    writer = csv.writer(buffer, lineterminator="\n")
    point_columns = [value if isinstance(value, str) else f"{value:g}" for value in report.point.values()]
    writer.writerow(["table", "forcing", "model", "denominator", "direction", "kind", "value", "units", *report.point])
    energy = report.energy
    for forcing in report.forcings:
        for model in energy.model.values:
            for direction in energy.direction.values:
                for kind in energy.kind.values:
                    value = energy.sel(forcing=forcing, model=model, direction=direction, kind=kind).item()
                    writer.writerow(
                        ["energy", forcing, model, "", direction, kind, _csv_value(value), "J", *point_columns]
                    )
    for forcing in report.forcings:
        for pair in report.dk:
            for direction in pair.values.direction.values:
                for kind in pair.values.kind.values:
                    value = pair.values.sel(forcing=forcing, direction=direction, kind=kind).item()
                    writer.writerow(
                        [
                            "dk",
                            forcing,
                            pair.numerator,
                            pair.denominator,
                            direction,
                            kind,
                            _csv_value(value),
                            "%",
                            *point_columns,
                        ]
                    )
    for forcing in report.forcings:
        if report.measures is not None:
            m = report.measures.sel(forcing=forcing)
            for model in m.model.values:
                for direction in m.direction.values:
                    for name in MEASURES:
                        value = m[name].sel(model=model, direction=direction).item()
                        writer.writerow(
                            [
                                "measures",
                                forcing,
                                model,
                                "",
                                direction,
                                name,
                                _csv_value(value),
                                VARIABLES[name].units,
                                *point_columns,
                            ]
                        )
        if report.exposure is not None:
            e = report.exposure.sel(forcing=forcing)
            for model in e.model.values:
                writer.writerow(
                    ["exposure", forcing, model, "", "", "exposure_hours", repr(report.hours), "h", *point_columns]
                )
                for name in EXPOSURE_VARIABLES:
                    value = e[name].sel(model=model).item()
                    writer.writerow(
                        [
                            "exposure",
                            forcing,
                            model,
                            "",
                            "",
                            name,
                            _csv_value(value),
                            EXPOSURE_UNITS[name],
                            *point_columns,
                        ]
                    )
    return buffer.getvalue()


def _nested(values: xr.DataArray) -> dict:
    """{direction: {kind: value or None}} of a (direction, kind) array."""
    return {
        str(d): {
            str(k): (v if math.isfinite(v) else None)
            for k, v in zip(values.kind.values, values.sel(direction=d).values.tolist())
        }
        for d in values.direction.values
    }


def _json_value(value: float):
    return value if math.isfinite(value) else None


def _json_measures(report: Report):
    """{forcing: {model: {direction: {measure: value}}}}, or None without measures."""
    if report.measures is None:
        return None
    m = report.measures
    return {
        f: {
            str(model): {
                str(d): {
                    name: _json_value(m[name].sel(forcing=f, model=model, direction=d).item()) for name in MEASURES
                }
                for d in m.direction.values
            }
            for model in m.model.values
        }
        for f in report.forcings
    }


def _json_exposure(report: Report):
    """The exposure's hours and values {forcing: {model: {quantity: value}}}, or None."""
    if report.exposure is None:
        return None
    e = report.exposure
    return {
        "hours": report.hours,
        "action_value": ACTION_VALUE,
        "limit_value": LIMIT_VALUE,
        "values": {
            f: {
                str(model): {
                    name: _json_value(e[name].sel(forcing=f, model=model).item()) for name in EXPOSURE_VARIABLES
                }
                for model in e.model.values
            }
            for f in report.forcings
        },
    }


def _render_json(report: Report) -> str:
    document = {
        "store": report.source,
        **report.attrs,
        "grid_point": report.point,
        "units": {
            **{d: units(d) or "1" for d in report.point},
            "energy": "J",
            "dk": "%",
            **{name: VARIABLES[name].units for name in MEASURES},
            **EXPOSURE_UNITS,
        },
        "kinds": {
            ALL_KINDS: f"inertia + dissipation + elasticity: the {SUM_OF_KINDS} (not input_energy, "
            f"the {INPUT_ENERGY_TEXT})"
        },
        "directions": {TOTAL_DIRECTION: "sum over the directions"},
        "forcing": report.forcings,
        "energy": {
            f: {str(m): _nested(report.energy.sel(forcing=f, model=m)) for m in report.energy.model.values}
            for f in report.forcings
        },
        "dk": [
            {
                "forcing": f,
                "numerator": p.numerator,
                "denominator": p.denominator,
                "values": _nested(p.values.sel(forcing=f)),
            }
            for f in report.forcings
            for p in report.dk
        ],
        "measures": _json_measures(report),
        "exposure": _json_exposure(report),
        "notes": report.notes,
    }
    return json.dumps(document, indent=2) + "\n"


# -------------------------------------------------------------------------------------------------- html

# One sentence per figure, by the start of its file name (README, "Analysis").
FIGURE_CAPTIONS = {
    "dk_by_kind": "The article's Figure 3: D_K per kind of energy and direction at the report's grid point, "
    "bars from zero (a broken value axis where one bar dwarfs the rest).",
    "dk_input": "The article's Figure 4: D_K of the energy input (the sum of the three kinds) per direction "
    "and of the total at the report's grid point.",
    "dk_vs_frequency": "D_K versus frequency, a row per kind and a column per direction, a line per tool mass "
    "(or per waveform); the panels of a row share their scale.",
    "dk_vs_tool_mass": "D_K versus tool mass, the same panels, a line for each of a few frequencies (or per waveform).",
    "dk_map": "D_K over frequency and tool mass, coloured on a logarithmic scale: red where the numerator "
    "model takes more energy, blue where less, white and the black line at 100 %.",
    "energy_vs_frequency": "The energies of both models versus frequency at the report's tool mass and "
    "amplitude, a row per kind and a column per direction.",
    "measures_vs_frequency": "ISO 5349-1 weighted acceleration a_hw (dashed: unweighted) and absorbed power "
    "versus frequency, a line per model; the last column for x, y and z at once.",
}
HTML_DPI = 110
HTML_STYLE = """
body { font-family: system-ui, -apple-system, "Segoe UI", Roboto, sans-serif; color: #1a1a1a;
       max-width: 1240px; margin: 0 auto; padding: 1.5em; line-height: 1.4; background: #fff; }
h1 { font-size: 1.6em; margin-bottom: 0.2em; }
h2 { border-bottom: 1px solid #ccc; padding-bottom: 0.2em; margin-top: 2em; }
h3 { font-size: 1.05em; margin: 1.4em 0 0.4em; }
table { border-collapse: collapse; margin: 0.4em 0 1em; font-size: 0.92em; }
th, td { border: 1px solid #d0d0d0; padding: 0.25em 0.6em; }
th { background: #f2f2f2; text-align: left; }
td.num { text-align: right; font-variant-numeric: tabular-nums; }
pre { background: #f6f6f6; border: 1px solid #ddd; padding: 0.8em; overflow-x: auto; font-size: 0.88em; }
figure { margin: 1.5em 0; }
figure img { width: 100%; height: auto; border: 1px solid #e4e4e4; }
figcaption { font-size: 0.92em; color: #333; margin-top: 0.3em; }
.meta, .footnote { color: #555; font-size: 0.9em; }
.ok { color: #1b6e1b; } .warn { color: #a33; }
nav ol { columns: 2; }
.summary { background: #f7f9fc; border: 1px solid #d5dde8; padding: 0.6em 1.2em; }
@media print {
  body { max-width: none; padding: 0; font-size: 10pt; }
  nav { display: none; }
  h2, h3 { break-after: avoid; page-break-after: avoid; }
  table, figure, .summary { break-inside: avoid; page-break-inside: avoid; }
  figure img { max-height: 23cm; width: auto; max-width: 100%; }
}
"""


def html_text(text) -> str:
    """``text`` escaped for HTML."""
    import html

    return html.escape(str(text), quote=True)


def html_table(header: list[str], rows: list[list[str]]) -> str:
    """A table: label columns (:func:`~hte_sweep.outputs.tables.label_columns`) left, numbers right."""
    n_labels = label_columns(header)
    head = "".join(f"<th>{html_text(h)}</th>" for h in header)
    body = "".join(
        "<tr>"
        + "".join(
            f"<td>{html_text(c)}</td>" if i < n_labels else f'<td class="num">{html_text(c)}</td>'
            for i, c in enumerate(row)
        )
        + "</tr>"
        for row in rows
    )
    return f"<table><thead><tr>{head}</tr></thead><tbody>{body}</tbody></table>"


def _definition_html(ds: xr.Dataset, report: Report) -> str:
    """The study as defined: the config that made the store, or (a ``simulate`` result) the grid."""
    labels = model_labels(ds)
    parts = []
    if ds.attrs.get("config_text"):
        name = ds.attrs.get("config_name", "")
        parts.append(
            f"<p>The store was made by <code>hte-sweep run</code> from the config "
            f"<code>{html_text(name)}</code>:</p><pre>{html_text(ds.attrs['config_text'].rstrip())}</pre>"
        )
    else:
        parts.append(
            "<p>The dataset was computed by <code>hte_sweep.simulate</code> on this grid (the full "
            "Cartesian product):</p>"
        )
    rows = [
        ["model", ", ".join(f"{m} ({labels[m]})" for m in labels), ""],
        ["direction", ", ".join(str(d) for d in ds.indexes["direction"]), ""],
    ]
    rows += [[dim, format_values(ds.indexes[dim], limit=40), units(dim)] for dim in point_dims(ds)]
    rows.append(["forcing", "; ".join(f"{name} = {text}" for name, text in report.waveforms.items()), ""])
    for key, label in (
        ("duration", "duration [s]"),
        ("integrator", "integrator"),
        ("dt_setting", "dt"),
        ("steady_state", "steady_state"),
    ):
        if key in ds.attrs:
            value = ds.attrs[key]
            rows.append([label, f"{value:g}" if isinstance(value, float) else str(value), ""])
    n_cases = int(np.prod([ds.sizes[d] for d in ("model", "direction", "forcing", *point_dims(ds))]))
    parts.append(html_table(["grid", "values", "units"], rows))
    parts.append(f"<p>{n_cases:,} cases.</p>")
    return "\n".join(parts)


def summary_lines(report: Report) -> list[str]:
    """The findings of a report in a few sentences: the largest D_K of each pair and where, the
    direction that takes the most energy in each model, and each model's daily exposure against the
    EU action and limit values."""
    lines = []
    for pair in report.dk:
        values = pair.values.sel(direction=[d for d in pair.values.direction.values if d != "total"])
        for forcing in values.forcing.values:
            one = values.sel(forcing=forcing)
            if not np.isfinite(one.values).any():
                continue
            at = np.unravel_index(int(np.nanargmax(one.values)), one.shape)
            point = {d: str(one[d].values[i]) for d, i in zip(one.dims, at)}
            of = f" under {forcing}" if len(values.forcing) > 1 else ""
            lines.append(
                f"The largest D_K of {pair.numerator} over {pair.denominator}{of}: "
                f"{float(one.values[at]):.4g} %, {KIND_LABELS.get(point['kind'], point['kind'])} in {point['direction']}."
            )
    energy = report.energy.sel(kind=ALL_KINDS)
    for forcing in energy.forcing.values:
        for model in energy.model.values:
            per = energy.sel(forcing=forcing, model=model)
            per = per.sel(direction=[d for d in per.direction.values if d != "total"])
            if len(per.direction) < 2 or not np.isfinite(per.values).any():
                continue
            top = int(np.nanargmax(per.values))
            share = float(per.values[top] / np.nansum(per.values))
            of = f" under {forcing}" if len(energy.forcing) > 1 else ""
            lines.append(
                f"{model}{of} takes most energy in {per.direction.values[top]}: {share:.0%} of its energy input."
            )
    if report.exposure is not None:
        for forcing in report.exposure.forcing.values:
            for model in report.exposure.model.values:
                a8 = float(report.exposure["daily_exposure"].sel(forcing=forcing, model=model))
                if not np.isfinite(a8):
                    continue
                verdict = (
                    f"above the EU limit value of {LIMIT_VALUE:g} m/s^2"
                    if a8 > LIMIT_VALUE
                    else f"above the action value of {ACTION_VALUE:g} m/s^2, below the limit value"
                    if a8 > ACTION_VALUE
                    else f"below the EU action value of {ACTION_VALUE:g} m/s^2"
                )
                of = f" under {forcing}" if len(report.exposure.forcing) > 1 else ""
                lines.append(f"A({report.hours:g} h a day) of {model}{of}: {a8:.3g} m/s^2, {verdict}.")
    return lines


def _summary_html(report: Report) -> str:
    lines = summary_lines(report) or ["Nothing to summarise: no case at this grid point is computed."]
    return '<div class="summary"><ul>' + "".join(f"<li>{html_text(line)}</li>" for line in lines) + "</ul></div>"


def _status_html(report: Report) -> str:
    failures = report.failures
    others = [n for n in report.notes if n not in failures and not n.startswith(POINT_NOTE)]
    text = (
        "".join(f'<li class="warn">{html_text(n)}</li>' for n in failures)
        if failures
        else '<li class="ok">Every case of the store is computed, and none failed.</li>'
    )
    text += "".join(f"<li>{html_text(n)}</li>" for n in others)
    return f"<ul>{text}</ul>"


def _figures_html(ds: xr.Dataset, report: Report, dpi: float) -> tuple[str, list[str]]:
    """Every figure of :mod:`hte_sweep.outputs.plots` at the report's grid point, as embedded PNG."""
    import base64

    from hte_sweep.outputs import plots

    p = plots.prepare(ds, **report.point)
    blocks = []
    for number, (stem, figure) in enumerate(plots.figures(p), start=1):
        buffer = io.BytesIO()
        figure.savefig(buffer, format="png", dpi=dpi)
        data = base64.b64encode(buffer.getvalue()).decode("ascii")
        caption = next((text for prefix, text in FIGURE_CAPTIONS.items() if stem.startswith(prefix)), "")
        title = figure.get_suptitle() if hasattr(figure, "get_suptitle") else ""
        described = " ".join(title.replace("$", "").replace("\\times", "x").replace("\\", "").split()) or stem
        blocks.append(
            f'<figure id="{html_text(stem)}"><img src="data:image/png;base64,{data}" '
            f'alt="Figure {number}: {html_text(described)}. {html_text(caption)}"><figcaption><b>Figure {number}</b> '
            f"({html_text(stem)}). {html_text(caption)}</figcaption></figure>"
        )
    notes = [n for n in p.notes if n not in report.notes and not n.startswith("figures at the grid point")]
    return "\n".join(blocks), notes


def _provenance_html(ds: xr.Dataset) -> str:
    from datetime import UTC, datetime

    from hte_sweep import __version__

    rows = []
    for key, label in (
        ("hte_sweep_version", "hte-sweep version that computed it"),
        ("integrator", "integrator"),
        ("duration", "duration [s]"),
        ("dt_setting", "dt setting"),
        ("steady_state", "steady state"),
        ("amplitude_scaling", "amplitude scaling (1: on)"),
        ("config_name", "config"),
        ("config_hash", "config hash (SHA-256)"),
        ("created", "created"),
        ("Conventions", "conventions"),
        ("dependency_versions", "dependency versions"),
    ):
        if key in ds.attrs:
            rows.append([label, str(ds.attrs[key])])
    rows.append(["report made", f"{datetime.now(UTC).isoformat(timespec='seconds')} by hte-sweep {__version__}"])
    return html_table(["", "value"], rows)


def render_html(report: Report, ds: xr.Dataset, figures: bool = True, dpi: float = HTML_DPI) -> str:
    """The report as one self-contained HTML page: the study's definition, the failures and missing
    cases, the article's tables at the report's grid point, the figures (PNG, embedded) and the
    provenance (versions, integrator, settings). Nothing is fetched from anywhere when it is opened."""
    name = ds.attrs.get("config_name") or report.source or "results"
    figure_html, figure_notes = _figures_html(ds, report, dpi) if figures else ("", [])
    tables = []
    for title, header, rows in _sections(report):
        tables.append(f"<h3>{html_text(title)}</h3>\n{html_table(header, rows)}")
    footnotes = "".join(f'<p class="footnote">{html_text(n)}</p>' for n in _footnotes(report))
    sections = [
        ("summary", "Summary of findings", _summary_html(report)),
        ("study", "The study", _definition_html(ds, report)),
        ("status", "Failures and missing cases", _status_html(report)),
        (
            "tables",
            f"The article's tables at {point_label(report.point)}",
            "".join(f'<p class="footnote">{html_text(n)}</p>' for n in report.notes if n.startswith(POINT_NOTE))
            + "\n".join(tables)
            + footnotes,
        ),
        ("figures", "Figures", figure_html + "".join(f'<p class="footnote">{html_text(n)}</p>' for n in figure_notes)),
        ("provenance", "Provenance", _provenance_html(ds)),
    ]
    if not figures:
        sections = [s for s in sections if s[0] != "figures"]
    toc = "".join(f'<li><a href="#{key}">{html_text(title)}</a></li>' for key, title, _ in sections)
    body = "\n".join(
        f'<section id="{key}"><h2>{i}. {html_text(title)}</h2>\n{content}</section>'
        for i, (key, title, content) in enumerate(sections, start=1)
    )
    lines = "".join(f"<b>{html_text(label)}:</b> {html_text(text)}<br>" for label, text in _run_lines(report))
    return (
        f'<!DOCTYPE html>\n<html lang="en">\n<head>\n<meta charset="utf-8">\n'
        f'<meta name="viewport" content="width=device-width, initial-scale=1">\n'
        f"<title>hte-sweep report: {html_text(name)}</title>\n<style>{HTML_STYLE}</style>\n</head>\n<body>\n"
        f'<h1>Energy flow in the hand-arm models: {html_text(name)}</h1>\n<p class="meta">{lines}</p>\n'
        f"<nav><ol>{toc}</ol></nav>\n{body}\n</body>\n</html>\n"
    )
