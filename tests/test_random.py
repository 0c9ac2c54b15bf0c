"""Random and recorded forces: the spectral closed form, rk4 ensembles, recordings, determinism, bad input.

References: naive.random_rates (adaptive quadrature of the frequency response, written apart from
the package), closed forms (the Student t interval, the sampled sine), a second integrator.
"""

from __future__ import annotations

import math
import wave

import numpy as np
import pytest
from scipy import stats

import hte_sweep
from hte_sweep.errors import InputError
from tests import naive

MODEL1, MODEL2 = "iso10068_2012_model1", "iso10068_2012_model2"
BAND = {"band": [25, 200]}
F0 = 200.0
RMS = F0 / math.sqrt(2)  # the default rms, 1/sqrt(2) of F0
FLAT = RMS**2 / (200 - 25)  # the flat one-sided PSD [N^2/Hz]
KW = dict(amplitude=F0, tool_mass=5.0)


def noise(**extra):
    return {"noise": {"random": {**BAND, **extra}}}


# --- spectral against the quadrature -------------------------------------------------


@pytest.mark.parametrize("model", [MODEL1, MODEL2])
@pytest.mark.parametrize("direction", ["x", "y", "z"])
def test_spectral_rates_are_the_frequency_domain_quadrature(model, direction):
    duration = 10.0
    ds = hte_sweep.simulate(
        models=model, directions=direction, duration=duration, integrator="spectral", forcing=noise(), **KW
    )
    M, C, K, fp = naive.system(model, direction, 5.0)
    ref = naive.random_rates(M, C, K, fp, lambda f: FLAT, 25.0, 200.0)
    point = ds["energy_point"].squeeze()
    n = M.shape[0]
    for kind, key in (("inertia", "ine"), ("dissipation", "dis"), ("elasticity", "ela")):
        got = point.sel(kind=kind).values[:n] / duration
        np.testing.assert_allclose(got, ref[key], rtol=1e-7, atol=1e-12, err_msg=kind)
    np.testing.assert_allclose(ds["input_energy"].item() / duration, ref["input"], rtol=1e-7)
    np.testing.assert_allclose(ds["work"].item() / duration, ref["power"], rtol=1e-7)
    np.testing.assert_allclose(ds["absorbed_power"].item(), ref["power"], rtol=1e-7)
    np.testing.assert_allclose(ds["weighted_acceleration"].item(), ref["a_hw"], rtol=1e-7)
    assert abs(ds["balance_residual"].item()) < 1e-12


def test_spectral_of_shaped_spectra_is_the_quadrature(tmp_path):
    """Third-octave levels (band rms) and a PSD file (linear between points) against the quadrature."""
    M, C, K, fp = naive.system(MODEL2, "z", 5.0)
    levels = {31.5: 1.0, 40: 2.0, 50: 0.5}
    ds = hte_sweep.simulate(
        models=MODEL2,
        directions="z",
        duration=1.0,
        integrator="spectral",
        forcing={"random": {"third_octaves": levels}},
        **KW,
    )
    # Band n has edges 10^((n -+ 0.5) / 10) and a flat PSD of level^2 / width, scaled to rms^2 in all.
    bands = [(10 ** ((n - 0.5) / 10), 10 ** ((n + 0.5) / 10), level) for n, level in ((15, 1.0), (16, 2.0), (17, 0.5))]
    total = sum(level**2 for _, _, level in bands)
    dis = 0.0
    for lo, hi, level in bands:
        dis += naive.random_rates(M, C, K, fp, lambda f, d=level**2 / (hi - lo) * RMS**2 / total: d, lo, hi)["dis"]
    np.testing.assert_allclose(ds["energy_point"].sel(kind="dissipation").squeeze().values, dis, rtol=1e-7)

    (tmp_path / "psd.csv").write_text("hz,psd\n20,0\n60,4\n150,1\n250,0\n")
    ds = hte_sweep.simulate(
        models=MODEL2,
        directions="z",
        duration=1.0,
        integrator="spectral",
        forcing={"random": {"spectrum": {"file": str(tmp_path / "psd.csv")}}},
        **KW,
    )
    points = np.array([[20, 0], [60, 4], [150, 1], [250, 0]], dtype=float)
    area = np.trapezoid(points[:, 1], points[:, 0])

    def psd(f):
        return np.interp(f, points[:, 0], points[:, 1]) * RMS**2 / area

    ref = sum(naive.random_rates(M, C, K, fp, psd, a, b)["dis"] for a, b in zip(points[:-1, 0], points[1:, 0]))
    np.testing.assert_allclose(ds["energy_point"].sel(kind="dissipation").squeeze().values, ref, rtol=1e-7)


