import numpy as np
import pytest
import yaml

from hte_sweep.study.models import ModelError, assemble, builtin_library, load_model_file, parse_library

from .conftest import MODEL1, MODEL2


def test_model2_matrices_follow_the_equations_of_motion(lib):
    # docs/physics.md, section 1.2, model 2, direction z, written out by hand
    m1, m2, m3, m4 = 1.1252, 0.0769, 0.0200, 0.0100
    k1, k2, k3, k4 = 1000, 12000, 43635, 174542
    c1, c2, c3, c4 = 111.5, 39.3, 86.8, 121.0
    s = lib.system(MODEL2, "z", tool_mass=5.0)
    np.testing.assert_allclose(s.mass, [m1, m2, m3 + m4 + 5.0])
    np.testing.assert_allclose(s.stiffness, [[k1 + k2 + k3, -k2, -k3], [-k2, k2 + k4, -k4], [-k3, -k4, k3 + k4]])
    np.testing.assert_allclose(s.damping, [[c1 + c2 + c3, -c2, -c3], [-c2, c2 + c4, -c4], [-c3, -c4, c3 + c4]])
    assert s.force_point == 2


def test_model1_x_has_a_floating_tool_coordinate(lib):
    s = lib.system(MODEL1, "x", tool_mass=5.0)
    np.testing.assert_allclose(s.stiffness, [[400.0, 0.0], [0.0, 0.0]])
    assert np.min(np.abs(s.eigenvalues())) < 1e-9


def test_fastest_eigenvalue_matches_reference(lib):
    lam = np.abs(lib.system(MODEL2, "x", tool_mass=5.0).eigenvalues()).max()
    assert 2.5e3 < lam < 2.7e3


def test_builtin_models_have_all_directions(lib):
    assert lib.names() == [MODEL1, MODEL2]
    for m in lib.names():
        assert set(lib.models[m]) == {"x", "y", "z"}
    assert lib.n_points(MODEL1) == 2 and lib.n_points(MODEL2) == 3


def _one_chain(**chain):
    base = {
        "points": [{"mass": 1.0}, {"mass": 0.5}],
        "elements": [{"between": ["ground", 1], "k": 10, "c": 1}, {"between": [1, 2], "k": 5, "c": 0.5}],
        "tool_point": 2,
        "force_point": 2,
    }
    base.update(chain)
    return {"models": {"mine": {"directions": {"z": base}}}}


def test_user_model_file_round_trip(tmp_path):
    path = tmp_path / "mine.yaml"
    path.write_text(yaml.safe_dump(_one_chain()))
    lib = load_model_file(path)
    s = assemble(lib.chain("mine", "z"), tool_mass=2.0)
    np.testing.assert_allclose(s.mass, [1.0, 2.5])
    np.testing.assert_allclose(s.stiffness, [[15, -5], [-5, 5]])


@pytest.mark.parametrize(
    "change, message",
    [
        ({"points": [{"mass": -1.0}, {"mass": 0.5}]}, "points[1].mass: must be positive"),
        ({"points": [{"mass": 0.0}, {"mass": 0.5}]}, "points[1].mass: must be positive"),
        ({"points": [{"mass": float("nan")}, {"mass": 0.5}]}, "points[1].mass: must be finite"),
        (
            {"elements": [{"between": ["ground", 1], "k": -10, "c": 1}, {"between": [1, 2], "k": 5, "c": 0.5}]},
            "elements[1].k: must be non-negative",
        ),
        ({"elements": [{"between": ["ground", 1], "k": 10, "c": 1}]}, "point 2 has no path to ground"),
        (
            {"elements": [{"between": ["ground", 1], "k": 10, "c": 1}, {"between": [1, 2], "k": 0, "c": 0}]},
            "point 2 has no path to ground",
        ),
        ({"elements": [{"between": ["ground", 3], "k": 10, "c": 1}]}, "elements[1].between: expected a point"),
        ({"tool_point": 3}, "tool_point: expected a point 1..2"),
        ({"force_point": 0}, "force_point: expected a point 1..2"),
        ({"spring": 1}, "spring: unknown field"),
    ],
)
def test_bad_model_definitions_name_model_direction_and_field(change, message):
    with pytest.raises(ModelError) as err:
        parse_library(_one_chain(**change))
    assert "model 'mine', direction 'z'" in str(err.value)
    assert message in str(err.value)


def test_missing_file_and_bad_yaml(tmp_path):
    with pytest.raises(ModelError, match="cannot read"):
        load_model_file(tmp_path / "absent.yaml")
    bad = tmp_path / "bad.yaml"
    bad.write_text("models: [unclosed\n")
    with pytest.raises(ModelError, match="not valid YAML"):
        load_model_file(bad)


def test_builtin_library_parses():
    assert builtin_library().descriptions[MODEL2]


def test_the_documented_model_example_is_a_valid_model_file(tmp_path):
    from .docs_text import section, yaml_blocks

    block = yaml_blocks(section("models"))[0]
    path = tmp_path / "my_models.yaml"
    path.write_text(block)
    s = load_model_file(path).system("my_model", "z", tool_mass=1.0)
    np.testing.assert_allclose(s.mass, [1.2, 1.07])
    np.testing.assert_allclose(s.stiffness, [[51000, -50000], [-50000, 50000]])


