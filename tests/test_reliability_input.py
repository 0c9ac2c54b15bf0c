"""Bad input is refused before anything runs: exit status 2, one line ``error: <key>: <what is wrong>``
on stderr, no traceback, and every file already there (an existing store above all) byte for byte
as it was."""

import os
import re

import pytest
import yaml
from click.testing import CliRunner

from hte_sweep.cli import main
from hte_sweep.study.config import load
from hte_sweep.sweep import runner as sweeps

from .conftest import MODEL1, MODEL2
from .reliability import run_sweep, tree_digest

# The config of the existing store; every bad input below is a variation of it.
BASE = {
    "models": f"[{MODEL1}, {MODEL2}]",
    "directions": "[x, z]",
    "frequency": "[20, 80]",
    "amplitude": "[100, 250]",
    "tool_mass": "[2, 6]",
    "duration": "0.5",
}
# Placeholders in a case's config text and options, replaced by paths in its directory.
STORE, FILE, FOREIGN, READ_ONLY, LOOP = "<store>", "<file>", "<foreign>", "<read-only>", "<loop>"
ONE_LINE = re.compile(r"error: [\w.\[\]-]+: \S[^\n]*\n")


def config_text(extra: str = "", **keys) -> str:
    """BASE with ``keys`` (YAML text of a value; None drops the key), and an ``extra`` value of
    an unknown key last."""
    text = "".join(f"{k}: {v}\n" for k, v in {**BASE, **keys}.items() if v is not None)
    return text + (f"extra: {extra}\n" if extra else "")


def model_file(
    name="mine", directions=("x", "z"), masses=(1.0, 0.1), elements=(("ground", 1, 1000, 10), (1, 2, 5000, 20)), **extra
) -> str:
    """A model file of one model with the same chain in each of ``directions``."""
    chain = {
        "points": [{"mass": m} for m in masses],
        "elements": [{"between": [a, b], "k": k, "c": c} for a, b, k, c in elements],
        "tool_point": 2,
        "force_point": 2,
        **extra,
    }
    return yaml.safe_dump({"models": {name: {"directions": {d: chain for d in directions}}}})


USES_MODEL_FILE = {"models": "[mine]", "model_files": "[models.yaml]"}
OUT_STORE = ("--out", STORE)


def bad(case_id, expected, *, ends="", text=None, model=None, options=OUT_STORE, skip_as_root=False, **keys):
    """A bad input: the config (``text`` or BASE with ``keys``), a model file, command line options,
    and how the expected message starts after ``error: `` and ends."""
    marks = [pytest.mark.skipif(skip_as_root and os.geteuid() == 0, reason="root may write anywhere")]
    return pytest.param(
        config_text(**keys) if text is None else text, model, options, expected, ends, id=case_id, marks=marks
    )


