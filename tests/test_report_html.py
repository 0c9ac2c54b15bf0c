"""``hte-sweep report --format html``: one self-contained page, checked as text and in a real browser.

The browser test runs where Debian's ``chromium`` is installed (``apt-get install -y chromium``) and is
skipped elsewhere."""

import base64
import re
import shutil
import subprocess

import matplotlib.image
import numpy as np
import pytest
from click.testing import CliRunner

from hte_sweep.cli import main

from .analysis_stores import mark_not_computed, seed_dataset, write_store
from .conftest import MODEL2

CHROMIUM = shutil.which("chromium")
CONFIG_TEXT = "# a small study\nmodels: [iso10068_2012_model1, iso10068_2012_model2]\n"
PROBE = (
    "<script>window.addEventListener('load', () => { for (const img of document.images) "
    "{ img.setAttribute('data-decoded', img.complete && img.naturalWidth > 0 ? "
    "img.naturalWidth + 'x' + img.naturalHeight : 'no'); } "
    "document.body.setAttribute('data-images', document.images.length); });</script>"
)


def run(*args):
    return CliRunner().invoke(main, [str(a) for a in args])


@pytest.fixture(scope="module")
def report_file(tmp_path_factory):
    """The html report of a small sweep with one case missing, from a store that records its config."""
    directory = tmp_path_factory.mktemp("html")
    ds = seed_dataset(frequency=[10.0, 30.0, 100.0], tool_mass=[2.0, 5.0])
    ds = mark_not_computed(ds, model=MODEL2, direction="y", frequency=100.0, tool_mass=2.0)
    ds.attrs.update(config_name="small", config_text=CONFIG_TEXT, dependency_versions="python 3; numpy 2")
    store = write_store(ds, directory / "small.zarr")
    out = directory / "report.html"
    result = run("report", store, "--format", "html", "--out", out, "--at", "frequency=30", "tool_mass=5")
    assert result.exit_code == 0, result.output
    assert result.stdout == f"wrote {out}\n"
    assert result.stderr.startswith("note: 1 of 36 cases not computed yet")
    return out


@pytest.mark.slow
def test_the_page_holds_the_study_tables_figures_failures_and_provenance(report_file):
    page = report_file.read_text()
    assert page.startswith("<!DOCTYPE html>") and page.rstrip().endswith("</html>")
    for heading in (
        "1. Summary of findings",
        "2. The study",
        "3. Failures and missing cases",
        "4. The article&#x27;s tables at frequency = 30 Hz, amplitude = 200 N, tool_mass = 5 kg",
        "5. Figures",
        "6. Provenance",
    ):
        assert f"{heading}</h2>" in page, heading
    assert "# a small study" in page  # the config that made the store
    assert "Table 1. Energy [J]" in page and "Table 2. D_K" in page and "sum of kinds [%]" in page
    assert f"1 of 36 cases not computed yet (status -1; an interrupted run?): {MODEL2} y at 100 Hz/200 N/2 kg" in page
    assert "python 3; numpy 2" in page and "CF-1.10" in page  # provenance
    images = re.findall(r'<img src="data:image/png;base64,([A-Za-z0-9+/=]+)"', page)
    assert len(images) == 7 and all(base64.b64decode(i).startswith(b"\x89PNG") for i in images)
    # Self-contained: nothing to fetch.
    assert not re.search(r'(src|href)="(?!data:|#)', page)


def test_the_summary_states_the_largest_dk_the_governing_direction_and_the_exposure():
    """The summary's numbers against the tables they come from: the largest D_K over the directions
    and kinds, the direction of the largest energy input, A(8) against 2.5 and 5 m/s^2."""
    import hte_sweep
    from hte_sweep.outputs.report import KIND_LABELS, build_report, summary_lines

    ds = hte_sweep.simulate(directions=["x", "y", "z"], integrator="harmonic", amplitude=[20.0, 200.0])
    for amplitude in (20.0, 200.0):
        lines = summary_lines(build_report(ds, amplitude=amplitude))
        d_k = hte_sweep.dk(ds).sel(amplitude=amplitude, direction=["x", "y", "z"]).squeeze()
        top = d_k.where(d_k == d_k.max(), drop=True)
        assert (
            f"{float(d_k.max()):.4g} %, {KIND_LABELS[str(top.kind.values[0])]} in {top.direction.values[0]}."
            in lines[0]
        )
        energy = hte_sweep.energy_with_sums(ds).sel(amplitude=amplitude, kind="all", direction=["x", "y", "z"])
        for model in ds.model.values:
            per = energy.sel(model=model).squeeze()
            assert f"{model} takes most energy in {per.direction.values[int(per.argmax())]}" in " ".join(lines)
        a8 = hte_sweep.exposure(ds.sel(amplitude=amplitude))["daily_exposure"].squeeze()
        for model in ds.model.values:
            value = float(a8.sel(model=model))
            word = "limit value" if value > 5 else "action value" if value > 2.5 else "below the EU action value"
            (line,) = [x for x in lines if x.startswith(f"A(8 h a day) of {model}")]
            assert f"{value:.3g} m/s^2" in line and word in line


