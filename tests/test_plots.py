from pathlib import Path

import matplotlib.image
import numpy as np
import pytest
from click.testing import CliRunner

from hte_sweep.cli import main
from hte_sweep.plots import BAR_FIGSIZE, FREQUENCY_FIGSIZE, figure_pixels

from .analysis_stores import mark_not_computed, seed_dataset, write_store
from .conftest import MODEL1, MODEL2


def run(*args):
    return CliRunner().invoke(main, [str(a) for a in args])


def written(result):
    """Paths printed by ``plot``, in order."""
    assert all(line.startswith("wrote ") for line in result.stdout.splitlines())
    return [Path(line.removeprefix("wrote ")) for line in result.stdout.splitlines()]


def assert_picture(path, figsize):
    image = matplotlib.image.imread(path)
    assert image.shape[:2] == figure_pixels(figsize)
    assert image.shape[2] in (3, 4)
    assert np.ptp(image[..., :3]) > 0.5  # drawn on, not a blank canvas
    svg = path.with_suffix(".svg")
    assert svg.stat().st_size > 0 and "<svg" in svg.read_text()[:2000]


def test_seed_store_gives_the_two_bar_figures(tmp_path):
    store = write_store(seed_dataset(), tmp_path / "seed.zarr")
    result = run("plot", store, "--out", tmp_path / "figures")
    assert result.exit_code == 0, result.output
    names = [p.name for p in written(result)]
    assert names == ["dk_by_kind_f30Hz_F200N_m5kg.png", "dk_by_kind_f30Hz_F200N_m5kg.svg",
                     "dk_input_f30Hz_F200N_m5kg.png", "dk_input_f30Hz_F200N_m5kg.svg"]
    for path in written(result)[::2]:
        assert_picture(path, BAR_FIGSIZE)
    assert result.stderr == "note: figures versus frequency skipped: the store has a single frequency (30 Hz)\n"


def test_incomplete_store_lists_missing_cases_and_plots_the_rest(tmp_path):
    store = write_store(mark_not_computed(seed_dataset(), model=MODEL2, direction="z"), tmp_path / "part.zarr")
    result = run("plot", store, "--out", tmp_path / "figures")
    assert result.exit_code == 0, result.output
    assert result.stderr.splitlines()[0] == (
        f"note: 1 of 6 cases not computed yet (status -1; an interrupted run?): {MODEL2} z")
    pngs = written(result)[::2]
    assert [p.name for p in pngs] == ["dk_by_kind_f30Hz_F200N_m5kg.png", "dk_input_f30Hz_F200N_m5kg.png"]
    for path in pngs:
        assert_picture(path, BAR_FIGSIZE)


def test_sweep_store_gives_figures_versus_frequency(tmp_path):
    # Two directions (panels x, z, total) keep the test short; the seed's three give a 2 x 2 grid.
    ds = seed_dataset(directions=["x", "z"], frequency=[10.0, 30.0, 100.0])
    store = write_store(mark_not_computed(ds, model=MODEL2, direction="z", frequency=30.0), tmp_path / "part.zarr")
    result = run("plot", store, "--out", tmp_path / "figures")
    assert result.exit_code == 0, result.output
    assert result.stderr.splitlines() == [
        f"note: 1 of 12 cases not computed yet (status -1; an interrupted run?): {MODEL2} z at 30 Hz/200 N/5 kg",
        "note: bar figures skipped: several grid points; choose frequency from 10, 30, 100 Hz (e.g. frequency=10)"]
    pngs = written(result)[::2]
    assert [p.name for p in pngs] == ["dk_vs_frequency_F200N_m5kg.png",
                                      f"energy_vs_frequency_{MODEL1}_F200N_m5kg.png",
                                      f"energy_vs_frequency_{MODEL2}_F200N_m5kg.png"]
    for path in pngs:
        assert_picture(path, FREQUENCY_FIGSIZE)


