"""A page as a person sees it: load an HTML file in a real headless Chromium at a given
width and measure its layout (issue 29). The page itself stays script-free: a copy with a
measuring script injected is loaded from the same folder, Chromium's `--dump-dom` prints
the DOM after the load event (images decoded), and the script's findings are read back
from it. `python tests/browser.py PAGE.html` prints them."""

from __future__ import annotations

import json
import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

BROWSERS = ("chromium-headless-shell", "chromium", "chromium-browser", "google-chrome")

# Runs on window load: every <img> decoded with a size, the page's width against the window's,
# and the pairs of text boxes (one rect per line of each text node) that overlap by more than a
# pixel in both directions, plus text boxes lying on an image.
MEASURE = r"""
<script>
window.addEventListener("load", () => {
  const out = {width: window.innerWidth, scroll_width: document.documentElement.scrollWidth,
               images: [], overlaps: [], text_on_image: []};
  for (const img of document.images) {
    const r = img.getBoundingClientRect();
    out.images.push({src: img.getAttribute("src"), loaded: img.complete && img.naturalWidth > 0,
                     width: r.width, height: r.height});
  }
  const boxes = [];
  const walker = document.createTreeWalker(document.body, NodeFilter.SHOW_TEXT);
  let node;
  while ((node = walker.nextNode())) {
    if (!node.textContent.trim()) continue;
    const range = document.createRange();
    range.selectNodeContents(node);
    for (const r of range.getClientRects()) {
      if (r.width > 0 && r.height > 0)
        boxes.push({text: node.textContent.trim().slice(0, 40), l: r.left, r: r.right,
                    t: r.top + window.scrollY, b: r.bottom + window.scrollY});
    }
  }
  const overlap = (a, b) => Math.min(a.r, b.r) - Math.max(a.l, b.l) > 1 && Math.min(a.b, b.b) - Math.max(a.t, b.t) > 1;
  boxes.sort((a, b) => a.t - b.t);
  for (let i = 0; i < boxes.length; i++)
    for (let j = i + 1; j < boxes.length && boxes[j].t < boxes[i].b; j++)
      if (overlap(boxes[i], boxes[j])) out.overlaps.push([boxes[i].text, boxes[j].text]);
  for (const img of document.images) {
    const r = img.getBoundingClientRect();
    const box = {l: r.left, r: r.right, t: r.top + window.scrollY, b: r.bottom + window.scrollY};
    for (const t of boxes) if (overlap(t, box)) out.text_on_image.push([img.getAttribute("src"), t.text]);
  }
  out.text_boxes = boxes.length;
  const pre = document.createElement("pre");
  pre.id = "grainflow-layout";
  pre.textContent = JSON.stringify(out);
  document.body.appendChild(pre);
});
</script>
"""


def find_browser() -> str | None:
    return next((shutil.which(b) for b in BROWSERS if shutil.which(b)), None)


def _run(browser: str, args: list[str], timeout: float) -> subprocess.CompletedProcess:
    flags = ["--headless", "--disable-gpu", "--no-sandbox", "--hide-scrollbars", "--allow-file-access-from-files"]
    return subprocess.run([browser, *flags, *args], check=True, capture_output=True, text=True, timeout=timeout,
                          env={**os.environ, "HOME": os.environ.get("HOME", "/tmp")})


def layout(page: Path, *, width: int = 1280, height: int = 900, timeout: float = 120) -> dict:
    """The measured layout of `page` at `width` px (see MEASURE)."""
    browser = find_browser()
    if browser is None:
        raise RuntimeError("no headless Chromium (apt-get install chromium-headless-shell)")
    html = page.read_text()
    probe = page.with_name(f".layout-probe-{page.name}")
    probe.write_text(html.replace("</body>", MEASURE + "</body>", 1))
    try:
        done = _run(browser, [f"--window-size={width},{height}", "--virtual-time-budget=10000", "--dump-dom",
                              probe.as_uri()], timeout)
    finally:
        probe.unlink(missing_ok=True)
    found = re.search(r'<pre id="grainflow-layout">(.*?)</pre>', done.stdout, re.S)
    if found is None:
        raise RuntimeError(f"the measuring script did not report; browser said: {done.stderr[-500:]}")
    import html as html_lib
    return json.loads(html_lib.unescape(found.group(1)))


def screenshot(page: Path, shot: Path, *, width: int = 1280, height: int = 4000, timeout: float = 120) -> Path:
    """A full-width PNG of `page` (the first `height` px)."""
    browser = find_browser()
    if browser is None:
        raise RuntimeError("no headless Chromium (apt-get install chromium-headless-shell)")
    _run(browser, [f"--window-size={width},{height}", "--virtual-time-budget=10000", f"--screenshot={shot}",
                   page.as_uri()], timeout)
    return shot


if __name__ == "__main__":
    print(json.dumps(layout(Path(sys.argv[1]).resolve()), indent=1))
