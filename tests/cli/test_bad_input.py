"""Bad input as a user would try it (issue 13, items 4-13): every case gets a clear error naming
the argument, field, file or limit; the commands exit 2 with one line (never 1, never a
traceback); interrupts exit 130 with one true line; concurrent runs never leave a mixed set."""

from __future__ import annotations

import contextlib
import io
import json
import os
import shutil
import signal
import stat
import subprocess
import sys
import textwrap
import threading
import time
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import prr3jax as pj
from prr3jax.analysis import design
from prr3jax.cli import design_files
from prr3jax.cli import files as fileio
from prr3jax.cli import main as cli
from prr3jax.cli import simulate as sim
from prr3jax.cli.figure_worker import available_cpus

REPO = Path(__file__).resolve().parents[2]


def run(argv):
    """``cli.main(argv)`` in-process: (exit status, stdout, stderr)."""
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = cli.main(argv)
    return code, out.getvalue(), err.getvalue()


def assert_one_line_usage_error(code, stderr, *words):
    assert code == 2, stderr
    assert "Traceback" not in stderr and "internal error" not in stderr
    lines = stderr.strip().splitlines()
    assert len(lines) == 1, stderr
    for word in words:
        assert word in lines[0], (word, lines[0])


@pytest.fixture(scope="module")
def small_problem():
    return design.make_problem(["rod_length"], samples=5)


# -- 4, 5: the optimize command and its config file ---------------------------------------------


def test_command_line_samples_override_the_config_file(tmp_path):
    config = tmp_path / "c.toml"
    config.write_text("steps = 0\n[task]\nsamples = 5\n")
    code, _, stderr = run(
        ["optimize", "--config", str(config), "--samples", "7", "--out", str(tmp_path / "o")]
    )
    assert code == 0, stderr
    result = json.loads((tmp_path / "o" / "result.json").read_text())
    assert result["task"]["samples"] == 7 and result["steps"] == 0
    # and the library: keyword overrides win over the file
    assert design_files.load_problem(config, samples=6).task.t.shape == (6,)


@pytest.mark.parametrize(
    "config, words",
    [
        ("variables = 3\n", ["variables", "3"]),
        ("design = 3\n", ["design", "3"]),
        ('task = "x"\n', ["task", "'x'"]),
        ("constraints = 1\n", ["constraints", "1"]),
        ('temperature = "hot"\n', ["temperature", "'hot'"]),
        ("temperature = nan\n", ["temperature", "nan"]),
        ("penalty = -1\n", ["penalty", "-1"]),
        ("steps = -2\n", ["steps", "-2"]),
        ("objective = 3\n", ["objective", "3"]),
        ("[design]\nslider_mass = -1\n", ["slider_mass", "-1"]),
        ("[design]\nrod_density = 0\n", ["rod_density", "0"]),
        ('[design]\nrod_wall = "thin"\n', ["rod_wall", "thin"]),
        ('[variables]\nrod_length = "x"\n', ["rod_length", "'x'"]),
        ("[variables]\nrod_length = [0.0, 0.3]\n", ["rod_length", "> 0"]),
        ('[task]\nexamples = "translation"\n', ["examples", "'translation'"]),
        ("[task]\nsamples = 1\n", ["samples", "1"]),
        ('[constraints]\nparallel_margin = "big"\n', ["parallel_margin", "'big'"]),
        ("tempreature = 0.1\n", ["tempreature", "temperature"]),
    ],
)
def test_every_config_error_is_one_line_naming_file_key_and_value(tmp_path, monkeypatch, config, words):
    from prr3jax.analysis import design

    def never(*args, **kwargs):  # refused before the optimisation, not by it
        raise AssertionError("the optimisation started")

    monkeypatch.setattr(design, "optimize", never)
    path = tmp_path / "bad.toml"
    path.write_text(config)
    code, _, stderr = run(["optimize", "--config", str(path), "--out", str(tmp_path / "o")])
    assert_one_line_usage_error(code, stderr, "bad.toml", *words)
    assert not (tmp_path / "o").exists()