def test_spectral_scales_as_the_amplitude_squared_and_its_zero_force_is_zero():
    kw = dict(models=MODEL1, directions="z", duration=2.0, integrator="spectral", forcing=noise(), tool_mass=5.0)
    ds = hte_sweep.simulate(amplitude=[0.0, 100.0, 300.0], **kw)
    e = ds["energy"].values.reshape(3, 3)  # one model and direction: scalar coordinates
    assert np.all(e[0] == 0) and ds["status"].values.max() == 0
    np.testing.assert_allclose(e[2], 9 * e[1], rtol=1e-13)


# --- time-domain ensembles -------------------------------------------------------------


@pytest.mark.parametrize("model", [MODEL1, MODEL2])
def test_rk4_ensemble_means_are_within_their_confidence_intervals_of_spectral(model):
    """16 records of 16 s after 5 s of settling: the mean of every kind, direction z, within its 95 %
    Student-t interval of the expected value."""
    kw = dict(models=model, directions="z", duration=16.0, forcing=noise(realisations=16, seed=3), **KW)
    ensemble = hte_sweep.ensemble(hte_sweep.simulate(settle=5.0, **kw))
    expected = hte_sweep.simulate(integrator="spectral", **kw)
    for name in ("energy", "input_energy", "weighted_acceleration"):
        mean = ensemble[name].values.ravel()
        half = ensemble[f"{name}_ci"].values.ravel()
        assert np.all(ensemble[f"{name}_count"].values == 16)
        ref = expected[name].values.ravel()
        assert np.all(np.abs(mean - ref) <= half), (name, mean, ref, half)
        assert np.all(half < 0.05 * np.abs(ref)), name  # an interval that says something


def test_ensemble_is_the_mean_and_the_student_interval():
    ds = hte_sweep.simulate(models=MODEL2, directions="z", duration=2.0, forcing=noise(realisations=5, seed=2), **KW)
    e = hte_sweep.ensemble(ds, confidence=0.9)
    values = ds["input_energy"].squeeze().values
    assert values.shape == (5,) and len(set(values.tolist())) == 5
    assert e["input_energy"].item() == pytest.approx(values.mean(), rel=1e-14)
    half = stats.t.ppf(0.95, 4) * values.std(ddof=1) / math.sqrt(5)
    assert e["input_energy_ci"].item() == pytest.approx(half, rel=1e-12)
    assert e.attrs["Conventions"].startswith("CF-") and "realisation" not in e.dims
    with pytest.raises(InputError, match="realisation"):
        hte_sweep.ensemble(hte_sweep.simulate(models=MODEL1, directions="z", duration=1.0, integrator="harmonic"))


def test_dk_is_the_ratio_of_the_ensemble_means():
    ds = hte_sweep.simulate(directions="z", duration=2.0, forcing=noise(realisations=3, seed=4), **KW)
    mean = ds["energy"].mean("realisation")
    by_hand = 100 * mean.sel(model=MODEL2) / mean.sel(model=MODEL1)
    got = hte_sweep.dk(ds).sel(direction="z", kind=["inertia", "dissipation", "elasticity"])
    np.testing.assert_allclose(got.values.ravel(), by_hand.values.ravel(), rtol=1e-13)