CATALOGUE = [
    # Not a config at all.
    bad(
        "yaml-malformed",
        "config: not valid YAML at line 2: expected ',' or ']', but got ':' (in the flow sequence from line 1)",
        text=f"models: [{MODEL1}\ndirections: [x]\n",
    ),
    bad(
        "yaml-key-twice", "config: key 'duration' given twice (again at line 7)", text=config_text() + "duration: 300\n"
    ),
    bad("yaml-list", "config: expected a mapping of keys, got list", text="- models\n- directions\n"),
    bad("yaml-empty", "config: the file is empty", text=""),
    # Keys.
    bad(
        "unknown-key", "frequncy: unknown key; did you mean 'frequency'? (allowed: models, model_files,", frequncy="30"
    ),
    bad("unknown-nested-key", "cluster.nodes: unknown key; allowed: workers,", cluster="{nodes: 2}"),
    bad("unknown-range-key", "frequency.step: unknown key", frequency="{start: 10, stop: 80, num: 3, step: 5}"),
    bad("missing-key", "duration: missing (a required key)", duration=None),
    # Types.
    bad("models-not-a-list", f"models: expected a list, got '{MODEL1}'", models=MODEL1),
    bad("duration-a-word", "duration: expected a number of seconds, got 'soon'", duration="soon"),
    bad("batch-size-fraction", "batch_size: expected an integer, got 2.5", batch_size="2.5"),
    bad("dt-a-list", "dt: expected a number of seconds or 'auto', got [0.001]", dt="[0.001]"),
    bad(
        "check-stability-a-word",
        "check_stability: expected true or false, got 'sometimes'",
        check_stability="sometimes",
    ),
    bad("boolean-tool-mass", "tool_mass[1]: expected a number, got True", tool_mass="[2, true]"),
    # Empty lists.
    bad("no-models", "models: must not be empty", models="[]"),
    bad("no-directions", "directions: must not be empty", directions="[]"),
    bad("no-frequencies", "frequency: must not be empty", frequency="[]"),
    # Zero.
    bad("zero-duration", "duration: must be a positive number of seconds, got 0", duration="0"),
    bad("zero-frequency", "frequency: must be positive, got 0.0", frequency="[0, 80]"),
    bad("zero-tool-mass", "tool_mass: must be positive, got 0.0", tool_mass="0"),
    bad("zero-dt", "dt: must be a positive number of seconds or 'auto', got 0", dt="0"),
    bad("zero-range-num", "frequency.num: must be at least 1, got 0", frequency="{start: 10, stop: 80, num: 0}"),
    bad("zero-workers", "cluster.workers: must be at least 1, got 0", cluster="{workers: 0}"),
    # Negative.
    bad("negative-amplitude", "amplitude: must be zero or positive, got -100.0", amplitude="[-100, 250]"),
    bad("negative-duration", "duration: must be a positive number of seconds, got -1", duration="-1"),
    bad("negative-batch-size", "batch_size: must be at least 1, got -3", batch_size="-3"),
    # Not a number, infinite.
    bad("nan-frequency", "frequency: must be finite, got nan", frequency=".nan"),
    bad("nan-duration", "duration: must be a positive number of seconds, got nan", duration=".nan"),
    bad("nan-dt", "dt: must be a positive number of seconds or 'auto', got nan", dt=".nan"),
    bad("infinite-tool-mass", "tool_mass: must be finite, got inf", tool_mass=".inf"),
    bad("infinite-amplitude", "amplitude[1]: must be finite, got inf", amplitude="[100, .inf]"),
    bad("infinite-range-stop", "frequency.stop: must be finite, got inf", frequency="{start: 10, stop: .inf, num: 3}"),
    # Unknown names.
    bad(
        "unknown-model",
        "models: unknown model 'iso10068_2012_model3'; did you mean 'iso10068_2012_model2'? (known:",
        models="[iso10068_2012_model3]",
    ),
    bad("unknown-direction", "directions: unknown direction 'w'; use x, y, z", directions="[x, w]"),
    bad(
        "unknown-integrator",
        "integrator: unknown 'euler'; choose one of rk4, newmark, exact, harmonic",
        integrator="euler",
    ),
    # Model files.
    bad(
        "model-floating-point",
        "model_files: model 'mine', direction 'x', elements: point 2 has no path to ground",
        model=model_file(elements=(("ground", 1, 1000, 10), (1, 2, 0, 0))),
        **USES_MODEL_FILE,
    ),
    bad(
        "model-not-grounded",
        "model_files: model 'mine', direction 'x', elements: point 1 has no path to ground",
        model=model_file(elements=((1, 2, 1000, 10),)),
        **USES_MODEL_FILE,
    ),
    bad(
        "model-negative-mass",
        "model_files: model 'mine', direction 'x', points[1].mass: must be positive",
        model=model_file(masses=(-1.0, 0.1)),
        **USES_MODEL_FILE,
    ),
    bad(
        "model-zero-mass",
        "model_files: model 'mine', direction 'x', points[2].mass: must be positive",
        model=model_file(masses=(1.0, 0)),
        **USES_MODEL_FILE,
    ),
    bad(
        "model-nan-stiffness",
        "model_files: model 'mine', direction 'x', elements[1].k: must be finite",
        model=model_file(elements=(("ground", 1, float("nan"), 10), (1, 2, 5000, 20))),
        **USES_MODEL_FILE,
    ),
    bad(
        "model-infinite-damping",
        "model_files: model 'mine', direction 'x', elements[2].c: must be finite",
        model=model_file(elements=(("ground", 1, 1000, 10), (1, 2, 5000, float("inf")))),
        **USES_MODEL_FILE,
    ),
    bad(
        "model-negative-stiffness",
        "model_files: model 'mine', direction 'x', elements[2].k: must be non-negative",
        model=model_file(elements=(("ground", 1, 1000, 10), (1, 2, -5000, 20))),
        **USES_MODEL_FILE,
    ),
    bad(
        "model-unknown-direction",
        "model_files: model 'mine', directions: unknown direction 'w'",
        model=model_file(directions=("x", "w")),
        **USES_MODEL_FILE,
    ),
    bad(
        "model-unknown-field",
        "model_files: model 'mine', direction 'x', spin: unknown field",
        model=model_file(spin=3),
        **USES_MODEL_FILE,
    ),
    bad("model-malformed-yaml", "model_files: ", model="models: {mine: [\n", **USES_MODEL_FILE),
    bad("model-file-missing", "model_files: cannot read", models="[mine]", model_files="[absent.yaml]"),
    bad(
        "model-redefines-builtin",
        f"model_files: model '{MODEL1}': defined twice",
        model=model_file(name=MODEL1),
        model_files="[models.yaml]",
    ),
    bad(
        "model-lacks-direction",
        "directions: model 'mine' has no direction 'x'; it has z",
        model=model_file(directions=("z",)),
        **USES_MODEL_FILE,
    ),
    # Step size: outside RK4's stability region, or too coarse for the forcing.
    bad("dt-unstable", f"dt: 0.0012 s is outside the stability region of rk4 for model {MODEL2}", dt="0.0012"),
    bad(
        "dt-coarser-than-forcing",
        "dt: 0.01 s gives 1.25 steps per period at 80 Hz, the highest frequency; "
        "an explicit dt must give at least 40 for newmark",
        integrator="newmark",
        dt="0.01",
    ),
    # YAML 1.2, bounded.
    bad("yaml-1-1-sexagesimal", "tool_mass: expected a number, got '1:30'", tool_mass="1:30"),
    bad(
        "range-of-one-value",
        "frequency.num: 1 value from start 10 to stop 80 would be start alone",
        frequency="{start: 10, stop: 80, num: 1}",
    ),
    bad("yaml-nested-too-deep", "config: nested deeper than 64 levels", extra="[" * 200 + "]" * 200),
    bad(
        "yaml-alias-bomb",
        "config: aliases expand to more than 100,000 values",
        text=config_text()
        + "".join(f"a{k}: &a{k} [" + ", ".join([f"*a{k - 1}" if k else "0"] * 10) + "]\n" for k in range(7)),
    ),
    # Numbers beyond float64 or any useful run: step counts and matrix entries.
    bad(
        "dt-tiny",
        "dt: 1e-300 s gives 5e+299 steps over the duration of 0.5 s; a case may take at most 1e+12",
        dt="1.0e-300",
    ),
    bad(
        "duration-huge",
        "duration: 1e+20 s at 80 Hz needs 1.02e+24 steps at dt auto (128 per period)",
        duration="1.0e20",
    ),
    bad(
        "frequency-huge",
        "frequency: 1e+300 Hz over a duration of 0.5 s needs 6.4e+301 steps",
        frequency="[20, 1.0e300]",
    ),
    bad(
        "third-octave-up-to-huge",
        "frequency: 1e+300 Hz over a duration of 0.5 s needs 6.4e+301 steps",
        frequency="{third_octave: [10, 1.0e300]}",
    ),
    bad(
        "harmonic-frequency-huge",
        "frequency: 1e+300 Hz makes w^2 = (2 pi f)^2 in the dynamic stiffness",
        frequency="[20, 1.0e300]",
        integrator="harmonic",
    ),
    bad(
        "model-stiffness-huge",
        "models: model mine, direction x, tool_mass 2 kg: rk4 at dt auto needs 1e+150 "
        "steps over the duration of 0.5 s for its fastest eigenvalue",
        model=model_file(elements=(("ground", 1, 1e300, 10), (1, 2, 5000, 20))),
        **USES_MODEL_FILE,
    ),
    bad(
        "model-stiffness-beyond-float64",
        "model_files: model 'mine', direction 'x', elements: the k of the "
        "elements at point 1 sum to more than float64 holds",
        model=model_file(elements=(("ground", 1, 1e308, 10), (1, 2, 1e308, 20))),
        **USES_MODEL_FILE,
    ),
    bad(
        "model-mass-tiny",
        "model_files: model 'mine', direction 'x', points[1].mass: 1e-300 kg against k = "
        "1e+09 N/m: k / mass is not representable",
        model=model_file(masses=(1e-300, 0.1), elements=(("ground", 1, 1e9, 10), (1, 2, 5000, 20))),
        **USES_MODEL_FILE,
    ),
    bad(
        "model-too-many-points",
        "model_files: model 'mine', direction 'x', points: 13 points; a direction may have at most 12",
        model=model_file(
            masses=(1.0,) * 13, elements=(("ground", 1, 1000, 10),) + tuple((i, i + 1, 1000, 10) for i in range(1, 13))
        ),
        **USES_MODEL_FILE,
    ),
    bad(
        "model-200-points",
        "model_files: model 'mine', direction 'x', points: 200 points; a direction may have at most 12",
        model=model_file(
            masses=(1.0,) * 200,
            elements=(("ground", 1, 1000, 10),) + tuple((i, i + 1, 1000, 10) for i in range(1, 200)),
        ),
        **USES_MODEL_FILE,
    ),
    # Schedulers: only tcp://HOST:PORT, named by the key that gave it.
    bad(
        "scheduler-tls",
        "--scheduler: 'tls://127.0.0.1:8786': only tcp:// addresses are supported (a tls:// "
        "scheduler needs security settings",
        options=OUT_STORE + ("--scheduler", "tls://127.0.0.1:8786"),
    ),
    bad(
        "scheduler-ucx",
        "--scheduler: 'ucx://127.0.0.1:8786': only tcp:// addresses are supported",
        options=OUT_STORE + ("--scheduler", "ucx://127.0.0.1:8786"),
    ),
    bad(
        "cluster-address-ucx",
        "cluster.address: 'ucx://10.0.0.5:8786': only tcp:// addresses are supported",
        cluster="{address: 'ucx://10.0.0.5:8786'}",
    ),
    bad(
        "scheduler-without-port",
        "--scheduler: 'tcp://127.0.0.1': expected tcp://HOST:PORT",
        options=OUT_STORE + ("--scheduler", "tcp://127.0.0.1"),
    ),
    # Where the results go.
    bad("output-under-a-file", "output: cannot create", output=f"{FILE}/run.zarr", options=()),
    bad("out-under-a-file", "--out: cannot create", options=("--out", f"{FILE}/run.zarr")),
    bad("output-is-a-file", "output: ", ends="exists and is not a directory (a zarr store)", output=FILE, options=()),
    bad(
        "output-read-only-directory",
        "output: cannot create",
        output=f"{READ_ONLY}/run.zarr",
        options=(),
        skip_as_root=True,
    ),
    bad(
        "output-foreign-directory",
        "output: ",
        ends="is not an hte-sweep store; choose another output",
        output=FOREIGN,
        options=(),
    ),
    bad(
        "out-foreign-directory",
        "--out: ",
        ends="is not an hte-sweep store; choose another output",
        options=("--out", FOREIGN),
    ),
    bad(
        "out-on-proc",
        "--out: cannot create a zarr store at '/proc/hte-sweep.zarr': /proc is a proc pseudo file system",
        options=("--out", "/proc/hte-sweep.zarr"),
    ),
    bad(
        "out-on-sys",
        "--out: cannot create a zarr store at '/sys/hte-sweep.zarr': /sys is a sysfs pseudo file system",
        options=("--out", "/sys/hte-sweep.zarr"),
    ),
    bad(
        "output-on-proc",
        "output: cannot create a zarr store at '/proc/self/hte-sweep.zarr': /proc is a proc",
        output="/proc/self/hte-sweep.zarr",
        options=(),
    ),
    bad("out-symlink-loop", "--out: ", ends="is a symbolic link loop", options=("--out", LOOP)),
    bad(
        "out-name-too-long",
        "--out: the file name 'xxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxx... (300 characters) is 300 "
        "bytes long; at most 245 are possible here",
        options=("--out", f"{FOREIGN}/{'x' * 300}"),
    ),
    bad(
        "output-nul-byte",
        "output: ",
        ends="holds a NUL byte, which no file name may hold",
        output='"run\\0.zarr"',
        options=(),
    ),
    bad(
        "store-of-another-config",
        "--out: ",
        ends="use --overwrite to replace it or --out for another store",
        duration="1.0",
    ),
    bad(
        "store-of-another-config-from-the-config",
        "output: ",
        ends="use --overwrite to replace it or --out for another store",
        duration="1.0",
        output=STORE,
        options=(),
    ),
    bad(
        "store-made-with-amplitude-scaling",
        "--out: ",
        ends="was made with amplitude scaling; run it the same way to resume, or use --overwrite to replace it",
        options=OUT_STORE + ("--no-amplitude-scaling",),
    ),
]


