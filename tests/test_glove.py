"""Gloves: transmissibility to the palm against the naive matrices (closed form, full solve, time domain),
the ISO 10819:2013 band means, bad input, and the ``hte-sweep glove`` command."""

import warnings

import numpy as np
import pytest

import hte_sweep
from hte_sweep.study.cases import with_grid_dims
from tests import naive

MODEL1, MODEL2 = naive.MODEL1_NAME, naive.MODEL2_NAME
BANDS = 10.0 ** (np.arange(14, 32) / 10.0)  # ISO 10819's true band centres, 25.1 to 1259 Hz
GLOVES = {
    "soft": {"stiffness": 5e4, "damping": 50.0},
    "mid": {"stiffness": 2e5, "damping": 150.0, "mass": 0.02},
    "hard": {"stiffness": 1e6, "damping": 300.0},
}


def tr(*args, **kwargs):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", hte_sweep.ValidityRangeWarning)
        return hte_sweep.transmissibility(*args, **kwargs)


@pytest.mark.parametrize("model", [MODEL1, MODEL2])
@pytest.mark.parametrize("direction", ["x", "y", "z"])
def test_single_contact_is_the_closed_form_of_the_naive_matrices(model, direction):
    f = np.geomspace(5.0, 2000.0, 40)
    ds = tr(model, direction, f, glove=GLOVES)
    w = 2 * np.pi * f
    z_hand = naive.dpmi(model, direction, f)
    for name, g in GLOVES.items():
        z_g = g["damping"] + g["stiffness"] / (1j * w)
        want = z_g / (z_g + z_hand + 1j * w * g.get("mass", 0.0))
        got = ds.transmissibility.sel(glove=name).values
        np.testing.assert_allclose(got, want, rtol=1e-10)
        # The same from a full solve of hand, glove and handle (a handle of any mass: the ratio holds).
        M, C, K, handle, palm = naive.glove_system(
            model, direction, g["stiffness"], g["damping"], g.get("mass", 0.0), handle_mass=3.0
        )
        np.testing.assert_allclose(got, naive.glove_transmissibility(M, C, K, handle, palm, f), rtol=1e-9)


@pytest.mark.parametrize("direction", ["x", "y", "z"])
def test_split_contact_is_the_naive_full_matrix_solve(direction):
    ds = tr(MODEL2, direction, BANDS, glove=GLOVES, contact="split")
    for name, g in GLOVES.items():
        M, C, K, handle, palm = naive.glove_system(
            MODEL2, direction, g["stiffness"], g["damping"], g.get("mass", 0.0), contact="split"
        )
        want = naive.glove_transmissibility(M, C, K, handle, palm, BANDS)
        got = ds.transmissibility.sel(glove=name).values
        np.testing.assert_allclose(got, want, rtol=1e-9)


def test_split_contact_of_a_one_mass_tool_point_is_the_single_contact():
    single = tr(MODEL1, "z", glove=GLOVES).transmissibility
    split = tr(MODEL1, "z", glove=GLOVES, contact="split").transmissibility
    np.testing.assert_allclose(split.values, single.values, rtol=1e-10)


def test_the_split_palm_is_isolated_less_in_model2():
    """Documented in docs/gloves.md: without m4 and k4, c4 the palm behind its layer is a lighter load."""
    single = tr(MODEL2, "z", glove=GLOVES)
    split = tr(MODEL2, "z", glove=GLOVES, contact="split")
    for name in GLOVES:
        assert split.tr_h.sel(glove=name).item() > single.tr_h.sel(glove=name).item()


@pytest.mark.parametrize("contact", ["single", "split"])
def test_transmissibility_tends_to_one_as_the_glove_stiffens(contact):
    errors = []
    for k in (1e7, 1e9, 1e11):
        ds = tr([MODEL1, MODEL2], ["x", "y", "z"], glove={"stiffness": k, "damping": 100.0}, contact=contact)
        errors.append(np.abs(ds.transmissibility.sel(glove="glove").values - 1).max())
    # 1 - TR = Z_p / (Z_g + Z_p) with Z_g ~ k_g / (i w): the gap closes as 1 / k_g.
    assert errors[0] > errors[1]
    assert errors[1] / errors[2] == pytest.approx(100.0, rel=0.01)
    assert errors[2] < 1e-4
    # A rigid glove lets the TR_M and TR_H of the bare hand through: 1.
    np.testing.assert_allclose(ds.tr_m.sel(glove="glove").values, 1.0, atol=1e-5)