# -- 6: make_problem and optimize refuse non-physical values at construction --------------------


@pytest.mark.parametrize(
    "kwargs, words",
    [
        ({"design": {"rod_density": float("nan")}}, ["rod_density", "nan"]),
        ({"design": {"slider_mass": -1.0}}, ["slider_mass", "-1"]),
        ({"design": {"rod_density": 0.0}}, ["rod_density", "0"]),
        ({"design": {"rod_wall": -0.001}}, ["rod_wall", "-0.001"]),
        ({"temperature": float("nan")}, ["temperature", "nan"]),
        ({"temperature": -1.0}, ["temperature", "-1"]),
        ({"penalty": -1.0}, ["penalty", "-1"]),
        ({"penalty": float("inf")}, ["penalty", "inf"]),
        ({"temperature": "hot"}, ["temperature", "hot"]),
    ],
)
def test_make_problem_refuses_non_physical_values_naming_the_field(kwargs, words):
    with pytest.raises(pj.DesignError) as info:
        design.make_problem(["rod_length"], samples=5, **kwargs)
    for word in words:
        assert word in str(info.value)


@pytest.mark.parametrize("rate", [float("nan"), -1.0, 0.0, "0.1"])
def test_optimize_refuses_a_bad_learning_rate(small_problem, rate):
    with pytest.raises(pj.DesignError, match="learning_rate"):
        design.optimize(small_problem, 1, learning_rate=rate)


# -- 7: huge values on the command line ---------------------------------------------------------


@pytest.mark.parametrize(
    "argv, words",
    [
        (["simulate", "--samples", "99999999999999999999"], ["--samples", "100,000"]),
        (["simulate", "--samples", "100000000"], ["--samples", "100,000"]),
        (["simulate", "--dpi", "100000"], ["--dpi", "1,200"]),
        (["optimize", "--samples", "99999999999999999999"], ["--samples", "10,000"]),
        (["optimize", "--steps", "99999999999999999999"], ["--steps", "1,000,000"]),
        (["loadmap", "--dpi", "100000"], ["--dpi", "1,200"]),
        (["identify", "--data", "any.csv", "--dpi", "100000"], ["--dpi", "1,200"]),
        (["track", "--dpi", "100000"], ["--dpi", "1,200"]),
        (["loadmap", "--grid", "99999999999999999999", "3"], ["--grid", "100,000"]),
    ],
)
def test_huge_counts_are_refused_up_front_naming_the_limit(tmp_path, argv, words):
    code, _, stderr = run(argv + ["--out", str(tmp_path / "o")])
    assert code == 2 and "Traceback" not in stderr and "internal error" not in stderr
    last = stderr.strip().splitlines()[-1]  # argparse: usage, then the error line
    for word in words:
        assert word in last, last
    assert not (tmp_path / "o").exists()


def test_a_load_map_grid_over_the_output_limit_exits_2(tmp_path):
    code, _, stderr = run(["loadmap", "--grid", "100000", "100000", "--out", str(tmp_path / "o")])
    assert_one_line_usage_error(code, stderr, "--grid", "GiB", "peak_map")


# -- 8: the output-size guard of peak_map and dynamic_envelope ----------------------------------


@pytest.mark.parametrize(
    "call, n, words",
    [
        (lambda p, x, y, phi, **kw: pj.peak_map(p, x, y, phi, **kw), 20_000, ["peak_map", "GiB", "split x"]),
        (lambda p, x, y, phi, **kw: pj.peak_map(p, x, y, phi, **kw), 100_000, ["peak_map", "GiB"]),
        (
            lambda p, x, y, phi, **kw: pj.dynamic_envelope(p, x, y, phi, acc_magnitude=1.0, **kw),
            2_000,
            ["dynamic_envelope", "GiB"],
        ),
    ],
)
def test_peak_map_and_envelope_refuse_outputs_over_the_limit(call, n, words):
    x = np.linspace(-0.2, 0.2, n)
    phi = np.linspace(-0.1, 0.1, 100 if n == 2_000 else 1)
    with pytest.raises(ValueError) as info:
        call(pj.paper_params(), x, x, phi)
    for word in words + ["max_output_bytes"]:
        assert word in str(info.value)
    # the limit is the caller's to raise or lower, and is checked itself
    small = np.linspace(-0.1, 0.1, 8)
    with pytest.raises(ValueError, match="max_output_bytes"):
        call(pj.paper_params(), small, small, [0.0], max_output_bytes=100)
    with pytest.raises(ValueError, match="max_output_bytes: expected a positive integer"):
        call(pj.paper_params(), small, small, [0.0], max_output_bytes="x")


