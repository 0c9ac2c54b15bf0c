from pathlib import Path

import matplotlib.image
import numpy as np
import pytest
from click.testing import CliRunner

from hte_sweep.cli import main
from hte_sweep.outputs import plots
from hte_sweep.outputs.plots import BAR_FIGSIZE, figure_pixels

from .analysis_stores import mark_not_computed, seed_dataset, write_store
from .conftest import MODEL1, MODEL2

SWEEP_FILES = [
    "dk_by_kind_f30Hz_m5kg.png",
    "dk_input_f30Hz_m5kg.png",
    "dk_vs_frequency.png",
    "dk_vs_tool_mass.png",
    "dk_map.png",
    "energy_vs_frequency_F200N_m5kg.png",
    "measures_vs_frequency_F200N_m5kg.png",
]


def run(*args):
    return CliRunner().invoke(main, [str(a) for a in args])


def written(result):
    """Paths printed by ``plot``, in order."""
    assert all(line.startswith("wrote ") for line in result.stdout.splitlines())
    return [Path(line.removeprefix("wrote ")) for line in result.stdout.splitlines()]


def assert_picture(path, figsize=None, dpi=plots.DPI):
    image = matplotlib.image.imread(path)
    if figsize is not None:
        assert image.shape[:2] == figure_pixels(figsize, dpi)
    assert image.shape[2] in (3, 4)
    assert np.ptp(image[..., :3]) > 0.5  # drawn on, not a blank canvas
    colored = np.ptp(image[..., :3], axis=-1) > 0.3  # bars, lines and cells, not black text on white
    assert colored.mean() > 0.002, path


@pytest.fixture(scope="module")
def sweep():
    """Both models, x and z, three frequencies and two tool masses (panels x, z and their total)."""
    return seed_dataset(directions=["x", "z"], frequency=[10.0, 30.0, 100.0], tool_mass=[2.0, 5.0])


def test_seed_store_gives_the_two_bar_figures(tmp_path):
    store = write_store(seed_dataset(), tmp_path / "seed.zarr")
    result = run("plot", store, "--out", tmp_path / "figures")
    assert result.exit_code == 0, result.output
    assert [p.name for p in written(result)] == ["dk_by_kind_f30Hz_m5kg.png", "dk_input_f30Hz_m5kg.png"]
    for path in written(result):
        assert_picture(path, BAR_FIGSIZE)
    assert result.stderr == (
        "note: figures versus frequency and tool mass skipped: the store has a single "
        "frequency (30 Hz) and tool mass (5 kg)\n"
    )


@pytest.mark.slow
def test_a_sweep_gives_a_handful_of_figures_and_says_where_they_are_drawn(tmp_path, sweep):
    store = write_store(mark_not_computed(sweep, model=MODEL2, direction="z", frequency=100.0), tmp_path / "p.zarr")
    result = run("plot", store, "--out", tmp_path / "figures")
    assert result.exit_code == 0, result.output
    assert result.stderr.splitlines() == [
        f"note: 2 of 24 cases not computed yet (status -1; an interrupted run?): {MODEL2} z at 100 Hz/200 N/2 kg, "
        "100 Hz/200 N/5 kg",
        "note: figures at the grid point nearest the article's (30 Hz, 200 N, 5 kg): frequency = 30 Hz, "
        "tool_mass = 5 kg; choose another with --at",
    ]
    assert [p.name for p in written(result)] == SWEEP_FILES
    for path in written(result):
        assert_picture(path)


