"""Fitting a model to measured driving-point impedance: round trips on impedance computed by the
naive reference (tests/naive.py) with known coefficient factors, intervals under noise, coefficients
the data cannot identify, the fitted model file, and bad input."""

import numpy as np
import pytest
from click.testing import CliRunner

import hte_sweep
from hte_sweep.analysis.fit import fit_impedance, read_measured
from hte_sweep.cli import main

from . import naive

MODEL1, MODEL2 = naive.MODEL1_NAME, naive.MODEL2_NAME
F = np.arange(10.0, 505.0, 5.0)  # Hz: the frequencies of the public records, 99 of them
# Known factors on model 2 z, every coefficient but k2 and m4 (which 10-500 Hz impedance does not
# identify: m3 and m4 move together, and k2 is 1 % of the stiffness between points 1 and 2).
TRUE = {"m1": 1.15, "m2": 0.9, "m3": 1.3, "k1": 1.2, "c1": 0.85, "c2": 1.25, "k3": 0.8, "c3": 1.1, "k4": 1.3, "c4": 0.9}


def naive_impedance(model, direction, scales, f=F):
    masses, elements, tool_point, force_point = naive.chain(model, direction, scales)
    M, C, K, _ = naive.assemble(masses, elements, tool_point, force_point, 0.0)
    return naive.driving_point_impedance(M, C, K, tool_point, f)


def test_naive_impedance_is_the_closed_form_of_a_two_point_chain():
    # Z = i w m2 + Z12 Z1 / (Z12 + Z1), Z12 = c2 + k2 / (i w), Z1 = c1 + i w m1 + k1 / (i w)
    p = naive.MODEL1["z"]
    s = 2j * np.pi * F
    z12, z1 = p["c2"] + p["k2"] / s, p["c1"] + s * p["m1"] + p["k1"] / s
    np.testing.assert_allclose(naive_impedance(MODEL1, "z", {}), s * p["m2"] + z12 * z1 / (z12 + z1), rtol=1e-12)


@pytest.mark.parametrize(
    "model, true",
    [(MODEL1, {"m1": 1.2, "m2": 0.8, "k1": 1.5, "c1": 0.9, "k2": 1.3, "c2": 1.1}), (MODEL2, TRUE)],
)
def test_noise_free_round_trip_recovers_the_factors(model, true):
    z = naive_impedance(model, "z", true)
    fit = fit_impedance((F, z), model, "z", name="round_trip")
    assert fit.magnitude_error < 0.1 and fit.phase_error < 0.05  # % and degrees
    assert fit.start_magnitude_error > 5.0
    factors = {c.name: c.factor for c in fit.coefficients if c.fitted}
    assert set(factors) == set(true)  # all but those the data cannot identify
    for name, factor in factors.items():
        assert factor == pytest.approx(true[name], rel=1e-3), name


def test_with_two_percent_noise_the_intervals_hold_the_true_values():
    rng = np.random.default_rng(20240607)
    z = naive_impedance(MODEL2, "z", TRUE)
    noisy = z * np.exp(0.02 * rng.standard_normal(len(F)) + 0.02j * rng.standard_normal(len(F)))
    fit = fit_impedance((F, noisy), MODEL2, "z", name="noisy")
    assert 1.5 < fit.magnitude_error < 2.5  # the noise: a fit cannot follow it
    start = dict(naive.MODEL2["z"])
    fitted = [c for c in fit.coefficients if c.fitted]
    assert len(fitted) >= 8
    for c in fitted:
        true_value = start[c.name] * TRUE.get(c.name, 1.0)
        assert c.low < true_value < c.high, (c.name, c.low, true_value, c.high)


def test_model1_x_k2_is_reported_not_identifiable():
    # k2 = 0 from the start: the tool point reaches point 1 through c2 alone; up to 2000 N/m it
    # changes |Z| by less than 2 % anywhere in 10-500 Hz.
    z0 = naive_impedance(MODEL1, "x", {})
    stiff = dict(naive.MODEL1["x"], k2=2000.0)
    M, C, K, _ = naive.assemble(
        [stiff["m1"], stiff["m2"]], [(0, None, stiff["k1"], stiff["c1"]), (0, 1, 2000.0, stiff["c2"])], 1, 1, 0.0
    )
    assert np.max(np.abs(np.abs(naive.driving_point_impedance(M, C, K, 1, F) / z0) - 1)) < 0.02
    z = naive_impedance(MODEL1, "x", {"m1": 1.1, "c2": 0.9})
    fit = fit_impedance((F, z), MODEL1, "x", name="x_fit")
    k2 = next(c for c in fit.coefficients if c.name == "k2")
    assert not k2.identifiable and not k2.fitted and k2.value == 0.0
    assert "k2" in fit.unidentifiable and "k2" in fit.table()
    assert {c.name for c in fit.coefficients if c.fitted} >= {"m1", "m2", "c1", "c2"}


def test_the_fitted_file_loads_and_gives_the_fit_impedance_exactly(tmp_path):
    z = naive_impedance(MODEL2, "z", TRUE)
    fit = hte_sweep.fit_impedance((F, z * 1.05), MODEL2, "z", name="mine", free="m1,k3,c4", bounds=(0.2, 5.0))
    path = tmp_path / "fitted.yaml"
    fit.write(path)
    ds = hte_sweep.impedance("mine", ["x", "z"], F, model_files=[path])
    np.testing.assert_array_equal(ds.impedance.sel(direction="z").values, fit.impedance)
    start = hte_sweep.impedance(MODEL2, "x", F).impedance.values  # the other directions copied
    np.testing.assert_array_equal(ds.impedance.sel(direction="x").values, start)
    energies = hte_sweep.simulate(models="mine", directions="z", integrator="harmonic", model_files=[path])
    assert np.isfinite(energies.energy.values).all()


