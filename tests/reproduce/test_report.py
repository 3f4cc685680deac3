"""results/index.html (grainflow.reproduce.report): every figure of the summary is on the
page with its image and data, every number on it is the number in summary.json, and the
page needs nothing but the files beside it (no script, relative links)."""

import json
import os
from html.parser import HTMLParser
from pathlib import Path

import pytest

from browser import find_browser, layout, screenshot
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


@pytest.fixture(scope="module")
def smoke_report(tmp_path_factory):
    out = tmp_path_factory.mktemp("report")
    for fig in ("figA", "fig2", "kinetics", "figO"):
        reproduce(fig, preset="smoke", out=out, progress=False)
    return out


def test_the_report_of_the_theory_figures(smoke_report):
    tmp_path = smoke_report
    page = check_page(tmp_path)
    assert page.sections == ["figA", "fig2", "figO", "kinetics"]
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


BROWSER_REQUIRED = os.environ.get("GRAINFLOW_REQUIRE_BROWSER") == "1"  # .ci/run sets it
needs_browser = pytest.mark.skipif(find_browser() is None and not BROWSER_REQUIRED,
                                   reason="no headless Chromium here (apt-get install chromium-headless-shell)")


@needs_browser
def test_the_report_renders_headless(smoke_report):
    """The page as a person sees it at 1280 px: every figure loaded and drawn, no text on
    text or on a figure, no horizontal scroll; the screenshot is kept."""
    tmp_path = smoke_report
    seen = layout(tmp_path / "index.html", width=1280)
    assert len(seen["images"]) == 7  # figA, fig2, kinetics and figO's four (the gains against rms: issue 37)
    for img in seen["images"]:
        assert img["loaded"] and img["width"] > 300 and img["height"] > 200, img
    assert seen["overlaps"] == [] and seen["text_on_image"] == []
    assert seen["text_boxes"] > 50
    assert seen["scroll_width"] <= seen["width"] == 1280
    artifacts = Path(os.environ.get("GRAINFLOW_ARTIFACTS", tmp_path))
    artifacts.mkdir(parents=True, exist_ok=True)
    shot = screenshot(tmp_path / "index.html", artifacts / "report-1280.png", width=1280, height=3000)
    assert shot.stat().st_size > 20_000


@needs_browser
def test_the_layout_check_sees_what_a_person_would(tmp_path):
    """The detector itself, on a page with each fault: a missing figure, text drawn over
    text and over a figure, and a table wider than the window."""
    (tmp_path / "fig.png").write_bytes(_png())
    (tmp_path / "bad.html").write_text(
        "<html><body><p>first line of text</p><p style='margin-top:-1.2em'>second line of text</p>"
        "<img src='fig.png' width=200 height=100><p style='margin-top:-60px'>caption on the image</p>"
        "<img src='missing.png' width=50 height=50>"
        "<table><tr><td style='min-width:2000px'>wide</td></tr></table></body></html>")
    seen = layout(tmp_path / "bad.html", width=1280)
    assert [i["loaded"] for i in seen["images"]] == [True, False]
    assert ["first line of text", "second line of text"] in seen["overlaps"]
    assert ["fig.png", "caption on the image"] in seen["text_on_image"]
    assert seen["scroll_width"] > 1280


def _png() -> bytes:
    import matplotlib
    matplotlib.use("Agg")
    import io

    import matplotlib.pyplot as plt
    fig, ax = plt.subplots(figsize=(2, 1))
    ax.plot([0, 1], [0, 1])
    buf = io.BytesIO()
    fig.savefig(buf, format="png")
    plt.close(fig)
    return buf.getvalue()
