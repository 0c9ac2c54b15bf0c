"""Vibration measures against references independent of the code under test: the ISO 8041-1 table of
W_h, a time-domain simulation from rest (tests/naive.py) weighted with a digital W_h filter, impedances
assembled by hand and by tests/naive.py, limits derived by hand, and exposures worked out by hand."""

import csv
import io
import math

import matplotlib.image
import numpy as np
import pytest
import xarray as xr
import yaml
from scipy import signal

import hte_sweep
from hte_sweep.analysis.impedance import driving_point_impedance
from hte_sweep.outputs.measures_plots import impedance_csv, impedance_figures
from hte_sweep.results.compute import compute
from hte_sweep.results.measures import MEASURES, case_measures, wh_squared
from hte_sweep.results.variables import STATUS_NONFINITE, VARIABLES
from hte_sweep.study.build import build
from hte_sweep.study.models import assemble, library
from hte_sweep.sweep.worker import scale_to_amplitudes

from . import naive
from .conftest import MODEL1, MODEL2

daily_exposure, exposure, impedance, wh = (
    hte_sweep.daily_exposure,
    hte_sweep.exposure,
    hte_sweep.impedance,
    hte_sweep.wh,
)


def custom_library(tmp_path, models):
    path = tmp_path / "models.yaml"
    path.write_text(yaml.safe_dump({"models": models}, sort_keys=False))
    return library([path]), path


# ---------------------------------------------------------------------------------------------
# W_h

# ISO 8041-1:2017 Annex B, Table B.6 (W_h): the design-goal weighting factor (4 significant
# figures) and phase [degrees] per one-third-octave band n, at the true band centre 10^(n/10) Hz.
# Source: the transcription of the standard in the repository jmrplens/phonometry, file
# tests/reference_data/vibration.py (ISO8041_1_ANNEX_B_FACTORS["Wh"] and
# ISO8041_1_ANNEX_B_PHASES_DEG["Wh"], commit 08749ca058d53383567ad9b9268455d945694457).
# The phase runs on one continuous branch (from near +180 degrees down past -180).
WH_TABLE_B6 = [  # (n, |W_h|, phase [deg])
    (-1, 0.01586, 168.1),
    (0, 0.02514, 165.0),
    (1, 0.03985, 161.0),
    (2, 0.06314, 155.9),
    (3, 0.09992, 149.3),
    (4, 0.1576, 140.8),
    (5, 0.2461, 129.7),
    (6, 0.3754, 115.2),
    (7, 0.5450, 96.7),
    (8, 0.7272, 74.91),
    (9, 0.8731, 51.74),
    (10, 0.9514, 29.15),
    (11, 0.9576, 7.81),
    (12, 0.8958, -12.05),
    (13, 0.7820, -29.71),
    (14, 0.6471, -44.37),
    (15, 0.5192, -55.89),
    (16, 0.4111, -64.78),
    (17, 0.3244, -71.7),
    (18, 0.2560, -77.27),
    (19, 0.2024, -81.94),
    (20, 0.1602, -86.06),
    (21, 0.1270, -89.92),
    (22, 0.1007, -93.75),
    (23, 0.07988, -97.8),
    (24, 0.06338, -102.3),
    (25, 0.05026, -107.5),
    (26, 0.03980, -113.8),
    (27, 0.03137, -121.7),
    (28, 0.02447, -131.8),
    (29, 0.01862, -144.7),
    (30, 0.01346, -160.8),
    (31, 0.008940, -179.2),
    (32, 0.005359, -197.5),
    (33, 0.002950, -213.5),
    (34, 0.001544, -226.2),
    (35, 0.0007878, -235.9),
    (36, 0.0003978, -243.3),
]


def test_wh_matches_iso8041_table_b6():
    n, factor, phase = (np.array(col) for col in zip(*WH_TABLE_B6))
    w = wh(10.0 ** (n / 10.0))
    # Magnitude: within half a unit of the 4th significant figure the table prints.
    half_unit = 0.5 * 10.0 ** (np.floor(np.log10(factor)) - 3)
    assert np.all(np.abs(np.abs(w) - factor) <= half_unit), np.abs(w) - factor
    # Phase: to 0.1 degree, whatever branch the angle is taken on.
    difference = (np.degrees(np.angle(w)) - phase + 180.0) % 360.0 - 180.0
    assert np.all(np.abs(difference) <= 0.1), difference


def test_wh_at_the_iso8041_reference_frequency():
    # ISO 8041-1 Table 1: W_h = 0.2020 at 500 rad/s = 79.577 Hz.
    assert round(abs(wh(79.577)), 4) == 0.2020
    assert round(abs(wh(500.0 / (2 * math.pi))), 4) == 0.2020
    assert hte_sweep.wh is wh and "wh" in hte_sweep.__all__


def wh_analog_zpk():
    """W_h as zeros, poles and gain, built here section by section (not from hte_sweep).

    H_h = s^2 / (s^2 + w1 s / Q1 + w1^2), H_l = w2^2 / (s^2 + w2 s / Q2 + w2^2),
    H_t = (w4^2 / w3) (s + w3) / (s^2 + w4 s / Q4 + w4^2).
    """
    w1, w2, w3, w4 = 2 * np.pi * 10**0.8, 2 * np.pi * 10**3.1, 100.0, 100.0
    q1 = q2 = 1 / np.sqrt(2)
    q4 = 0.64
    poles = np.concatenate(
        [np.roots([1, w1 / q1, w1**2]), np.roots([1, w2 / q2, w2**2]), np.roots([1, w4 / q4, w4**2])]
    )
    return np.array([0.0, 0.0, -w3]), poles, w2**2 * w4**2 / w3


def test_wh_equals_the_analog_cascade_by_another_route():
    f = np.geomspace(0.1, 1e5, 200)
    _, response = signal.freqs_zpk(*wh_analog_zpk(), worN=2 * np.pi * f)
    np.testing.assert_allclose(wh(f), response, rtol=1e-12)


def test_the_real_route_to_wh_squared_is_the_complex_one():
    f = np.geomspace(0.1, 1e5, 300)
    np.testing.assert_allclose(wh_squared(f), np.abs(wh(f)) ** 2, rtol=1e-13)


def test_wh_keeps_the_shape_and_gives_a_complex_number_for_a_number():
    assert isinstance(wh(30.0), complex)
    assert wh([[10.0, 20.0], [30.0, 40.0]]).shape == (2, 2)