@pytest.mark.parametrize(
    ("model", "contact", "glove"),
    [(MODEL1, "single", GLOVES["soft"]), (MODEL2, "split", GLOVES["mid"]), (MODEL2, "single", GLOVES["hard"])],
)
def test_steady_rms_ratio_of_a_time_domain_run_is_the_transmissibility(model, contact, glove):
    """A sine force on a 1 kg handle from rest, solved exactly in time (naive matrix exponential):
    the rms palm over rms handle acceleration, once the start-up has decayed, is |TR|."""
    M, C, K, handle, palm = naive.glove_system(
        model, "z", glove["stiffness"], glove["damping"], glove.get("mass", 0.0), contact, handle_mass=1.0
    )
    n = M.shape[0]
    a = np.zeros((2 * n, 2 * n))
    a[:n, n:] = np.eye(n)
    a[n:, :n] = -np.linalg.solve(M, K)
    a[n:, n:] = -np.linalg.solve(M, C)
    rate = -np.linalg.eigvals(a).real.max()
    settle = 12.0 / rate  # the start-up decays to e^-12 of itself
    for f in BANDS[[0, 6, 12]]:  # 25, 100 and 400 Hz
        duration = settle + 0.2
        t, _, _, acc, _ = naive.trajectory(M, C, K, handle, naive.single_sine(100.0, f), duration, 64)
        keep = t >= settle
        ratio = np.sqrt(np.mean(acc[palm, keep] ** 2) / np.mean(acc[handle, keep] ** 2))
        want = abs(tr(model, "z", [f], glove=glove, contact=contact).transmissibility.sel(glove="glove").item())
        assert ratio == pytest.approx(want, rel=0.02)


def test_band_means_and_the_iso10819_criteria():
    ds = tr([MODEL1, MODEL2], "z", glove=GLOVES)
    assert ds.glove.values.tolist() == ["none", "soft", "mid", "hard"]
    np.testing.assert_allclose(ds.band.values, BANDS)
    np.testing.assert_allclose(ds.band.values[[0, 9, 17]], [25, 200, 1250], rtol=0.01)  # nominal 25, 200, 1250 Hz
    mags = np.abs(ds.transmissibility.values)  # the default frequencies are the band centres
    np.testing.assert_allclose(ds.band_transmissibility.values, mags)
    np.testing.assert_allclose(ds.tr_m.values, mags[..., :10].mean(axis=-1))  # 25-200 Hz
    np.testing.assert_allclose(ds.tr_h.values, mags[..., 9:].mean(axis=-1))  # 200-1250 Hz
    np.testing.assert_array_equal(ds.meets_iso10819.values, (ds.tr_m.values <= 0.9) & (ds.tr_h.values <= 0.6))
    bare = ds.sel(glove="none")
    np.testing.assert_array_equal(bare.transmissibility.values, 1.0)
    assert not bare.meets_iso10819.values.any()
    assert ds.attrs["contact"] == "single"


def test_a_single_glove_and_the_validity_warning():
    with pytest.warns(hte_sweep.ValidityRangeWarning, match="above 500 Hz"):
        ds = hte_sweep.transmissibility(MODEL1, "z", glove={"stiffness": 1e5, "damping": 80})
    assert ds.glove.values.tolist() == ["none", "glove"]
    assert float(ds.glove_mass.sel(glove="glove")) == 0.0


