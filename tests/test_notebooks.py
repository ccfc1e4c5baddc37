"""Every notebook in notebooks/ (jupytext percent sources) is executed at its small size, so that it cannot rot.

Each code cell runs in order in one namespace, as a Jupyter kernel runs it: the value of a cell's last
expression is what the notebook displays. A notebook must display at least one figure, leave no file in
its working directory, and never choose matplotlib's backend or save a figure itself; the backend is
chosen here, for the test only.
"""

import ast
import re
from pathlib import Path

import matplotlib
import pytest
from matplotlib.figure import Figure

NOTEBOOKS = sorted((Path(__file__).resolve().parents[1] / "notebooks").glob("[0-9]*.py"))
_CELL = re.compile(r"^# %%(.*)$")


def code_cells(text: str) -> list[str]:
    """The code cells of a percent-format notebook (``# %%`` starts a cell, ``# %% [markdown]`` a text cell)."""
    cells, kind, lines = [], None, []
    for line in text.splitlines():
        m = _CELL.match(line)
        if m:
            if kind == "code":
                cells.append("\n".join(lines))
            kind, lines = ("markdown" if "[markdown]" in m.group(1) else "code"), []
        else:
            lines.append(line)
    if kind == "code":
        cells.append("\n".join(lines))
    return cells


def run_cell(source: str, name: str, namespace: dict):
    """Execute a cell; return the value of its last expression (what Jupyter would display), else None."""
    tree = ast.parse(source, name)
    last = tree.body.pop() if tree.body and isinstance(tree.body[-1], ast.Expr) else None
    exec(compile(tree, name, "exec"), namespace)
    if last is not None:
        return eval(compile(ast.Expression(last.value), name, "eval"), namespace)
    return None


def test_notebooks_exist():
    assert [p.name for p in NOTEBOOKS][:1] == ["01_quickstart.py"]
    assert len(NOTEBOOKS) >= 5


@pytest.mark.parametrize("path", NOTEBOOKS, ids=lambda p: p.stem)
def test_notebook_renders(path):
    """``jupytext --to ipynb`` gives a valid notebook with the same code cells and no stored outputs."""
    jupytext = pytest.importorskip("jupytext")
    nbformat = pytest.importorskip("nbformat")
    text = path.read_text()
    nb = jupytext.reads(text, fmt="py:percent")
    nbformat.validate(nb)
    code = [c for c in nb.cells if c.cell_type == "code"]
    assert len(code) == len(code_cells(text))
    assert any(c.cell_type == "markdown" for c in nb.cells)
    assert all(not c.get("outputs") for c in code)
    assert nb.metadata["kernelspec"]["name"] == "python3"


@pytest.mark.parametrize("path", NOTEBOOKS, ids=lambda p: p.stem)
def test_notebook_executes(path, tmp_path, monkeypatch):
    text = path.read_text()
    assert "matplotlib.use(" not in text and "savefig(" not in text, "a notebook shows its figures inline"
    matplotlib.use("Agg")  # no display here; a notebook never chooses the backend itself
    monkeypatch.setenv("RUDDERJAX_NOTEBOOK_SMALL", "1")
    monkeypatch.chdir(tmp_path)
    namespace = {"__name__": "__main__"}
    shown = []
    for i, cell in enumerate(code_cells(text)):
        value = run_cell(cell, f"{path.name}[cell {i}]", namespace)
        if isinstance(value, Figure):
            assert value.axes, f"cell {i} shows an empty figure"
            shown.append(i)
    assert shown, "the notebook shows at least one figure"
    assert not list(tmp_path.iterdir()), "a notebook writes no file into its working directory"