@pytest.mark.parametrize("bad", [0.0, -1.0, math.nan, math.inf, [10.0, 0.0], [10.0, math.nan], "abc", []])
def test_wh_refuses_bad_frequency(bad):
    with pytest.raises(ValueError, match=r"^frequency: "):
        wh(bad)


def test_wh_error_names_the_value():
    with pytest.raises(ValueError, match=r"got -3\.0"):
        wh([10.0, -3.0])


# ---------------------------------------------------------------------------------------------
# The per-case measures against a time-domain simulation from rest (tests/naive.py)

TRANSIENT = 3.0  # s from rest before the measurement: a whole number of periods of every case below
WINDOW = 1.0  # s measured after it: 30 periods of 30 Hz, 40 of 40 Hz
SAMPLES = 256  # per period of the highest component: 7680 or 23040 Hz
CHUNK = 512  # steps per chunk of the naive trajectory (its matrix exponentials are cheapest so)
ROTARY = {
    "components": [
        {"ratio": 1},
        {"ratio": 2, "amplitude": 0.5, "phase": 90},
        {"ratio": 3, "amplitude": 0.25, "phase": 45},
    ]
}
SPLIT = {
    "split": {
        "directions": {
            "z": {  # the force on point 1, the tool on point 2
                "points": [{"mass": 0.5}, {"mass": 0.2}],
                "elements": [{"between": ["ground", 1], "k": 2000, "c": 40}, {"between": [1, 2], "k": 30000, "c": 60}],
                "tool_point": 2,
                "force_point": 1,
            }
        }
    }
}
# name: (model, direction, tool mass [kg], fundamental [Hz], F0 [N], forcing, the naive components)
CASES = {
    "model 2 z, sine": (MODEL2, "z", 5.0, 30.0, 200.0, None, [(200.0, 30.0, 0.0)]),
    "model 1 z, rotary": (
        MODEL1,
        "z",
        5.0,
        30.0,
        100.0,
        ROTARY,
        [(100.0, 30.0, 0.0), (50.0, 60.0, math.pi / 2), (25.0, 90.0, math.pi / 4)],
    ),
    "force and tool apart, 40 Hz": (
        "split",
        "z",
        2.0,
        40.0,
        50.0,
        {"components": [{"ratio": 1, "phase": 17.0}]},
        [(50.0, 40.0, math.radians(17.0))],
    ),
}


def naive_system(model, direction, tool_mass):
    """(M, C, K, force index, tool index) from tests/naive.py, the split chain written out here."""
    if model == "split":
        M, C, K, fi = naive.assemble(
            [0.5, 0.2],
            [(0, None, 2000.0, 40.0), (0, 1, 30000.0, 60.0)],
            tool_point=1,
            force_point=0,
            tool_mass=tool_mass,
        )
        return M, C, K, fi, 1
    M, C, K, fi = naive.system(model, direction, tool_mass)
    return M, C, K, fi, naive.chain(model, direction)[2]


def rms(x):
    return float(np.sqrt(np.mean(x**2)))


def joined(chunks, index):
    """One array of the naive trajectory's chunks (``index`` 3: u, 4: v, 5: a), each shared node once."""
    return np.concatenate([c[index][..., (0 if k == 0 else 1) :] for k, c in enumerate(chunks)], axis=-1)


@pytest.fixture(scope="module")
def time_domain(tmp_path_factory):
    """Per case: the measures of the results dataset and of a naive run from rest after the transient."""
    _, model_file = custom_library(tmp_path_factory.mktemp("split"), SPLIT)
    out = {}
    for name, (model, direction, tool_mass, f, f0, forcing, components) in CASES.items():
        ds = hte_sweep.simulate(
            models=model,
            directions=direction,
            frequency=f,
            amplitude=f0,
            tool_mass=tool_mass,
            forcing=forcing,
            duration=1.0,
            integrator="harmonic",
            model_files=[model_file],
        )
        M, C, K, fi, tool = naive_system(model, direction, tool_mass)
        assert np.max(np.linalg.eigvals(naive._first_order(M, C, K)).real) < -5.0  # e^-15 left at 3 s
        chunks = list(naive.trajectory_chunks(M, C, K, fi, components, TRANSIENT + WINDOW, SAMPLES, chunk_steps=CHUNK))
        h = chunks[0][1]
        u, v, a = joined(chunks, 3), joined(chunks, 4), joined(chunks, 5)[tool]
        start = round(TRANSIENT / h)
        keep = slice(start, round((TRANSIENT + WINDOW) / h))  # whole periods, the end node left out
        sos = signal.zpk2sos(*signal.bilinear_zpk(*wh_analog_zpk(), 1.0 / h))
        weighted = signal.sosfilt(sos, a)  # its own transient decays at 28 1/s
        # The energies of the window, from the state at its start (the force is periodic over 3 s).
        window = naive.energies(
            M, C, K, fi, components, WINDOW, SAMPLES, t0_state=(u[:, start], v[:, start]), chunk_steps=CHUNK
        )
        out[name] = {
            "dataset": ds,
            "rms": rms(a[keep]),
            "weighted_rms": rms(weighted[keep]),
            "dissipation_rate": window["dissipated"] / WINDOW,
            "work_rate": window["work"] / WINDOW,
        }
    return out


@pytest.mark.parametrize("case", list(CASES))
def test_tool_acceleration_rms_matches_a_naive_run_after_the_transient(time_domain, case):
    got = time_domain[case]["dataset"].tool_acceleration_rms.item()
    # Measured 1e-15 to 2e-13: both are exact, the sampled mean of whole periods is the period mean.
    assert got == pytest.approx(time_domain[case]["rms"], rel=1e-9)


@pytest.mark.parametrize("case", list(CASES))
def test_weighted_acceleration_matches_a_digitally_weighted_naive_run(time_domain, case):
    got = time_domain[case]["dataset"].weighted_acceleration.item()
    # Measured 7e-6 to 5e-5: the bilinear transform's frequency warping, (pi f / fs)^2 / 3 = 5e-5 in
    # frequency at 30 Hz and 7680 samples per second; the issue asks for 0.5 %.
    assert got == pytest.approx(time_domain[case]["weighted_rms"], rel=2e-4)