@pytest.mark.parametrize(
    ("glove", "contact", "message"),
    [
        ({"stiffness": -1.0, "damping": 10.0}, "single", "glove.stiffness: must be a finite number"),
        ({"stiffness": 1e5, "damping": float("nan")}, "single", "glove.damping: must be a finite number"),
        ({"stiffness": 1e5, "damping": 10.0, "mass": float("inf")}, "single", "glove.mass: must be"),
        ({"stiffness": 0.0, "damping": 0.0}, "single", "glove: stiffness and damping are both zero"),
        ({"stiffnes": 1e5, "damping": 10.0}, "single", "glove: unknown key 'stiffnes'; did you mean 'stiffness'"),
        ({"stiffness": 1e5}, "single", "glove: missing key 'damping'"),
        ({"a": {"stiffness": 1e5, "damping": 1.0, "colour": 1}}, "single", "glove\\['a'\\]: unknown key 'colour'"),
        ({"none": {"stiffness": 1e5, "damping": 1.0}}, "single", "glove: 'none' is the bare hand's name"),
        (None, "single", "glove: required"),
        ({"stiffness": 1e5, "damping": 1.0}, "both", "contact: unknown 'both'"),
    ],
)
def test_bad_input_is_refused_naming_the_key(glove, contact, message):
    with pytest.raises(ValueError, match=message) as info:
        tr(MODEL1, "z", glove=glove, contact=contact)
    assert "\n" not in str(info.value)


# ------------------------------------------------------------------------------------------- command


def run(*args):
    from click.testing import CliRunner

    from hte_sweep.cli import main

    return CliRunner().invoke(main, [str(a) for a in args])


def test_glove_command_prints_the_bands_and_writes_figures_and_table(tmp_path):
    import csv

    result = run(
        "glove",
        "--models",
        f"{MODEL1},{MODEL2}",
        "--glove",
        "soft:k=5e4,c=50",
        "--glove",
        "mid:k=2e5,c=150,m=0.02",
        "--contact",
        "split",
        "--out",
        tmp_path,
    )
    assert result.exit_code == 0, result.output
    assert "warning: above 500 Hz the ISO 10068 models" in result.output
    assert "must not be used to lower a computed daily exposure A(8)" in result.output
    assert (tmp_path / "glove_tr_z.png").stat().st_size > 0 and (tmp_path / "glove_tr_z.svg").exists()
    ds = tr([MODEL1, MODEL2], ["z"], glove={k: GLOVES[k] for k in ("soft", "mid")}, contact="split")
    rows = list(csv.DictReader((tmp_path / "glove_tr.csv").open()))
    assert len(rows) == 3 * 2 * 20  # none, soft, mid; two models; 18 bands, TR_M and TR_H
    for r in rows:
        one = ds.sel(glove=r["glove"], model=r["model"], direction=r["direction"])
        if r["band_Hz"] in ("TR_M", "TR_H"):
            want = float(one[r["band_Hz"].lower()])
        else:
            want = float(one.band_transmissibility.sel(band=float(r["band_Hz"]), method="nearest"))
        assert float(r["transmissibility"]) == pytest.approx(want, abs=6e-5)
        assert r["meets_iso10819"] == ("yes" if bool(one.meets_iso10819) else "no")
    tr_m_line = next(line for line in result.output.splitlines() if line.startswith("TR_M"))
    assert [float(v) for v in tr_m_line.split()[1:]] == pytest.approx(
        ds.tr_m.sel(model=MODEL1).values.ravel(), abs=6e-4
    )


@pytest.mark.parametrize(
    ("args", "message"),
    [
        ((), "error: --glove: required"),
        (("--glove", "soft"), "error: --glove: expected NAME:k=N/m"),
        (("--glove", "soft:k=1e5,d=3"), "error: --glove: 'soft:k=1e5,d=3': unknown 'd'"),
        (("--glove", "soft:k=x,c=3"), "error: --glove: 'soft:k=x,c=3': k: expected a number"),
        (("--glove", "soft:k=-1,c=3"), "error: --glove soft k: must be a finite number"),
        (("--glove", "soft:k=0,c=0"), "error: --glove soft: stiffness and damping are both zero"),
        (("--glove", "none:k=1,c=1"), "error: --glove: 'none' is the bare hand's name"),
        (("--glove", "a:k=1,c=1", "--glove", "a:k=2,c=1"), "error: --glove: 'a' given twice"),
        (("--glove", "a:k=1,c=1", "--contact", "both"), "error: --contact: unknown 'both'"),
        (("--glove", "a:k=1,c=1", "--models", "nope"), "error: --models: unknown model 'nope'"),
    ],
)
def test_glove_command_bad_input_gives_one_line_and_exit_2(args, message, tmp_path):
    out = tmp_path / "out"
    result = run("glove", *args, "--out", out)
    assert result.exit_code == 2
    assert result.output.strip().splitlines() == [next(x for x in result.output.splitlines() if x.startswith("error"))]
    assert result.output.startswith(message)
    assert not out.exists()