# -- 9: messages that name the culprit ----------------------------------------------------------


def stacked(params, n=2):
    return jax.tree_util.tree_map(lambda a: jnp.stack([a] * n), params)


Q5 = np.zeros((5, 3))


@pytest.mark.parametrize(
    "call, error, words",
    [
        (
            lambda p: pj.inverse_dynamics(stacked(p), pj.PlatformMotion(Q5, Q5, Q5)),
            ValueError,
            ["params", "(2,)", "pose", "(5,)", "broadcast", "(2, 1)"],
        ),
        (
            lambda p: pj.inverse_dynamics(p, pj.PlatformMotion(Q5, None, Q5)),
            TypeError,
            ["motion.vel", "None"],
        ),
        (
            lambda p: pj.inverse_dynamics(p, pj.PlatformMotion("abc", Q5, Q5)),
            TypeError,
            ["motion.pose", "'abc'"],
        ),
        (
            lambda p: pj.inverse_dynamics(p, pj.PlatformMotion(Q5, Q5, Q5), wrench=np.zeros((6, 3))),
            ValueError,
            ["wrench", "(6,)", "(5,)"],
        ),
        (
            lambda p: pj.relative_velocities(p, Q5, np.zeros((4, 3))),
            ValueError,
            ["vel", "(4,)", "pose", "(5,)"],
        ),
        (
            lambda p: pj.relative_accelerations(p, Q5, Q5, np.zeros((4, 3))),
            ValueError,
            ["acc", "(4,)", "(5,)"],
        ),
        (
            lambda p: pj.paper_components(
                p, np.zeros((4, 3)), pj.inverse_dynamics(p, pj.PlatformMotion(Q5, Q5, Q5))
            ),
            ValueError,
            ["loads", "(5,)", "pose", "(4,)"],
        ),
        (lambda p: p.replace(platform_mass="3"), TypeError, ["platform_mass"]),
    ],
)
def test_dynamics_errors_name_the_argument_and_the_shapes(call, error, words):
    with pytest.raises(error) as info:
        call(pj.paper_params())
    for word in words:
        assert word in str(info.value), (word, str(info.value))


def test_stacked_designs_that_broadcast_still_work():
    p = pj.paper_params()
    loads = pj.inverse_dynamics(
        jax.tree_util.tree_map(lambda a: a[:, None], stacked(p)), pj.PlatformMotion(Q5, Q5, Q5)
    )
    one = pj.inverse_dynamics(p, pj.PlatformMotion(Q5, Q5, Q5))
    assert loads.actuator.shape == (2, 5, 3)
    # two compiled programs (stacked and single design) may round differently by an ulp
    np.testing.assert_allclose(np.asarray(loads.actuator[1]), np.asarray(one.actuator), rtol=1e-14, atol=0)


@pytest.fixture(scope="module")
def small_map():
    x = np.linspace(-0.05, 0.05, 3)
    return pj.load_map(pj.paper_params(), x, x, [0.0, 0.1])


