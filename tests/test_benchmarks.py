"""Every benchmark script runs from a fresh install and prints its table (tiny sizes; nothing is
timed or compared here: the figures are the scripts' business, benchmarks/README.md)."""

import pathlib
import re
import subprocess
import sys

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[1]

RUNS = {
    "throughput": (["--sizes", "1000", "3000", "--chunk", "2048", "--repeats", "1"], "chunked"),
    "gradient": (["--batch", "3000", "--chunk", "2048", "--repeats", "1"], "summed_value_and_grad"),
    "memory": (["--sizes", "1000"], "temp/out"),
    "kernels": (["--poses", "1000", "--repeats", "1", "--top", "3"], "B/pose moved"),
    "kernels --gradient": (["--poses", "1000", "--repeats", "1", "--top", "3", "--gradient"], "B/pose moved"),
    "accuracy": (["--designs", "2", "--poses", "8"], "power-balance residual"),
    "load_map": (["--grid", "8", "8", "2", "--repeats", "1"], "poses/s"),
    "baselines": (["--loop-poses", "2", "--batch", "100", "--repeats", "1"], "NumPy loop"),
    "design_baseline": (["--steps", "3", "--seeds", "1"], "initial peak"),
    "assembly": (["--batch", "20", "--repeats", "1"], "inputs/s"),
    "identification": (["--samples", "200", "--repeats", "1"], "identify end to end"),
    "compile": (["--poses", "31", "--repeats", "1", "--only", "loads", "gradient"], "kernels"),
}


@pytest.mark.parametrize("run", RUNS)
def test_benchmark_script_runs(run):
    args, expected = RUNS[run]
    script = ROOT / "benchmarks" / f"{run.split()[0]}.py"
    out = subprocess.run(
        [sys.executable, str(script), *args], cwd=ROOT, capture_output=True, text=True, timeout=600
    )
    assert out.returncode == 0, f"{run} failed:\n{out.stderr[-3000:]}"
    assert expected in out.stdout, f"{run} printed no {expected!r}:\n{out.stdout[-2000:]}"
    assert not re.search(r"\bnan\b", out.stdout, re.IGNORECASE), f"{run} printed a NaN:\n{out.stdout}"