# --------------------------------------------------------------------------- time domain: the glove dim

GLOVED = {"mid": {"stiffness": 2e5, "damping": 150.0, "mass": 0.02}}
CASES = [(MODEL1, "single", "soft"), (MODEL2, "single", "mid"), (MODEL2, "split", "mid")]


def study_glove(name, contact):
    return {name: {**GLOVES[name], "contact": contact}}


def max_rel(got, want):
    return float(np.max(np.abs(np.asarray(got) - want) / np.max(np.abs(want))))


@pytest.mark.parametrize(("model", "contact", "name"), CASES)
def test_gloved_harmonic_energies_are_the_naive_steady_state(model, contact, name):
    ds = hte_sweep.simulate(
        model, "z", 30.0, 200.0, 5.0, duration=10.0, integrator="harmonic", glove=study_glove(name, contact)
    ).squeeze()
    g = GLOVES[name]
    M, C, K, handle, _ = naive.glove_system(
        model, "z", g["stiffness"], g["damping"], g.get("mass", 0.0), contact, handle_mass=5.0
    )
    ref = naive.steady_state_energies(M, C, K, handle, naive.single_sine(200.0, 30.0), 10.0)
    got = ds.sel(glove=name)
    n = M.shape[0]
    assert max_rel(got.energy_point.values[:, :n], ref["energy_point"]) < 1e-9
    assert np.isnan(got.energy_point.values[:, n:]).all()
    for key in ("input_energy", "work", "dissipated"):
        assert float(got[key]) == pytest.approx(ref[key], rel=1e-9), key


@pytest.mark.parametrize(("model", "contact", "name"), CASES)
def test_gloved_rk4_energies_from_rest_are_the_naive_exact_trajectory(model, contact, name):
    """From rest over 0.5 s: the transient, the glove's spring storing energy and its damper dissipating it."""
    ds = hte_sweep.simulate(
        model, "z", 40.0, 150.0, 5.0, duration=0.5, integrator="rk4", steady_state="off",
        glove=study_glove(name, contact),
    ).squeeze()  # fmt: skip
    g = GLOVES[name]
    M, C, K, handle, _ = naive.glove_system(
        model, "z", g["stiffness"], g["damping"], g.get("mass", 0.0), contact, handle_mass=5.0
    )
    ref = naive.energies(M, C, K, handle, naive.single_sine(150.0, 40.0), 0.5, samples_per_period=512)
    got = ds.sel(glove=name)
    assert int(got.status) == 0
    n = M.shape[0]
    # rk4 at its default step: fourth order, some 1e-7 of the exact values.
    assert max_rel(got.energy_point.values[:, :n], ref["energy_point"]) < 1e-6
    for key in ("input_energy", "work", "dissipated", "stored_energy"):
        assert float(got[key]) == pytest.approx(ref[key], rel=1e-6), key
    # The glove's damper is in the dissipated energy, its spring in the stored: the balance closes.
    assert abs(float(got.balance_residual)) < 1e-6


def test_energy_balance_with_a_glove_holds_for_rk4_at_the_default_step():
    ds = hte_sweep.simulate(
        [MODEL1, MODEL2], ["x", "y", "z"], [30.0, 125.0], 200.0, 5.0, duration=5.0, integrator="rk4",
        glove={"soft": GLOVES["soft"], "split": {**GLOVES["mid"], "contact": "split"}},
    )  # fmt: skip
    assert (ds.status.values == 0).all()
    assert np.abs(ds.balance_residual.values).max() < 1e-6
    # The glove's point, the handle, carries the tool's mass: its kinetic energy is the largest share of INE.
    handle = ds.energy_point.sel(model=MODEL1, glove="soft", kind="inertia").isel(point=2)
    assert (handle > 0).all()


