"""``python -m prr3jax.cli.distributed_demo``: load maps and a design sweep split among processes.

Two ways to run it:

- ``python -m prr3jax.cli.distributed_demo --processes 2`` starts two processes on this machine,
  joined over loopback (CPU collectives: gloo), runs :func:`~prr3jax.load_map`,
  :func:`~prr3jax.peak_map` (on a stack of two designs) and :func:`~prr3jax.sweep` in them, then
  the same calls in one process, and says whether the results are bit-identical.
- On a cluster, one process per host, each with its own ``--process-id``::

      python -m prr3jax.cli.distributed_demo --coordinator HOST0:1234 --num-processes N \
          --process-id I --out DIR

  (or ``--auto`` where :func:`jax.distributed.initialize` finds them itself: Slurm, Open MPI,
  Cloud TPU). Process 0 writes ``DIR/result.npz``.

float64 throughout, as in the tests. JAX and the library are imported inside the functions: the
launcher starts the processes before it pays JAX's start-up, and each process configures JAX
(float64, the collectives, :func:`jax.distributed.initialize`) before it computes.
"""

from __future__ import annotations

import argparse
import os
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from .files import write_atomically

RESULT = "result.npz"
#: Seconds the processes of a local run may take in all, start-up and compilation included
#: (``--timeout``); also what each process waits for the others to join and to shut down.
DEFAULT_TIMEOUT = 300.0
PROG = "python -m prr3jax.cli.distributed_demo"


class DemoError(RuntimeError):
    """A local run failed: ``process`` (its index) timed out or exited with ``code``; the message
    is one line, ``output`` holds every process's output."""

    def __init__(self, message: str, process: int, code, output: str):
        super().__init__(message)
        self.process, self.code, self.output = process, code, output


def inputs(nx: int = 21, ny: int = 20, nphi: int = 4, ndesigns: int = 10):
    """The demo's grid and designs (deterministic): ``params, x, y, phi, stack, problem, designs``."""
    import jax
    import jax.numpy as jnp

    import prr3jax as pj

    params = pj.paper_params()
    stack = jax.tree.map(lambda a: jnp.stack([a, a * 1.05]), params)  # two designs, 5 % apart
    x = np.linspace(-0.12, 0.12, nx)
    y = np.linspace(-0.11, 0.13, ny)
    phi = np.linspace(-0.4, 0.4, nphi)
    problem = pj.make_problem(["rod_length"], samples=7, examples=("translation",))  # quick to compile
    lo, hi = problem.bounds_of("rod_length")
    designs = np.linspace(lo, hi, ndesigns)[:, None]
    return params, x, y, phi, stack, problem, designs


def compute(nx: int = 21, ny: int = 20, nphi: int = 4, ndesigns: int = 10, chunk_size: int = 256):
    """Every array of the four calls, by name (``load_map.*``, ``peak_map.*``, ``sweep.*``,
    ``capacity_map.*``),
    and the seconds each call took. ``chunk_size`` poses per chunk: small, so that the grid
    spans several chunks (an odd count, split unevenly between two processes)."""
    import jax

    import prr3jax as pj

    params, x, y, phi, stack, problem, designs = inputs(nx, ny, nphi, ndesigns)
    out, seconds = {}, {}

    def record(name, tree):
        for path, leaf in jax.tree_util.tree_leaves_with_path(tree):
            out[name + jax.tree_util.keystr(path)] = np.asarray(leaf)

    start = time.perf_counter()
    m = pj.load_map(params, x, y, phi, chunk_size=chunk_size, progress=False)
    record("load_map", m._asdict())
    seconds["load_map"] = time.perf_counter() - start
    start = time.perf_counter()
    record("peak_map", pj.peak_map(stack, x, y, phi, chunk_size=chunk_size, progress=False)._asdict())
    seconds["peak_map"] = time.perf_counter() - start
    start = time.perf_counter()
    record("sweep", pj.sweep(problem, designs, batch_size=4))
    seconds["sweep"] = time.perf_counter() - start
    start = time.perf_counter()
    cap = pj.capacity_map(params, x, y, phi, force_limit=60.0, chunk_size=chunk_size, progress=False)
    record("capacity_map", cap._asdict())
    seconds["capacity_map"] = time.perf_counter() - start
    return out, seconds


