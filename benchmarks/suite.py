"""Wall time of the tests: README.md's test command (the quick tier), install excluded, on a fresh clone.

The command is the second line of README.md's first ``bash`` block (what ``.ci/run`` runs), less
its ``pip install ... &&`` part: this environment must already have the test extra. It runs in a
fresh ``git clone`` of this checkout's committed HEAD (so no cache or stray file of the working
tree helps), with this interpreter first on ``PATH``.

    python benchmarks/suite.py [--full] [--durations 30] [--compile-profile 30] [--record]

``--full`` runs the whole suite instead (the command less its ``-m quick``), recorded as
``test_suite_full_wall``.

``--compile-profile N`` also loads the plugin ``benchmarks/compile_profile.py`` into every pytest
process and prints, per process, the seconds spent tracing, lowering and compiling (XLA), a
histogram of the compile times, and the N tests that compile longest.

Target (issue 33): README.md's command at most 6 minutes on the 2-core machine, with its install.
"""

from __future__ import annotations

import argparse
import json
import os
import pathlib
import re
import subprocess
import sys
import tempfile
import time

ROOT = pathlib.Path(__file__).resolve().parents[1]


def test_command() -> str:
    """README.md's test command without its install step."""
    text = (ROOT / "README.md").read_text()
    block = re.search(r"```bash\n(.*?)```", text, re.S).group(1).splitlines()
    return block[1].split("&&")[-1].strip()


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--full", action="store_true", help="the whole suite, not README.md's quick tier")
    ap.add_argument("--durations", type=int, default=0, help="also print pytest's N slowest phases")
    ap.add_argument(
        "--compile-profile",
        type=int,
        default=0,
        metavar="N",
        help="also print JAX's compile time per pytest process and the N tests that compile longest",
    )
    sys.path.insert(0, str(ROOT / "benchmarks"))
    from timing import Results, add_record_options

    add_record_options(ap)
    args = ap.parse_args(argv)
    results = Results(args, "suite.py")
    command = test_command()
    if args.full:
        command = command.replace(" -m quick", "")
    if args.durations:
        command += f" --durations={args.durations}"
    env = dict(os.environ, PATH=os.path.dirname(sys.executable) + os.pathsep + os.environ.get("PATH", ""))
    with tempfile.TemporaryDirectory() as tmp:
        clone = pathlib.Path(tmp) / "clone"
        subprocess.run(["git", "clone", "--quiet", str(ROOT), str(clone)], check=True)
        if args.compile_profile:
            command += " -p compile_profile"
            profiles = pathlib.Path(tmp) / "profiles"
            profiles.mkdir()
            path = os.pathsep.join(filter(None, [str(clone / "benchmarks"), env.get("PYTHONPATH")]))
            env.update(PYTHONPATH=path, PRR3JAX_COMPILE_PROFILE=str(profiles))
        print(f"+ {command}  (in a fresh clone of {ROOT} at HEAD; load average {os.getloadavg()[0]:.1f})")
        t0 = time.perf_counter()
        run = subprocess.run(["bash", "-c", command], cwd=clone, env=env, capture_output=True, text=True)
        wall = time.perf_counter() - t0
        profile = []
        if args.compile_profile:
            profile = [json.loads(p.read_text()) for p in sorted(profiles.glob("*.json"))]
    print(run.stdout[-6000:])
    if profile:
        print_compile_profile(profile, args.compile_profile)
    if run.returncode != 0:
        print(run.stderr[-3000:], file=sys.stderr)
        sys.exit(f"the test command failed (exit {run.returncode}); nothing recorded")
    summary = re.findall(r"(\d+) passed", run.stdout)
    print(f"test suite: {wall:.0f} s wall, {summary[-1] if summary else '?'} passed")
    name, what = (
        ("test_suite_full_wall", "the whole suite")
        if args.full
        else ("test_suite_wall", "README.md's test command")
    )
    results.add(name, wall, "s", f"{what} on a fresh clone: {command}")
    results.save()


def print_compile_profile(profile: list[dict], top: int) -> None:
    """Per pytest process: its wall time and JAX's trace / lower / compile seconds; the compile
    times' histogram; the ``top`` tests by compile seconds (one table over the processes)."""
    print("\nJAX compile time per pytest process (benchmarks/compile_profile.py):")
    print("process wall s | trace s | lower s | XLA compile s (programs) | compile share")
    for p in profile:
        s, n = p["seconds"], p["counts"]
        print(
            f"{p['wall']:14.0f} | {s.get('trace', 0):7.1f} | {s.get('lower', 0):7.1f} | "
            f"{s.get('compile', 0):8.1f} ({n.get('compile', 0)}) | {s.get('compile', 0) / p['wall']:.0%}"
        )
    histogram = {}
    for p in profile:
        for edge, count in p["histogram"].items():
            histogram[edge] = histogram.get(edge, 0) + count
    print("programs by compile time: " + ", ".join(f"< {e} s: {c}" for e, c in histogram.items()))
    tests = sorted(
        ((c, wall, n, name) for p in profile for name, (wall, c, n) in p["tests"].items()), reverse=True
    )
    print(f"\n{'compile s':>9} {'wall s':>7} {'programs':>8}  test")
    for c, wall, n, name in tests[:top]:
        print(f"{c:9.1f} {wall:7.1f} {n:8d}  {name}")


if __name__ == "__main__":
    main()
