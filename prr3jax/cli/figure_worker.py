"""Figures drawn in two processes: a command's figures are independent of each other, and drawing
them (matplotlib, in Python) is most of ``prr3jax simulate``'s time once the loads are compiled.

:class:`FigureWorker` starts a second Python process at once, so that its start-up (importing
prr3jax and matplotlib, about 1.5 s) overlaps the command's own work; :func:`save_figures` then
hands it figures while this process draws others. The worker is a plain ``python -c`` child that
reads pickled jobs on its stdin and answers the file's bytes on its stdout; it never writes a file
(this process writes every one, inside the command's staging folder, so a failed or interrupted
run still leaves nothing half-written) and never runs the caller's ``__main__``.
"""

from __future__ import annotations

import io
import os
import pickle
import subprocess
import sys
import threading
from collections import deque
from collections.abc import Callable, Iterable
from pathlib import Path
from typing import NamedTuple

__all__ = [
    "NO_WORKER_ENV",
    "FigureJob",
    "FigureWorker",
    "WorkerGone",
    "available_cpus",
    "figure_bytes",
    "save_figures",
]

#: Set to anything but ``0`` to draw every figure in the command's own process.
NO_WORKER_ENV = "PRR3JAX_NO_FIGURE_WORKER"


class FigureJob(NamedTuple):
    """One figure file: ``draw(*args)`` returns the :class:`~matplotlib.figure.Figure`, saved to
    ``path`` as ``fmt`` at ``dpi``. A ``shareable`` job pickles (a module-level ``draw``, NumPy
    arguments) and needs no JAX, so the worker may draw it."""

    path: Path
    draw: Callable
    args: tuple
    fmt: str
    dpi: int
    shareable: bool = True


class WorkerGone(RuntimeError):
    """The figure worker is not running (never started, or ended)."""


def figure_bytes(draw: Callable, args: tuple, fmt: str, dpi: int) -> bytes:
    """The file's bytes of the figure ``draw(*args)`` (what ``savefig(path)`` would write)."""
    buffer = io.BytesIO()
    draw(*args).savefig(buffer, format=fmt, dpi=dpi)
    return buffer.getvalue()


def available_cpus() -> int:
    """CPUs this process may run on (its affinity, where the platform reports it)."""
    try:
        return len(os.sched_getaffinity(0))
    except (AttributeError, OSError):
        return os.cpu_count() or 1


# The worker's program: the caller's sys.path first (the same prr3jax), its stdout kept for the
# replies, the figures module imported (the start-up cost, paid before the first job), then serve.
_WORKER = (
    "import pickle, sys; sys.path[:] = pickle.load(sys.stdin.buffer); "
    "import prr3jax.cli.figure_worker as worker; replies = worker.take_stdout(); "
    "import prr3jax.cli.plots; worker.serve(replies)"
)


def take_stdout():
    """This process's stdout as a binary file for the replies; file descriptor 1 then goes to
    ``os.devnull``, so that anything a figure prints goes nowhere, not into the replies."""
    replies = os.fdopen(os.dup(1), "wb")
    os.dup2(os.open(os.devnull, os.O_WRONLY), 1)
    return replies


def serve(replies) -> None:
    """The worker's loop: a pickled ``(draw, args, fmt, dpi)`` in on stdin, ``("ok", bytes)`` or
    ``("error", exception)`` out on ``replies``, until stdin ends; then it exits at once."""
    requests = sys.stdin.buffer
    while True:
        try:
            draw, args, fmt, dpi = pickle.load(requests)
        except EOFError:  # the command closed the pipe, or ended
            os._exit(0)
        try:
            reply = ("ok", figure_bytes(draw, args, fmt, dpi))
        except Exception as exc:
            reply = ("error", exc)
        try:
            data = pickle.dumps(reply, protocol=pickle.HIGHEST_PROTOCOL)
        except Exception:  # an exception that does not pickle: its text, then
            data = pickle.dumps(("error", RuntimeError(f"{type(reply[1]).__name__}: {reply[1]}")))
        try:
            replies.write(data)
            replies.flush()
        except OSError:  # the command ended
            os._exit(0)


