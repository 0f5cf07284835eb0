"""Wall time of the test suite: README.md's test command, install excluded, on a fresh clone.

The command is the second line of README.md's first ``bash`` block (what ``.ci/run`` runs), less
its ``pip install ... &&`` part: this environment must already have the test extra. It runs in a
fresh ``git clone`` of this checkout's committed HEAD (so no cache or stray file of the working
tree helps), with this interpreter first on ``PATH``.

    python benchmarks/suite.py [--durations 30] [--record]

Target (issue 14): at most 5 minutes on the 2-core machine.
"""

from __future__ import annotations

import argparse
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
    ap.add_argument("--durations", type=int, default=0, help="also print pytest's N slowest phases")
    sys.path.insert(0, str(ROOT / "benchmarks"))
    from timing import Results, add_record_options

    add_record_options(ap)
    args = ap.parse_args(argv)
    results = Results(args, "suite.py")
    command = test_command()
    if args.durations:
        command += f" --durations={args.durations}"
    env = dict(os.environ, PATH=os.path.dirname(sys.executable) + os.pathsep + os.environ.get("PATH", ""))
    with tempfile.TemporaryDirectory() as tmp:
        clone = pathlib.Path(tmp) / "clone"
        subprocess.run(["git", "clone", "--quiet", str(ROOT), str(clone)], check=True)
        print(f"+ {command}  (in a fresh clone of {ROOT} at HEAD; load average {os.getloadavg()[0]:.1f})")
        t0 = time.perf_counter()
        run = subprocess.run(["bash", "-c", command], cwd=clone, env=env, capture_output=True, text=True)
        wall = time.perf_counter() - t0
    print(run.stdout[-6000:])
    if run.returncode != 0:
        print(run.stderr[-3000:], file=sys.stderr)
        sys.exit(f"the test command failed (exit {run.returncode}); nothing recorded")
    summary = re.findall(r"(\d+) passed", run.stdout)
    print(f"test suite: {wall:.0f} s wall, {summary[-1] if summary else '?'} passed")
    results.add("test_suite_wall", wall, "s", f"README.md's test command on a fresh clone: {command}")
    results.save()


if __name__ == "__main__":
    main()