def test_workspace_arguments_are_named(small_map):
    p, x = pj.paper_params(), np.linspace(-0.05, 0.05, 3)
    with pytest.raises(ValueError, match=r"serial_tol: expected a margin in \[0, 1\), got '0.1'"):
        pj.load_map(p, x, x, [0.0], serial_tol="0.1")
    with pytest.raises(ValueError, match="parallel_tol"):
        pj.peak_map(p, x, x, [0.0], parallel_tol=True)
    with pytest.raises(ValueError, match="max_output_bytes: expected a positive integer.*'x'"):
        pj.load_map(p, x, x, [0.0], max_output_bytes="x")
    with pytest.raises(
        ValueError, match=r"phi_index: 2 is out of range for the map's 2 orientations \(0 to 1\)"
    ):
        small_map.peaks(2)
    with pytest.raises(ValueError, match="phi_index: expected an integer"):
        small_map.peaks(0.5)
    # Python's negative indices count from the end
    last, at_one = small_map.peaks(-1), small_map.peaks(1)
    np.testing.assert_array_equal(np.asarray(last.actuator), np.asarray(at_one.actuator))
    with pytest.raises(ValueError, match="phi_index: -3 is out of range"):
        small_map.peaks(-3)


def test_design_arguments_are_named(small_problem):
    with pytest.raises(pj.DesignError, match="batch_size must be a whole number >= 1, got -1"):
        design.sweep(small_problem, [[0.2]], batch_size=-1)
    with pytest.raises(pj.DesignError, match="missing design field.*platform_radius"):
        design.design_params({"rod_length": 0.2})
    with pytest.raises(pj.DesignError, match=r"variables: .*'rod_length'.*write \['rod_length'\]"):
        design.make_problem("rod_length", samples=5)
    with pytest.raises(pj.DesignError, match="variables: expected design field names, got 3"):
        design.make_problem([3], samples=5)
    with pytest.raises(pj.DesignError, match="unknown constraint 'serial'; did you mean 'serial_margin'"):
        design.make_problem(["rod_length"], samples=5, constraints={"serial": 0.3})
    with pytest.raises(pj.DesignError, match="constraints: expected prr3jax.Constraints"):
        design.make_problem(["rod_length"], samples=5, constraints=0.3)
    with pytest.raises(pj.DesignError, match="examples: expected a list"):
        design.make_problem(["rod_length"], samples=5, examples="translation")
    # a mapping of constraints is accepted
    p = design.make_problem(["rod_length"], samples=5, constraints={"parallel_margin": 0.1})
    assert p.constraints == pj.Constraints(parallel_margin=0.1)


# -- 10: describe_flags ------------------------------------------------------------------------


def test_describe_flags_describes_each_leg_of_an_array():
    assert pj.describe_flags(0) == "ok"
    assert pj.describe_flags(pj.FLAG_SERIAL).startswith("serial singularity")
    flags = jnp.array([0, pj.FLAG_UNREACHABLE, pj.FLAG_PARALLEL | pj.FLAG_SERIAL], jnp.int32)
    lines = pj.describe_flags(flags).splitlines()
    assert lines[0] == "leg A: ok"
    assert lines[1].startswith("leg B: out of reach")
    assert "serial singularity" in lines[2] and "parallel singularity" in lines[2]
    many = pj.describe_flags(np.stack([flags, flags * 0]))
    assert many.splitlines()[4] == "[1] leg B: ok" and len(many.splitlines()) == 6
    assert pj.describe_flags(np.int32(8)).startswith("non-finite")
    with pytest.raises(TypeError, match="describe_flags: expected integer flags"):
        pj.describe_flags(np.array([0.5]))


# -- 12: the interrupt message is true ----------------------------------------------------------