class FigureWorker:
    """A second process drawing figures for :func:`save_figures`; a context manager that ends it.

    Started only where it can help: two or more CPUs, and :data:`NO_WORKER_ENV` unset. Otherwise,
    or if the process cannot start, ``running`` is False and :func:`save_figures` draws every
    figure itself. Its stderr is discarded, so a Ctrl-C at the terminal (sent to the whole process
    group) ends it without a word, and the command's own handling of interrupts (one line, exit
    130) is unchanged; if the command ends first, the worker sees its stdin close and exits."""

    def __init__(self) -> None:
        self._process: subprocess.Popen | None = None
        if os.environ.get(NO_WORKER_ENV, "0") != "0" or available_cpus() < 2:
            return
        try:
            self._process = subprocess.Popen(
                [sys.executable, "-c", _WORKER],
                stdin=subprocess.PIPE,
                stdout=subprocess.PIPE,
                stderr=subprocess.DEVNULL,
            )
            pickle.dump(list(sys.path), self._process.stdin)
            self._process.stdin.flush()
        except Exception:  # no process to be had (limits, a sandbox): draw here instead
            self.close()

    @property
    def running(self) -> bool:
        return self._process is not None

    def draw(self, job: FigureJob) -> bytes:
        """The figure's bytes, drawn in the worker; :class:`WorkerGone` if it is not running (the
        job can then be drawn here). Call from one thread at a time."""
        process = self._process
        if process is None:
            raise WorkerGone("the figure worker is not running")
        try:
            pickle.dump(
                (job.draw, job.args, job.fmt, job.dpi), process.stdin, protocol=pickle.HIGHEST_PROTOCOL
            )
            process.stdin.flush()
            status, value = pickle.load(process.stdout)
        except (OSError, EOFError, pickle.UnpicklingError) as exc:
            self.close()
            raise WorkerGone("the figure worker ended") from exc
        if status == "error":
            raise value
        return value

    def close(self) -> None:
        process, self._process = self._process, None
        if process is None:
            return
        for stream in (process.stdin, process.stdout):
            try:
                stream.close()
            except OSError:
                pass
        try:
            process.wait(timeout=5)  # it exits as soon as it reads the end of its stdin
        except subprocess.TimeoutExpired:  # busy with a figure nobody waits for
            process.kill()
            process.wait()

    def __enter__(self) -> FigureWorker:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def save_figures(jobs: Iterable[FigureJob], worker: FigureWorker | None = None) -> list[Path]:
    """Write every job's figure and return the paths, in the jobs' order.

    With a running ``worker``, a thread hands it the shareable jobs one at a time from the front of
    the list while this process draws its own (not shareable) jobs, then shareable ones from the
    back; if the worker dies, this process draws what is left. Drawn either way, a figure's file is
    the same byte for byte."""
    jobs = list(jobs)
    queue = deque(job for job in jobs if job.shareable)
    lock = threading.Lock()
    failures: list[BaseException] = []

    def take(front: bool) -> FigureJob | None:
        with lock:
            if not queue:
                return None
            return queue.popleft() if front else queue.pop()

    def feed() -> None:
        while (job := take(front=True)) is not None:
            try:
                data = worker.draw(job)
            except WorkerGone:  # the worker ended: give the job back
                with lock:
                    queue.appendleft(job)
                return
            except BaseException as exc:  # a figure's own error: stop, and raise it below
                failures.append(exc)
                return
            job.path.write_bytes(data)

    def draw_here(job: FigureJob) -> None:
        job.path.write_bytes(figure_bytes(job.draw, job.args, job.fmt, job.dpi))

    feeder = threading.Thread(target=feed, daemon=True) if worker is not None and worker.running else None
    if feeder is not None:
        feeder.start()
    try:
        for job in jobs:
            if not job.shareable:
                draw_here(job)
        while not failures and (job := take(front=False)) is not None:
            draw_here(job)
    except BaseException:
        with lock:
            queue.clear()  # the feeder stops after its current figure
        raise
    finally:
        if feeder is not None:
            feeder.join()
    if failures:
        raise failures[0]
    while (job := take(front=False)) is not None:  # given back by a worker that died
        draw_here(job)
    return [job.path for job in jobs]
