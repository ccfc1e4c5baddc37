"""Every notebook in notebooks/ is executed (at a small size) so that it cannot rot."""

import os
from pathlib import Path

import matplotlib
import nbformat
import pytest

NOTEBOOKS = sorted((Path(__file__).resolve().parents[1] / "notebooks").glob("*.ipynb"))


def test_notebooks_exist():
    assert any(p.name.startswith("01_quickstart") for p in NOTEBOOKS)


@pytest.mark.parametrize("path", NOTEBOOKS, ids=lambda p: p.name)
def test_notebook_executes(path, tmp_path, monkeypatch):
    matplotlib.use("Agg")
    monkeypatch.setenv("RUDDERJAX_NOTEBOOK_SMALL", "1")
    monkeypatch.chdir(tmp_path)
    nb = nbformat.read(path, as_version=4)
    assert all(not c.get("outputs") for c in nb.cells if c.cell_type == "code"), "notebooks keep no stored outputs"
    namespace = {"__name__": "__main__"}
    for i, cell in enumerate(c for c in nb.cells if c.cell_type == "code"):
        exec(compile(cell.source, f"{path.name}[cell {i}]", "exec"), namespace)
    assert list(tmp_path.glob("*.png")), "the notebook draws its figure"
    os.environ.pop("RUDDERJAX_NOTEBOOK_SMALL", None)
