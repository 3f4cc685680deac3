"""Run the Python examples of a Markdown file and check what they print (issue 34: docs that
tests check).

A ```python block runs as it is, in a fresh namespace, in a temporary working folder. A
first line `# slow` runs it only with `pytest -m slow`. Every `print(...)` line that ends in
`# -> EXPECTED` (optionally followed by `  # a comment`) is checked against the line it printed (the prints of a block are matched
to its output lines in order):

- the numbers of EXPECTED (integers, decimals, 1.2e-3) must be the numbers printed, as many
  and each within half a unit of the last digit written (so `0.9991` checks four places), or
  within `(+-N %)` written after them;
- the words of EXPECTED that are not numbers must appear in the printed line.

`python tests/doc_examples.py docs/usage.md` runs every block (slow ones too) and prints
each annotated line beside what it printed.
"""

from __future__ import annotations

import contextlib
import io
import math
import os
import re
import sys
import tempfile
from dataclasses import dataclass
from pathlib import Path

NUMBER = re.compile(r"[-+]?(?:\d+\.\d*|\.\d+|\d+)(?:[eE][-+]?\d+)?")
ANNOTATION = re.compile(r"#\s*->\s*(.*)$")


@dataclass
class Block:
    source: str
    line: int
    slow: bool

    @property
    def expectations(self) -> list[str]:
        """The `# -> ...` annotations of the block's print lines, in order."""
        out = []
        for text in self.source.splitlines():
            m = ANNOTATION.search(text)
            if m and text.lstrip().startswith("print("):
                out.append(_expected(m.group(1)))
        return out

    @property
    def printing_lines(self) -> int:
        return sum(1 for t in self.source.splitlines() if t.lstrip().startswith("print("))


def python_blocks(path: Path) -> list[Block]:
    text = path.read_text()
    blocks = []
    for m in re.finditer(r"```python\n(.*?)```", text, re.S):
        code = m.group(1)
        blocks.append(Block(code, text[: m.start()].count("\n") + 2, code.lstrip().startswith("# slow")))
    return blocks


def _expected(annotation: str) -> str:
    """What an annotation says is printed: the text after `# ->`, up to a further `#` (a comment)."""
    return annotation.split(" #")[0].strip()


def _tolerance(token: str) -> float:
    mantissa = token.lower().split("e")[0].lstrip("+-")
    exponent = int(token.lower().split("e")[1]) if "e" in token.lower() else 0
    decimals = len(mantissa.split(".")[1]) if "." in mantissa else 0
    return 0.5 * 10.0 ** (exponent - decimals)


def check_line(expected: str, printed: str) -> str | None:
    """None when `printed` matches the annotation `expected`, else what differs."""
    percent = re.search(r"\(\+-\s*([\d.]+)\s*%\)", expected)
    body = expected[: percent.start()] if percent else expected
    want = NUMBER.findall(body)
    got = NUMBER.findall(printed)
    if want:
        if len(want) != len(got):
            return f"{len(want)} numbers expected ({body.strip()}), {len(got)} printed: {printed.strip()}"
        for w, g in zip(want, got, strict=True):
            tol = abs(float(w)) * float(percent.group(1)) / 100 if percent else _tolerance(w)
            if not math.isclose(float(w), float(g), rel_tol=0, abs_tol=tol * (1 + 1e-9)):
                return f"{g} printed where the docs say {w} (+- {tol:.2g}): {printed.strip()}"
    for word in re.findall(r"[A-Za-z_][\w.]*", NUMBER.sub(" ", body)):
        if word not in printed:
            return f"{word!r} is not in the printed line: {printed.strip()}"
    return None


def run_block(block: Block) -> tuple[list[str], list[str]]:
    """Execute the block in a temporary folder; (its printed lines, the mismatches)."""
    buffer = io.StringIO()
    cwd = os.getcwd()
    with tempfile.TemporaryDirectory(prefix="grainflow-docs-") as tmp:
        os.chdir(tmp)
        try:
            with contextlib.redirect_stdout(buffer):
                exec(compile(block.source, f"block at line {block.line}", "exec"), {"__name__": "__docs__"})
        finally:
            os.chdir(cwd)
    lines = buffer.getvalue().splitlines()
    problems = []
    if block.printing_lines != len(lines):
        problems.append(f"{block.printing_lines} print lines, {len(lines)} lines printed")
    annotated = [(k, text) for k, text in enumerate(block.source.splitlines()) if text.lstrip().startswith("print(")]
    for index, (_, text) in enumerate(annotated):
        m = ANNOTATION.search(text)
        if m and index < len(lines):
            why = check_line(_expected(m.group(1)), lines[index])
            if why:
                problems.append(why)
    return lines, problems


if __name__ == "__main__":
    for path in sys.argv[1:] or ["docs/usage.md"]:
        for block in python_blocks(Path(path)):
            lines, problems = run_block(block)
            print(f"--- {path}:{block.line}{' (slow)' if block.slow else ''}")
            for line in lines:
                print("   ", line)
            for p in problems:
                print("  !!", p)