def test_an_interrupt_after_the_files_are_in_place_says_so(tmp_path, monkeypatch):
    out = tmp_path / "o"

    def interrupted(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(sim, "peak_table", interrupted)  # during the summary print
    argv = [
        "simulate",
        "--example",
        "rotation",
        "--samples",
        "5",
        "--figure-format",
        "none",
        "--out",
        str(out),
    ]
    code, _, stderr = run(argv)
    assert code == 130 and len(stderr.strip().splitlines()) == 1
    assert "left as they were" not in stderr and "output was written" in stderr and "o/" in stderr
    assert (out / "rotation" / "loads.csv").is_file()
    # an interrupt before anything is written says that
    monkeypatch.setattr(sim, "write_results", interrupted)
    code, _, stderr = run(argv)
    assert code == 130 and "nothing written, earlier results left as they were" in stderr


# -- 13: a run's whole output appears at once ---------------------------------------------------


def slow_renames(monkeypatch):
    """Make every rename slow, so that two writers interleave whatever the scheduler does."""
    for name in ("rename", "replace"):
        real = getattr(os, name)

        def slow(src, dst, *args, _real=real, **kwargs):
            time.sleep(0.002)
            return _real(src, dst, *args, **kwargs)

        monkeypatch.setattr(os, name, slow)


def writer(tag: str, names):
    def write(staging):
        for name in names:
            (staging / name).write_text(tag)
        return list(names)

    return write


def test_two_concurrent_writers_leave_one_complete_set(tmp_path, monkeypatch):
    slow_renames(monkeypatch)
    out = tmp_path / "out"
    names = [f"file{i}" for i in range(6)]
    # the second writer starts a little later each round, so that its first look at ``out`` falls
    # at every moment of the first one's swap (``out`` renamed aside, the new folder renamed in):
    # a check in two steps, exists() then is_dir(), once took the folder for a file there
    for round_ in range(16):
        errors = []

        def go(tag, delay, errors=errors):
            time.sleep(delay)
            try:
                fileio.write_atomically(out, writer(tag, names))
            except BaseException as exc:  # pragma: no cover - reported below
                errors.append(exc)

        delays = {"a": 0.0, "b": 0.0005 * round_}
        threads = [threading.Thread(target=go, args=(f"run{round_}{k}", delays[k])) for k in "ab"]
        for t in threads:
            t.start()
        for t in threads:
            t.join()
        assert not errors
        contents = {p.name: p.read_text() for p in out.iterdir()}
        assert sorted(contents) == names
        assert len(set(contents.values())) == 1, contents  # one run's set, never a mix
        assert sorted(p.name for p in tmp_path.iterdir()) == ["out"]  # nothing left aside


def test_the_swap_keeps_other_entries_and_the_folder_mode(tmp_path):
    out = tmp_path / "out"
    out.mkdir()
    os.chmod(out, 0o750)
    (out / "notes.txt").write_text("mine")
    (out / "a").write_text("old a")
    fileio.write_atomically(out, writer("new", ["a", "b"]))
    assert {p.name: p.read_text() for p in out.iterdir()} == {"notes.txt": "mine", "a": "new", "b": "new"}
    assert stat.S_IMODE(out.stat().st_mode) == 0o750
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out"]
    new = tmp_path / "new"
    fileio.write_atomically(new, writer("x", ["a"]))
    assert stat.S_IMODE(new.stat().st_mode) == 0o777 & ~fileio.current_umask()


def test_a_failed_swap_restores_every_entry(tmp_path, monkeypatch):
    out = tmp_path / "out"
    out.mkdir()
    (out / "a").write_text("old a")
    (out / "keep").write_text("keep")
    real = os.rename

    def disk_full(src, dst):
        if Path(dst) == out and ".tmp-" in str(src):
            raise OSError(28, "No space left on device")
        return real(src, dst)

    monkeypatch.setattr(os, "rename", disk_full)
    with pytest.raises(fileio.OutputError, match="No space left"):
        fileio.write_atomically(out, writer("new", ["a", "b"]))
    assert {p.name: p.read_text() for p in out.iterdir()} == {"a": "old a", "keep": "keep"}
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out"]


def test_writing_into_the_working_directory_moves_entries_in(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "mine.txt").write_text("mine")
    paths = fileio.write_atomically(".", writer("new", ["a"]))
    assert paths == [tmp_path / "a"] and (tmp_path / "a").read_text() == "new"
    assert Path.cwd() == tmp_path and (tmp_path / "mine.txt").read_text() == "mine"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a", "mine.txt"]


def test_moving_entries_in_restores_every_entry_when_a_later_move_fails(tmp_path, monkeypatch):
    """The one-at-a-time path (``out`` holds the working directory): a failed move undoes all."""
    out = tmp_path / "out"
    out.mkdir()
    (out / "a").write_text("old a")
    (out / "b").write_text("old b")
    monkeypatch.chdir(out)
    real_replace = os.replace

    def disk_full_on_b(src, dst):
        if Path(dst) == out / "b" and not str(src).endswith(".old"):
            raise OSError(28, "No space left on device")
        return real_replace(src, dst)

    monkeypatch.setattr(os, "replace", disk_full_on_b)
    with pytest.raises(fileio.OutputError, match="No space left"):
        fileio.write_atomically(out, writer("new", ["a", "b"]))
    assert (out / "a").read_text() == "old a" and (out / "b").read_text() == "old b"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out"]


# -- 11: Ctrl-C in a real process ---------------------------------------------------------------


def start(args, tmp_path, **popen):
    env = dict(os.environ, PYTHONPATH=f"{REPO}{os.pathsep}{os.environ.get('PYTHONPATH', '')}")
    return subprocess.Popen(
        [sys.executable, "-c", "from prr3jax.__main__ import main; main()", *args],
        cwd=tmp_path,
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        **popen,
    )


def finish(proc):
    try:
        _, stderr = proc.communicate(timeout=120)
    except subprocess.TimeoutExpired:  # pragma: no cover - the failure this test is about
        proc.kill()
        proc.communicate()
        pytest.fail("the interrupted command hangs")
    return proc.returncode, stderr


def open_when_read(fifo, proc, timeout=120.0) -> int:
    """Open ``fifo`` for writing once ``proc`` has opened it for reading (so JAX is loaded and
    the command is running); returns the descriptor."""
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        try:
            return os.open(fifo, os.O_WRONLY | os.O_NONBLOCK)
        except OSError:  # ENXIO: no reader yet
            assert proc.poll() is None, proc.communicate()
            time.sleep(0.02)
    pytest.fail("the command never opened its parameters file")


def test_ctrl_c_right_after_the_output_is_in_place_says_it_was_written(tmp_path):
    """A SIGINT between the command's return and the process's exit (sent from a patched exit,
    so the moment is certain) is reported by the command's handler: the output was written, and
    the folder it names is complete. (The start-up handler, put back there before, said
    "nothing written".)"""
    script = textwrap.dedent(
        """
        import os, signal, sys
        from prr3jax.__main__ import main
        from prr3jax.cli import main as cli

        real = cli.exit_process

        def late(code, line=None):
            cli.exit_process = real
            os.kill(os.getpid(), signal.SIGINT)  # handled before the next line runs
            real(code, line)

        cli.exit_process = late
        main()
        """
    )
    args = ["simulate", "--example", "rotation", "--samples", "31", "--figure-format", "none", "--out", "o"]
    env = dict(os.environ, PYTHONPATH=f"{REPO}{os.pathsep}{os.environ.get('PYTHONPATH', '')}")
    proc = subprocess.run(
        [sys.executable, "-c", script, *args],
        cwd=tmp_path,
        env=env,
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert proc.returncode == 130, proc.stderr
    assert proc.stderr.strip().splitlines() == [
        "prr3jax simulate: interrupted after the output was written: o/ holds this run's complete results"
    ], proc.stderr
    assert (tmp_path / "o" / "rotation" / "loads.csv").is_file()


def processes_in(folder) -> list[int]:
    """The processes whose working folder is ``folder`` (Linux's /proc)."""
    pids = []
    for entry in os.listdir("/proc"):
        try:
            if entry.isdigit() and os.readlink(f"/proc/{entry}/cwd") == str(folder):
                pids.append(int(entry))
        except OSError:  # ended meanwhile, or not ours to read
            pass
    return pids


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="process groups and /proc")
@pytest.mark.skipif(available_cpus() < 2, reason="the figure worker starts on 2 or more CPUs")
@pytest.mark.parametrize("to_group", [True, False], ids=["terminal", "command"])
def test_ctrl_c_ends_simulate_and_its_figure_worker(tmp_path, monkeypatch, to_group):
    """A Ctrl-C at the terminal reaches the whole process group (the command and its figure
    worker); ``kill -INT`` reaches the command alone. Either way: exit 130, one line, and no
    process left."""
    monkeypatch.delenv("PRR3JAX_NO_FIGURE_WORKER", raising=False)
    args = ["simulate", "--samples", "31", "--dpi", "30", "--out", "o"]
    proc = start(args, tmp_path, start_new_session=True)
    end = time.monotonic() + 120
    # the first figure is written (in the staging folder): both processes are drawing
    while not ([pid for pid in processes_in(tmp_path) if pid != proc.pid] and any(tmp_path.rglob("*.png"))):
        assert proc.poll() is None and time.monotonic() < end, proc.communicate()
        time.sleep(0.01)
    if to_group:
        os.killpg(proc.pid, signal.SIGINT)
    else:
        proc.send_signal(signal.SIGINT)
    code, stderr = finish(proc)
    assert code == 130, stderr
    assert len(stderr.strip().splitlines()) == 1 and "interrupted" in stderr and "Traceback" not in stderr
    end = time.monotonic() + 30  # the worker ends with its current figure at most
    while processes_in(tmp_path) and time.monotonic() < end:
        time.sleep(0.05)
    assert processes_in(tmp_path) == []
    assert sorted(p.name for p in tmp_path.iterdir()) in ([], ["o"])


@pytest.mark.skipif(not hasattr(os, "mkfifo"), reason="POSIX signals and FIFOs")
def test_ctrl_c_at_any_moment_exits_130_with_one_line(tmp_path):
    args = ["simulate", "--example", "rotation", "--samples", "31", "--dpi", "30", "--out", "o"]
    # at start-up (importing JAX; the first ~50 ms, while Python itself starts, are its own)
    for delay in (0.4, 1.0, 2.0, 4.0):
        proc = start(args, tmp_path)
        time.sleep(delay)
        proc.send_signal(signal.SIGINT)
        code, stderr = finish(proc)
        assert code == 130, (delay, stderr)
        assert len(stderr.strip().splitlines()) == 1 and "Traceback" not in stderr, (delay, stderr)
        assert "interrupted" in stderr
        assert sorted(p.name for p in tmp_path.iterdir()) in ([], ["o"]), delay
        shutil.rmtree(tmp_path / "o", ignore_errors=True)
    # inside the command, JAX loaded: the parameters file is a FIFO, so the command waits in it;
    # then at several moments of the computation and the writing
    fifo = tmp_path / "params.toml"
    for delay in (None, 0.0, 0.5, 2.0, 5.0):
        os.mkfifo(fifo)
        proc = start(args + ["--params", str(fifo)], tmp_path)
        writer_fd = open_when_read(fifo, proc)
        if delay is None:  # the command waits in reading the file
            time.sleep(0.2)
        else:
            os.write(writer_fd, b"platform_mass = 3.0\nplatform_inertia = 0.0075\n")
            os.close(writer_fd)
            time.sleep(delay)
        done_before = proc.poll() is not None
        proc.send_signal(signal.SIGINT)
        code, stderr = finish(proc)
        fifo.unlink()
        if delay is None:
            os.close(writer_fd)
        if done_before:  # a fast machine finished first
            assert code == 0, stderr
            shutil.rmtree(tmp_path / "o")
            continue
        assert code == 130, (delay, stderr)
        lines = stderr.strip().splitlines()
        assert len(lines) == 1 and "Traceback" not in stderr, (delay, stderr)
        assert lines[0].startswith("prr3jax simulate: interrupted"), (delay, lines)
        leftovers = sorted(p.name for p in tmp_path.iterdir())
        if "output was written" in lines[0]:
            assert leftovers == ["o"] and (tmp_path / "o" / "rotation" / "loads.csv").is_file()
            shutil.rmtree(tmp_path / "o")
        else:
            assert "nothing written" in lines[0] and leftovers == [], (delay, leftovers)
