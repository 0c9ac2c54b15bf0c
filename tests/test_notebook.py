"""examples/seed_study.ipynb runs from top to bottom in a Jupyter kernel, and is stored without outputs."""

import shutil
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
NOTEBOOK = REPO / "examples" / "seed_study.ipynb"
CELL_TIMEOUT = 300  # s: a cold kernel compile takes seconds to half a minute per kernel

nbformat = pytest.importorskip("nbformat")


def test_the_notebook_is_stored_without_outputs():
    nb = nbformat.read(NOTEBOOK, as_version=4)
    nbformat.validate(nb)
    for cell in nb.cells:
        if cell.cell_type == "code":
            assert cell.outputs == [] and cell.execution_count is None, cell.source[:60]


def test_the_notebook_uses_public_names_only():
    """Names of the package as hte_sweep.NAME with NAME in its __all__, never a module inside it."""
    import re

    import hte_sweep

    code = "\n".join(c.source for c in nbformat.read(NOTEBOOK, as_version=4).cells if c.cell_type == "code")
    assert not re.search(r"from hte_sweep\.|import hte_sweep\.", code)
    used = set(re.findall(r"hte_sweep\.(\w+)", code))
    assert used and used <= set(hte_sweep.__all__), used - set(hte_sweep.__all__)


@pytest.mark.slow
def test_the_notebook_runs(tmp_path):
    nbclient = pytest.importorskip("nbclient")
    pytest.importorskip("ipykernel")
    # A copy, with the config it reads, so that its stores and figures land in tmp_path.
    (tmp_path / "examples").mkdir()
    (tmp_path / "configs").mkdir()
    shutil.copy(NOTEBOOK, tmp_path / "examples")
    shutil.copy(REPO / "configs" / "seed.yaml", tmp_path / "configs")
    nb = nbformat.read(tmp_path / "examples" / NOTEBOOK.name, as_version=4)
    client = nbclient.NotebookClient(
        nb, timeout=CELL_TIMEOUT, kernel_name="python3", resources={"metadata": {"path": str(tmp_path / "examples")}}
    )
    client.execute()
    outputs = {i: cell.outputs for i, cell in enumerate(nb.cells) if cell.cell_type == "code"}
    errors = [o for cell in outputs.values() for o in cell if o.output_type == "error"]
    assert not errors
    warnings = [o.text for cell in outputs.values() for o in cell if o.get("name") == "stderr" and "Warning" in o.text]
    assert not warnings
    text = "\n".join(
        o.get("text", "") or o.get("data", {}).get("text/plain", "") for cell in outputs.values() for o in cell
    )
    assert "D_K of the total energy input: 147.18 %" in text  # the seed study (rk4, 300 s)
    assert "126 cases in the store" in text
    images = [o for cell in outputs.values() for o in cell if "image/png" in o.get("data", {})]
    assert len(images) == 3
    assert (tmp_path / "examples" / "results" / "small_sweep.zarr").is_dir()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["configs", "examples"]
