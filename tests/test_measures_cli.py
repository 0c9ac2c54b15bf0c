"""The vibration measures on the command line: ``impedance`` against the API, bad input as one line and
exit status 2."""

import csv
import io

import matplotlib.image
import numpy as np
import pytest
from click.testing import CliRunner

import hte_sweep
from hte_sweep.cli import main

from .conftest import MODEL1, MODEL2


def run(*args):
    return CliRunner().invoke(main, [str(a) for a in args])


# ------------------------------------------------------------------------------------------- impedance

def test_impedance_figures_per_direction(tmp_path):
    result = run("impedance", "--directions", "x,z", "--frequency", "5:1000", "--points", "50", "--out", tmp_path)
    assert result.exit_code == 0, result.output
    assert result.stdout.splitlines() == [f"wrote {tmp_path / name}" for name in
                                          ("dpmi_x.png", "dpmi_x.svg", "dpmi_z.png", "dpmi_z.svg")]
    image = matplotlib.image.imread(tmp_path / "dpmi_z.png")
    assert image.shape[:2] == (960, 1200) and np.ptp(image[..., :3]) > 0.5


def test_impedance_csv_is_the_api_table(tmp_path):
    result = run("impedance", "--models", MODEL2, "--models", MODEL1, "--directions", "y", "--frequency", "10:500",
                 "--points", "5", "--format", "csv")
    assert result.exit_code == 0, result.output
    rows = list(csv.DictReader(io.StringIO(result.stdout)))
    f = np.geomspace(10.0, 500.0, 5)
    ds = hte_sweep.impedance([MODEL2, MODEL1], "y", f)
    assert [r["model"] for r in rows] == [MODEL2] * 5 + [MODEL1] * 5
    assert [float(r["frequency_Hz"]) for r in rows] == pytest.approx(list(f) * 2, rel=1e-6)
    for r in rows:
        z = ds.impedance.sel(model=r["model"], direction="y").sel(frequency=float(r["frequency_Hz"]),
                                                                 method="nearest").item()
        assert complex(float(r["impedance_real_N_s_per_m"]), float(r["impedance_imag_N_s_per_m"])) == \
            pytest.approx(z, rel=1e-6)
        assert float(r["impedance_phase_deg"]) == pytest.approx(np.degrees(np.angle(z)), abs=1e-5)
    written = run("impedance", "--directions", "y", "--format", "csv", "--out", tmp_path / "table")
    assert written.stdout == f"wrote {tmp_path / 'table' / 'dpmi.csv'}\n"
    assert len((tmp_path / "table" / "dpmi.csv").read_text().splitlines()) == 1 + 2 * 200


@pytest.mark.parametrize("args, message", [
    (("--models", "nope", "--format", "csv"),
     f"error: --models: unknown model 'nope'; known: {MODEL1}, {MODEL2}"),
    (("--directions", "x,w", "--format", "csv"), f"error: --directions: model '{MODEL1}' has no direction 'w'; it has x, y, z"),
    (("--models", ",", "--format", "csv"), "error: --models: empty"),
    (("--frequency", "0:100", "--format", "csv"), "error: --frequency: LO must be a positive number of Hz, got '0'"),
    (("--frequency", "100:10", "--format", "csv"), "error: --frequency: LO must be below HI, got '100:10'"),
    (("--frequency", "10:abc", "--format", "csv"), "error: --frequency: HI expected a number of Hz, got 'abc'"),
    (("--frequency", "-3", "--format", "csv"), "error: --frequency: must be a positive number of Hz, got '-3'"),
    (("--frequency", "1:2:3", "--format", "csv"), "error: --frequency: expected LO:HI or one frequency [Hz], got '1:2:3'"),
    (("--points", "1", "--format", "csv"), "error: --points: must be 2 to 100000, got 1"),
    (("--points", "many", "--format", "csv"), "error: --points: expected a whole number, got 'many'"),
    (("--format", "png"), "error: --format: unknown 'png'; choose one of figures, csv"),
    ((), "error: --out: required for figures; the directory to write them to (or use --format csv)"),
    (("--model-file", "absent.yaml", "--format", "csv"),
     "error: --model-file: cannot read 'absent.yaml': No such file or directory"),
])
def test_impedance_bad_input_gives_one_line_and_exit_2(args, message):
    result = run("impedance", *args)
    assert result.exit_code == 2
    assert result.stderr.splitlines() == [message]
