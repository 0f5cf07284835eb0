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


def test_the_command_line_entry_sets_multi_output_fusion_before_jax_starts(monkeypatch):
    """prr3jax/__main__.py adds XLA:CPU's multi-output fusion to XLA_FLAGS for the commands (not
    for track, whose vmapped simulation XLA aborts on with it), keeps a user's own setting, and
    the library's import sets nothing."""
    import prr3jax.__main__ as entry

    monkeypatch.delenv("XLA_FLAGS", raising=False)
    entry._set_xla_flags(["loadmap", "--grid", "5", "5"])
    assert os.environ["XLA_FLAGS"] == entry.XLA_CPU_OPTIONS
    monkeypatch.setenv("XLA_FLAGS", "--xla_force_host_platform_device_count=2")
    entry._set_xla_flags(["simulate"])
    assert os.environ["XLA_FLAGS"] == f"--xla_force_host_platform_device_count=2 {entry.XLA_CPU_OPTIONS}"
    own = "--xla_backend_extra_options=xla_cpu_use_multi_output_fusion --xla_dump_to=/tmp/x"
    monkeypatch.setenv("XLA_FLAGS", own)  # already set by the user: not added twice
    entry._set_xla_flags(["optimize"])
    assert os.environ["XLA_FLAGS"] == own
    monkeypatch.delenv("XLA_FLAGS")
    entry._set_xla_flags(["track", "--duration", "1"])
    assert "XLA_FLAGS" not in os.environ
