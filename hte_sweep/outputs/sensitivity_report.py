"""The Sobol indices of a sensitivity store as tables: the drivers of every output, then each output's
first-order and total indices per parameter, with the largest second-order ones.

Internal: not part of the public API (see :mod:`hte_sweep`).

A parameter "drives" an output at a grid point where its total index ST is
at least :data:`~hte_sweep.analysis.sobol.DRIVER_THRESHOLD` (5 % of the
output's variance, itself and its interactions). Indices are estimates:
each comes with the half-width of its 95 % confidence interval (``+-``).
"""

from __future__ import annotations

import csv
import io
import json
import math

import numpy as np
import xarray as xr

from hte_sweep.analysis.ratios import grid_point, point_label
from hte_sweep.analysis.sobol import DRIVER_THRESHOLD, drivers
from hte_sweep.outputs.tables import text_table
from hte_sweep.study.cases import PARAMETER_DIM
from hte_sweep.study.sensitivity import CONF_LEVEL, QUANTITIES

FORMATS = ("text", "markdown", "csv", "json", "html")
S2_SHOWN = 3  # second-order pairs listed per output


def short_keys(keys) -> list[str]:
    """Parameter keys without what they all share: the direction, where it is one, and the common
    part of the model names.

    >>> short_keys(["iso10068_2012_model1:z:k2", "iso10068_2012_model2:z:m3"])
    ['model1:k2', 'model2:m3']
    >>> short_keys(["k2", "iso10068_2012_model2:c1"])
    ['k2', 'iso10068_2012_model2:c1']
    """
    parts = [str(k).split(":") for k in keys]
    if not all(len(p) == 3 for p in parts):
        return [str(k) for k in keys]
    directions = {p[1] for p in parts}
    models = [p[0] for p in parts]
    prefix = ""
    if len(set(models)) > 1:
        words = [m.split("_") for m in models]
        common = 0
        while all(len(w) > common + 1 and w[common] == words[0][common] for w in words):
            common += 1
        prefix = "_".join(words[0][:common]) + "_" if common else ""
    out = []
    for model, direction, coefficient in parts:
        model = model[len(prefix) :] if len(set(models)) > 1 else ""
        head = ":".join(x for x in (model, "" if len(directions) == 1 else direction) if x)
        out.append(f"{head}:{coefficient}" if head else coefficient)
    return out


def _f(value: float, digits: int = 3) -> str:
    return f"{value:.{digits}f}" if math.isfinite(value) else "n/a"


def _at_point(indices: xr.Dataset, at: dict) -> tuple[dict, xr.Dataset]:
    point = grid_point(indices, **at)
    values = indices.sel(point).compute()
    if "forcing" in values.dims and values.sizes["forcing"] == 1:
        values = values.isel(forcing=0)
    return point, values


def _pieces(values: xr.Dataset):
    """(forcing or None, direction, output, the indices of that output) in order."""
    forcings = [None] if "forcing" not in values.dims else [str(f) for f in values.indexes["forcing"]]
    for forcing in forcings:
        one = values if forcing is None else values.sel(forcing=forcing)
        for direction in (str(d) for d in one.indexes["direction"]):
            for output in (str(o) for o in one.indexes["output"]):
                yield forcing, direction, output, one.sel(direction=direction, output=output)


def _title(forcing, direction, output, piece) -> str:
    quantity = str(piece["output_quantity"].item())
    units = QUANTITIES[quantity][1]
    where = f"direction {direction}" + (f", forcing {forcing}" if forcing else "")
    return f"{output} [{units}], {where}"


def build(indices: xr.Dataset, source: str = "", **at: float) -> dict:
    """The numbers of a sensitivity report at one grid point (``at``: frequency, amplitude, tool_mass and
    Cartesian scale dims; a dim with one value needs none)."""
    point, values = _at_point(indices, at)
    keys = [str(k) for k in values.indexes[PARAMETER_DIM]]
    short = dict(zip(keys, short_keys(keys)))
    tables = []
    for forcing, direction, output, piece in _pieces(values):
        s1, s1c, st, stc = (piece[n].values for n in ("S1", "S1_conf", "ST", "ST_conf"))
        order = np.argsort(-np.nan_to_num(st, nan=-1.0), kind="stable")
        rows = [(keys[j], float(s1[j]), float(s1c[j]), float(st[j]), float(stc[j])) for j in order]
        s2, s2c = piece["S2"].values, piece["S2_conf"].values
        pairs = [
            (keys[j], keys[k], float(s2[j, k]), float(s2c[j, k]))
            for j in range(len(keys))
            for k in range(j + 1, len(keys))
            if np.isfinite(s2[j, k])
        ]
        largest = sorted((p for p in pairs if p[2] > p[3]), key=lambda p: -p[2])[:S2_SHOWN]
        tables.append(
            {
                "forcing": forcing,
                "direction": direction,
                "output": output,
                "model": str(piece["output_model"].item()),
                "quantity": str(piece["output_quantity"].item()),
                "title": _title(forcing, direction, output, piece),
                "rows": rows,
                "second_order": largest,
                "all_second_order": pairs,
                "drivers": drivers(piece),
            }
        )
    attrs = indices.attrs
    return {
        "source": source,
        "point": point,
        "keys": keys,
        "short": short,
        "tables": tables,
        "bounds": dict(
            zip(keys, zip(values["parameter_low"].values.tolist(), values["parameter_high"].values.tolist()))
        ),
        "samples": int(attrs.get("samples", 0)),
        "rows": int(attrs.get("sample_rows", 0)),
        "seed": attrs.get("seed"),
        "num_resamples": attrs.get("num_resamples"),
        "pair": attrs.get("dk_pair"),
        "notes": json.loads(attrs.get("notes", "[]")),
    }