@pytest.mark.parametrize("integrator", ["newmark", "exact"])
def test_a_second_integrator_gives_the_rk4_energies_of_the_same_record(integrator):
    kw = dict(models=MODEL2, directions=["x", "z"], duration=2.0, forcing=noise(realisations=2, seed=5), **KW)
    rk4 = hte_sweep.simulate(**kw)
    other = hte_sweep.simulate(integrator=integrator, **kw)
    np.testing.assert_allclose(other["energy"].values, rk4["energy"].values, rtol=2e-5)
    assert np.all(np.abs(other["balance_residual"].values) < 1e-6)


def test_energies_converge_at_fourth_order_in_the_step():
    """rk4 on one record at dt, dt / 2 and dt / 4: the differences fall about 16 times."""
    kw = dict(models=MODEL1, directions="z", duration=1.0, forcing=noise(seed=6), **KW)
    steps = [1 / 8000, 1 / 16000, 1 / 32000]
    e = [hte_sweep.simulate(dt=h, **kw)["energy"].values.ravel() for h in steps]
    order = np.log2(np.abs(e[0] - e[1]) / np.abs(e[1] - e[2]))
    assert np.all(order > 3.5), order


# --- records ---------------------------------------------------------------------------


def test_a_record_has_the_psd_rms_and_is_gaussian():
    from hte_sweep.engine.forcing import parse

    (w,) = parse({"n": {"random": {"band": [25, 200], "realisations": 64, "seed": 7}}})
    w = w.for_duration(20.0)
    rms = np.array([np.sqrt(np.mean(w.realisation(j).table()[: w.period_samples(), 0] ** 2)) for j in range(64)])
    # The realised rms scatters about 1/sqrt(2) by about 1 / sqrt(2 B T) = 1.2 % (B = 175 Hz, T = 20 s).
    assert abs(rms.mean() / (1 / math.sqrt(2)) - 1) < 0.005
    assert 0.002 < rms.std() / rms.mean() < 0.02
    one = w.realisation(0).table()[: w.period_samples(), 0]
    assert stats.kstest(one / one.std(), "norm").pvalue > 1e-3
    spectrum = np.abs(np.fft.rfft(one)) ** 2
    f = np.fft.rfftfreq(len(one), w.spacing())
    assert spectrum[(f < 24.9) | (f > 200.1)].max() < 1e-20 * spectrum.max()  # band-limited


@pytest.mark.slow
def test_realisations_are_the_same_whatever_the_batch_and_the_workers(tmp_path):
    text = (
        f"models: [{MODEL1}, {MODEL2}]\ndirections: [x, z]\nfrequency: 30\namplitude: 200\ntool_mass: [2, 5]\n"
        "duration: 1\nforcing:\n  noise:\n    random: {band: [25, 200], realisations: 5, seed: 11}\n"
    )
    stores = []
    for batch, workers in ((1, 1), (7, 2), (256, 1)):
        path = tmp_path / f"b{batch}.yaml"
        path.write_text(text + f"batch_size: {batch}\ncluster: {{workers: {workers}, threads_per_worker: 1}}\n")
        stores.append(hte_sweep.run(path, tmp_path / f"b{batch}.zarr", progress=False))
    alone = hte_sweep.simulate(
        models=MODEL2,
        directions="z",
        frequency=30,
        duration=1.0,
        tool_mass=5.0,
        amplitude=200.0,
        forcing=noise(realisations=5, seed=11),
    )
    first = stores[0]
    for other in stores[1:]:
        for name in ("energy", "input_energy", "weighted_acceleration"):
            assert first[name].values.tobytes() == other[name].values.tobytes(), name
    sel = dict(model=MODEL2, direction="z", tool_mass=5.0)
    assert first["energy"].sel(sel).values.tobytes() == alone["energy"].values.tobytes()  # scalars given


def test_a_realisation_is_the_same_in_any_study():
    """A record depends on its seed and index alone: realisation 2 of 3 equals realisation 2 of 5."""
    kw = dict(models=MODEL1, directions="z", duration=1.0, **KW)
    three = hte_sweep.simulate(forcing=noise(realisations=3, seed=9), **kw)
    five = hte_sweep.simulate(forcing=noise(realisations=5, seed=9), **kw)
    assert three["energy"].isel(realisation=2).values.tobytes() == five["energy"].isel(realisation=2).values.tobytes()