@pytest.mark.slow
def test_no_figure_per_amplitude(tmp_path):
    ds = seed_dataset(directions="z", frequency=[10.0, 30.0], amplitude=[0.0, 100.0, 200.0, 400.0])
    store = write_store(ds, tmp_path / "amplitudes.zarr")
    result = run("plot", store, "--out", tmp_path / "every")
    assert result.exit_code == 0, result.output
    names = [p.name for p in written(result)]
    assert names == [
        "dk_by_kind_f30Hz_m5kg.png",
        "dk_input_f30Hz_m5kg.png",
        "dk_vs_frequency.png",
        "energy_vs_frequency_F200N_m5kg.png",
        "measures_vs_frequency_F200N_m5kg.png",
    ]
    chosen = run("plot", store, "--out", tmp_path / "chosen", "--at", "amplitude=100", "frequency=10")
    assert [p.name for p in written(chosen)] == [
        "dk_by_kind_f10Hz_m5kg.png",
        "dk_input_f10Hz_m5kg.png",
        "dk_vs_frequency.png",
        "energy_vs_frequency_F100N_m5kg.png",
        "measures_vs_frequency_F100N_m5kg.png",
    ]
    # The figure says why one amplitude is enough.
    p = plots.prepare(ds)
    _, figure = next((s, f) for s, f in plots.figures(p) if s == "dk_vs_frequency")
    assert "does not depend on $F_0$" in figure.get_suptitle() and "$F_0$ = 200 N" in figure.get_suptitle()


@pytest.mark.slow
def test_one_model_gives_the_energy_and_measures_figures(tmp_path):
    store = write_store(seed_dataset(models=MODEL1, directions="z", frequency=[10.0, 30.0]), tmp_path / "one.zarr")
    result = run("plot", store, "--out", tmp_path / "f")
    assert [p.name for p in written(result)] == [
        "energy_vs_frequency_F200N_m5kg.png",
        "measures_vs_frequency_F200N_m5kg.png",
    ]
    assert "note: D_K figures skipped: the store has one model" in result.stderr.splitlines()


@pytest.mark.slow
def test_formats_and_dpi(tmp_path):
    store = write_store(seed_dataset(directions="z"), tmp_path / "seed.zarr")
    result = run("plot", store, "--out", tmp_path / "f", "--format", "svg,pdf")
    assert result.exit_code == 0, result.output
    assert [p.name for p in written(result)] == [
        "dk_by_kind_f30Hz_m5kg.svg",
        "dk_by_kind_f30Hz_m5kg.pdf",
        "dk_input_f30Hz_m5kg.svg",
        "dk_input_f30Hz_m5kg.pdf",
    ]
    assert "<svg" in (tmp_path / "f" / "dk_by_kind_f30Hz_m5kg.svg").read_text()[:2000]
    assert (tmp_path / "f" / "dk_input_f30Hz_m5kg.pdf").read_bytes().startswith(b"%PDF")
    small = run("plot", store, "--out", tmp_path / "small", "--dpi", "60")
    assert small.exit_code == 0, small.output
    assert_picture(tmp_path / "small" / "dk_by_kind_f30Hz_m5kg.png", BAR_FIGSIZE, dpi=60)


def _figure(ds, name, **at):
    return next(f for s, f in plots.figures(plots.prepare(ds, **at)) if s.startswith(name))


def test_bars_start_at_zero_and_the_axis_breaks_above_a_bar_that_dwarfs_the_rest(sweep):
    # Model 2 over model 1 in elasticity, x, at 30 Hz: about 9000 %, the other bars below 500 %.
    figure = _figure(sweep, "dk_by_kind")
    upper, lower = figure.axes[:2]
    assert lower.get_ylim()[0] == 0 and lower.get_ylim()[1] < 1000
    x_elasticity = (
        100
        * (
            sweep.energy.sel(model=MODEL2, direction="x", kind="elasticity", frequency=30, tool_mass=5)
            / sweep.energy.sel(model=MODEL1, direction="x", kind="elasticity", frequency=30, tool_mass=5)
        ).item()
    )
    assert x_elasticity > 5000
    assert upper.get_ylim()[0] < x_elasticity < upper.get_ylim()[1]
    printed = [t.get_text() for ax in (upper, lower) for t in ax.texts]
    assert f"{x_elasticity:.0f}" in printed
    for ax in (upper, lower):  # every bar is drawn from zero, whatever part of the axis shows it
        assert all(bar.get_y() == 0 for bar in ax.patches)
    # Without an outlier (energy input), one axis from zero.
    (single,) = _figure(sweep, "dk_input").axes
    assert single.get_ylim()[0] == 0 and single.get_yscale() == "linear"


