"""The front page's examples run as printed (issue 29: README is the front page, with one
API and one CLI example), its links resolve, and it stays a front page (<= 200 lines)."""

from __future__ import annotations

import json
import re
import shlex
from pathlib import Path

import pytest
from typer.testing import CliRunner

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


def test_usage_reference_python_blocks_compile():
    for k, code in enumerate(blocks((ROOT / "docs" / "usage.md").read_text(), "python")):
        compile(code, f"docs/usage.md block {k}", "exec")
