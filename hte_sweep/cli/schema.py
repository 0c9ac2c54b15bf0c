"""``hte-sweep schema``: the JSON schema of a config file, for editors that check YAML as they type.

Internal: not part of the public API (see :mod:`hte_sweep`).
"""

from __future__ import annotations

import json

import click


def config_schema() -> dict:
    """The JSON schema (draft 2020-12) of a config file's keys and the forms of their values.

    It describes the forms only; what a value means (a model that exists, a file that can be read, a
    step that resolves the highest frequency) is checked by ``hte-sweep validate``.

    >>> schema = config_schema()
    >>> schema["title"], schema["required"][:3]
    ('hte-sweep config', ['models', 'directions', 'frequency'])
    """
    from hte_sweep.study.config import Config
    from hte_sweep.study.schema import BY_NAME

    schema = Config.model_json_schema()
    schema["title"] = "hte-sweep config"
    for name, prop in schema["properties"].items():  # the reference table's words, for an editor's hover
        key = BY_NAME[name]
        units = f" [{key.units}]" if key.units else ""
        prop["description"] = f"{key.meaning}{units}: {key.form}"
    return {"$schema": "https://json-schema.org/draft/2020-12/schema", **schema}


@click.command("schema")
def schema_command():
    """Print the JSON schema of a config file on stdout (for an editor's YAML checks; `hte-sweep
    validate CONFIG` checks what the values mean)."""
    click.echo(json.dumps(config_schema(), indent=2))
