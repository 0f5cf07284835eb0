"""The extras the README names exist (issue 32, item 9): the notebooks extra installs Jupyter and
nbconvert, and the test extra what notebooks/execute.py imports."""

from __future__ import annotations

import pathlib
import re
import tomllib

ROOT = pathlib.Path(__file__).resolve().parents[1]
EXTRAS = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["optional-dependencies"]


def names(extra: str) -> set[str]:
    return {re.match(r"[A-Za-z0-9_.-]+", spec).group(0).lower() for spec in EXTRAS[extra]}


def test_every_extra_the_readme_installs_exists():
    text = (ROOT / "README.md").read_text()
    named = set(re.findall(r'pip install "\.\[([a-z,]+)\]"', text))
    assert named and {e for group in named for e in group.split(",")} <= set(EXTRAS)


def test_notebooks_extra_installs_jupyter_and_the_test_extra_runs_execute_py():
    assert {"jupyterlab", "nbconvert", "ipykernel"} <= names("notebooks")
    imports = set(re.findall(r"^import (\w+)", (ROOT / "notebooks" / "execute.py").read_text(), re.M))
    third_party = imports - {"os", "sys", "tempfile", "pathlib", "__future__"}
    assert third_party and third_party <= names("test")
