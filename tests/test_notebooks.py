"""The notebooks run top to bottom without errors, and are stored without outputs."""

from __future__ import annotations

import shutil
from pathlib import Path

import nbclient
import nbformat
import pytest

NOTEBOOKS = sorted((Path(__file__).resolve().parents[1] / "notebooks").glob("*.ipynb"))
TIMEOUT_S = 180  # per cell; the whole notebook takes well under a minute


def test_there_are_notebooks():
    assert [p.name for p in NOTEBOOKS] == [
        "01_paper_reproduction.ipynb",
        "02_workspace_load_maps.ipynb",
        "03_design_sizing.ipynb",
        "05_identification.ipynb",
    ]


@pytest.mark.parametrize("path", NOTEBOOKS, ids=lambda p: p.name)
def test_notebook_is_stored_clean(path):
    nb = nbformat.read(path, as_version=4)
    nbformat.validate(nb)
    code = [cell for cell in nb.cells if cell.cell_type == "code"]
    assert code, "no code cells"
    assert all(cell.outputs == [] and cell.execution_count is None for cell in code), "outputs not cleared"
    assert 'jax.config.update("jax_enable_x64", True)' in code[0].source


@pytest.mark.parametrize("path", NOTEBOOKS, ids=lambda p: p.name)
def test_notebook_executes_without_errors(path, tmp_path):
    workdir = tmp_path / "work"
    workdir.mkdir()
    copy = workdir / path.name
    shutil.copy(path, copy)  # run a copy, in a scratch directory: nothing is written into the repo
    nb = nbformat.read(copy, as_version=4)
    client = nbclient.NotebookClient(
        nb, timeout=TIMEOUT_S, kernel_name="python3", resources={"metadata": {"path": str(workdir)}}
    )
    client.execute()  # raises CellExecutionError on the first failing cell
    outputs = [out for cell in nb.cells if cell.cell_type == "code" for out in cell.outputs]
    assert not [out for out in outputs if out.output_type == "error"]
    images = [out for out in outputs if "image/png" in out.get("data", {})]
    assert len(images) >= 5, "the notebook should show its figures"
    assert sorted(p.name for p in workdir.iterdir()) == [path.name]
