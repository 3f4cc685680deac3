"""results/index.html (grainflow.reproduce.report): every figure of the summary is on the
page with its image and data, every number on it is the number in summary.json, and the
page needs nothing but the files beside it (no script, relative links)."""

import json
import shutil
import subprocess
from html.parser import HTMLParser
from pathlib import Path

import pytest

from grainflow.reproduce import reproduce, write_report
from grainflow.reproduce.report import ENTRIES, _lookup


class Page(HTMLParser):
    def __init__(self):
        super().__init__()
        self.sections, self.images, self.links, self.numbers, self.scripts = [], [], [], [], 0

    def handle_starttag(self, tag, attrs):
        a = dict(attrs)
        if tag == "section":
            self.sections.append(a["id"])
        elif tag == "img":
            self.images.append(a["src"])
        elif tag == "a":
            self.links.append(a["href"])
        elif tag == "script":
            self.scripts += 1
        elif tag == "td" and "data-key" in a:
            self.numbers.append((a["data-key"], a["data-value"]))


def check_page(out: Path) -> Page:
    summary = json.loads((out / "summary.json").read_text())
    page = Page()
    page.feed((out / "index.html").read_text())
    wanted = [k for k in ENTRIES if summary.get(k)]
    assert page.sections == wanted
    assert page.scripts == 0
    for src in page.images + [h for h in page.links if not h.startswith("#")]:
        assert not src.startswith(("/", "http")), src  # relative: the folder can move
        assert (out / src).exists(), src
    assert page.numbers
    for key, text in page.numbers:
        value = _lookup(summary, key)
        assert repr(value) == text, key  # exactly the number in summary.json
    return page


def test_the_report_of_the_theory_figures(tmp_path):
    for fig in ("figA", "fig2", "kinetics"):
        reproduce(fig, preset="smoke", out=tmp_path, progress=False)
    page = check_page(tmp_path)
    assert page.sections == ["figA", "fig2", "kinetics"]
    assert "fig2_phoresis_janus.png" in page.images and "fig2_phoresis_janus.nc" in page.links
    summary = json.loads((tmp_path / "summary.json").read_text())
    # the refined maximum and the asymptotic law with its flag (issue 18's numbers)
    f2 = summary["fig2"]
    assert 0.84 < f2["xi_at_max"] < 0.86 and f2["xi_at_max_grid"] != f2["xi_at_max"]
    assert f2["law_small_xi"] == 3.0 and f2["slope_small_xi_converged"] is False and 2.85 < f2["slope_small_xi"] < 3
    assert f2["slope_large_xi_converged"] is True
    # rewriting from the same summary gives the same page
    before = (tmp_path / "index.html").read_text()
    write_report(tmp_path, summary)
    assert (tmp_path / "index.html").read_text() == before


@pytest.mark.skipif(not any(shutil.which(b) for b in ("chromium", "chromium-browser", "google-chrome")),
                    reason="no headless browser on this machine")
def test_the_report_renders_headless(tmp_path):
    reproduce("figA", preset="smoke", out=tmp_path, progress=False)
    browser = next(shutil.which(b) for b in ("chromium", "chromium-browser", "google-chrome") if shutil.which(b))
    shot = tmp_path / "page.png"
    subprocess.run([browser, "--headless", "--disable-gpu", f"--screenshot={shot}", "--window-size=1200,2000",
                    (tmp_path / "index.html").as_uri()], check=True, capture_output=True, timeout=120)
    assert shot.stat().st_size > 10_000
