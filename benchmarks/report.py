"""The table of current figures at the top of benchmarks/README.md, generated from
benchmarks/results.json, and the check that every figure quoted in the docs matches the file.

Usage: python benchmarks/report.py            # print the table
       python benchmarks/report.py --write    # put it into benchmarks/README.md
       python benchmarks/report.py --check    # exit 1 if the table, a quoted figure or its command is stale

A figure quoted in prose is wrapped in markers, ``<!-- result:<name> -->4.8<!-- /result -->``: the
first number between them must be the file's value of ``<name>`` rounded to the digits shown
(``4.8`` quotes 4.75-4.85; ``2.8e-15`` quotes 2.75e-15-2.85e-15). A paragraph (text between blank
lines) that quotes a figure of a script and shows a command of that script (``python
benchmarks/<script>.py ...``, in backticks or a code block) must show the figure's recorded command,
without ``--record`` and ``--machine-note``. ``tests/test_docs.py`` runs the same checks.
"""

from __future__ import annotations

import argparse
import json
import pathlib
import re
import shlex
import sys

HERE = pathlib.Path(__file__).resolve().parent
ROOT = HERE.parent
RESULTS = HERE / "results.json"
README = HERE / "README.md"
QUOTING = (
    ROOT / "README.md",
    ROOT / "docs" / "guide.md",
    README,
)  # the files whose quoted figures are checked
BEGIN, END = "<!-- report:begin (python benchmarks/report.py --write) -->", "<!-- report:end -->"
QUOTE = re.compile(r"<!-- result:([A-Za-z0-9_]+) -->(.*?)<!-- /result -->", re.S)
COMMAND = re.compile(r"python benchmarks/([A-Za-z0-9_]+\.py)([^`\n#]*)")  # a command shown
NUMBER = re.compile(r"[-+]?(\d[\d,]*)(\.\d+)?([eE][-+]?\d+)?")
REQUIRED = ("value", "unit", "what", "script", "command", "machine", "date", "source")

