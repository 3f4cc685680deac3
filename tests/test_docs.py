"""The docs that tests check. The front page's examples run as printed (issue 29: README is
the front page, with one API and one CLI example), its links resolve, and it stays a front
page (<= 200 lines). docs/usage.md's Python examples run and print what they say (issue 34;
`tests/doc_examples.py`, the long ones under `-m slow`), and every module and every CLI
command appears in ARCHITECTURE.md and docs/usage.md."""

from __future__ import annotations

import json
import re
import shlex
from pathlib import Path

import pytest
from typer.testing import CliRunner

from doc_examples import Block, check_line, python_blocks, run_block
from grainflow.cli import app

ROOT = Path(__file__).resolve().parents[1]
README = (ROOT / "README.md").read_text()


def blocks(text: str, language: str) -> list[str]:
    return re.findall(rf"```{language}\n(.*?)```", text, re.S)


def test_readme_is_a_front_page():
    assert len(README.splitlines()) <= 200
    assert "arXiv:2510.18436" in README and "../shared" not in README


def test_readme_links_resolve():
    for target in re.findall(r"\]\(([^)#]+)\)", README):
        if not target.startswith("http"):
            assert (ROOT / target).exists(), target


def test_readme_python_example_runs_and_prints_what_it_says(capsys):
    (code,) = blocks(README, "python")
    exec(compile(code, "README.md", "exec"), {})
    printed = capsys.readouterr().out.split("\n")
    xi, gamma = (float(v) for v in printed[0].split())
    assert xi == pytest.approx(69.9, abs=0.05) and gamma == pytest.approx(1.37e-3, rel=5e-3)
    assert float(printed[1]) == pytest.approx(7.1e-4, rel=1e-2)


def test_readme_cli_examples_parse_and_the_first_runs():
    commands = [shlex.split(line.split("#")[0]) for line in blocks(README, "bash")[1].strip().splitlines()]
    runner = CliRunner()
    for argv in commands:
        assert argv[0] == ".venv/bin/grainflow"
        result = runner.invoke(app, [*argv[1:], "--help"])
        assert result.exit_code == 0, (argv, result.output)
    first = runner.invoke(app, commands[0][1:])
    assert first.exit_code == 0, first.output
    assert json.loads(first.output)["u_kin_over_sqrt_T0"] == pytest.approx(7.1e-4, rel=1e-2)


USAGE_BLOCKS = python_blocks(ROOT / "docs" / "usage.md")


@pytest.mark.parametrize("block", [pytest.param(b, id=f"line{b.line}", marks=[pytest.mark.slow] if b.slow else [])
                                   for b in USAGE_BLOCKS])
def test_usage_example_runs_and_prints_what_it_says(block):
    _, problems = run_block(block)
    assert not problems, f"docs/usage.md, the block at line {block.line}: " + "; ".join(problems)


def test_the_doc_checker_catches_a_wrong_number_and_a_missing_word():
    assert check_line("0.9991 -0.0528", "0.99911 -0.052837") is None
    assert check_line("0.9991", "0.99931") is not None            # the fourth decimal differs
    assert check_line("1.5e-3 (+-10 %)", "0.00160") is None        # an explicit tolerance
    assert check_line("file 40 2", "array 40 2") is not None       # a word
    assert check_line("3 numbers 1 2 3", "1 2") is not None        # a count
    wrong = Block('print(1 + 1)  # -> 3\n', 1, False)
    assert run_block(wrong)[1] and "3" in run_block(wrong)[1][0]


def _modules() -> list[str]:
    from import_graph import graph

    return sorted(m for m in graph() if not m.endswith("__main__"))


def _commands() -> list[str]:
    """Every command path of the CLI, e.g. "phoresis gas-response"."""
    import typer

    root = typer.main.get_command(app)

    def walk(command, prefix):
        subs = getattr(command, "commands", None)
        if subs:
            for name, sub in subs.items():
                yield from walk(sub, [*prefix, name])
        else:
            yield " ".join(prefix)

    return sorted(walk(root, []))


@pytest.mark.parametrize("doc", ["ARCHITECTURE.md", "docs/usage.md"])
def test_every_module_and_command_is_documented(doc):
    text = (ROOT / doc).read_text()
    flat = re.sub(r"\s+", " ", text)
    missing = []
    for module in _modules():
        parts = module.split(".")
        # a module is named by its dotted path, or (in ARCHITECTURE's tree) by its file name
        leaf = parts[-1] + ("/" if (ROOT / "python" / Path(*parts)).is_dir() else ".py")
        if module not in flat and ".".join(parts[1:]) not in flat and leaf not in flat:
            missing.append(module)
    assert not missing, f"{doc} does not mention the modules {missing}"
    commands = _commands()
    assert len(commands) >= 15
    absent = [c for c in commands if f"grainflow {c}" not in flat and not _in_a_listing(c, flat)]
    assert not absent, f"{doc} does not mention the commands {absent}"


def _in_a_listing(command: str, flat: str) -> bool:
    """ARCHITECTURE lists a group's commands as `group a|b|c`."""
    group, _, name = command.rpartition(" ")
    return bool(group) and re.search(rf"\b{re.escape(group)} [\w|-]*\b{re.escape(name)}\b", flat) is not None