def _sine_recording(path, duration, rate, frequency=30.0):
    t = np.arange(round(duration * rate) + 1) / rate
    path.write_text("time,force\n" + "".join(f"{float(x)!r},{math.sin(2 * math.pi * frequency * x)!r}\n" for x in t))


def test_a_recorded_sine_is_the_sine_within_the_interpolation_error(tmp_path):
    """Energies of a sine recorded at 1000 and 2000 samples per second against the sine: the error is
    small and falls with the fourth power of the spacing, as the interpolation's does."""
    kw = dict(models=[MODEL1, MODEL2], directions=["x", "z"], frequency=30.0, duration=2.0, dt=1 / 7680, **KW)
    sine = hte_sweep.simulate(**kw)
    errors = []
    for rate in (1000.0, 2000.0):
        _sine_recording(tmp_path / "sine.csv", 2.0, rate)
        recording = {"rec": {"recording": {"file": str(tmp_path / "sine.csv")}}}
        recorded = hte_sweep.simulate(forcing=recording, **kw).isel(forcing=0)  # a named waveform: a dim
        errors.append(
            max(
                float(np.max(np.abs(recorded[name].values - sine[name].values) / np.abs(sine[name].values)))
                for name in ("energy", "input_energy", "work")
            )
        )
    assert errors[1] < 1e-5 and errors[0] / errors[1] > 10, errors
    w_h = 2 * math.pi * 30.0 / 2000.0
    # The interpolation itself, at the times between the samples.
    from hte_sweep.engine.forcing import parse
    from hte_sweep.engine.forcing.sampled import interpolate

    (w,) = parse({"r": {"recording": {"file": str(tmp_path / "sine.csv")}}})
    t = np.linspace(0.1, 1.9, 100_001)
    value, slope = interpolate(w.table(), w.spacing(), t)
    assert np.max(np.abs(value - np.sin(2 * np.pi * 30 * t))) < w_h**4 / 384 * 1.5
    assert np.max(np.abs(slope / (2 * np.pi * 30) - np.cos(2 * np.pi * 30 * t))) < w_h**3


def test_a_wav_recording_is_its_csv(tmp_path):
    rate = 4000
    t = np.arange(rate + 1) / rate
    samples = np.round(0.5 * np.sin(2 * np.pi * 40 * t) * 32767).astype("<i2")
    with wave.open(str(tmp_path / "f.wav"), "wb") as out:
        out.setnchannels(1)
        out.setsampwidth(2)
        out.setframerate(rate)
        out.writeframes(samples.tobytes())
    (tmp_path / "f.csv").write_text(
        "time,force\n" + "".join(f"{k / rate!r},{s / 32768!r}\n" for k, s in enumerate(samples.tolist()))
    )
    kw = dict(models=MODEL1, directions="z", duration=1.0, **KW)
    a = hte_sweep.simulate(forcing={"recording": {"file": str(tmp_path / "f.wav")}}, **kw)
    b = hte_sweep.simulate(forcing={"recording": {"file": str(tmp_path / "f.csv")}}, **kw)
    np.testing.assert_allclose(a["energy"].values, b["energy"].values, rtol=1e-12)


# --- bad input -------------------------------------------------------------------------


def error_of(forcing, **kw):
    args = dict(models=MODEL1, directions="z", duration=1.0) | kw
    with pytest.raises(InputError) as info:
        hte_sweep.simulate(forcing=forcing, **args)
    return str(info.value)