@pytest.mark.parametrize("case", list(CASES))
def test_absorbed_power_is_the_per_period_increment_of_the_dissipated_energy(time_domain, case):
    got = time_domain[case]["dataset"].absorbed_power.item()
    # Measured 2e-14 to 6e-13 (dissipated) and 1e-13 to 1.2e-12 (work) after 3 s (transient e^-15).
    assert got == pytest.approx(time_domain[case]["dissipation_rate"], rel=1e-6)
    assert got == pytest.approx(time_domain[case]["work_rate"], rel=1e-6)


def test_absorbed_power_of_the_seed_study_is_the_physics_reference_table():
    # docs/physics.md, section 8.1: P and DIS / T [W] of the seed study, and their ratio.
    table = {
        (MODEL1, "x"): (0.980, 6.82),
        (MODEL1, "y"): (2.261, 4.22),
        (MODEL1, "z"): (5.301, 8.90),
        (MODEL2, "x"): (0.923, 11.96),
        (MODEL2, "y"): (1.970, 3.98),
        (MODEL2, "z"): (5.030, 13.22),
    }
    ds = hte_sweep.simulate(integrator="harmonic", duration=300.0).squeeze()
    for (model, direction), (power, dis_rate) in table.items():
        case = ds.sel(model=model, direction=direction)
        assert round(case.absorbed_power.item(), 3) == power
        assert round(case.energy.sel(kind="dissipation").item() / 300.0, 2) == dis_rate
        # The steady state's dissipated energy is the absorbed power times the duration.
        assert case.dissipated.item() == pytest.approx(300.0 * case.absorbed_power.item(), rel=1e-12)


def test_a_long_run_dissipates_the_absorbed_power_but_for_the_transient():
    # rk4 from rest over 20 s: dissipated / T exceeds the steady power by the start-up transient only,
    # which decays at 8.5 1/s (model 1 z, 5 kg; docs/physics.md, section 6).
    short, long = (hte_sweep.simulate(models=MODEL1, directions="z", duration=t).squeeze() for t in (10.0, 20.0))
    power = long.absorbed_power.item()
    assert short.absorbed_power.item() == power  # independent of the integration
    transient = long.dissipated.item() - 20.0 * power
    assert 0 < transient < 1e-3 * long.dissipated.item()
    # The transient's share is the same after 10 s and after 20 s: the 10 s between add P * 10 s.
    # Measured 8e-8 of the dissipated energy: rk4's own error at its default step (README: 4e-7).
    assert abs(short.dissipated.item() - 10.0 * power - transient) < 1e-6 * long.dissipated.item()


def test_components_at_one_frequency_are_one_sine():
    base = dict(models=MODEL1, directions="y", frequency=30.0, tool_mass=3.0, duration=1.0, integrator="harmonic")
    whole = hte_sweep.simulate(amplitude=200.0, **base)
    halves = hte_sweep.simulate(
        amplitude=200.0,
        forcing={"components": [{"ratio": 1, "amplitude": 0.5}, {"hz": 30.0, "amplitude": 0.5}]},
        **base,
    )
    cancelled = hte_sweep.simulate(
        amplitude=200.0, forcing={"components": [{"ratio": 1}, {"hz": 30.0, "phase": 180}]}, **base
    )
    quadrature = hte_sweep.simulate(
        amplitude=100.0, forcing={"components": [{"ratio": 1}, {"ratio": 1, "phase": 90}]}, **base
    )
    for name in MEASURES:
        assert halves[name].item() == pytest.approx(whole[name].item(), rel=1e-12)
        assert abs(cancelled[name].item()) < 1e-12 * whole[name].item()
        # 100 N twice, 90 degrees apart, is one sine of 100 sqrt(2) N: half the power of 200 N.
        scale = 0.5 if name == "absorbed_power" else math.sqrt(0.5)
        assert quadrature[name].item() == pytest.approx(scale * whole[name].item(), rel=1e-12)


def test_distinct_frequencies_add_in_mean_square_and_power():
    base = dict(
        models=MODEL2,
        directions="x",
        frequency=30.0,
        amplitude=100.0,
        tool_mass=5.0,
        duration=1.0,
        integrator="harmonic",
    )
    total = hte_sweep.simulate(forcing=ROTARY, **base)
    parts = [hte_sweep.simulate(forcing={"components": [component]}, **base) for component in ROTARY["components"]]
    for name in ("tool_acceleration_rms", "weighted_acceleration"):
        assert total[name].item() == pytest.approx(math.sqrt(sum(p[name].item() ** 2 for p in parts)), rel=1e-12)
    assert total.absorbed_power.item() == pytest.approx(sum(p.absorbed_power.item() for p in parts), rel=1e-12)


def test_a_case_is_the_same_bits_whatever_the_cases_beside_it():
    study = build(
        directions=["x", "z"],
        frequency=[20.0, 31.5, 80.0],
        amplitude=[0.0, 200.0],
        tool_mass=[2.0, 5.0],
        forcing={"sine": {"components": [{"ratio": 1}]}, "rotary": ROTARY},
        integrator="harmonic",
        duration=1.0,
    )
    cases = study.cases()
    systems = [study.library.system(m, d, float(t)) for m, d, t in zip(cases.model, cases.direction, cases.tool_mass)]
    together = case_measures(systems, cases.forcing, cases.frequency, cases.amplitude)
    order = np.random.default_rng(1).permutation(len(cases))
    shuffled = case_measures(
        [systems[n] for n in order], cases.forcing[order], cases.frequency[order], cases.amplitude[order]
    )
    for name in MEASURES:
        assert together[name][order].tobytes() == shuffled[name].tobytes(), name
        for n in (0, 13, len(cases) - 1):
            alone = case_measures([systems[n]], cases.forcing[[n]], cases.frequency[[n]], cases.amplitude[[n]])
            assert alone[name].tobytes() == together[name][[n]].tobytes(), name
    zero = cases.amplitude == 0
    assert all(np.all(together[name][zero] == 0) and np.all(together[name][~zero] > 0) for name in MEASURES)


def test_amplitude_scaling_gives_what_running_each_amplitude_gives():
    grid = dict(directions="z", frequency=[20.0, 80.0], tool_mass=5.0, duration=1.0, integrator="harmonic")
    run = hte_sweep.simulate(amplitude=[0.0, 100.0, 300.0], **grid)
    reference = hte_sweep.simulate(amplitude=[100.0], **grid)
    scaled = scale_to_amplitudes(
        {name: reference[name].values for name in VARIABLES}, np.array([0.0, 100.0, 300.0]), 100.0
    )
    for name in MEASURES:
        assert VARIABLES[name].amplitude_power == (2 if name == "absorbed_power" else 1)
        np.testing.assert_allclose(scaled[name], run[name].values, rtol=1e-14, atol=0)