def test_one_figure_per_amplitude_unless_one_is_chosen(tmp_path):
    # One model keeps this to the energy figures, the ones a slice multiplies.
    store = write_store(seed_dataset(models=MODEL1, directions="z", frequency=[10.0, 30.0], amplitude=[100.0, 200.0]),
                        tmp_path / "one.zarr")
    every = run("plot", store, "--out", tmp_path / "every")
    assert every.exit_code == 0, every.output
    assert [p.name for p in written(every)][::2] == [f"energy_vs_frequency_{MODEL1}_F100N_m5kg.png",
                                                     f"energy_vs_frequency_{MODEL1}_F200N_m5kg.png"]
    assert every.stderr == "note: D_K figures skipped: the store has one model\n"
    chosen = run("plot", store, "--out", tmp_path / "chosen", "--at", "amplitude=200")
    assert [p.name for p in written(chosen)][::2] == [f"energy_vs_frequency_{MODEL1}_F200N_m5kg.png"]


@pytest.mark.parametrize("make_args, message", [
    (lambda tmp: (tmp / "absent.zarr", "--out", tmp / "f"),
     "error: STORE: {tmp}/absent.zarr: no such file or directory"),
    (lambda tmp: (tmp, "--out", tmp / "f"), "error: STORE: {tmp}: not a zarr store"),
    (lambda tmp: (tmp,), "error: --out: required; the directory to write the figures to"),
])
def test_bad_input_gives_one_line_and_exit_2(tmp_path, make_args, message):
    result = run("plot", *make_args(tmp_path))
    assert result.exit_code == 2
    (line,) = result.stderr.splitlines()
    assert line.startswith(message.format(tmp=tmp_path))


@pytest.mark.parametrize("value", ["nan", "NaN", "inf", "-inf"])
def test_a_value_that_is_not_finite_gives_one_line_and_exit_2(tmp_path, value):
    store = write_store(seed_dataset(directions="z", frequency=[10.0, 30.0]), tmp_path / "seed.zarr")
    result = run("plot", store, "--out", tmp_path / "f", "--at", f"frequency={value}")
    assert result.exit_code == 2
    assert result.stderr == f"error: --at: frequency: expected a finite number, got '{value}'\n"
    assert not (tmp_path / "f").exists()


def test_a_value_not_in_the_store_gives_one_line_and_exit_2(tmp_path):
    store = write_store(seed_dataset(directions="z"), tmp_path / "seed.zarr")
    result = run("plot", store, "--out", tmp_path / "f", "--at", "tool_mass=2")
    assert result.exit_code == 2
    assert result.stderr == "error: --at: tool_mass=2: no such grid value (within 0.5 %); available: 5 kg\n"


@pytest.mark.parametrize("out", ["/proc/hte-sweep-figures", "/sys/hte-sweep-figures"])
def test_out_on_a_pseudo_file_system_is_refused_before_reading_the_store(tmp_path, out):
    result = run("plot", tmp_path / "absent.zarr", "--out", out)
    assert result.exit_code == 2
    assert result.stderr.startswith(f"error: --out: cannot create a directory at '{out}': /")
    assert result.stderr.count("\n") == 1 and "pseudo file system" in result.stderr


def test_a_directory_that_cannot_be_written_is_one_line(tmp_path, monkeypatch):
    import errno

    from matplotlib.figure import Figure

    store = write_store(seed_dataset(directions="z"), tmp_path / "seed.zarr")

    def read_only(self, path, **kwargs):
        raise OSError(errno.EROFS, "Read-only file system", str(path))

    monkeypatch.setattr(Figure, "savefig", read_only)
    result = run("plot", store, "--out", tmp_path / "figures")
    assert result.exit_code == 2
    assert result.stderr.startswith(f"error: --out: cannot write the figures to {tmp_path / 'figures'}: ")
    assert result.stderr.rstrip("\n").endswith("Read-only file system") and result.stderr.count("\n") == 1
