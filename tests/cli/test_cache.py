"""The commands' persistent compilation cache folder (cli.compilation_cache_dir)."""

import os
import sys

import pytest

from prr3jax.cli import main as cli


@pytest.mark.skipif(sys.platform in ("win32", "darwin"), reason="the XDG folder is for Linux and others")
def test_cache_folder_follows_xdg_and_can_be_turned_off(monkeypatch, tmp_path):
    monkeypatch.delenv("PRR3JAX_NO_CACHE", raising=False)
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path))
    assert cli.compilation_cache_dir() == os.path.join(tmp_path, "prr3jax", "jax-compilation-cache")
    monkeypatch.delenv("XDG_CACHE_HOME")
    monkeypatch.setenv("HOME", str(tmp_path))
    assert cli.compilation_cache_dir() == os.path.join(tmp_path, ".cache", "prr3jax", "jax-compilation-cache")
    monkeypatch.setenv("PRR3JAX_NO_CACHE", "0")
    assert cli.compilation_cache_dir() is not None
    monkeypatch.setenv("PRR3JAX_NO_CACHE", "1")
    assert cli.compilation_cache_dir() is None


def test_library_import_leaves_the_cache_off():
    import jax

    import prr3jax  # noqa: F401

    # the test session runs without the commands' cache unless JAX_COMPILATION_CACHE_DIR is set
    assert jax.config.jax_compilation_cache_dir == os.environ.get("JAX_COMPILATION_CACHE_DIR")


def test_the_test_session_shares_one_temporary_cache_folder():
    """tests/conftest.py: the controller's folder, inherited by its xdist workers (and by the
    processes the tests start), in the temporary directory, never in the user's home."""
    import tempfile

    import jax

    path = os.environ["JAX_COMPILATION_CACHE_DIR"]
    assert path == os.environ["PRR3JAX_TEST_SESSION_CACHE"] == jax.config.jax_compilation_cache_dir
    assert os.path.isdir(path)
    assert os.path.commonpath([path, tempfile.gettempdir()]) == tempfile.gettempdir()
    assert os.path.commonpath([path, os.path.expanduser("~")]) != os.path.expanduser("~")