@pytest.mark.parametrize("integrator", ["harmonic", "rk4"])
def test_the_bare_hand_of_a_glove_study_is_the_run_without_glove_bitwise(integrator):
    kw = dict(
        models=[MODEL1, MODEL2], directions=["x", "z"], frequency=[30.0, 80.0], amplitude=[50.0, 200.0],
        tool_mass=[2.0, 5.0], duration=2.0, integrator=integrator, parameters={"k2": [1.0, 1.2]},
    )  # fmt: skip
    bare = hte_sweep.simulate(**kw)
    with_glove = hte_sweep.simulate(**kw, glove=study_glove("mid", "split"))
    dims = with_glove.energy.dims
    assert dims[dims.index("tool_mass") + 1] == "glove" and with_glove.sizes["point"] == 5
    assert with_glove.glove.values.tolist() == ["none", "mid"]
    none = with_glove.sel(glove="none")
    n = bare.sizes["point"]
    for name, var in bare.data_vars.items():
        got = none[name].transpose(*var.dims) if "point" not in var.dims else none[name].isel(point=slice(0, n))
        np.testing.assert_array_equal(got.values, var.values, err_msg=name)
        if "point" in var.dims and var.dtype.kind == "f":
            assert np.isnan(none[name].isel(point=slice(n, None)).values).all(), name
    assert with_glove.glove_stiffness.values.tolist() == [np.inf, 2e5]
    assert with_glove.glove_contact.values.tolist() == ["none", "split"]


