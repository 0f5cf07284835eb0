"""Progress bars in a log (not a terminal) end at their true total, shown once."""

import io
import sys
import time

from prr3jax.core.progress import progress


def _last_line(err: str) -> str:
    return [line for line in err.replace("\r", "\n").splitlines() if line.strip()][-1]


def test_bar_in_a_log_ends_at_its_total(capsys):
    assert list(progress(range(3), total=3, desc="load map")) == [0, 1, 2]
    assert "3/3" in _last_line(capsys.readouterr().err)


def test_final_evaluation_is_not_a_step(capsys):
    # optimize: ``steps`` steps, then one evaluation of the last iterate
    assert len(list(progress(range(201), total=200, desc="optimize"))) == 201
    err = capsys.readouterr().err
    assert "200/200" in _last_line(err) and "/201" not in err and "201/" not in err


def test_disabled_bar_is_silent(capsys):
    assert list(progress(range(3), total=3, enable=False)) == [0, 1, 2]
    assert list(progress(range(1), total=1)) == [0]
    assert capsys.readouterr().err == ""


def _segments(err: str) -> list[str]:
    """The lines a log shows of a bar's output (tqdm separates its refreshes with ``\\r``)."""
    return [line for line in err.replace("\r", "\n").splitlines() if line.strip()]


def test_bar_in_a_log_shows_100_percent_once(monkeypatch):
    """Issue 32: steps slower than tqdm's refresh interval (as ``track``'s pieces are) made the
    last step's refresh and the closing line both print 100 %."""
    log = io.StringIO()  # not a terminal: the bar's final line is kept
    monkeypatch.setattr(sys, "stderr", log)
    for _ in progress(range(4), total=4, desc="prr3jax track"):
        time.sleep(0.15)  # longer than tqdm's 0.1 s minimum interval: every step refreshes
    lines = _segments(log.getvalue())
    assert sum("100%" in line for line in lines) == 1, lines
    assert "4/4" in lines[-1] and log.getvalue().endswith("\n")


def test_bar_with_a_final_evaluation_shows_100_percent_once(monkeypatch):
    log = io.StringIO()
    monkeypatch.setattr(sys, "stderr", log)
    for _ in progress(range(4), total=3, desc="optimize"):
        time.sleep(0.15)
    lines = _segments(log.getvalue())
    assert sum("100%" in line for line in lines) == 1, lines
    assert "3/3" in lines[-1]