def test_a_failed_integration_keeps_the_steady_state_measures(tmp_path):
    # A light point on a stiff spring: rk4 at dt = 5e-4 s is far outside its stability region, the
    # state becomes non-finite. The measures do not depend on the integration (nan_when_failed=False).
    _, path = custom_library(
        tmp_path,
        {
            "stiff": {
                "directions": {
                    "z": {
                        "points": [{"mass": 0.001}, {"mass": 0.1}],
                        "elements": [
                            {"between": ["ground", 1], "k": 10_000_000, "c": 1},
                            {"between": [1, 2], "k": 1000, "c": 10},
                        ],
                        "tool_point": 2,
                        "force_point": 2,
                    }
                }
            }
        },
    )
    grid = dict(models="stiff", directions="z", frequency=20.0, amplitude=200.0, tool_mass=2.0, duration=0.5)
    failed = compute(build(**grid, dt=5e-4, check_stability=False, model_files=[path]))
    steady = hte_sweep.simulate(**grid, integrator="harmonic", model_files=[path])
    assert failed["status"].tolist() == [STATUS_NONFINITE] and np.isnan(failed["work"]).all()
    for name in MEASURES:
        assert not VARIABLES[name].nan_when_failed
        assert failed[name].tobytes() == steady[name].values.ravel().tobytes(), name


def test_an_undamped_chain_absorbs_nothing_and_has_no_steady_state_at_resonance(tmp_path):
    # One point of m = 0.5 kg on a spring to ground, no damper; a 0.5 kg tool: M = 1 kg. Driven at
    # w the steady acceleration is F / (M - k / w^2); at w^2 = k / M there is no steady state.
    w0 = 2 * math.pi * 1.0
    lib, _ = custom_library(
        tmp_path,
        {
            "undamped": {
                "directions": {
                    "z": {
                        "points": [{"mass": 0.5}],
                        "elements": [{"between": ["ground", 1], "k": w0 * w0, "c": 0}],
                        "tool_point": 1,
                        "force_point": 1,
                    }
                }
            }
        },
    )
    system = lib.system("undamped", "z", 0.5)
    sine = hte_sweep.engine.forcing.SINE
    got = case_measures([system] * 2, [sine] * 2, [1.0, 3.0], [10.0, 10.0])
    assert all(math.isnan(got[name][0]) for name in MEASURES)
    assert got["tool_acceleration_rms"][1] == pytest.approx(10.0 / (1.0 - 1.0 / 9.0) / math.sqrt(2), rel=1e-12)
    assert got["absorbed_power"][1] == 0.0


# ---------------------------------------------------------------------------------------------
# Driving-point mechanical impedance


def test_dpmi_of_a_one_point_chain(tmp_path):
    m, k, c = 0.8, 5000.0, 60.0
    _, path = custom_library(
        tmp_path,
        {
            "one": {
                "directions": {
                    "z": {
                        "points": [{"mass": m}],
                        "elements": [{"between": ["ground", 1], "k": k, "c": c}],
                        "tool_point": 1,
                        "force_point": 1,
                    }
                }
            }
        },
    )
    f = np.geomspace(0.1, 1e4, 50)
    w = 2 * np.pi * f
    ds = impedance("one", "z", f, model_files=path)  # one file, or a list of them
    want = c + 1j * (w * m - k / w)  # F = (i w m + c + k / (i w)) v
    np.testing.assert_allclose(ds.impedance.values, want, rtol=1e-12)


def two_point_impedance(f, m1, m2, k1, c1, k2, c2, tool):
    """Z at point ``tool`` (1 or 2) of ground -(k1, c1)- m1 -(k2, c2)- m2, by impedances.

    The ground element and m1 load point 1 in parallel: Z1 = i w m1 + c1 + k1 / (i w); the
    element between the points has z2 = c2 + k2 / (i w). Driven at 2: the element force is
    f = z2 (v2 - v1) = Z1 v1, so f = z2 Z1 / (z2 + Z1) v2 and Z = i w m2 + z2 Z1 / (z2 + Z1).
    Driven at 1: m2 hangs on z2, f = z2 (v1 - v2) = i w m2 v2, so Z = Z1 + z2 i w m2 / (z2 + i w m2).
    """
    iw = 2j * np.pi * np.asarray(f)
    z1 = iw * m1 + c1 + k1 / iw
    z2 = c2 + k2 / iw
    if tool == 2:
        return iw * m2 + z2 * z1 / (z2 + z1)
    return z1 + z2 * iw * m2 / (z2 + iw * m2)


# ISO 10068:2012 model 1, z (physics reference, section 1): m1, m2, k1, c1, k2, c2.
MODEL1_Z = dict(m1=1.2458, m2=0.0742, k1=1000.0, c1=108.1, k2=50000.0, c2=142.4)


def test_dpmi_of_a_two_point_chain_builtin():
    f = np.geomspace(1.0, 5000.0, 60)
    ds = impedance(MODEL1, "z", f)
    np.testing.assert_allclose(ds.impedance.values, two_point_impedance(f, **MODEL1_Z, tool=2), rtol=1e-11)


@pytest.mark.parametrize("model", [MODEL1, MODEL2])
@pytest.mark.parametrize("direction", ["x", "y", "z"])
def test_dpmi_is_the_inverse_of_the_naive_dynamic_stiffness(model, direction):
    # tests/naive.py assembles M, C, K from the element lists of docs/physics.md, section 1.
    M, C, K, _ = naive.system(model, direction, 0.0)
    tool = naive.chain(model, direction)[2]
    f = np.geomspace(0.5, 5000.0, 40)
    w = 2 * np.pi * f
    want = [1 / (1j * wk * np.linalg.inv(K - wk**2 * M + 1j * wk * C)[tool, tool]) for wk in w]
    got = impedance(model, direction, f).impedance.values
    np.testing.assert_allclose(got, want, rtol=1e-11)