@pytest.fixture(scope="module")
def existing_store(tmp_path_factory, dask_scheduler):
    """A finished store of BASE, the output of every bad input that does not name another."""
    directory = tmp_path_factory.mktemp("existing")
    config = directory / "study.yaml"
    config.write_text(config_text())
    summary = sweeps.run_sweep(
        load(config, out=directory / "study.zarr"), scheduler=dask_scheduler, echo=lambda _: None
    )
    assert not summary.interrupted
    return summary.output


def prepare(directory, text, model, options, store):
    """Write the case's files in ``directory``; its config path and command line options."""
    places = {
        STORE: store,
        FILE: directory / "file.txt",
        FOREIGN: directory / "notes",
        READ_ONLY: directory / "ro",
        LOOP: directory / "loop.zarr",
    }
    places[LOOP].symlink_to(places[LOOP].name)
    places[FILE].write_text("a file, not a directory")
    places[FOREIGN].mkdir()
    (places[FOREIGN] / "keep.txt").write_text("someone else's")
    places[READ_ONLY].mkdir(mode=0o555)
    for mark, path in places.items():
        text = text.replace(mark, str(path))
        options = tuple(o.replace(mark, str(path)) for o in options)
    if model is not None:
        (directory / "models.yaml").write_text(model)
    config = directory / "study.yaml"
    config.write_text(text)
    return config, options


