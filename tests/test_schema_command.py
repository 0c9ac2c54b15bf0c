"""``hte-sweep schema``: a JSON schema that every example config meets and that refuses what the
config model refuses by its form."""

import json
from pathlib import Path

import pytest
import yaml
from click.testing import CliRunner

from hte_sweep.cli import main

jsonschema = pytest.importorskip("jsonschema")
CONFIGS = sorted((Path(__file__).resolve().parents[1] / "configs").glob("*.yaml"))


@pytest.fixture(scope="module")
def schema():
    result = CliRunner().invoke(main, ["schema"])
    assert result.exit_code == 0, result.output
    return json.loads(result.stdout)


def test_the_schema_is_a_json_schema_of_the_config(schema):
    jsonschema.Draft202012Validator.check_schema(schema)
    assert schema["title"] == "hte-sweep config" and "models" in schema["required"]
    assert schema["properties"]["tool_mass"]["description"].startswith("the mass of the tool [kg]")


@pytest.mark.parametrize("path", CONFIGS, ids=[p.name for p in CONFIGS])
def test_every_example_config_meets_the_schema(schema, path):
    jsonschema.validate(yaml.safe_load(path.read_text()), schema)


@pytest.mark.parametrize(
    "change",
    [{"integrater": "rk4"}, {"tool_mass": "5 kg"}, {"directions": "x"}, {"batch_size": 0}],
    ids=["unknown key", "not a number", "not a list", "below its minimum"],
)
def test_the_schema_refuses_a_config_of_the_wrong_form(schema, change):
    config = {**yaml.safe_load(CONFIGS[0].read_text()), **change}
    with pytest.raises(jsonschema.ValidationError):
        jsonschema.validate(config, schema)
