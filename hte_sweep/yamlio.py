"""YAML as the config and model files read it: YAML 1.2 floats, no repeated keys.

Internal: not part of the public API (see :mod:`hte_sweep`).
"""

from __future__ import annotations

import re

import yaml


class Loader(yaml.SafeLoader):
    """YAML with 1.2 floats (``1e-4`` is a number; YAML 1.1 reads it as a string) and without
    repeated keys (PyYAML would keep the last of two without a word)."""

    def construct_mapping(self, node, deep=False):
        seen = set()
        for key_node, _ in node.value:
            if key_node.tag == "tag:yaml.org,2002:merge":
                continue
            key = self.construct_object(key_node, deep=True)
            try:
                repeated = key in seen
            except TypeError:  # an unhashable key, which the base class reports
                continue
            if repeated:
                raise RepeatedKeyError(f"key {key!r} given twice (again at line {key_node.start_mark.line + 1})")
            seen.add(key)
        return super().construct_mapping(node, deep=deep)


Loader.add_implicit_resolver(
    "tag:yaml.org,2002:float",
    re.compile(r"""^[-+]?(?:[0-9][0-9_]*)(?:\.[0-9_]*)?[eE][-+]?[0-9]+$""", re.X),
    list("-+0123456789"),
)



class RepeatedKeyError(ValueError):
    """A mapping names a key twice."""


def load(text: str, what: str):
    """Parse ``text``; errors name ``what`` (``config``, a model file) and the line."""
    try:
        return yaml.load(text, Loader=Loader)
    except RepeatedKeyError as exc:
        raise ValueError(f"{what}: {exc}") from None
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        at = f" at line {mark.line + 1}" if mark else ""
        raise ValueError(f"{what}: not valid YAML{at}") from None