@pytest.mark.parametrize("text, model, options, expected, ends", CATALOGUE)
def test_bad_input_is_one_line_exit_2_and_changes_nothing(
    text, model, options, expected, ends, existing_store, tmp_path
):
    config, options = prepare(tmp_path, text, model, options, existing_store)
    before = tree_digest(tmp_path), tree_digest(existing_store)
    result = CliRunner().invoke(main, ["run", str(config), *options])
    assert result.exit_code == 2, result.output
    assert isinstance(result.exception, SystemExit)  # a clean exit, not an exception caught by the runner
    message = result.stderr
    assert ONE_LINE.fullmatch(message), message
    assert message.startswith(f"error: {expected}"), message
    assert message.rstrip("\n").endswith(ends), message
    assert result.stdout == ""
    assert (tree_digest(tmp_path), tree_digest(existing_store)) == before


@pytest.mark.parametrize("case_id", ["yaml-malformed", "model-floating-point", "store-of-another-config"])
def test_bad_input_as_a_command_prints_nothing_else(case_id, existing_store, tmp_path):
    """As a real process: no warning or log line from the libraries gets onto stderr either."""
    ((text, model, options, expected, _),) = (p.values for p in CATALOGUE if p.id == case_id)
    config, options = prepare(tmp_path, text, model, options, existing_store)
    before = tree_digest(existing_store)
    code, out, err = run_sweep("run", config, *options, timeout=60)
    assert code == 2 and out == ""
    assert ONE_LINE.fullmatch(err) and err.startswith(f"error: {expected}"), err
    assert tree_digest(existing_store) == before
