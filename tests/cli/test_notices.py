"""The notice before a long compilation (issue 32, item 3): said at once on a first run, only
after QUIET_S on a later one, always without a cache; the marker written only on success."""

from __future__ import annotations

import io
import time

import pytest

from prr3jax.cli import notices


@pytest.fixture
def cache(tmp_path, monkeypatch):
    monkeypatch.setattr(notices, "_cache_folder", lambda: str(tmp_path))
    monkeypatch.setattr(notices, "FIRST_S", 0.0)
    return tmp_path


def block(seconds: float = 0.0, **kwargs) -> str:
    stream = io.StringIO()
    with notices.compiling("track", "the forward dynamics", 120.0, stream=stream, **kwargs):
        time.sleep(seconds)
    return stream.getvalue()


def test_first_run_says_so_at_once_then_later_runs_are_quiet(cache):
    assert notices.first_run("track", "the forward dynamics")
    first = block()
    assert first == (
        "prr3jax track: compiling the forward dynamics (first run only, about 2 min on a 2-core CPU; "
        "later runs use the cache)\n"
    )
    assert not notices.first_run("track", "the forward dynamics")
    assert list((cache / "prr3jax-runs").iterdir())  # the marker, in a folder JAX's cache ignores
    assert block() == ""  # quicker than QUIET_S: nothing said
    assert notices.first_run("identify", "the forward dynamics")  # per command


def test_a_later_run_that_compiles_again_says_so_after_the_quiet_time(cache, monkeypatch):
    block()
    monkeypatch.setattr(notices, "QUIET_S", 0.05)
    later = block(0.3)
    assert later.startswith(
        "prr3jax track: the forward dynamics: compiling for new shapes or options, or loading from the cache"
    )


def test_without_a_cache_every_run_says_so(monkeypatch):
    monkeypatch.setattr(notices, "_cache_folder", lambda: None)
    monkeypatch.setattr(notices, "FIRST_S", 0.0)
    for _ in range(2):
        assert "(about 2 min on a 2-core CPU; the compilation cache is off)" in block()


def test_a_quick_error_stays_one_line(tmp_path, monkeypatch):
    """A bad option or file is found before the compilation: no notice before its error."""
    monkeypatch.setattr(notices, "_cache_folder", lambda: str(tmp_path))
    stream = io.StringIO()
    with pytest.raises(ValueError):
        with notices.compiling("optimize", "the design problem", 20.0, stream=stream):
            raise ValueError("bad config")
    assert stream.getvalue() == "" and notices.first_run("optimize", "the design problem")


def test_a_failed_block_leaves_no_marker_and_enable_false_is_silent(cache):
    stream = io.StringIO()
    with pytest.raises(RuntimeError):
        with notices.compiling("track", "the forward dynamics", 30.0, stream=stream):
            raise RuntimeError("singular")
    assert "about 30 s" in stream.getvalue()
    assert notices.first_run("track", "the forward dynamics")
    assert block(enable=False) == ""
    assert not notices.first_run("track", "the forward dynamics")
