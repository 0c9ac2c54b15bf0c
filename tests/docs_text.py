"""The text of README.md and the pages of docs/, where the tests find the examples and tables they check.

A marked part is found by its marker wherever it is: ``<!-- section: NAME -->`` ...
``<!-- end section: NAME -->`` and ``<!-- table: NAME ... -->`` ... ``<!-- end table: NAME -->``,
each exactly once in README.md and docs/*.md.
"""

import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
README = ROOT / "README.md"


def pages() -> list[Path]:
    """README.md and every page of the documentation."""
    return [README, *sorted((ROOT / "docs").glob("*.md"))]


def _marked(pattern: str, what: str) -> str:
    found = [(path, match.group(1)) for path in pages() for match in re.finditer(pattern, path.read_text(), re.S)]
    assert found, f"neither README.md nor docs/ has {what}"
    assert len(found) == 1, f"{what} is marked more than once: {[str(path.relative_to(ROOT)) for path, _ in found]}"
    return found[0][1]


def section(name: str) -> str:
    """The text between ``<!-- section: NAME -->`` and its end marker."""
    return _marked(
        rf"<!-- section: {re.escape(name)} -->\n(.*?)<!-- end section: {re.escape(name)} -->", f"a section {name!r}"
    )


def generated_table(name: str) -> str:
    """A table that the code generates, between ``<!-- table: NAME ... -->`` and its end marker."""
    return _marked(
        rf"<!-- table: {re.escape(name)} [^>]*-->\n(.*?)\n<!-- end table: {re.escape(name)} -->",
        f"a generated table {name!r}",
    )


def python_blocks(text: str) -> list[str]:
    return re.findall(r"```python\n(.*?)```", text, re.S)


def yaml_blocks(text: str) -> list[str]:
    return re.findall(r"```yaml\n(.*?)```", text, re.S)
