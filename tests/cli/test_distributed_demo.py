"""distributed_demo's failures (issue 32, item 7): a --timeout, and one line naming the limit and
the process, exit 2. No collective runs here: the processes are killed at start-up."""

from __future__ import annotations

import contextlib
import io

import pytest

from prr3jax.cli import distributed_demo


def test_a_run_past_its_timeout_names_the_process_and_the_limit(tmp_path):
    with pytest.raises(distributed_demo.DemoError) as caught:
        distributed_demo.launch(2, tmp_path, timeout=0.2)
    e = caught.value
    assert str(e) == (
        f"process {e.process} of 2 did not finish within --timeout 0.2 s (start-up, compilation and "
        "the collectives; a busy machine needs more): give a larger --timeout"
    )
    assert e.code == "timed out" and "--- process 1:" in e.output
    assert not (tmp_path / distributed_demo.RESULT).exists()


def test_the_command_exits_2_with_one_line(tmp_path):
    err = io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
        code = distributed_demo.main(["--processes", "2", "--timeout", "0.2", "--out", str(tmp_path)])
    assert code == 2
    (line,) = err.getvalue().splitlines()
    assert line.startswith("python -m prr3jax.cli.distributed_demo: error: process ")
    assert "--timeout 0.2 s" in line


def test_a_failed_process_is_one_line_from_its_last_output_line():
    gloo = "Traceback (most recent call last):\n  ...\nRuntimeError: Gloo connectFullMesh failed: Timed out\n"
    e = distributed_demo._failure([(1, 1)], ["process 0 ok\n", gloo], 2, 120.0)
    assert str(e) == (
        "process 1 of 2 failed (exit 1): RuntimeError: Gloo connectFullMesh failed: Timed out; the "
        "processes waited for each other longer than --timeout 120 s: give a larger one"
    )
    e = distributed_demo._failure([(0, 3)], ["ValueError: bad grid\n", ""], 2, 120.0)
    assert str(e) == "process 0 of 2 failed (exit 3): ValueError: bad grid"


@pytest.mark.parametrize("value", ["0", "-1", "nan"])
def test_a_bad_timeout_is_refused(value):
    with contextlib.redirect_stderr(io.StringIO()) as err, pytest.raises(SystemExit) as caught:
        distributed_demo.main(["--timeout", value])
    assert caught.value.code == 2 and "--timeout: expected a positive number" in err.getvalue()