def heading(report: dict) -> list[tuple[str, str]]:
    n = len(report["keys"])
    lines = [
        ("Store", report["source"]),
        (
            "Sensitivity",
            f"Sobol indices of {n} parameter{'s' if n != 1 else ''} (uniform scale factors), "
            f"N = {report['samples']} ({report['rows']} samples per grid point), seed "
            f"{report['seed']}; +- is the half-width of the {CONF_LEVEL * 100:g} % confidence interval "
            f"({report['num_resamples']} bootstrap resamples)",
        ),
        ("Grid point", point_label(report["point"])),
    ]
    if report["pair"]:
        numerator, denominator = report["pair"].split("/")
        lines.append(("D_K", f"E({numerator}) / E({denominator}) * 100"))
    return lines


def sections(report: dict):
    """(title, header, rows) of every table."""
    short = report["short"]
    yield (
        "Parameters",
        ["label", "parameter", "low [1]", "high [1]"],
        [[short[k], k, f"{lo:g}", f"{hi:g}"] for k, (lo, hi) in report["bounds"].items()],
    )
    yield (
        f"Drivers: parameters with total index ST >= {DRIVER_THRESHOLD:g}, largest first (ST)",
        ["output", "direction", "drivers"],
        [
            [
                t["output"] + (f" ({t['forcing']})" if t["forcing"] else ""),
                t["direction"],
                ", ".join(f"{short[k]} {st:.2f}" for k, st, _ in t["drivers"]) or "none",
            ]
            for t in report["tables"]
        ],
    )
    for t in report["tables"]:
        # A parameter that cannot change the output (another model's) has every index exactly 0.
        shown = [r for r in t["rows"] if not all(v == 0 for v in r[1:])]
        rows = [[short[k], _f(s1), _f(s1c), _f(st), _f(stc)] for k, s1, s1c, st, stc in shown]
        left_out = len(t["rows"]) - len(shown)
        title = t["title"] + (f" ({left_out} parameters with indices exactly 0 left out)" if left_out else "")
        yield (title, ["parameter", "S1 [1]", "+- [1]", "ST [1]", "+- [1]"], rows)
        if t["second_order"]:
            yield (
                f"{t['output']}, direction {t['direction']}: second-order indices beyond their confidence "
                "intervals, largest first",
                ["pair", "S2 [1]", "+- [1]"],
                [[f"{short[a]} x {short[b]}", _f(v), _f(c)] for a, b, v, c in t["second_order"]],
            )


def render(report: dict, output_format: str = "text") -> str:
    if output_format == "json":
        return json.dumps(_json(report), indent=2) + "\n"
    if output_format == "csv":
        return _csv(report)
    out = []
    for label, text in heading(report):
        out.append(f"{label}: {text}" if output_format == "text" else f"- **{label}:** {text}")
    for note in report["notes"]:
        out.append(f"Note: {note}" if output_format == "text" else f"- **Note:** {note}")
    for title, header, rows in sections(report):
        if output_format == "text":
            out += ["", title] + text_table(header, rows)
        else:
            labels = sum(not h.endswith("]") for h in header)
            out += [
                "",
                f"### {title}",
                "",
                "| " + " | ".join(header) + " |",
                "|" + "|".join(":---" if c < labels else "---:" for c in range(len(header))) + "|",
            ]
            out += ["| " + " | ".join(r) + " |" for r in rows]
    return "\n".join(out) + "\n"


def _value(v: float):
    return v if math.isfinite(v) else None


def _json(report: dict) -> dict:
    return {
        "store": report["source"],
        "grid_point": report["point"],
        "samples": report["samples"],
        "sample_rows": report["rows"],
        "seed": report["seed"],
        "conf_level": CONF_LEVEL,
        "dk_pair": report["pair"],
        "parameters": {k: {"low": lo, "high": hi} for k, (lo, hi) in report["bounds"].items()},
        "outputs": [
            {
                "output": t["output"],
                "forcing": t["forcing"],
                "direction": t["direction"],
                "model": t["model"],
                "quantity": t["quantity"],
                "indices": {
                    k: {"S1": _value(s1), "S1_conf": _value(s1c), "ST": _value(st), "ST_conf": _value(stc)}
                    for k, s1, s1c, st, stc in t["rows"]
                },
                "drivers": [k for k, _, _ in t["drivers"]],
                "second_order": [
                    {"pair": [a, b], "S2": _value(v), "S2_conf": _value(c)} for a, b, v, c in t["all_second_order"]
                ],
            }
            for t in report["tables"]
        ],
        "notes": report["notes"],
    }


def _csv(report: dict) -> str:
    buffer = io.StringIO()
    writer = csv.writer(buffer, lineterminator="\n")
    point = report["point"]
    writer.writerow(["output", "forcing", "direction", "parameter", "index", "value", "conf_half_width", *point])
    where = [f"{v:g}" for v in point.values()]
    for t in report["tables"]:
        for k, s1, s1c, st, stc in t["rows"]:
            for name, v, c in (("S1", s1, s1c), ("ST", st, stc)):
                writer.writerow([t["output"], t["forcing"] or "", t["direction"], k, name, _cell(v), _cell(c), *where])
        for a, b, v, c in t["all_second_order"]:
            writer.writerow(
                [t["output"], t["forcing"] or "", t["direction"], f"{a} x {b}", "S2", _cell(v), _cell(c), *where]
            )
    return buffer.getvalue()


def _cell(value: float) -> str:
    return repr(value) if math.isfinite(value) else ""
