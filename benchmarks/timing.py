"""What every benchmark script shares: the timing rule (the median wall time of repeated calls;
for a ratio, the median of per-round ratios of calls made in turn), the round-robin chunk route,
and the results file (``--record``, :class:`Results`)."""

from __future__ import annotations

import datetime
import json
import os
import pathlib
import platform
import shlex
import statistics
import sys
import time

import jax
import numpy as np


def median_time(fn, repeats: int) -> float:
    """Median over ``repeats`` calls of ``fn()`` of its wall time in seconds (warm ``fn`` first:
    the first call of a jitted function compiles)."""
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def paired_times(first, second, repeats: int) -> tuple[float, float, float]:
    """``(median first, median second, median of second / first)`` over ``repeats`` rounds that
    call ``first()`` then ``second()`` back to back (warm both first). The ratio of each round is
    taken before the median, so a change in the machine's load between rounds cancels out of it,
    where two medians taken one after the other would carry it."""
    a, b = [], []
    for _ in range(repeats):
        for fn, times in ((first, a), (second, b)):
            t0 = time.perf_counter()
            fn()
            times.append(time.perf_counter() - t0)
    return (
        statistics.median(a),
        statistics.median(b),
        statistics.median(y / x for x, y in zip(a, b, strict=True)),
    )


def in_turn(fn, params, chunks, devices):
    """A call of ``fn(params, chunk)`` on every chunk, the chunks handed to ``devices`` in turn
    (each device with its own copy of ``params``); it returns the list of results."""
    placed = [jax.device_put(params, d) for d in devices]
    chunks = [jax.device_put(c, devices[k % len(devices)]) for k, c in enumerate(chunks)]
    return lambda: [fn(placed[k % len(devices)], c) for k, c in enumerate(chunks)]


# -- the results file: one home for every figure ------------------------------------------------

RESULTS_FILE = pathlib.Path(__file__).resolve().with_name("results.json")


def add_record_options(parser) -> None:
    """Add ``--record [FILE]`` and ``--machine-note TEXT`` to a script's argument parser.

    Without ``--record`` a script records nothing (the test suite runs every script on tiny sizes);
    with it, the figures the script passes to :meth:`Results.add` are merged into FILE
    (default ``benchmarks/results.json``) when it calls :meth:`Results.save`."""
    parser.add_argument(
        "--record",
        nargs="?",
        const=str(RESULTS_FILE),
        default=None,
        metavar="FILE",
        help="merge this run's figures into FILE (default: benchmarks/results.json)",
    )
    parser.add_argument(
        "--machine-note",
        default="",
        metavar="TEXT",
        help="words about the machine, recorded with the figures (e.g. 'shared, other jobs running')",
    )


def machine(note: str = "") -> str:
    """One line naming the machine: CPU model, cores, memory, JAX and its backend, and ``note``."""
    model = platform.processor() or platform.machine()
    try:
        with open("/proc/cpuinfo") as f:
            names = [line.split(":", 1)[1].strip() for line in f if line.startswith("model name")]
        model = names[0] if names else model
    except OSError:
        pass
    try:
        with open("/proc/meminfo") as f:
            kb = next(int(line.split()[1]) for line in f if line.startswith("MemTotal"))
        memory = f", {kb / 2**20:.0f} GiB"
    except (OSError, StopIteration, ValueError):
        memory = ""
    line = (
        f"{model} ({platform.machine()}), {os.cpu_count()} cpus{memory}, "
        f"jax {jax.__version__} on {jax.default_backend()}, numpy {np.__version__}"
    )
    return f"{line}; {note}" if note else line


class Results:
    """The figures of one benchmark run, for the results file (``benchmarks/results.json``).

    ``results = Results(args, "throughput.py")`` (``args`` from a parser given
    :func:`add_record_options`), then ``results.add(name, value, unit, what)`` per figure and
    ``results.save()`` once at the end. Each entry of the file holds the value, its unit, what it
    is, the script, the command line that produced it, the machine, the UTC date and the 1-minute
    load average at the start and end of the run (how busy the machine was). Entries of other
    names are kept; an entry of the same name is replaced. Without ``--record`` nothing is written.
    """

    def __init__(self, args, script: str):
        self.path = pathlib.Path(args.record) if getattr(args, "record", None) else None
        self.note = getattr(args, "machine_note", "")
        self.script = script
        self.command = shlex.join(["python", f"benchmarks/{script}", *sys.argv[1:]])
        self.load_start = os.getloadavg()[0]
        self.figures: dict[str, dict] = {}

    def add(self, name: str, value: float, unit: str, what: str) -> None:
        """Record figure ``name`` (a stable identifier, e.g. ``throughput_float64_100000_argument``)."""
        self.figures[name] = {"value": float(value), "unit": unit, "what": what}

    def save(self) -> None:
        """Merge the figures into the results file (atomically) and say so; no-op without ``--record``."""
        if self.path is None or not self.figures:
            return
        stamp = {
            "script": self.script,
            "command": self.command,
            "machine": machine(self.note),
            "date": datetime.datetime.now(datetime.UTC).strftime("%Y-%m-%d %H:%M UTC"),
            "load_average": [round(self.load_start, 2), round(os.getloadavg()[0], 2)],
            "source": "run",
        }
        data = json.loads(self.path.read_text()) if self.path.exists() else {"figures": {}}
        for name, entry in self.figures.items():
            data["figures"][name] = {**entry, **stamp}
        data["figures"] = dict(sorted(data["figures"].items()))
        tmp = self.path.with_name(self.path.name + ".tmp")
        tmp.write_text(json.dumps(data, indent=1, ensure_ascii=False) + "\n")
        os.replace(tmp, self.path)
        print(f"recorded {len(self.figures)} figures in {self.path}")