def csv_text(f, z, subject=None):
    head = ("subject," if subject else "") + "frequency,real,imag\n"
    return head + "".join(
        f"{subject + ',' if subject else ''}{float(a)!r},{float(b.real)!r},{float(b.imag)!r}\n" for a, b in zip(f, z)
    )


def test_cli_fits_each_subject_and_their_mean(tmp_path):
    z = naive_impedance(MODEL1, "z", {})
    text = csv_text(F, z * 1.1, "A") + csv_text(F, z * 0.9, "B").split("\n", 1)[1]
    (tmp_path / "m.csv").write_text(text)
    out, figure = tmp_path / "fitted.yaml", tmp_path / "fit.png"
    result = CliRunner().invoke(
        main,
        [
            "fit",
            str(tmp_path / "m.csv"),
            "--model",
            MODEL1,
            "--direction",
            "z",
            "--name",
            "me",
            "--out",
            str(out),
            "--figure",
            str(figure),
        ],
    )
    assert result.exit_code == 0, result.output
    assert "complex mean" in result.output and figure.stat().st_size > 0
    ds = hte_sweep.impedance(["me_A", "me_B", "me"], "z", F, model_files=[out]).impedance.squeeze()
    np.testing.assert_allclose(ds.sel(model="me_A").values, 1.1 * z, rtol=1e-6)
    np.testing.assert_allclose(ds.sel(model="me").values, z, rtol=1e-6)  # the mean of 1.1 z and 0.9 z
    records = read_measured([tmp_path / "m.csv"])
    assert sorted(records) == ["A", "B"]


GOOD = csv_text(F[:5], naive_impedance(MODEL1, "z", {}, F[:5]))


@pytest.mark.parametrize(
    "text, options, message",
    [
        (
            "frequency,real\n10,1\n",
            (),
            "m.csv' line 1: expected the columns frequency,real,imag or frequency,magnitude,phase",
        ),
        ("frequency,real,imag\n10,1,x\n", (), "m.csv' line 2, column imag: expected a number, got 'x'"),
        (
            "frequency,real,imag\n10,1,1\n-5,1,1\n",
            (),
            "m.csv' line 3, column frequency: must be positive [Hz], got -5.0",
        ),
        (
            "frequency,real,imag\n10,1,1\n10,1,1\n",
            (),
            "m.csv' line 3, column frequency: 10 Hz repeated (first at line 2)",
        ),
        (GOOD, (), "5 frequencies for 6 free coefficients"),
        (
            GOOD,
            ("--free", "k1,k9"),
            "error: --free: model 'iso10068_2012_model1', direction 'z' has no coefficient 'k9'",
        ),
        (GOOD, ("--free", "k1", "--bounds", "2,10"), "error: --bounds: 2,10 excludes the starting values (factor 1)"),
        (
            GOOD,
            ("--free", "k1", "--name", "iso10068_2012_model2"),
            "error: --name: 'iso10068_2012_model2' is a model already",
        ),
    ],
)
def test_cli_bad_input_is_one_line_exit_2_and_nothing_written(tmp_path, text, options, message):
    (tmp_path / "m.csv").write_text(text)
    out = tmp_path / "fitted.yaml"
    args = ["fit", str(tmp_path / "m.csv"), "--model", MODEL1, "--direction", "z", "--name", "me", "--out", str(out)]
    result = CliRunner().invoke(main, [*args, *options])
    assert result.exit_code == 2, result.output
    lines = result.stderr.splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: ") and message in lines[0], lines
    assert not out.exists()


def test_cli_refuses_what_is_not_a_regular_file(tmp_path):
    result = CliRunner().invoke(
        main, ["fit", str(tmp_path), "--direction", "z", "--name", "me", "--out", str(tmp_path / "o.yaml")]
    )
    assert result.exit_code == 2 and result.stderr.strip().endswith(
        "is a directory, not a regular file; give a CSV file"
    )


def test_the_docs_example_runs(tmp_path, monkeypatch, capsys):
    from .docs_text import python_blocks, section

    (code,) = python_blocks(section("fitting"))
    monkeypatch.chdir(tmp_path)
    exec(compile(code, "docs (fitting)", "exec"), {})
    assert capsys.readouterr().out.split() == ["9.1", "0.0", "True"]  # |1/1.1 - 1| = 9.09 %


def test_the_intervals_cover_the_true_values_about_95_percent_of_the_time():
    z = naive_impedance(MODEL2, "z", TRUE)
    start = naive.MODEL2["z"]
    inside = []
    for seed in range(20):
        rng = np.random.default_rng(seed)
        noisy = z * np.exp(0.02 * rng.standard_normal(len(F)) + 0.02j * rng.standard_normal(len(F)))
        fit = fit_impedance((F, noisy), MODEL2, "z", name="noisy")
        inside += [c.low < start[c.name] * TRUE.get(c.name, 1.0) < c.high for c in fit.coefficients if c.fitted]
    assert len(inside) == 200 and 0.88 <= np.mean(inside) <= 0.99  # binomial 95 % of 200: 0.92-0.98
