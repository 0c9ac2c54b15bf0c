import re
from pathlib import Path

from .analysis_stores import seed_dataset, write_store

README = Path(__file__).resolve().parents[1] / "README.md"


def section(name: str) -> str:
    text = README.read_text()
    match = re.search(rf"<!-- section: {name} -->\n(.*?)<!-- end section: {name} -->", text, re.S)
    assert match, f"README has no section {name!r}"
    return match.group(1)


def python_blocks(text: str) -> list[str]:
    return re.findall(r"```python\n(.*?)```", text, re.S)


def test_analysis_example_runs_on_a_store(tmp_path, monkeypatch, capsys):
    (code,) = python_blocks(section("analysis"))
    monkeypatch.chdir(tmp_path)
    write_store(seed_dataset(frequency=[10.0, 30.0, 100.0]), Path("results") / "grid.zarr")
    exec(compile(code, "README.md (analysis)", "exec"), {})
    out = capsys.readouterr().out
    assert "('direction', 'frequency', 'amplitude', 'tool_mass', 'kind')" in out
    assert "146.85" in out  # D_K of the total energy input at the seed point
    assert "Empty DataFrame" in out  # no missing cases in a complete store