def test_dpmi_of_a_two_point_chain_with_the_tool_on_the_inner_point(tmp_path):
    p = dict(m1=0.6, m2=0.05, k1=800.0, c1=30.0, k2=20000.0, c2=90.0)
    _, path = custom_library(
        tmp_path,
        {
            "inner": {
                "directions": {
                    "y": {
                        "points": [{"mass": p["m1"]}, {"mass": [0.03, 0.02]}],  # a point of two masses summed
                        "elements": [
                            {"between": ["ground", 1], "k": p["k1"], "c": p["c1"]},
                            {"between": [1, 2], "k": p["k2"], "c": p["c2"]},
                        ],
                        "tool_point": 1,
                        "force_point": 2,
                    }
                }
            }
        },
    )
    f = np.geomspace(1.0, 5000.0, 60)
    got = impedance("inner", "y", f, model_files=[path]).impedance.values
    np.testing.assert_allclose(got, two_point_impedance(f, **p, tool=1), rtol=1e-11)


def test_impedance_dataset_layout_and_derived_variables():
    f = [10.0, 31.5, 100.0, 500.0]
    ds = impedance([MODEL1, MODEL2], ["x", "y", "z"], f)
    assert ds.impedance.dims == ("model", "direction", "frequency")
    assert ds.impedance.shape == (2, 3, 4)
    assert list(ds.model.values) == [MODEL1, MODEL2] and list(ds.direction.values) == ["x", "y", "z"]
    np.testing.assert_array_equal(ds.frequency.values, f)
    units = {
        "impedance": "N s/m",
        "impedance_magnitude": "N s/m",
        "impedance_phase": "degree",
        "apparent_mass": "kg",
        "apparent_mass_magnitude": "kg",
    }
    for name, unit in units.items():
        assert ds[name].attrs["units"] == unit and ds[name].attrs["long_name"]
    z = ds.impedance.values
    iw = 2j * np.pi * np.asarray(f)
    np.testing.assert_allclose(ds.apparent_mass.values, z / iw, rtol=1e-14)
    np.testing.assert_allclose(ds.apparent_mass_magnitude.values, np.abs(z) / (2 * np.pi * np.asarray(f)), rtol=1e-14)
    np.testing.assert_allclose(ds.impedance_magnitude.values, np.abs(z), rtol=1e-14)
    np.testing.assert_allclose(np.radians(ds.impedance_phase.values), np.angle(z), rtol=1e-14)


# Hand values from the physics reference (section 1): tool-point mass m_t (model 2: m3 + m4),
# dampers at the tool point C_tt, and the static stiffness at the tool point k_eff:
# model 1: k1 in series with k2; model 2: k3 in parallel with (k2 in series with k4) between
# points 1 and 3, in series with k1 to ground.
PARAMETERS = {
    (MODEL1, "x"): dict(m1=0.5479, m2=0.0391, k1=400, k2=0, c1=22.5, c2=202.6),
    (MODEL1, "y"): dict(m1=0.5374, m2=0.0100, k1=400, k2=17648, c1=38.3, c2=75.5),
    (MODEL1, "z"): dict(m1=1.2458, m2=0.0742, k1=1000, k2=50000, c1=108.1, c2=142.4),
    (MODEL2, "x"): dict(
        m1=0.4129, m2=0.0736, m3=0.0163, m4=0.0100, k1=400, k2=200, k3=4000, k4=8000, c1=20.0, c2=100, c3=144.6, c4=79.9
    ),
    (MODEL2, "y"): dict(
        m1=0.7600,
        m2=0.0521,
        m3=0.0060,
        m4=0.0028,
        k1=500,
        k2=100,
        k3=4907,
        k4=17943,
        c1=28.1,
        c2=39.7,
        c3=50.7,
        c4=14.3,
    ),
    (MODEL2, "z"): dict(
        m1=1.1252,
        m2=0.0769,
        m3=0.0200,
        m4=0.0100,
        k1=1000,
        k2=12000,
        k3=43635,
        k4=174542,
        c1=111.5,
        c2=39.3,
        c3=86.8,
        c4=121.0,
    ),
}


def tool_point_mass(model, p):
    return p["m2"] if model == MODEL1 else p["m3"] + p["m4"]


def tool_point_damping(model, p):
    return p["c2"] if model == MODEL1 else p["c3"] + p["c4"]


def static_shape(model, p):
    """Static displacements per unit force at the tool point, and the elements' stretches.

    Model 1: u1 = 1/k1, u2 - u1 = 1/k2. Model 2: k1 carries the whole force, u1 = 1/k1; between
    points 1 and 3, k3 in parallel with the branch k2 - point 2 - k4 (stiffness k2 k4/(k2 + k4)),
    u3 - u1 = 1/k13; the branch carries f_b = (u3 - u1) k2 k4/(k2 + k4), so u2 - u1 = f_b/k2 and
    u3 - u2 = f_b/k4. Returns (u_tool, {damper: stretch}).
    """
    if model == MODEL1:
        u1 = 1 / p["k1"]
        return u1 + 1 / p["k2"], {"c1": u1, "c2": 1 / p["k2"]}
    branch = p["k2"] * p["k4"] / (p["k2"] + p["k4"])
    u1, d13 = 1 / p["k1"], 1 / (p["k3"] + branch)
    f_b = d13 * branch
    return u1 + d13, {"c1": u1, "c2": f_b / p["k2"], "c3": d13, "c4": f_b / p["k4"]}


GROUNDED = [key for key in PARAMETERS if key != (MODEL1, "x")]
PHYSICS_LOW_FREQUENCY = {
    (MODEL1, "y"): (391.1, 36.66),
    (MODEL1, "z"): (980.4, 103.96),
    (MODEL2, "x"): (365.2, 18.49),
    (MODEL2, "y"): (454.6, 23.97),
    (MODEL2, "z"): (982.1, 107.58),
}
LOW, HIGH = 1e-3, 1e6  # Hz


def dpmi(model, direction, f):
    return complex(impedance(model, direction, f).impedance.item())


