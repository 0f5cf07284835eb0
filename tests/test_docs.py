"""The docs quote the results file, and nothing cites a file outside the repository.

Every benchmark figure has one home, benchmarks/results.json (written by the scripts with
``--record``); the table at the top of benchmarks/README.md is generated from it and the figures
quoted in README.md and benchmarks/README.md (``<!-- result:NAME -->...<!-- /result -->``) must
be its values to the digits shown, and a paragraph that shows a command of the script beside a
quoted figure shows the command recorded for it. No timing happens here.
"""

import importlib.util
import pathlib
import re
import shlex
import subprocess
import sys

import pytest

from prr3jax.cli.main import build_parser

pytestmark = pytest.mark.quick

ROOT = pathlib.Path(__file__).resolve().parents[1]


def _report():
    spec = importlib.util.spec_from_file_location("benchmarks_report", ROOT / "benchmarks" / "report.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


report = _report()
FIGURES = report.load()


def test_every_entry_says_where_it_came_from():
    assert FIGURES, "benchmarks/results.json has no figures"
    assert report.entry_errors(FIGURES) == []


def test_the_table_of_benchmarks_readme_is_generated_from_the_results_file():
    text = (ROOT / "benchmarks" / "README.md").read_text()
    assert report.BEGIN in text and report.END in text
    assert report.readme_with_table(text, FIGURES) == text, "run: python benchmarks/report.py --write"


@pytest.mark.parametrize("path", ["README.md", "docs/guide.md", "benchmarks/README.md"])
def test_quoted_figures_match_the_results_file(path):
    text = (ROOT / path).read_text()
    assert report.QUOTE.search(text), f"{path} quotes no figure"
    assert report.quote_errors(text, FIGURES, path) == []


def test_a_stale_quote_is_caught():
    """The check can fail: a quote one digit off, a missing name and a quote without a number."""
    name, entry = next((n, e) for n, e in FIGURES.items() if e["value"] > 0)
    value = entry["value"]
    good = f"<!-- result:{name} -->{value:.2e}<!-- /result -->"
    bad = f"<!-- result:{name} -->{value * 1.1:.2e}<!-- /result -->"
    assert report.quote_errors(good, FIGURES, "t") == []
    assert len(report.quote_errors(bad, FIGURES, "t")) == 1
    assert len(report.quote_errors("<!-- result:no_such_figure -->1<!-- /result -->", FIGURES, "t")) == 1
    assert len(report.quote_errors(f"<!-- result:{name} -->many<!-- /result -->", FIGURES, "t")) == 1
    assert len(report.quote_errors(f"<!-- result:{name}-x -->1<!-- /result -->", FIGURES, "t")) == 1


@pytest.mark.parametrize("path", ["README.md", "docs/guide.md", "benchmarks/README.md"])
def test_commands_beside_quoted_figures_are_the_recorded_ones(path):
    """A paragraph that quotes a figure and shows a command of its script shows the command that
    produced it (results.json's, less the recording options)."""
    assert report.command_errors((ROOT / path).read_text(), FIGURES, path) == []


def test_a_wrong_command_beside_a_figure_is_caught():
    """Other options (the seeds of issue 32), a code block, or the right command with other
    scripts' commands beside it."""
    recorded = "python benchmarks/design_baseline.py --pareto 5 --seeds 2"
    figures = {
        "de": {
            "value": 34.8,
            "script": "design_baseline.py",
            "command": recorded + " --record --machine-note 'busy'",
        }
    }
    quote = "DE reaches <!-- result:de -->34.8<!-- /result --> N"
    right = "`python benchmarks/design_baseline.py --pareto 5 --seeds 2`"
    assert report.command_errors(f"{right} gives\n{quote}.", figures, "t") == []
    assert report.command_errors(f"{quote} (`python benchmarks/baselines.py --batch 10`)", figures, "t") == []
    assert report.command_errors(f"{right}\n\n{quote}, `python benchmarks/design_baseline.py`", figures, "t")
    (error,) = report.command_errors(
        f"`python benchmarks/design_baseline.py --pareto 5`: {quote}", figures, "t"
    )
    assert "--seeds 2" in error and "busy" not in error
    block = f"```sh\npython benchmarks/design_baseline.py --pareto 5 --seeds 3   # three seeds\n```\n{quote}"
    assert len(report.command_errors(block, figures, "t")) == 1
    both = f"{right}, `python benchmarks/design_baseline.py --seeds 2`: {quote}"
    assert report.command_errors(both, figures, "t") == []


def test_rounding_rule_of_quotes():
    figures = {"a": {"value": 1721.4}, "b": {"value": 2.84e-15}, "c": {"value": 4.849}}
    ok = "".join(
        f"<!-- result:{n} -->{q}<!-- /result -->"
        for n, q in [("a", "1721x"), ("a", "1,721"), ("b", "2.8e-15"), ("c", "4.8 M poses/s"), ("c", "5")]
    )
    assert report.quote_errors(ok, figures, "t") == []
    for n, q in [("a", "1720x"), ("b", "2.9e-15"), ("c", "4.9"), ("c", "4.80")]:
        assert report.quote_errors(f"<!-- result:{n} -->{q}<!-- /result -->", figures, "t"), q


def test_report_check_command_passes():
    out = subprocess.run(
        [sys.executable, str(ROOT / "benchmarks" / "report.py"), "--check"],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert out.returncode == 0, out.stdout + out.stderr


def test_nothing_cites_a_file_outside_the_repository():
    """The conventions live in docs/conventions.md; the design notes outside the repository are
    never cited (README, docstrings, notebooks, benchmarks, tests, docs)."""
    files = subprocess.run(
        ["git", "ls-files", "--cached", "--others", "--exclude-standard"],
        cwd=ROOT,
        capture_output=True,
        text=True,
        check=True,
    ).stdout.split()
    me = pathlib.Path(__file__).resolve()
    # files outside the repository that its users do not have (split, so this test names none)
    OUTSIDE = ("DESIGN" + ".md", "../" + "shared", "/work/" + "shared")  # noqa: N806
    hits = []
    for name in files:
        path = ROOT / name
        if path.resolve() == me or path.suffix not in {".md", ".py", ".ipynb", ".toml", ".txt", ".cfg"}:
            continue
        if not path.is_file():
            continue
        for k, line in enumerate(path.read_text(errors="replace").splitlines(), 1):
            if any(name in line for name in OUTSIDE):
                hits.append(f"{name}:{k}: {line.strip()[:100]}")
    assert hits == [], "cite docs/conventions.md instead:\n" + "\n".join(hits)


def test_conventions_has_the_sections_the_docs_cite():
    text = (ROOT / "docs" / "conventions.md").read_text()
    sections = {line[3:].strip() for line in text.splitlines() if line.startswith("## ")}
    cited = {
        "Units",
        "Frames",
        "Joint coordinates",
        "Working mode",
        "Singularities and flags",
        "Usable poses",
        "Motion",
        "Loads",
        "Load vector",
        "Paper corrections",
        "Reference values",
    }
    assert cited <= sections, cited - sections


def shown_commands(text: str) -> list[str]:
    """Every ``prr3jax ...`` command line of the code blocks of ``text`` (comments and the
    ``pip install ... &&`` before it dropped)."""
    lines = []
    for block in re.findall(r"```(?:sh|bash)?\n(.*?)```", text, re.S):
        for line in block.splitlines():
            for part in line.split("#")[0].split("&&"):
                part = part.strip()
                if part.startswith("prr3jax "):
                    lines.append(part)
    return lines


@pytest.mark.parametrize("path", ["README.md", "docs/guide.md"])
def test_every_command_shown_parses(path):
    """Each command line the docs show is one the parser accepts (options, values, counts)."""
    commands = shown_commands((ROOT / path).read_text())
    assert commands, f"{path} shows no command"
    for line in commands:
        try:
            build_parser().parse_args(shlex.split(line)[1:])
        except SystemExit as exc:
            pytest.fail(f"{path}: {line!r} does not parse (exit {exc.code})")


def test_a_wrong_command_is_caught():
    (line,) = shown_commands("```sh\nprr3jax loadmap --grid 41   # one count only\n```\n")
    with pytest.raises(SystemExit):
        build_parser().parse_args(shlex.split(line)[1:])
