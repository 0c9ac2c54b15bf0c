"""A griffe extension for the API reference: docstrings as Markdown.

The docstrings are prose with doctest examples and Sphinx roles. A doctest
block (from a ``>>>`` line to the next blank line) becomes a fenced ``pycon``
block, without its ``# doctest:`` flags, and ``:func:`name``` becomes the
code span ``name``, so that Markdown neither reads ``>>>`` as quotes nor the
printed lists as links.
"""

from __future__ import annotations

import re

import griffe

ROLE = re.compile(r":(?:func|mod|class|data|meth|attr|obj|exc):`~?\.?([^`]+)`")
FLAGS = re.compile(r"\s*# doctest:[^\n]*")


def markdown(text: str) -> str:
    out: list[str] = []
    block: list[str] = []
    indent = ""

    def close() -> None:
        if block:
            out.extend([f"{indent}```pycon", *block, f"{indent}```"])
            block.clear()

    for line in text.splitlines():
        stripped = line.lstrip()
        if block and stripped:
            block.append(FLAGS.sub("", line))
            continue
        close()
        if stripped.startswith(">>>"):
            indent = line[: len(line) - len(stripped)]
            block.append(FLAGS.sub("", line))
        else:
            out.append(ROLE.sub(r"`\1`", line))
    close()
    return "\n".join(out)


class DoctestBlocks(griffe.Extension):
    def on_instance(self, *, obj: griffe.Object, **kwargs) -> None:
        if obj.docstring is not None:
            obj.docstring.value = markdown(obj.docstring.value)