def test_break_rule():
    assert plots._break([100, 150, 410, 9100]) == (471.5, 8372.0, 10010.0)
    assert plots._break([98, 101, 146, 183]) is None
    assert plots._break([np.nan, 5.0]) is None


def test_panels_of_a_row_share_their_scale_and_the_band_centres_are_labelled(sweep):
    figure = _figure(sweep, "dk_vs_frequency")
    axes = figure.axes
    assert len(axes) == 4 * 3  # kinds x (x, z, total)
    for row in range(4):
        limits = {axes[3 * row + c].get_ylim() for c in range(3)}
        assert len(limits) == 1
    bottom = axes[-1]
    assert [t.get_text() for t in bottom.get_xticklabels()] == ["10", "30", "100"]
    assert "ISO 10068:2012 model 2" in figure.get_suptitle()
    labels = [t.get_text() for t in figure.legends[0].get_texts()]
    assert labels[:2] == ["2 kg", "5 kg"] and "100 % (equal energy)" in labels


def test_energy_figures_overlay_both_models_with_their_labels(sweep):
    figure = _figure(sweep, "energy_vs_frequency")
    assert len(figure.axes[0].lines) == 2  # one line per model on every panel
    assert [t.get_text() for t in figure.legends[0].get_texts()] == ["ISO 10068:2012 model 1", "ISO 10068:2012 model 2"]
    assert "energy input (sum of the three kinds)" in figure.get_suptitle()


@pytest.mark.slow
def test_the_map_has_a_colour_bar_per_row_centred_on_100_percent(sweep):
    figure = _figure(sweep, "dk_map")
    maps = [ax for ax in figure.axes if ax.collections and ax.get_label() != "<colorbar>"]
    assert len(maps) == 4 * 3 + 4  # the panels and a colour bar per row
    mesh = figure.axes[0].collections[0]
    assert mesh.norm.vmin == -mesh.norm.vmax  # log10(D_K / 100): white at 100 %


@pytest.mark.parametrize(
    "make_args, message",
    [
        (
            lambda tmp: (tmp / "absent.zarr", "--out", tmp / "f"),
            "error: STORE: {tmp}/absent.zarr: no such file or directory",
        ),
        (lambda tmp: (tmp, "--out", tmp / "f"), "error: STORE: {tmp}: not a zarr store"),
        (lambda tmp: (tmp,), "error: --out: required; the directory to write the figures to"),
        (
            lambda tmp: (tmp, "--out", tmp / "f", "--format", "jpg"),
            "error: --format: unknown 'jpg'; did you mean 'png'? (choose from png, svg, pdf (several separated by commas))",
        ),
        (lambda tmp: (tmp, "--out", tmp / "f", "--dpi", "5000"), "error: --dpi: must be a number from 20 to 1200"),
    ],
)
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


@pytest.mark.parametrize(("size", "bar_width", "grid_width"), [("page", 7.0, 7.0), ("column", 3.5, 7.0)])
def test_journal_figures_are_a_column_or_a_page_wide_with_text_of_8_to_9_points(
    sweep, tmp_path, size, bar_width, grid_width
):
    from matplotlib.text import Text

    store = write_store(sweep, tmp_path / "sweep.zarr")
    result = run("plot", store, "--out", tmp_path / size, "--size", size, "--format", "png,pdf")
    assert result.exit_code == 0, result.output
    for path in written(result):
        if path.suffix != ".png":
            assert path.read_bytes().startswith(b"%PDF")  # vector
            continue
        width = bar_width if path.name.startswith(("dk_by_kind", "dk_input")) else grid_width
        assert matplotlib.image.imread(path).shape[1] == round(width * plots.DPI), path.name
    figure = plots.plot(sweep, "dk_vs_frequency", size=size)
    sizes = {t.get_fontsize() for t in figure.findobj(Text) if t.get_text() and t.get_visible()}
    assert sizes and min(sizes) >= 8 and max(sizes) <= 9
    bad = run("plot", store, "--out", tmp_path / "bad", "--size", "poster")
    assert bad.exit_code == 2 and bad.stderr.startswith(
        "error: --size: unknown 'poster'; choose one of screen, column, page"
    )