def test_model_file_reads_yaml_1_2_numbers_and_refuses_repeated_keys(tmp_path):
    path = tmp_path / "mine.yaml"
    path.write_text(yaml.safe_dump(_one_chain()).replace("k: 10", "k: 1e1"))
    assert load_model_file(path).system("mine", "z", 0.0).stiffness[0, 0] == 15.0
    path.write_text("models:\n  a: {}\n  a: {}\n")
    with pytest.raises(ModelError, match="key 'a' given twice"):
        load_model_file(path)


def test_models_have_human_readable_labels(tmp_path):
    import json

    import hte_sweep
    from hte_sweep.analysis.ratios import model_labels
    from hte_sweep.study.models import ModelError, builtin_library, load_model_file

    lib = builtin_library()
    assert lib.label("iso10068_2012_model1") == "ISO 10068:2012 model 1"
    path = tmp_path / "mine.yaml"
    chain = "{points: [{mass: 1.0}], elements: [{between: [ground, 1], k: 100, c: 10}], tool_point: 1, force_point: 1}"
    path.write_text(
        f"models:\n  labelled:\n    label: My hand\n    directions: {{z: {chain}}}\n"
        f"  described:\n    description: a one-mass hand\n    directions: {{z: {chain}}}\n"
        f"  plain:\n    directions: {{z: {chain}}}\n"
    )
    mine = load_model_file(path)
    assert [mine.label(m) for m in ("labelled", "described", "plain")] == ["My hand", "a one-mass hand", "plain"]
    ds = hte_sweep.simulate(
        models=["labelled", "iso10068_2012_model2"], directions="z", integrator="harmonic", model_files=[path]
    )
    assert json.loads(ds.attrs["model_labels"]) == {
        "labelled": "My hand",
        "iso10068_2012_model2": "ISO 10068:2012 model 2",
    }
    assert model_labels(ds) == {"labelled": "My hand", "iso10068_2012_model2": "ISO 10068:2012 model 2"}
    # Of the models named (those of a sensitivity study's outputs), from the same attribute.
    assert model_labels(ds, ["labelled", "iso10068_2012_model1"]) == {
        "labelled": "My hand",
        "iso10068_2012_model1": "ISO 10068:2012 model 1",
    }
    # A store written before the labels: the built-in models' labels, else the name.
    del ds.attrs["model_labels"]
    assert model_labels(ds) == {"labelled": "labelled", "iso10068_2012_model2": "ISO 10068:2012 model 2"}
    path.write_text(f"models:\n  bad:\n    label: ''\n    directions: {{z: {chain}}}\n")
    with pytest.raises(ModelError, match="model 'bad', label: expected a short non-empty text"):
        load_model_file(path)


# --- coefficient names ---------------------------------------------------------------


def test_coefficient_names_follow_the_article(lib):
    # docs/physics.md, section 1.3: model 2's tool point carries m3 and m4; elements k1, c1 ... k4, c4.
    names = [c.name for c in lib.chain(MODEL2, "y").coefficients()]
    assert names == ["m1", "m2", "m3", "m4", "k1", "c1", "k2", "c2", "k3", "c3", "k4", "c4"]
    values = {c.name: c.value for c in lib.chain(MODEL2, "y").coefficients()}
    assert (values["m3"], values["m4"], values["k3"], values["c4"]) == (0.0060, 0.0028, 4907.0, 14.3)
    assert [c.name for c in lib.chain(MODEL1, "x").coefficients()] == ["m1", "m2", "k1", "c1", "k2", "c2"]
    kinds = {c.name: (c.kind, c.units, c.where) for c in lib.chain(MODEL1, "z").coefficients()}
    assert kinds["m2"] == ("mass", "kg", "point 2") and kinds["c1"] == ("damping", "N s/m", "ground-1")
    assert kinds["k2"] == ("stiffness", "N/m", "1-2")


def test_a_model_file_may_name_its_coefficients(tmp_path):
    data = _one_chain(
        points=[{"mass": 1.0, "name": "palm"}, {"mass": [0.5, 0.25], "name": ["m_a", "m_b"]}],
        elements=[
            {"between": ["ground", 1], "k": 10, "c": 1, "name": {"k": "k_arm"}},
            {"between": [1, 2], "k": 5, "c": 0.5, "name": {"k": "kw", "c": "cw"}},
        ],
    )
    chain = parse_library(data).chain("mine", "z")
    assert [c.name for c in chain.coefficients()] == ["palm", "m_a", "m_b", "k_arm", "c1", "kw", "cw"]
    np.testing.assert_array_equal(chain.masses, [1.0, 0.75])