# (figure, result name, "C" where the 2026-12-13 figure is carried over as NAME + CARRIED, format)
ROWS = [
    (
        "throughput, float64, 1e5 poses, design as argument",
        "throughput_float64_100000_argument",
        "C",
        "{:.2f}",
    ),
    (
        "throughput, float64, 1e6 poses, 16 384-pose chunks",
        "throughput_float64_1000000_chunked",
        "C",
        "{:.2f}",
    ),
    (
        "throughput, float32, 1e5 poses, design as argument",
        "throughput_float32_100000_argument",
        "C",
        "{:.2f}",
    ),
    ("compile, float64, 1e5 poses, design as argument", "compile_float64_100000_argument", None, "{:.1f}"),
    ("gradient / forward, `jax.grad`, 1e3 poses", "gradient_1000_grad_ratio", "C", "{:.1f}"),
    ("gradient / forward, `jax.grad`, 1e5 poses", "gradient_100000_grad_ratio", "C", "{:.1f}"),
    (
        "gradient / forward, `summed_value_and_grad`, 1e6 poses",
        "gradient_1000000_summed_ratio",
        "C",
        "{:.1f}",
    ),
    (
        "`jax.grad` time / `summed_value_and_grad` time, 1e6 poses",
        "gradient_1000000_grad_over_summed",
        "C",
        "{:.1f}",
    ),
    ("gradient compile, 1e5 poses", "gradient_100000_grad_compile", None, "{:.1f}"),
    ("gradient compile, VW, 301 poses", "compile_gradient_virtual_work_301_default", None, "{:.1f}"),
    ("gradient compile, NE, 301 poses", "compile_gradient_newton_euler_301_default", None, "{:.1f}"),
    # baselines.py times prr3jax with the design closed over, not as the throughput rows above
    ("NumPy loop, one pose at a time", "baseline_numpy_us_per_pose", "C", "{:.0f}"),
    ("Pinocchio, one pose at a time", "baseline_pinocchio_us_per_pose", "C", "{:.0f}"),
    (
        "prr3jax beside them, 1e5 poses, design closed over (`baselines.py`)",
        "baseline_prr3jax_us_per_pose",
        "C",
        "{:.3f}",
    ),
    ("prr3jax (that time) over the NumPy loop", "baseline_speedup_numpy", "C", "{:.0f}"),
    ("prr3jax (that time) over Pinocchio", "baseline_speedup_pinocchio", "C", "{:.0f}"),
    (
        "`load_map`, 1000 x 1000 x 8 grid, float64",
        "load_map_1000x1000x8_float64_devices1_throughput",
        "C",
        "{:.2f}",
    ),
    (
        "`load_map`, 500 x 500 x 8 grid, float64 (beside the capability maps)",
        "load_map_500x500x8_float64_devices1_throughput",
        None,
        "{:.2f}",
    ),
    (
        "`capacity_map`, 500 x 500 x 8 grid, float64",
        "capacity_map_500x500x8_float64_devices1_throughput",
        None,
        "{:.2f}",
    ),
    (
        "`acceleration_map`, 500 x 500 x 8 grid, float64",
        "acceleration_map_500x500x8_float64_devices1_throughput",
        None,
        "{:.2f}",
    ),
    (
        "`load_map` / its chunked kernel alone, 500 x 500 x 8 grid (target 90 %)",
        "load_map_500x500x8_float64_devices1_kernel_ratio",
        None,
        "{:.2f}",
    ),
    ("temporaries / output, 1e6 poses", "memory_1000000_temp_over_output", None, "{:.2f}"),
    # everyday speed (issue 14): first and repeated eager calls, the commands, the test suite
    ("eager `inverse_dynamics`, 301 poses, first call", "eager_new_first_forward", None, "{:.2f}"),
    ("eager `inverse_dynamics`, 301 poses, repeated (target 5 ms)", "eager_new_forward", None, "{:.2f}"),
    ("eager `jax.grad` of a load objective, first (target 3 s)", "eager_new_first_grad", None, "{:.2f}"),
    ("eager `jax.grad` of a load objective, repeated (target 100 ms)", "eager_new_grad", None, "{:.0f}"),
    ("the same repeated `jax.grad`, unjitted core (op by op)", "eager_old_grad", None, "{:.0f}"),
    ("`prr3jax simulate`, first run (target 8 s)", "command_simulate_first", None, "{:.1f}"),
    ("`prr3jax simulate`, repeated run (target 4 s)", "command_simulate_repeated", None, "{:.1f}"),
    (
        "the same, every figure in one process (`PRR3JAX_NO_FIGURE_WORKER=1`, in turn)",
        "command_simulate_repeated_one_process",
        None,
        "{:.1f}",
    ),
    ("`prr3jax optimize --steps 200`, first run (target 12 s)", "command_optimize_first", None, "{:.1f}"),
    (
        "`prr3jax optimize --steps 200`, repeated run (target 6 s)",
        "command_optimize_repeated",
        None,
        "{:.1f}",
    ),
    (
        "tests, README.md's command (quick tier), fresh clone (target 360 s)",
        "test_suite_wall",
        None,
        "{:.0f}",
    ),
    ("virtual work vs Newton-Euler, max relative difference", "accuracy_vw_ne_max_rel", "C", "{:.1e}"),
    ("power-balance residual, max relative", "accuracy_power_residual_rel", "C", "{:.1e}"),
    # the sizing problem has a workspace and payload requirement since issue 18: no carried-over figure
    ("design: peak actuator force, paper's robot, 2 kg payload", "design_initial_peak", None, "{:.2f}"),
    ("design: peak actuator force after Adam (200 steps)", "design_adam_best", None, "{:.2f}"),
    ("design: differential evolution, same budget, best seed", "design_de_best", None, "{:.2f}"),
    ("design: Pareto front, lightest design (Adam)", "design_pareto_light_mass", None, "{:.3f}"),
    (
        "design: Pareto front, lightest design (DE, same evaluations)",
        "design_pareto_light_mass_de",
        None,
        "{:.3f}",
    ),
    ("design: Pareto front, least peak force (Adam)", "design_pareto_best_force_adam", None, "{:.2f}"),
    (
        "design: Pareto front, least peak force (DE, same evaluations)",
        "design_pareto_best_force_de",
        None,
        "{:.2f}",
    ),
]
CARRIED = "_20261213"  # "C" above: the carried-over figure is named NAME + CARRIED


def load(path: pathlib.Path = RESULTS) -> dict[str, dict]:
    """The figures of the results file, by name."""
    return json.loads(path.read_text())["figures"]


def _value(entry: dict | None, fmt: str) -> str:
    if entry is None:
        return "-"
    unit = entry["unit"]
    number = fmt.format(entry["value"]) if entry["source"] == "run" else f"{entry['value']:.4g}"
    return number + ("" if unit == "1" else unit if unit in ("", "x") else f" {unit}")


def _shown(command: str) -> str:
    """``command`` without the recording options (``--record [FILE]``, ``--machine-note TEXT``)."""
    words, kept = shlex.split(command), []
    while words:
        word = words.pop(0)
        if word == "--machine-note":
            words.pop(0)
        elif word == "--record":
            if words and not words[0].startswith("-"):
                words.pop(0)
        else:
            kept.append(word)
    return shlex.join(kept)