@pytest.mark.parametrize("model, direction", list(PARAMETERS))
def test_dpmi_high_frequency_limit_is_the_tool_point_mass_and_its_dampers(model, direction):
    # As w -> oo every other point is held still by its own inertia: Z = i w m_t + C_tt + O(1/w),
    # where C_tt sums the dampers at the tool point (the series corrections are imaginary at first
    # order, so Re Z approaches C_tt at second order).
    p = PARAMETERS[(model, direction)]
    z = dpmi(model, direction, HIGH)
    w = 2 * np.pi * HIGH
    assert z.imag / w == pytest.approx(tool_point_mass(model, p), rel=1e-6)
    assert z.real == pytest.approx(tool_point_damping(model, p), rel=1e-6)
    # Phase 90 degrees less the damper's share: arctan(C_tt / (w m_t)), 0.05 degree at most here.
    phase = 90.0 - np.degrees(np.arctan(tool_point_damping(model, p) / (w * tool_point_mass(model, p))))
    assert np.degrees(np.angle(z)) == pytest.approx(phase, abs=1e-6)


@pytest.mark.parametrize("model, direction", GROUNDED)
def test_dpmi_low_frequency_limit_is_the_static_stiffness(model, direction):
    # With K nonsingular, D -> K and Z = 1 / (i w [K^-1]_tt) + c_eff + O(w): a spring k_eff =
    # 1 / [K^-1]_tt, phase -> -90 degrees, |apparent mass| ~ k_eff / w^2. The real part is the
    # damping seen through the static deflection shape: c_eff = sum_e c_e (stretch_e / u_t)^2.
    p = PARAMETERS[(model, direction)]
    u_tool, stretch = static_shape(model, p)
    k_eff = 1 / u_tool
    c_eff = sum(p[c] * (s / u_tool) ** 2 for c, s in stretch.items())
    # The same k_eff and R0 = c_eff as docs/physics.md, section 8.4, works out.
    assert (round(k_eff, 1), round(c_eff, 2)) == PHYSICS_LOW_FREQUENCY[(model, direction)]
    z = dpmi(model, direction, LOW)
    w = 2 * np.pi * LOW
    assert -z.imag * w == pytest.approx(k_eff, rel=1e-6)
    assert z.real == pytest.approx(c_eff, rel=1e-4)
    assert np.degrees(np.angle(z)) < -89.0


def test_dpmi_of_model1_x_tends_to_a_damper_at_low_frequency():
    # Model 1 x has k2 = 0: K = [[k1, 0], [0, 0]] is singular, the tool point has no spring path
    # to ground and a static force on it has no static answer. The tool point hangs on c2 from
    # point 1, and point 1 on k1 (impedance k1 / (i w) -> oo), so as w -> 0
    # Z = i w m2 + c2 / (1 + c2 / Z1) = c2 + i w (m2 - c2^2 / k1) + O(w^2):
    # a finite, real DPMI (phase -> 0) instead of the spring-like 1/w of the other chains, and an
    # apparent mass that grows only as c2 / w. The numbers: c2 = 202.6 N s/m, and
    # m2 - c2^2 / k1 = 0.0391 - 202.6^2 / 400 = -102.58 kg (a damper on a soft spring).
    p = PARAMETERS[(MODEL1, "x")]
    z = dpmi(MODEL1, "x", LOW)
    w = 2 * np.pi * LOW
    assert z.real == pytest.approx(p["c2"], rel=1e-4)
    assert z.imag / w == pytest.approx(p["m2"] - p["c2"] ** 2 / p["k1"], rel=1e-4)
    assert abs(np.degrees(np.angle(z))) < 0.2
    am = impedance(MODEL1, "x", LOW).apparent_mass_magnitude.item()
    assert am * w == pytest.approx(p["c2"], rel=1e-4)
    # And the matrix is singular indeed, while D(w) is not for w > 0.
    system = assemble(library().chain(MODEL1, "x"), 0.0)
    assert np.linalg.matrix_rank(system.stiffness) == 1


def test_dpmi_is_passive():
    # Mean power F v / 2 Re Z >= 0 for a chain of masses, springs and dampers: phase within +-90.
    ds = impedance([MODEL1, MODEL2], ["x", "y", "z"], np.geomspace(1e-3, 1e6, 200))
    assert np.all(ds.impedance.real.values > 0)
    assert np.all(np.abs(ds.impedance_phase.values) < 90.0)


def test_driving_point_impedance_takes_any_point_of_an_assembled_system(lib):
    system = assemble(lib.chain(MODEL1, "z"), 0.0)
    f = np.array([5.0, 50.0, 500.0])
    np.testing.assert_allclose(
        driving_point_impedance(system, 0, f), two_point_impedance(f, **MODEL1_Z, tool=1), rtol=1e-11
    )


@pytest.mark.parametrize(
    "models, directions, frequency, match",
    [
        ("no_such_model", "z", 30.0, r"^models: unknown model 'no_such_model'"),
        ([MODEL1, "other"], "z", 30.0, r"^models: unknown model 'other'"),
        (MODEL1, "w", 30.0, r"^directions: .*'w'"),
        (MODEL1, ["x", "q"], 30.0, r"^directions: .*'q'"),
        ([], "z", 30.0, r"^models: empty"),
        (MODEL1, [], 30.0, r"^directions: empty"),
        ([MODEL1, MODEL1], "z", 30.0, r"^models: .* given twice"),
        (MODEL1, "z", 0.0, r"^frequency: .*got 0\.0"),
        (MODEL1, "z", [10.0, -5.0], r"^frequency: .*got -5\.0"),
        (MODEL1, "z", math.nan, r"^frequency: "),
        (MODEL1, "z", [[10.0, 20.0]], r"^frequency: .*1-D"),
    ],
)
def test_impedance_refuses_bad_input(models, directions, frequency, match):
    with pytest.raises(ValueError, match=match):
        impedance(models, directions, frequency)


# ---------------------------------------------------------------------------------------------
# Exposure


def test_daily_exposure_worked_example():
    # Three operations, by hand:
    #   a_1 = 4 m/s^2 for 2 h:   a^2 T = 16 * 2   = 32;  A_1(8) = 4 sqrt(2/8)   = 4 * 0.5  = 2
    #   a_2 = 8 m/s^2 for 0.5 h: a^2 T = 64 * 0.5 = 32;  A_2(8) = 8 sqrt(0.5/8) = 8 * 0.25 = 2
    #   a_3 = 2 m/s^2 for 4 h:   a^2 T = 4 * 4    = 16;  A_3(8) = 2 sqrt(4/8)   = sqrt(2) = 1.41421
    #   A(8) = sqrt((32 + 32 + 16) / 8) = sqrt(10) = 3.16228 = sqrt(2^2 + 2^2 + sqrt(2)^2)
    # above the action value 2.5, below the limit value 5.
    day = daily_exposure([(4.0, 2.0), (8.0, 0.5), (2.0, 4.0)])
    assert day.a8 == pytest.approx(math.sqrt(10.0), rel=1e-15)
    assert day.partial == pytest.approx((2.0, 2.0, math.sqrt(2.0)), rel=1e-15)
    assert day.hours == 6.5
    assert day.exceeds_action_value and not day.exceeds_limit_value