@pytest.mark.parametrize(
    ("spec", "message"),
    [
        ({"band": [200, 25]}, "forcing.n.random.band: f_lo must be below f_hi, got [200, 25]"),
        ({"band": [100, 100]}, "forcing.n.random.band: f_lo must be below f_hi, got [100, 100]"),
        ({"band": [25]}, "forcing.n.random.band: expected [f_lo, f_hi] in Hz, got [25]"),
        ({"band": [25, 200], "realisations": 0}, "forcing.n.random.realisations: must be between 1 and 10,000, got 0"),
        ({"band": [25, 200], "realisations": 10**7}, "forcing.n.random.realisations: must be between 1 and 10,000"),
        ({"band": [25, 200], "realisations": 2.5}, "forcing.n.random.realisations: expected a whole number, got 2.5"),
        ({"band": [25, 200], "seed": -1}, "forcing.n.random.seed: expected a whole number, zero or positive"),
        ({"band": [25, 200], "rms": 0}, "forcing.n.random.rms: must be positive, got 0"),
        (
            {"band": [25, 200], "third_octaves": {25: 1}},
            "forcing.n.random: give one of band, third_octaves or spectrum",
        ),
        ({"rms": 1}, "forcing.n.random: give one of band, third_octaves or spectrum"),
        ({"bands": [25, 200]}, "forcing.n.random.bands: unknown key; did you mean 'band'?"),
        ({"third_octaves": {30: 1}}, "forcing.n.random.third_octaves[30]: 30 Hz is no 1/3-octave band centre"),
        ({"third_octaves": {25: 0}}, "forcing.n.random.third_octaves: every level is 0"),
        ({"spectrum": {"hz": [10, 5], "psd": [1, 1]}}, "forcing.n.random.spectrum.hz[1]: hz must increase strictly"),
        ({"spectrum": {"hz": [10, 20], "psd": [1, -1]}}, "forcing.n.random.spectrum.psd[1]: must be zero or positive"),
    ],
)
def test_bad_random_definitions_name_the_key(spec, message):
    assert error_of({"n": {"random": spec}}).startswith(message)


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("hz,psd\n10,1\n10,2\n", "line 3: hz must increase strictly, got 10 after 10"),
        ("hz,psd\n10,1\n20,x\n", "line 3, column psd: expected a finite number, got 'x'"),
        ("hz,psd\n10,1\n20,-1\n", "line 3, column psd: must be zero or positive, got -1"),
        ("hz,power\n10,1\n20,1\n", "line 1: expected the columns hz and psd, got hz, power"),
        ("hz,psd\n10,1\n", "a spectrum needs at least 2 points, got 1"),
        ("hz,psd\n10,0\n20,0\n", "every psd value is 0"),
    ],
)
def test_a_bad_psd_file_is_refused_naming_the_file_and_line(tmp_path, text, message):
    (tmp_path / "psd.csv").write_text(text)
    got = error_of({"n": {"random": {"spectrum": {"file": str(tmp_path / "psd.csv")}}}})
    assert got.startswith("forcing.n.random.spectrum.file: ") and message in got, got


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("time,force\n0,0\n0.001,nan\n0.002,1\n", "line 3, column force: expected a finite number, got 'nan'"),
        ("time,force\n0,0\n0.002,1\n0.001,1\n", "line 4: time must increase strictly, got 0.001 after 0.002"),
        ("time,force\n0,1\n", "has 1 sample; a recording needs at least 2"),
        ("time,force\n0,1\n0.001,1\n0.003,1\n0.004,1\n", "samples must be uniformly spaced"),
        ("t,f\n0,1\n1,1\n", "line 1: expected the columns time and force"),
    ],
)
def test_a_bad_recording_is_refused_naming_the_file_and_line(tmp_path, text, message):
    (tmp_path / "f.csv").write_text(text)
    got = error_of({"r": {"recording": {"file": str(tmp_path / "f.csv")}}}, duration=0.001)
    assert got.startswith("forcing.r.recording.file: ") and message in got, got


def test_a_recording_shorter_than_the_duration_is_refused(tmp_path):
    _sine_recording(tmp_path / "s.csv", 0.5, 1000.0)
    got = error_of({"r": {"recording": {"file": str(tmp_path / "s.csv")}}}, duration=1.0)
    assert got.startswith("duration: 1 s is longer than the recording of forcing.r (0.5 s, 501 samples)")
    got = error_of({"r": {"recording": {"file": str(tmp_path / "s.csv"), "sha256": "0" * 64}}}, duration=0.5)
    assert got.startswith("forcing.r.recording.sha256: ") and "has changed since" in got