def test_the_page_prints_without_splitting_tables_or_figures_and_describes_its_figures(report_file):
    page = report_file.read_text()
    assert "@media print" in page and "break-inside: avoid" in page
    alts = re.findall(r'<img [^>]*alt="([^"]*)"', page)
    assert alts and all(a.startswith("Figure ") and len(a) > 60 and "\\" not in a for a in alts)


def test_a_simulate_result_shows_its_grid(tmp_path):
    store = write_store(seed_dataset(directions="z"), tmp_path / "seed.zarr")
    result = run("report", store, "--format", "html")
    assert result.exit_code == 0, result.output
    page = result.stdout
    assert "computed by <code>hte_sweep.simulate</code>" in page
    assert "iso10068_2012_model2 (ISO 10068:2012 model 2)" in page and "<td>30 Hz</td>" not in page
    assert "Every case of the store is computed, and none failed." in page
    assert page.count("<img ") == 2


def test_bad_out_gives_one_line_and_exit_2(tmp_path):
    store = write_store(seed_dataset(directions="z"), tmp_path / "seed.zarr")
    result = run("report", store, "--format", "html", "--out", tmp_path / "no" / "such" / "r.html")
    assert result.exit_code == 2
    assert result.stderr.startswith("error: --out: ") and len(result.stderr.splitlines()) == 1


def chromium(*args, user_data):
    command = [
        CHROMIUM,
        "--headless",
        "--no-sandbox",
        "--disable-gpu",
        "--disable-background-networking",
        "--disable-component-update",
        "--disable-sync",
        "--no-first-run",
        f"--user-data-dir={user_data}",
        "--virtual-time-budget=5000",
        *args,
    ]  # the page settles (images decoded) before it is captured
    return subprocess.run(command, capture_output=True, text=True, timeout=180)


@pytest.mark.slow
@pytest.mark.skipif(CHROMIUM is None, reason="chromium is not installed (apt-get install -y chromium)")
def test_the_page_opens_in_a_browser_with_every_figure_decoded(report_file, tmp_path):
    shot = tmp_path / "report.png"
    done = chromium(
        f"--screenshot={shot}", "--window-size=1200,3000", report_file.as_uri(), user_data=tmp_path / "profile"
    )
    assert shot.exists(), done.stderr[-2000:]
    image = matplotlib.image.imread(shot)
    assert image.shape[:2] == (3000, 1200)
    rgb = image[..., :3]
    ink = (rgb < 0.9).any(axis=-1).mean()
    colored = (np.ptp(rgb, axis=-1) > 0.3).mean()  # the figures' bars and lines, not black text on white
    assert ink > 0.02 and colored > 0.005, (ink, colored)
    # The same page with a probe that marks every image the browser has decoded.
    probe = tmp_path / "probe.html"
    probe.write_text(report_file.read_text().replace("</body>", PROBE + "</body>"))
    dom = chromium("--dump-dom", probe.as_uri(), user_data=tmp_path / "profile2").stdout
    assert 'data-images="7"' in dom, dom[-2000:]
    sizes = re.findall(r'data-decoded="([^"]*)"', dom)
    assert len(sizes) == 7 and all(re.fullmatch(r"\d+x\d+", s) for s in sizes), sizes


def console_lines(page, user_data) -> list[str]:
    """What a page wrote to the browser's console, errors and uncaught exceptions among them."""
    done = chromium("--enable-logging=stderr", "--v=0", "--dump-dom", page.as_uri(), user_data=user_data)
    return [line for line in done.stderr.splitlines() if ":CONSOLE" in line]


@pytest.mark.slow
@pytest.mark.skipif(CHROMIUM is None, reason="chromium is not installed (apt-get install -y chromium)")
def test_the_page_writes_nothing_to_the_console(report_file, tmp_path):
    # The check sees a page that does write there: an error and an uncaught exception.
    faulty = tmp_path / "faulty.html"
    faulty.write_text('<html><body><script>console.error("boom"); notDefined();</script></body></html>')
    seen = console_lines(faulty, tmp_path / "profile1")
    assert any('"boom"' in line for line in seen) and any("Uncaught ReferenceError" in line for line in seen), seen
    assert console_lines(report_file, tmp_path / "profile2") == []