def test_daily_exposure_examples_of_iso5349_2():
    # ISO 5349-2:2001 Annex E, as transcribed in the repository jmrplens/phonometry, file
    # tests/reference_data/vibration.py (ISO5349_2_E21_A8, ISO5349_2_E3_A8): E.2.1, a single tool,
    # 7.4 m/s^2 for 2.5 h, A(8) = 4.1 m/s^2; E.3, forestry work of three tasks, 4.6 m/s^2 for 2 h,
    # 6.0 m/s^2 for 1 h and 3.6 m/s^2 for 2 h, A(8) = 3.6 m/s^2.
    assert round(daily_exposure([(7.4, 2.5)]).a8, 1) == 4.1
    assert round(daily_exposure([(4.6, 2.0), (6.0, 1.0), (3.6, 2.0)]).a8, 1) == 3.6


@pytest.mark.parametrize(
    "operations, match",
    [
        ([], r"^operations: empty"),
        ("abc", r"^operations: "),
        (None, r"^operations: "),
        ([(4.0, 2.0), (3.0,)], r"^operations\[1\]: "),
        ([(4.0, 2.0), 3.0], r"^operations\[1\]: "),
        ([(-4.0, 2.0)], r"^operations\[0\]\.a_hv: "),
        ([(math.nan, 2.0)], r"^operations\[0\]\.a_hv: "),
        ([(4.0, 2.0), (3.0, math.inf)], r"^operations\[1\]\.hours: "),
        ([(4.0, 2.0), (3.0, -1.0)], r"^operations\[1\]\.hours: .*got -1\.0"),
        ([(4.0, 2.0), (3.0, 0.0)], r"^operations\[1\]\.hours: must be a positive"),
        ([(4.0, "2")], r"^operations\[0\]\.hours: "),
        ([(4.0, 20.0), (3.0, 5.0)], r"^operations: the hours add up to 25"),
    ],
)
def test_daily_exposure_refuses_bad_operations(operations, match):
    with pytest.raises(ValueError, match=match):
        daily_exposure(operations)


def weighted_dataset(values, directions=("x", "y", "z")):
    """a_hw over (model, direction, frequency)."""
    return xr.Dataset(
        {"weighted_acceleration": (("model", "direction", "frequency"), np.asarray(values, float), {"units": "m/s^2"})},
        coords={"model": ["a", "b"], "direction": list(directions), "frequency": [30.0, 60.0]},
    )


def test_exposure_by_hand():
    # a_hv = sqrt(3^2 + 4^2 + 12^2) = 13 and sqrt(1 + 4 + 4) = 3 (and 2 x those, 0 x those).
    ds = weighted_dataset([[[3.0, 1.0], [4.0, 2.0], [12.0, 2.0]], [[6.0, 0.0], [8.0, 0.0], [24.0, 0.0]]])
    out = exposure(ds, hours=2.0)
    assert out.vibration_total_value.dims == ("model", "frequency")
    np.testing.assert_allclose(out.vibration_total_value.values, [[13.0, 3.0], [26.0, 0.0]], rtol=1e-15)
    # A(8) = a_hv sqrt(2/8) = a_hv / 2.
    np.testing.assert_allclose(out.daily_exposure.values, [[6.5, 1.5], [13.0, 0.0]], rtol=1e-15)
    # Hours to reach A(8) = 2.5: 8 (2.5/13)^2 = 0.295858; to 5: 8 (5/3)^2 = 22.2222; a_hv = 0: never.
    np.testing.assert_allclose(
        out.hours_to_action_value.values, [[8 * (2.5 / 13) ** 2, 8 * (2.5 / 3) ** 2], [8 * (2.5 / 26) ** 2, np.inf]]
    )
    np.testing.assert_allclose(
        out.hours_to_limit_value.values, [[8 * (5 / 13) ** 2, 8 * (5 / 3) ** 2], [8 * (5 / 26) ** 2, np.inf]]
    )
    for name, unit in [
        ("vibration_total_value", "m/s^2"),
        ("daily_exposure", "m/s^2"),
        ("hours_to_action_value", "h"),
        ("hours_to_limit_value", "h"),
    ]:
        assert out[name].attrs["units"] == unit and out[name].attrs["long_name"]
    assert out.attrs["exposure_hours"] == 2.0


def test_each_exposure_variable_has_a_description_of_its_own():
    ds = weighted_dataset(np.arange(1.0, 13.0).reshape(2, 3, 2))
    ds["weighted_acceleration"].attrs = {"units": "m/s^2", "description": "a_hw", "note": "of the input"}
    out = exposure(ds)
    descriptions = [out[name].attrs["description"] for name in out.data_vars]
    assert len(set(descriptions)) == len(descriptions) == 4 and "a_hw" not in descriptions
    assert all(set(out[name].attrs) == {"units", "long_name", "description"} for name in out.data_vars)


def test_exposure_hours_to_the_values_give_the_values():
    ds = weighted_dataset(np.arange(1.0, 13.0).reshape(2, 3, 2))
    out = exposure(ds)
    at_action = exposure(ds.isel(model=[0], frequency=[0]), hours=float(out.hours_to_action_value[0, 0]))
    assert float(at_action.daily_exposure[0, 0]) == pytest.approx(2.5, rel=1e-12)
    np.testing.assert_allclose(out.daily_exposure.values, out.vibration_total_value.values)  # T = 8 h


def test_exposure_ignores_other_directions_and_order_and_keeps_nan():
    ds = weighted_dataset(np.ones((2, 4, 2)), directions=("z", "total", "x", "y"))
    ds["weighted_acceleration"][0, 0, 1] = np.nan
    out = exposure(ds)
    assert np.isnan(out.vibration_total_value[0, 1])
    np.testing.assert_allclose(out.vibration_total_value.values[[0, 1, 1], [0, 0, 1]], math.sqrt(3.0))