@pytest.mark.parametrize(
    "change, message",
    [
        (
            {"points": [{"mass": 1.0, "name": "m2"}, {"mass": 0.5}]},
            "points[2].name: two coefficients named 'm2': points[1].mass and points[2].mass",
        ),
        ({"points": [{"mass": 1.0, "name": "1x"}, {"mass": 0.5}]}, "points[1].name: a name is a letter"),
        (
            {"points": [{"mass": 1.0}, {"mass": [0.5, 0.1], "name": ["a"]}]},
            "points[2].name: expected one name per mass",
        ),
        ({"points": [{"mass": 1.0, "name": "m:1"}, {"mass": 0.5}]}, "points[1].name: a name is a letter"),
        (
            {
                "elements": [
                    {"between": ["ground", 1], "k": 10, "c": 1, "name": {"k": "c2"}},
                    {"between": [1, 2], "k": 5, "c": 0.5},
                ]
            },
            "elements[2].name.c: two coefficients named 'c2': elements[1].k and elements[2].c",
        ),
        (
            {
                "elements": [
                    {"between": ["ground", 1], "k": 10, "c": 1, "name": "k"},
                    {"between": [1, 2], "k": 5, "c": 0.5},
                ]
            },
            "elements[1].name: expected {k: <name>, c: <name>}",
        ),
    ],
)
def test_bad_coefficient_names_are_refused(change, message):
    with pytest.raises(ModelError) as err:
        parse_library(_one_chain(**change))
    assert "model 'mine', direction 'z'" in str(err.value) and message in str(err.value)


def test_scaled_chain_scales_named_coefficients_only(lib):
    base = lib.system(MODEL2, "z", 5.0)
    same = lib.system(MODEL2, "z", 5.0, {"k2": 1.0, "m4": 1.0})
    for a, b in ((base.mass, same.mass), (base.stiffness, same.stiffness), (base.damping, same.damping)):
        assert a.tobytes() == b.tobytes()
    s = lib.system(MODEL2, "z", 5.0, {"m4": 2.0, "c3": 0.0, "k1": 1.5})
    np.testing.assert_array_equal(s.mass, [1.1252, 0.0769, 0.0200 + 0.0100 * 2.0 + 5.0])
    assert s.damping[0, 2] == 0.0 and s.damping[0, 0] == 111.5 + 39.3
    assert s.stiffness[0, 0] == 1000 * 1.5 + 12000 + 43635
    assert [e.c for e in s.elements] == [111.5, 39.3, 0.0, 121.0]


@pytest.mark.parametrize(
    "scales, message",
    [
        ({"m5": 1.1}, "m5: no such coefficient"),
        ({"m1": 0.0}, "m1: a scale factor must be positive (a mass)"),
        ({"k1": -0.5}, "k1: a scale factor must be zero or positive"),
        ({"c1": float("inf")}, "c1: a scale factor must be zero or positive"),
    ],
)
def test_bad_scale_factors_are_refused(lib, scales, message):
    with pytest.raises(ValueError, match=message.replace("(", r"\(").replace(")", r"\)")):
        lib.system(MODEL2, "z", 5.0, scales)


def test_models_command_lists_coefficients_per_direction():
    from click.testing import CliRunner

    from hte_sweep.cli import main

    result = CliRunner().invoke(main, ["models", MODEL2])
    assert result.exit_code == 0, result.output
    lines = result.output.splitlines()
    assert lines[0].startswith(f"{MODEL2}: ")
    assert lines[1].split() == ["coefficient", "kind", "where", "units", "x", "y", "z"]
    assert lines[5].split() == ["m4", "mass", "point", "3", "kg", "0.01", "0.0028", "0.01"]
    assert lines[12].split() == ["k4", "stiffness", "2-3", "N/m", "8000", "17943", "174542"]
    csv_text = CliRunner().invoke(main, ["models", "--format", "csv"]).output
    assert f"{MODEL1},z,k2,stiffness,1-2,50000.0,N/m" in csv_text.splitlines()
    bad = CliRunner().invoke(main, ["models", "model3"])
    assert bad.exit_code == 2 and bad.stderr.startswith("error: MODEL: unknown model 'model3'")


def test_stacked_assembly_is_bitwise_that_of_each_system(lib):
    from hte_sweep.study.models import assemble_stack, eigenvalues_stack

    rng = np.random.default_rng(3)
    chain = lib.chain(MODEL2, "z")
    scales = {
        "m3": rng.uniform(0.8, 1.2, 5),
        "m4": rng.uniform(0.8, 1.2, 5),
        "k2": rng.uniform(0, 2, 5),
        "c4": rng.uniform(0, 2, 5),
    }
    mass, damping, stiffness = assemble_stack(chain, 5.0, scales, 5)
    eigenvalues = eigenvalues_stack(mass, damping, stiffness)
    for n in range(5):
        one = assemble(chain, 5.0, {name: float(f[n]) for name, f in scales.items()})
        assert mass[n].tobytes() == one.mass.tobytes()
        assert damping[n].tobytes() == one.damping.tobytes() and stiffness[n].tobytes() == one.stiffness.tobytes()
        np.testing.assert_allclose(np.sort_complex(eigenvalues[n]), np.sort_complex(one.eigenvalues()), rtol=1e-12)
