import numpy as np
import pytest
import yaml

from hte_sweep.models import ModelError, assemble, builtin_library, load_model_file, parse_library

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
    base = {"points": [{"mass": 1.0}, {"mass": 0.5}],
            "elements": [{"between": ["ground", 1], "k": 10, "c": 1},
                         {"between": [1, 2], "k": 5, "c": 0.5}],
            "tool_point": 2, "force_point": 2}
    base.update(chain)
    return {"models": {"mine": {"directions": {"z": base}}}}


def test_user_model_file_round_trip(tmp_path):
    path = tmp_path / "mine.yaml"
    path.write_text(yaml.safe_dump(_one_chain()))
    lib = load_model_file(path)
    s = assemble(lib.chain("mine", "z"), tool_mass=2.0)
    np.testing.assert_allclose(s.mass, [1.0, 2.5])
    np.testing.assert_allclose(s.stiffness, [[15, -5], [-5, 5]])


@pytest.mark.parametrize("change, message", [
    ({"points": [{"mass": -1.0}, {"mass": 0.5}]}, "points[1].mass: must be positive"),
    ({"points": [{"mass": 0.0}, {"mass": 0.5}]}, "points[1].mass: must be positive"),
    ({"points": [{"mass": float("nan")}, {"mass": 0.5}]}, "points[1].mass: must be finite"),
    ({"elements": [{"between": ["ground", 1], "k": -10, "c": 1}, {"between": [1, 2], "k": 5, "c": 0.5}]},
     "elements[1].k: must be non-negative"),
    ({"elements": [{"between": ["ground", 1], "k": 10, "c": 1}]}, "point 2 has no path to ground"),
    ({"elements": [{"between": ["ground", 1], "k": 10, "c": 1}, {"between": [1, 2], "k": 0, "c": 0}]},
     "point 2 has no path to ground"),
    ({"elements": [{"between": ["ground", 3], "k": 10, "c": 1}]}, "elements[1].between: expected a point"),
    ({"tool_point": 3}, "tool_point: expected a point 1..2"),
    ({"force_point": 0}, "force_point: expected a point 1..2"),
    ({"spring": 1}, "spring: unknown field"),
])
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


def test_readme_model_example_is_a_valid_model_file(tmp_path):
    from pathlib import Path

    readme = (Path(__file__).parents[1] / "README.md").read_text()
    section = readme[readme.index("## Models"):]
    block = section[section.index("```yaml") + len("```yaml"):]
    block = block[: block.index("```")]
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
    from hte_sweep.analysis import model_labels
    from hte_sweep.models import ModelError, builtin_library, load_model_file

    lib = builtin_library()
    assert lib.label("iso10068_2012_model1") == "ISO 10068:2012 model 1"
    path = tmp_path / "mine.yaml"
    chain = "{points: [{mass: 1.0}], elements: [{between: [ground, 1], k: 100, c: 10}], tool_point: 1, force_point: 1}"
    path.write_text(f"models:\n  labelled:\n    label: My hand\n    directions: {{z: {chain}}}\n"
                    f"  described:\n    description: a one-mass hand\n    directions: {{z: {chain}}}\n"
                    f"  plain:\n    directions: {{z: {chain}}}\n")
    mine = load_model_file(path)
    assert [mine.label(m) for m in ("labelled", "described", "plain")] == ["My hand", "a one-mass hand", "plain"]
    ds = hte_sweep.simulate(models=["labelled", "iso10068_2012_model2"], directions="z", integrator="harmonic",
                            model_files=[path])
    assert json.loads(ds.attrs["model_labels"]) == {"labelled": "My hand",
                                                    "iso10068_2012_model2": "ISO 10068:2012 model 2"}
    assert model_labels(ds) == {"labelled": "My hand", "iso10068_2012_model2": "ISO 10068:2012 model 2"}
    # A store written before the labels: the built-in models' labels, else the name.
    del ds.attrs["model_labels"]
    assert model_labels(ds) == {"labelled": "labelled", "iso10068_2012_model2": "ISO 10068:2012 model 2"}
    path.write_text(f"models:\n  bad:\n    label: ''\n    directions: {{z: {chain}}}\n")
    with pytest.raises(ModelError, match="model 'bad', label: expected a short non-empty text"):
        load_model_file(path)