def test_the_spectral_lines_of_a_record_hold_its_mean_square(tmp_path):
    """The lines of a record sum to its mean square, the Nyquist line (a real cosine) included."""
    from hte_sweep.engine.forcing import parse

    rate = 1000
    t = np.arange(2 * rate + 1) / rate
    force = 0.3 + np.cos(np.pi * rate * t) + 0.5 * np.sin(2 * np.pi * 40 * t + 0.3)  # DC, Nyquist, 40 Hz
    (tmp_path / "f.csv").write_text("time,force\n" + "".join(f"{float(a)!r},{float(b)!r}\n" for a, b in zip(t, force)))
    (w,) = parse({"r": {"recording": {"file": str(tmp_path / "f.csv")}}})
    w = w.for_duration(2.0)
    omega, squared = w.lines(30.0)
    assert squared.sum() / 2 == pytest.approx(1.0 + 0.125, rel=1e-9)
    assert omega[np.argmax(squared)] == pytest.approx(np.pi * rate)


def test_studies_that_cannot_hold_random_forces_are_refused():
    assert error_of(noise(), frequency=[30, 40]).startswith(
        "frequency: forcing.noise does not depend on the frequency; a study with a random or recorded force takes one value"
    )
    assert error_of({**noise(realisations=2), "sine": {"sine": {}}}).startswith(
        "forcing.sine: a study of random forces (forcing.noise) holds no deterministic waveform beside them"
    )
    assert error_of(
        {"a": {"random": {**BAND, "realisations": 2}}, "b": {"random": {**BAND, "realisations": 3}}}
    ).startswith("forcing.b.random.realisations: 3 differs from the 2 of forcing.a")
    assert error_of(noise(), integrator="harmonic").startswith(
        "forcing.noise: a random force is not periodic; integrator harmonic needs a periodic force: use spectral"
    )
    assert error_of(None, integrator="spectral").startswith("forcing.sine: integrator spectral takes random forces")
    assert error_of({"n": {"random": {"band": [30.01, 30.05]}}}, duration=10.0).startswith(
        "forcing.n.random: its spectrum (30.01-30.05 Hz) holds no line of a record of the duration (lines every 0.1 Hz)"
    )


def test_a_band_beyond_the_models_range_is_warned_of():
    with pytest.warns(hte_sweep.ValidityRangeWarning, match="forcing.noise components from 5 to 800 Hz"):
        hte_sweep.simulate(
            models=MODEL1,
            directions="z",
            duration=0.1,
            integrator="spectral",
            forcing={"noise": {"random": {"band": [5, 800]}}},
        )


def test_the_example_of_the_docs_runs():
    from .docs_text import python_blocks, section

    (code,) = python_blocks(section("random"))
    exec(compile(code, "docs/random.md", "exec"), {})


@pytest.mark.parametrize("model", [MODEL1, MODEL2])
def test_spectral_of_a_narrow_band_is_harmonic_at_its_centre(model):
    """E|x y| of Gaussians and the period mean of |x y| of two sinusoids are one function of the phase
    angle: a band of 0.02 Hz about 30 Hz, rms F0 / sqrt(2), gives the sine's steady-state energies."""
    kw = dict(models=model, directions=["x", "y", "z"], duration=300.0, **KW)
    narrow = hte_sweep.simulate(integrator="spectral", forcing={"random": {"band": [29.99, 30.01]}}, **kw)
    sine = hte_sweep.simulate(integrator="harmonic", frequency=30.0, **kw)
    for name in ("energy_point", "input_energy", "work", "weighted_acceleration"):
        a, b = narrow[name].values.ravel(), sine[name].values.ravel()
        keep = np.isfinite(b) & (np.abs(b) > 1e-9 * np.nanmax(np.abs(b)))
        np.testing.assert_allclose(a[keep], b[keep], rtol=1e-6, err_msg=name)
