"""``prr3jax export --mjcf FILE.xml`` (issue 30): the file is ``to_mjcf`` of the robot the options
name, written whole or not at all; bad input exits 2 with one line; an interrupt says what is on
disk. MuJoCo is not needed here (tests/cli/test_mjcf.py checks the model against it)."""

from __future__ import annotations

import contextlib
import io
import os
import stat

import pytest

import prr3jax as pj
from prr3jax.cli import export as export_command
from prr3jax.cli import files as fileio
from prr3jax.cli.formats import load_params
from prr3jax.cli.main import main


def _run(argv):
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = main([str(a) for a in argv])
    return code, out.getvalue(), err.getvalue()


def test_export_writes_the_model_of_the_options(tmp_path):
    toml = tmp_path / "robot.toml"
    toml.write_text(
        "rod_length = [0.21, 0.2, 0.19]\nrod_com = 0.09\nrod_inertia = 0.006\nworking_modes = [1, -1, 1]\n"
    )
    path = tmp_path / "models" / "robot.xml"
    code, stdout, stderr = _run(["export", "--mjcf", path, "--params", toml, "--payload", "0.5,0.01,0,0.001"])
    assert code == 0, stderr
    assert str(path) in stdout and "slide_A, hinge_A" in stdout
    expected = pj.with_payload(load_params(toml), 0.5, (0.01, 0.0), 0.001)
    assert path.read_text() == pj.to_mjcf(expected)
    assert stat.S_IMODE(path.stat().st_mode) == 0o666 & ~fileio.current_umask()
    code, _, stderr = _run(["export", "--mjcf", path])  # the paper's robot replaces it
    assert code == 0, stderr
    assert path.read_text() == pj.to_mjcf(pj.paper_params())
    assert sorted(p.name for p in path.parent.iterdir()) == ["robot.xml"]


def test_bad_input_leaves_the_earlier_file(tmp_path, monkeypatch):
    path = tmp_path / "robot.xml"
    path.write_text("earlier")
    os.chmod(path, 0o640)
    for argv, words in (
        (["--payload", "-1"], "--payload"),
        (["--payload", "1,2"], "MASS[,CX,CY[,IZZ]]"),
        (["--params", tmp_path / "missing.toml"], "missing.toml"),
    ):
        code, _, stderr = _run(["export", "--mjcf", path, *argv])
        assert code == 2 and len(stderr.strip().splitlines()) == 1 and words in stderr, stderr
        assert path.read_text() == "earlier"
    code, _, stderr = _run(["export", "--mjcf", tmp_path])
    assert code == 2 and len(stderr.strip().splitlines()) == 1 and "is a directory" in stderr, stderr
    code, _, stderr = _run(["export"])
    assert code == 2 and "--mjcf" in stderr

    def failing_replace(src, dst):  # the last step fails: the earlier file stays, no temporary
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(os, "replace", failing_replace)
    code, _, stderr = _run(["export", "--mjcf", path])
    assert code == 2 and "No space left on device" in stderr, stderr
    monkeypatch.undo()
    assert path.read_text() == "earlier" and sorted(p.name for p in tmp_path.iterdir()) == ["robot.xml"]
    code, _, stderr = _run(["export", "--mjcf", path])  # a replaced file keeps its permissions
    assert code == 0 and stat.S_IMODE(path.stat().st_mode) == 0o640


def test_an_interrupt_says_whether_the_file_is_in_place(tmp_path, monkeypatch):
    path = tmp_path / "robot.xml"

    def interrupted(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(export_command, "to_mjcf", interrupted)
    code, _, stderr = _run(["export", "--mjcf", path])
    assert code == 130 and "nothing written" in stderr and not path.exists()
    monkeypatch.undo()
    monkeypatch.setattr(export_command, "print", interrupted, raising=False)  # after the write
    code, _, stderr = _run(["export", "--mjcf", path])
    assert code == 130 and len(stderr.strip().splitlines()) == 1, stderr
    assert "output was written: " in stderr and "robot.xml holds" in stderr, stderr
    assert path.read_text() == pj.to_mjcf(pj.paper_params())


@pytest.mark.parametrize("bad", ["", "1,x,0", "nan"])
def test_payload_option_needs_numbers(tmp_path, bad):
    code, _, stderr = _run(["export", "--mjcf", tmp_path / "r.xml", "--payload", bad])
    assert code == 2 and "--payload" in stderr and not (tmp_path / "r.xml").exists()
