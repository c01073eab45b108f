"""Every tutorial of the docs site runs, cell by cell, on the tiny budget.

The tutorials are MyST-Markdown notebooks (``docs/tutorials/*.md``) that the site build
executes; running them here too means an API change breaks a test, not only the docs.
Each is read with jupytext and executed by nbclient in a fresh ``python3`` kernel — the
same machinery myst-nb uses during ``sphinx-build`` — with ``RIIMPII_DOCS_BUDGET=tiny``,
so a cell that raises fails the test with the cell's traceback.
"""

from __future__ import annotations

from pathlib import Path

import pytest

jupytext = pytest.importorskip("jupytext", reason="the docs extra is not installed")
nbclient = pytest.importorskip("nbclient", reason="the docs extra is not installed")

TUTORIALS = Path(__file__).resolve().parents[2] / "docs" / "tutorials"
NOTEBOOKS = sorted(path for path in TUTORIALS.glob("*.md") if path.name != "index.md")
CELL_TIMEOUT = 300
"""Seconds one cell may run before the test fails (the tiny budget needs a few)."""


def test_every_tutorial_is_listed_in_the_tutorials_index():
    index = (TUTORIALS / "index.md").read_text(encoding="utf-8")
    assert NOTEBOOKS, f"no tutorials found in {TUTORIALS}"
    missing = [path.stem for path in NOTEBOOKS if f"\n{path.stem}\n" not in index]
    assert not missing, f"tutorials missing from docs/tutorials/index.md: {missing}"


@pytest.mark.parametrize("path", NOTEBOOKS, ids=[path.stem for path in NOTEBOOKS])
def test_tutorial_runs_on_the_tiny_budget(path: Path, monkeypatch: pytest.MonkeyPatch):
    notebook = jupytext.read(path)
    assert notebook.metadata["kernelspec"]["name"] == "python3", path.name
    code = [cell for cell in notebook.cells if cell.cell_type == "code"]
    assert code, f"{path.name} has no code cells"
    monkeypatch.setenv("RIIMPII_DOCS_BUDGET", "tiny")
    client = nbclient.NotebookClient(notebook, timeout=CELL_TIMEOUT, kernel_name="python3",
                                     resources={"metadata": {"path": str(TUTORIALS)}})
    client.execute()  # raises CellExecutionError, with the cell and its traceback, on failure
    assert any(cell.outputs for cell in code), f"{path.name}: no cell produced output"
