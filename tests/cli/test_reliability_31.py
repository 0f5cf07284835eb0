"""Issue 31: silent wrong answers and unclear errors found by hostile inputs. Every command checks
the flags and the finiteness of what it writes, and names the input to blame; each test failed
before its fix."""

from __future__ import annotations

import contextlib
import io

import pytest

from prr3jax.cli import main as cli


def run(argv):
    """``cli.main(argv)`` in-process: (exit status, stdout, stderr)."""
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = cli.main(argv)
    return code, out.getvalue(), err.getvalue()


def assert_one_line_error(code, stderr, *words):
    assert code == 2, stderr
    lines = stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in stderr, stderr
    for word in words:
        assert word in lines[0], (word, lines[0])


# -- 1: simulate refuses loads that overflow, naming the input ------------------------------------


@pytest.mark.parametrize(
    "extra, words",
    [
        (["--params", "{gravity}"], ["overflow", "gravity in", "g.toml", "1e+308"]),
        (["--payload=1e308"], ["overflow", "--payload", "1e+308"]),
        (["--duration", "1e-160"], ["--duration", "overflow"]),
    ],
)
def test_simulate_refuses_overflowing_loads_naming_the_cause(tmp_path, extra, words):
    gravity = tmp_path / "g.toml"
    gravity.write_text("gravity = [0.0, -1e308]\n")
    extra = [str(gravity) if a == "{gravity}" else a for a in extra]
    out = tmp_path / "o"
    argv = ["simulate", "--example", "rotation", "--samples", "31", "--figure-format", "none"]
    code, stdout, stderr = run(argv + extra + ["--out", str(out)])
    assert_one_line_error(code, stderr, *words)
    assert "sample index 0" in stderr or "--duration" in stderr
    assert not out.exists() and stdout == ""
