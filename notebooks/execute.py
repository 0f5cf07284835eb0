"""Run the notebooks top to bottom at their full settings and store them with their outputs.

    python notebooks/execute.py                 # every notebook
    python notebooks/execute.py 02_workspace_load_maps.ipynb

The notebooks are committed with their outputs, so that their figures show on the repository page;
run this after changing a notebook or the library code it shows. Each notebook runs in a scratch
directory (whatever it writes is discarded); per-cell timing metadata is not stored.
"""

from __future__ import annotations

import os
import sys
import tempfile
from pathlib import Path

import nbclient
import nbformat

HERE = Path(__file__).resolve().parent
TIMEOUT_S = 600  # per cell


def execute(path: Path) -> None:
    nb = nbformat.read(path, as_version=4)
    with tempfile.TemporaryDirectory() as scratch:
        client = nbclient.NotebookClient(
            nb, timeout=TIMEOUT_S, kernel_name="python3", resources={"metadata": {"path": scratch}}
        )
        client.execute()
    for cell in nb.cells:
        cell.metadata.pop("execution", None)
    nbformat.validate(nb)
    nbformat.write(nb, path)


def main(names: list[str]) -> None:
    os.environ.pop("PRR3JAX_NOTEBOOK_FAST", None)  # full settings (the kernels inherit the environment)
    paths = [HERE / name for name in names] if names else sorted(HERE.glob("*.ipynb"))
    for path in paths:
        print(f"executing {path.name} ...", flush=True)
        execute(path)


if __name__ == "__main__":
    main(sys.argv[1:])