def steady_rms(values, t, settle, f):
    """The rms of samples ``values`` over the whole periods after ``settle`` (uniform samples only)."""
    step = np.diff(t)
    uniform = np.concatenate([[True], np.isclose(step, step[0], rtol=1e-9, atol=0)])
    per_period = round(1.0 / (step[0] * f))
    index = np.flatnonzero(uniform & (t >= settle))
    index = index[: (len(index) - 1) // per_period * per_period]
    return np.sqrt(np.mean(values[..., index] ** 2, axis=-1))


@pytest.mark.slow
@pytest.mark.parametrize(("model", "contact", "name"), [(MODEL1, "single", "soft"), (MODEL2, "split", "mid")])
def test_transmissibility_from_rk4_traces_is_the_frequency_domain_one(model, contact, name):
    """A sine on the 1 kg handle, traced by rk4 from rest: the steady rms palm over rms handle
    acceleration is |TR| of the closed form (single) or the full solve (split) within 2 %."""
    g = GLOVES[name]
    M, C, K, handle, palm = naive.glove_system(
        model, "z", g["stiffness"], g["damping"], g.get("mass", 0.0), contact, handle_mass=1.0
    )
    n = M.shape[0]
    a = np.zeros((2 * n, 2 * n))
    a[:n, n:] = np.eye(n)
    a[n:, :n] = -np.linalg.solve(M, K)
    a[n:, n:] = -np.linalg.solve(M, C)
    settle = 12.0 / -np.linalg.eigvals(a).real.max()
    for f in BANDS[[0, 6, 12]]:  # 25, 100 and 400 Hz
        traced = hte_sweep.trace(
            model, "z", float(f), 100.0, 1.0, duration=settle + 0.2, glove=study_glove(name, contact), every=16
        )
        assert traced.sizes["point"] == n and traced.attrs["glove_contact"] == contact
        rms = steady_rms(traced.a.values.T, traced.time.values, settle, f)
        want = abs(tr(model, "z", [f], glove=GLOVES[name], contact=contact).transmissibility.sel(glove="glove").item())
        assert rms[palm] / rms[handle] == pytest.approx(want, rel=0.02)


def test_a_glove_study_from_a_config_hashes_its_gloves(tmp_path):
    from hte_sweep.study.config import parse

    head = f"models: [{MODEL2}]\ndirections: [z]\nfrequency: 30\namplitude: 200\ntool_mass: 5\nduration: 1\n"
    one = parse(head + "glove: {mid: {stiffness: 2.0e+5, damping: 150, contact: split}}\n", name="g")
    other = parse(head + "glove: {mid: {stiffness: 2.0e+5, damping: 151, contact: split}}\n", name="g")
    bare = parse(head, name="g")
    assert one.grid.dims[6] == "glove" and one.grid.shape[6] == 2 and one.n_point == 5
    assert len({one.config_hash, other.config_hash, bare.config_hash}) == 3
    with pytest.raises(ValueError, match=r"^glove\['mid'\]\.stiffness: must be a finite number"):
        parse(head + "glove: {mid: {stiffness: -1, damping: 150}}\n", name="g")


SPLIT_MODEL = """models:
  three:
    directions:
      z:
        points: [{mass: 1.0}, {mass: [0.5, 0.2, 0.1]}]
        elements: [{between: [ground, 1], k: 1.0e+4, c: 50}, {between: [1, 2], k: 2.0e+4, c: 30}]
        tool_point: 2
        force_point: 2
"""


@pytest.mark.parametrize(
    ("glove", "message"),
    [
        ({"stiffness": -1.0, "damping": 10.0}, "glove.stiffness: must be a finite number, zero or positive"),
        ({"stiffness": float("inf"), "damping": 10.0}, "glove.stiffness: must be a finite number"),
        ({"a": {"stiffness": 1e5, "damping": float("nan")}}, r"glove\['a'\].damping: must be a finite number"),
        ({"stiffness": 1e5, "damping": 10.0, "mass": -0.1}, "glove.mass: must be a finite number"),
        ({"stiffness": 1e5, "damping": 10.0, "contact": "both"}, "glove.contact: unknown 'both'"),
        ({"stiffness": 1e5, "damping": 10.0, "colour": 1}, "glove: unknown key 'colour'"),
        ({"none": {"stiffness": 1e5, "damping": 1.0}}, "glove: 'none' is the bare hand's name"),
        ("soft", "glove: expected a mapping"),
    ],
)
def test_bad_glove_of_a_study_is_refused_naming_the_key(glove, message):
    with pytest.raises(ValueError, match=message) as info:
        hte_sweep.simulate(MODEL1, "z", duration=1.0, integrator="harmonic", glove=glove)
    assert "\n" not in str(info.value)


def test_a_split_glove_on_a_tool_point_of_three_masses_is_refused(tmp_path):
    path = tmp_path / "three.yaml"
    path.write_text(SPLIT_MODEL)
    glove = {"g": {"stiffness": 1e5, "damping": 10.0, "contact": "split"}}
    with pytest.raises(ValueError, match=r"^glove\['g'\].contact: model 'three', direction 'z': a split contact"):
        hte_sweep.simulate("three", "z", duration=1.0, integrator="harmonic", model_files=[path], glove=glove)
    # A single contact puts the glove at the tool point of any model.
    single = {"stiffness": 1e5, "damping": 10.0}
    ds = hte_sweep.simulate("three", "z", duration=1.0, integrator="harmonic", model_files=[path], glove=single)
    assert ds.sizes["point"] == 3 and ds.glove.values.tolist() == ["none", "glove"]


def test_a_trace_takes_one_glove():
    with pytest.raises(ValueError, match="glove: a trace takes one glove, got 2"):
        hte_sweep.trace(MODEL1, "z", glove={"a": GLOVES["soft"], "b": GLOVES["hard"]})


def test_a_sweep_with_gloves_and_a_scale_dim_is_simulate_bitwise(tmp_path):
    config = tmp_path / "g.yaml"
    config.write_text(
        f"models: [{MODEL1}, {MODEL2}]\ndirections: [z]\nfrequency: [30, 60]\namplitude: [100, 200]\n"
        "tool_mass: 5\nduration: 0.5\nintegrator: rk4\nparameters: {k2: [1.0, 1.2]}\n"
        "glove: {mid: {stiffness: 2.0e+5, damping: 150}, split: {stiffness: 2.0e+5, damping: 150, contact: split}}\n"
    )
    ds = hte_sweep.run(config, tmp_path / "g.zarr", progress=False)
    assert ds.energy.dims[6:8] == ("glove", "scale_k2") and ds.sizes["point"] == 5
    ref = hte_sweep.simulate(
        [MODEL1, MODEL2], "z", [30.0, 60.0], [100.0, 200.0], 5.0, duration=0.5, integrator="rk4",
        parameters={"k2": [1.0, 1.2]},
        glove={"mid": {"stiffness": 2e5, "damping": 150.0}, "split": {"stiffness": 2e5, "damping": 150.0, "contact": "split"}},
    )  # fmt: skip
    ref = with_grid_dims(ref)  # a store keeps every grid dim
    for name in ("energy_point", "input_energy", "dissipated", "stored_energy", "status"):
        want = ref[name].transpose(*ds[name].dims).values
        np.testing.assert_array_equal(ds[name].values, want, err_msg=name)
    assert ds.glove_contact.values.tolist() == ["none", "single", "split"]