def table(figures: dict[str, dict]) -> str:
    """The markdown table of :data:`ROWS`, then the command, date, load and machine of each run."""
    lines = [
        "| figure | latest run | 2026-12-13 run (carried over) | run |",
        "| --- | ---: | ---: | --- |",
    ]
    runs: dict[tuple, int] = {}
    for label, name, carried, fmt in ROWS:
        entry = figures.get(name)
        old = figures.get(name + CARRIED) if carried else None
        refs = []
        for e in (entry, old):
            if e is not None:
                key = (_shown(e["command"]), e["machine"], e["date"], tuple(e.get("load_average", ())))
                refs.append(f"[{runs.setdefault(key, len(runs) + 1)}]")
        lines.append(f"| {label} | {_value(entry, fmt)} | {_value(old, fmt)} | {' '.join(refs)} |")
    lines.append("")
    machines: dict[str, str] = {}
    for (command, machine, date, load), k in runs.items():
        letter = machines.setdefault(machine, chr(ord("A") + len(machines)))
        busy = f", load average {load[0]:.0f} at the start and {load[1]:.0f} at the end" if load else ""
        lines.append(f"[{k}] `{command}`: {date}{busy}, machine {letter}  ")
    lines.append("")
    sources = {e["machine"]: e["source"] for e in figures.values()}
    for machine, letter in machines.items():
        origin = "" if sources[machine] == "run" else f" Its figures are {sources[machine]}."
        lines.append(f"Machine {letter}: {machine}.{origin}  ")
    return "\n".join(lines).rstrip() + "\n"


def readme_with_table(text: str, figures: dict[str, dict]) -> str:
    """``text`` with the block between the report markers replaced by :func:`table`."""
    start, stop = text.index(BEGIN) + len(BEGIN), text.index(END)
    return text[:start] + "\n" + table(figures) + text[stop:]


def quote_errors(text: str, figures: dict[str, dict], where: str) -> list[str]:
    """Every quoted figure of ``text`` whose number is not the file's value to the digits shown."""
    errors = []
    opened = text.count("<!-- result:") - text.count("<!-- result:<name>")  # the placeholder of the docs
    if opened != len(QUOTE.findall(text)):
        errors.append(f"{where}: {opened} quote markers, {len(QUOTE.findall(text))} well formed")
    for name, quoted in QUOTE.findall(text):
        if name not in figures:
            errors.append(f"{where}: quotes {name!r}, which benchmarks/results.json does not have")
            continue
        m = NUMBER.search(quoted)
        if not m:
            errors.append(f"{where}: the quote of {name!r} has no number: {quoted!r}")
            continue
        fraction, exponent = m.group(2) or "", m.group(3) or ""
        shown = float(m.group(0).replace(",", ""))
        step = 10.0 ** (1 - len(fraction) if fraction else 0) * 10.0 ** int(exponent[1:] or 0)
        value = figures[name]["value"]
        if not abs(value - shown) <= 0.5 * step * (1 + 1e-9) + 1e-300:
            errors.append(f"{where}: quotes {name} as {m.group(0)}, the file says {value:.6g}")
    return errors


def command_errors(text: str, figures: dict[str, dict], where: str) -> list[str]:
    """Every quoted figure of ``text`` whose paragraph shows commands of its script but not the
    command that produced it (its entry's ``command`` without the recording options)."""
    errors = []
    for paragraph in re.split(r"\n[ \t]*\n", text):
        shown: dict[str, set[str]] = {}
        for script, rest in COMMAND.findall(paragraph):
            command = f"python benchmarks/{script}{rest}".strip()
            try:
                command = shlex.join(shlex.split(command))
            except ValueError:  # an unbalanced quote: compared as written
                pass
            shown.setdefault(script, set()).add(command)
        for name, _ in QUOTE.findall(paragraph):
            entry = figures.get(name)
            if entry is None or entry["script"] not in shown:
                continue
            recorded = _shown(entry["command"])
            if recorded not in shown[entry["script"]]:
                beside = " or ".join(f"`{c}`" for c in sorted(shown[entry["script"]]))
                errors.append(f"{where}: {name} is quoted beside {beside}, it was recorded by `{recorded}`")
    return errors


def entry_errors(figures: dict[str, dict]) -> list[str]:
    """Entries lacking a field, or neither run nor explicitly carried over with a date."""
    errors = []
    for name, entry in figures.items():
        missing = [k for k in REQUIRED if k not in entry]
        if missing:
            errors.append(f"{name}: missing {missing}")
        elif entry["source"] != "run" and not entry["source"].startswith("carried over from"):
            errors.append(f"{name}: source must be 'run' or 'carried over from ...', not {entry['source']!r}")
        elif not (HERE / entry["script"]).is_file():
            errors.append(f"{name}: no script benchmarks/{entry['script']}")
    return errors


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--write", action="store_true", help="write the table into benchmarks/README.md")
    ap.add_argument("--check", action="store_true", help="exit 1 if a table or quote is stale")
    args = ap.parse_args()
    figures = load()
    if args.write:
        README.write_text(readme_with_table(README.read_text(), figures))
        print(f"wrote the table into {README}")
    elif args.check:
        errors = entry_errors(figures)
        if readme_with_table(README.read_text(), figures) != README.read_text():
            errors.append("benchmarks/README.md: the table is stale (python benchmarks/report.py --write)")
        for path in QUOTING:
            text, where = path.read_text(), path.relative_to(ROOT).as_posix()
            errors += quote_errors(text, figures, where) + command_errors(text, figures, where)
        print("\n".join(errors) or "every table and quoted figure matches benchmarks/results.json")
        sys.exit(1 if errors else 0)
    else:
        print(table(figures), end="")


if __name__ == "__main__":
    main()
