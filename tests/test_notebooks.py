"""The notebooks are stored with the outputs of a full run (figures visible on the repository page),
and run top to bottom without errors on the small settings they read from PRR3JAX_NOTEBOOK_FAST.

The stored outputs come from ``python notebooks/execute.py``; the tests execute a copy in a scratch
directory and never write back.
"""

from __future__ import annotations

import shutil
from pathlib import Path

import nbclient
import nbformat
import pytest

NOTEBOOKS = sorted((Path(__file__).resolve().parents[1] / "notebooks").glob("*.ipynb"))
TIMEOUT_S = 180  # per cell
FAST_NOTE = "fast settings (PRR3JAX_NOTEBOOK_FAST=1)"
STRAY = ("<matplotlib.", "IProgress", "TqdmWarning", "Traceback")  # bare object reprs, widget warnings


def test_there_are_notebooks():
    assert [p.name for p in NOTEBOOKS] == [
        "01_paper_reproduction.ipynb",
        "02_workspace_load_maps.ipynb",
        "03_design_sizing.ipynb",
        "04_own_robot.ipynb",
        "05_identification.ipynb",
        "06_forward_dynamics_and_control.ipynb",
        "07_stiffness.ipynb",
    ]


def output_text(out) -> str:
    """The text an output shows: a stream, or the plain-text form of a result or display."""
    if out.output_type == "stream":
        return out.text
    if out.output_type == "error":
        return "\n".join([out.ename, out.evalue, *out.traceback])
    return out.get("data", {}).get("text/plain", "") if "image/png" not in out.get("data", {}) else ""


def check_outputs(nb) -> list:
    """Every code cell ran, in order, without an error, a stray object repr or a progress widget
    warning; the notebook shows at least five figures. Returns the outputs."""
    code = [cell for cell in nb.cells if cell.cell_type == "code"]
    assert code, "no code cells"
    assert [cell.execution_count for cell in code] == list(range(1, len(code) + 1)), "not run top to bottom"
    outputs = [out for cell in code for out in cell.outputs]
    assert not [out for out in outputs if out.output_type == "error"]
    for out in outputs:
        text = output_text(out)
        assert not [s for s in STRAY if s in text], text
    images = [out for out in outputs if "image/png" in out.get("data", {})]
    assert len(images) >= 5, "the notebook should show its figures"
    assert 'jax.config.update("jax_enable_x64", True)' in code[0].source
    return outputs


@pytest.mark.parametrize("path", NOTEBOOKS, ids=lambda p: p.name)
def test_notebook_is_stored_with_the_outputs_of_a_full_run(path):
    nb = nbformat.read(path, as_version=4)
    nbformat.validate(nb)
    outputs = check_outputs(nb)
    assert not [out for out in outputs if FAST_NOTE in output_text(out)], "stored from a fast run"
    assert not [cell for cell in nb.cells if "execution" in cell.metadata], "timing metadata stored"


@pytest.mark.parametrize("path", NOTEBOOKS, ids=lambda p: p.name)
def test_notebook_executes_without_errors(path, tmp_path, monkeypatch):
    workdir = tmp_path / "work"
    workdir.mkdir()
    copy = workdir / path.name
    shutil.copy(path, copy)  # run a copy, in a scratch directory: nothing is written into the repo
    stored = path.read_bytes()
    nb = nbformat.read(copy, as_version=4)
    for cell in nb.cells:
        if cell.cell_type == "code":  # the stored outputs must not pass for this run's
            cell.outputs, cell.execution_count = [], None
    monkeypatch.setenv("PRR3JAX_NOTEBOOK_FAST", "1")  # the kernel inherits the environment
    client = nbclient.NotebookClient(
        nb, timeout=TIMEOUT_S, kernel_name="python3", resources={"metadata": {"path": str(workdir)}}
    )
    client.execute()  # raises CellExecutionError on the first failing cell
    outputs = check_outputs(nb)
    assert [out for out in outputs if FAST_NOTE in output_text(out)], "the fast settings were not used"
    assert sorted(p.name for p in workdir.iterdir()) == [path.name]
    assert copy.read_bytes() == path.read_bytes() == stored  # executed in memory, never written back