def identical(a: dict, b: dict) -> list[str]:
    """Names whose arrays differ between ``a`` and ``b`` in shape, dtype or any bit."""
    keys = sorted(set(a) | set(b))
    return [
        k
        for k in keys
        if k not in a
        or k not in b
        or a[k].shape != b[k].shape
        or a[k].dtype != b[k].dtype
        or a[k].tobytes() != b[k].tobytes()
    ]


def free_port() -> int:
    """A TCP port free on loopback now (for the coordinator)."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def launch(
    processes: int,
    out: str | os.PathLike,
    grid=(21, 20, 4, 10),
    timeout: float = DEFAULT_TIMEOUT,
    echo: bool = False,
) -> Path:
    """Run the demo in ``processes`` local processes over loopback; returns the ``result.npz``
    process 0 wrote. Raises :class:`DemoError` (a ``RuntimeError``: one line naming the process
    and the limit, the processes' output in ``output``) if one fails or they are not done
    within ``timeout`` seconds (then they are killed). ``echo`` prints the timing line of each
    process."""
    address = f"127.0.0.1:{free_port()}"
    env = {**os.environ, "JAX_PLATFORMS": "cpu"}
    procs = []
    for i in range(processes):
        argv = [sys.executable, "-m", "prr3jax.cli.distributed_demo", "--coordinator", address]
        argv += ["--num-processes", str(processes), "--process-id", str(i), "--out", str(out)]
        argv += ["--grid", *map(str, grid), "--timeout", f"{timeout:g}"]
        log = tempfile.TemporaryFile()
        procs.append((subprocess.Popen(argv, env=env, stdout=log, stderr=subprocess.STDOUT), log))
    deadline = time.monotonic() + timeout
    failed = []
    for i, (proc, _) in enumerate(procs):
        try:
            code = proc.wait(timeout=max(0.0, deadline - time.monotonic()))
        except subprocess.TimeoutExpired:
            code = "timed out"
        if code != 0:
            failed.append((i, code))
    for proc, _ in procs:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    if failed:
        outputs = []
        for _, log in procs:
            log.seek(0)
            outputs.append(log.read().decode(errors="replace"))
        raise _failure(failed, outputs, processes, timeout)
    for _, log in procs:
        log.seek(0)
        lines = log.read().decode(errors="replace").splitlines()
        if echo:
            print("\n".join(line for line in lines if line.startswith("process ")))
        log.close()
    return Path(out) / RESULT


def _failure(failed, outputs, processes: int, timeout: float) -> DemoError:
    """One line for the first process that timed out (else the first that failed): which, the
    limit, and its last line of output (a traceback's last line: the error)."""
    output = "\n".join(f"--- process {i}:\n{text}" for i, text in enumerate(outputs))
    late = [i for i, code in failed if code == "timed out"]
    if late:
        i = late[0]
        return DemoError(
            f"process {i} of {processes} did not finish within --timeout {timeout:g} s (start-up, "
            "compilation and the collectives; a busy machine needs more): give a larger --timeout",
            i,
            "timed out",
            output,
        )
    i, code = failed[0]
    lines = [line.strip() for line in outputs[i].splitlines() if line.strip()]
    last = lines[-1][:300] if lines else "no output"
    waited = any(w in last.lower() for w in ("timeout", "timed out", "deadline"))
    hint = (
        f"; the processes waited for each other longer than --timeout {timeout:g} s: give a larger one"
        if waited
        else ""
    )
    return DemoError(f"process {i} of {processes} failed (exit {code}): {last}{hint}", i, code, output)


def _times(seconds: dict) -> str:
    return ", ".join(f"{k} {v:.2f} s" for k, v in seconds.items())


def worker(args) -> None:
    """One process of a run: join the others, compute, process 0 writes ``result.npz``."""
    import jax

    jax.config.update("jax_enable_x64", True)
    jax.config.update("jax_cpu_collectives_implementation", "gloo")
    if args.auto:
        jax.distributed.initialize()
    else:
        jax.distributed.initialize(
            coordinator_address=args.coordinator,
            num_processes=args.num_processes,
            process_id=args.process_id,
            initialization_timeout=max(1, int(args.timeout)),
            shutdown_timeout_seconds=max(1, int(args.timeout)),
        )
    from ..analysis.distributed import split_devices

    result, seconds = compute(*args.grid)
    # how the run went: the processes, and whether the maps split their work among them
    result.update({"run.processes": jax.process_count(), "run.split": split_devices(None)[1]})
    try:  # another process's devices without this one's: refused (the gather needs every process)
        split_devices([d for d in jax.devices() if d.process_index != jax.process_index()])
        result["run.refuses_partial_devices"] = False
    except ValueError as e:
        result["run.refuses_partial_devices"] = f"none of process(es) [{jax.process_index()}]" in str(e)
    me = jax.process_index()
    print(f"process {me} of {jax.process_count()}: {_times(seconds)}")
    if me == 0 and args.out is not None:

        def write(folder):
            np.savez(folder / RESULT, **result)
            return [RESULT]

        write_atomically(args.out, write)
    jax.distributed.shutdown()


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog=PROG, description=__doc__.split("\n")[0])
    parser.add_argument("--processes", type=int, default=2, help="local processes over loopback (default 2)")
    parser.add_argument("--coordinator", help="HOST:PORT of process 0: be one process of a cluster run")
    parser.add_argument("--num-processes", type=int)
    parser.add_argument("--process-id", type=int)
    parser.add_argument("--auto", action="store_true", help="jax.distributed.initialize() finds the cluster")
    parser.add_argument("--out", help="folder where process 0 writes result.npz")
    parser.add_argument(
        "--grid", type=int, nargs=4, default=[21, 20, 4, 10], metavar=("NX", "NY", "NPHI", "DESIGNS")
    )
    parser.add_argument(
        "--timeout",
        type=float,
        default=DEFAULT_TIMEOUT,
        metavar="S",
        help="seconds the local processes may take in all, start-up and compilation included, and "
        f"each process waits for the others to join (default {DEFAULT_TIMEOUT:g})",
    )
    parser.add_argument("--debug", action="store_true", help="on failure, print every process's output")
    args = parser.parse_args(argv)
    if not (args.timeout > 0 and np.isfinite(args.timeout)):
        parser.error(f"--timeout: expected a positive number of seconds, got {args.timeout:g}")
    if args.auto or args.coordinator:
        if not args.auto and (args.num_processes is None or args.process_id is None):
            parser.error("--coordinator needs --num-processes and --process-id")
        worker(args)
        return 0
    if args.processes < 1:
        parser.error("--processes: expected a number >= 1")
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(args.out or tmp)
        start = time.perf_counter()
        try:
            path = launch(args.processes, out, args.grid, timeout=args.timeout, echo=True)
        except DemoError as exc:
            if args.debug:
                print(exc.output, file=sys.stderr)
            print(f"{PROG}: error: {exc}", file=sys.stderr)
            return 2
        shared = dict(np.load(path))
        shared = {k: v for k, v in shared.items() if not k.startswith("run.")}
        wall = time.perf_counter() - start
        import jax

        jax.config.update("jax_enable_x64", True)
        one, seconds = compute(*args.grid)
    differ = identical(shared, one)
    print(f"{args.processes} processes: {wall:.1f} s in all (start-up and compilation included)")
    print(f"1 process: {_times(seconds)}")
    print("bit-identical: " + ("yes" if not differ else "NO, " + ", ".join(differ)))
    return 0 if not differ else 1


if __name__ == "__main__":
    sys.exit(main())