def test_exposure_of_a_results_dataset_keeps_every_other_dim_and_stays_lazy(tmp_path):
    ds = hte_sweep.simulate(
        frequency=[30.0, 60.0],
        amplitude=[100.0, 200.0],
        duration=1.0,
        integrator="harmonic",
        forcing={"sine": {"components": [{"ratio": 1}]}, "rotary": ROTARY},
    )
    out = exposure(ds, hours=2.0)
    assert out.daily_exposure.dims == ("model", "forcing", "frequency", "amplitude")
    assert out.tool_mass.item() == ds.tool_mass.item() == 5.0  # a scalar argument, a scalar coordinate
    a_hw = ds.weighted_acceleration
    by_hand = np.sqrt(a_hw.sel(direction="x") ** 2 + a_hw.sel(direction="y") ** 2 + a_hw.sel(direction="z") ** 2)
    np.testing.assert_allclose(out.vibration_total_value.values, by_hand.values, rtol=1e-15)
    np.testing.assert_allclose(out.daily_exposure.values, by_hand.values / 2, rtol=1e-15)  # sqrt(2 h / 8 h)
    # Linear systems: a_hv scales with F0, the hours to a value as 1/F0^2.
    ratio = out.sel(amplitude=200.0) / out.sel(amplitude=100.0)
    np.testing.assert_allclose(ratio.vibration_total_value.values, 2.0, rtol=1e-12)
    np.testing.assert_allclose(ratio.hours_to_limit_value.values, 0.25, rtol=1e-12)
    ds.to_zarr(tmp_path / "s.zarr", zarr_format=3, consolidated=False)
    lazy = exposure(xr.open_zarr(tmp_path / "s.zarr", consolidated=False), hours=2.0)
    assert lazy.daily_exposure.chunks is not None
    np.testing.assert_allclose(lazy.daily_exposure.values, out.daily_exposure.values, rtol=0)


@pytest.mark.parametrize("hours", [0.0, -1.0, math.nan, math.inf, "8", None, True])
def test_exposure_refuses_bad_hours(hours):
    with pytest.raises(ValueError, match=r"^hours: "):
        exposure(weighted_dataset(np.ones((2, 3, 2))), hours=hours)


def test_exposure_refuses_bad_datasets():
    good = weighted_dataset(np.ones((2, 3, 2)))
    with pytest.raises(ValueError, match=r"^ds: no variable 'weighted_acceleration'"):
        exposure(good.rename(weighted_acceleration="a_hw"))
    with pytest.raises(ValueError, match=r"^ds: weighted_acceleration has no direction 'y' \(it has x, z\)"):
        exposure(good.sel(direction=["x", "z"]))
    with pytest.raises(ValueError, match=r"^ds: weighted_acceleration has no direction 'x'"):
        exposure(good.sel(direction=["y", "z"]))
    with pytest.raises(ValueError, match=r"^ds: weighted_acceleration has direction 'x' 2 times"):
        exposure(good.sel(direction=["x", "y", "z", "x"]))
    with pytest.raises(ValueError, match=r"^ds: weighted_acceleration has no 'direction' dimension"):
        exposure(good.isel(direction=0, drop=True))
    with pytest.raises(ValueError, match=r"^ds: weighted_acceleration has negative values"):
        exposure(-good)
    with pytest.raises(ValueError, match=r"^ds: expected an xarray Dataset"):
        exposure(good.weighted_acceleration)


# ---------------------------------------------------------------------------------------------
# Figures and table


@pytest.fixture(scope="module")
def builtin_dpmi():
    return impedance([MODEL1, MODEL2], ["x", "y", "z"], np.geomspace(5.0, 1000.0, 60))


@pytest.mark.slow
def test_impedance_figures_write_pngs(builtin_dpmi, tmp_path):
    files = impedance_figures(builtin_dpmi, tmp_path / "figures", formats=("png", "svg"))
    assert [p.name for p in files] == [
        "dpmi_x.png",
        "dpmi_x.svg",
        "dpmi_y.png",
        "dpmi_y.svg",
        "dpmi_z.png",
        "dpmi_z.svg",
    ]
    for path in files[::2]:
        assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
        image = matplotlib.image.imread(path)
        assert image.shape[:2] == (960, 1200)
        assert np.ptp(image[..., :3]) > 0.5  # drawn on, not a blank canvas
    for path in files[1::2]:
        assert "<svg" in path.read_text()[:2000]


def test_impedance_figures_name_the_models_by_their_labels(builtin_dpmi):
    from hte_sweep.outputs.measures_plots import impedance_figure

    figure = impedance_figure(builtin_dpmi, "z")
    legends = [text.get_text() for legend in figure.legends for text in legend.get_texts()]
    assert "ISO 10068:2012 model 1" in legends and "ISO 10068:2012 model 2" in legends
    assert MODEL1 not in legends


def test_impedance_figures_refuse_bad_input(builtin_dpmi, tmp_path):
    with pytest.raises(ValueError, match=r"^formats: unknown 'jpg'"):
        impedance_figures(builtin_dpmi, tmp_path, formats=("jpg",))
    with pytest.raises(ValueError, match=r"^ds: "):
        impedance_figures(builtin_dpmi.drop_vars("impedance"), tmp_path)
    with pytest.raises(ValueError, match=r"^ds: "):
        impedance_csv(builtin_dpmi.impedance)


def test_impedance_csv_parses_back(builtin_dpmi):
    rows = list(csv.DictReader(io.StringIO(impedance_csv(builtin_dpmi))))
    assert len(rows) == 2 * 3 * 60
    first = rows[0]
    assert (first["model"], first["direction"]) == (MODEL1, "x")
    for row in rows:
        z = (
            builtin_dpmi.impedance.sel(model=row["model"], direction=row["direction"])
            .sel(frequency=float(row["frequency_Hz"]), method="nearest")
            .item()
        )
        assert complex(float(row["impedance_real_N_s_per_m"]), float(row["impedance_imag_N_s_per_m"])) == pytest.approx(
            z, rel=1e-6
        )
        assert float(row["impedance_magnitude_N_s_per_m"]) == pytest.approx(abs(z), rel=1e-6)
        assert float(row["impedance_phase_deg"]) == pytest.approx(np.degrees(np.angle(z)), rel=1e-6, abs=1e-6)
        assert float(row["apparent_mass_magnitude_kg"]) == pytest.approx(
            abs(z) / (2 * np.pi * float(row["frequency_Hz"])), rel=1e-5
        )
