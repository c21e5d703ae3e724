"""Open a report in headless Chromium and read what a reader sees (tests and scripts/check_reports.py).

``open_report(html, folder)`` writes the page with an error trap and a check script, loads it in
headless Chromium (``--dump-dom``) and returns what the script measured: images and broken images,
script errors, resources fetched from outside, the viewport height, the top of the summary and of
its results table, the bottom of the verdicts, and whether plotly drew the 3-D view.
:func:`first_screen_problems` turns that into sentences (empty when the page is fine).
"""

from __future__ import annotations

import re
import shutil
import subprocess
from pathlib import Path

CHROMIUM = shutil.which("chromium") or ("/usr/bin/chromium" if Path("/usr/bin/chromium").exists() else None)
FLAGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
         "--disable-background-networking", "--disable-component-update", "--disable-sync"]
VIEWPORT = (1200, 900)
#: first thing in <head>: collects script errors and console errors
TRAP = """<head><script>window.__errors = [];
window.addEventListener('error', function (e) { window.__errors.push(String(e.message)); });
(function () { var err = console.error; console.error = function () {
  window.__errors.push(Array.prototype.join.call(arguments, ' ')); err.apply(console, arguments); }; })();
</script>"""
#: last thing in <body>: writes what the test reads into attributes of <body>
CHECK = """<script>window.addEventListener('load', function () { var tries = 0; (function check() {
 var view = document.getElementById('pose-view');
 if (view && !view.querySelector('.main-svg') && !/not|cannot/.test(view.textContent) && tries++ < 100) {
   setTimeout(check, 100); return; }      // the view draws once plotly.js is unpacked
 var imgs = document.images, bad = 0, b = document.body;
 for (var i = 0; i < imgs.length; i++) { if (!imgs[i].complete || imgs[i].naturalWidth === 0) bad++; }
 var box = function (sel) { var e = document.querySelector(sel); return e ? e.getBoundingClientRect() : null; };
 var top = function (sel) { var r = box(sel); return r ? Math.round(r.top) : -1; };
 var bottom = function (sel) { var r = box(sel); return r ? Math.round(r.bottom) : -1; };
 var remote = performance.getEntriesByType('resource').filter(function (r) {
   return !/^(data|blob|file):/.test(r.name); });
 b.setAttribute('data-images', imgs.length); b.setAttribute('data-broken', bad);
 b.setAttribute('data-viewport', window.innerHeight);
 b.setAttribute('data-summary-top', top('#summary')); b.setAttribute('data-results-top', top('table.results'));
 b.setAttribute('data-verdicts-bottom', bottom('ul.verdicts'));
 b.setAttribute('data-plotly', document.querySelectorAll('#pose-view.js-plotly-plot .main-svg').length);
 b.setAttribute('data-remote', remote.length);
 var errors = function () {
   b.setAttribute('data-errors', window.__errors.length + ':' + window.__errors.join(' | ').replace(/"/g, "'")); };
 errors();
 if (!view || !view.layout || !view.layout.sliders) { return; }
 // the slider's last step, as a click on it runs it; the largest |x| of the last line (mm) before and after
 var reach = function () { var x = view._fullData[view._fullData.length - 1].x, m = 0;
   for (var i = 0; i < x.length; i++) { m = Math.max(m, Math.abs(x[i])); } return m; };
 var step = view.layout.sliders[0].steps, last = step[step.length - 1];
 var first = reach(), polls = 0;
 b.setAttribute('data-reach-first', first); b.setAttribute('data-last-step', last.label);
 Plotly.animate(view, last.args[0], last.args[1]);
 (function moved() {        // poll rather than wait on the promise: headless frames come when they come
   if (reach() === first && polls++ < 100) { setTimeout(moved, 100); return; }
   b.setAttribute('data-reach-last', reach()); errors(); })();
})(); });</script></body>"""


def open_report(html: str, tmp: Path, screenshot: Path | None = None) -> dict[str, str]:
    """What the check script measured in the page ``html`` (written into the folder ``tmp``)."""
    if CHROMIUM is None:
        raise RuntimeError("headless Chromium not installed (apt-get install -y chromium; `make browser`)")
    page = tmp / "report.html"
    page.write_text(html.replace("<head>", TRAP, 1).replace("</body>", CHECK, 1))
    base = [CHROMIUM, *FLAGS, f"--user-data-dir={tmp / 'profile'}", "--virtual-time-budget=30000",
            f"--window-size={VIEWPORT[0]},{VIEWPORT[1]}"]
    dom = subprocess.run(base + ["--dump-dom", page.as_uri()], capture_output=True, text=True, timeout=120)
    body = re.search(r"<body[^>]*>", dom.stdout)
    attrs = dict(re.findall(r'data-([a-z-]+)="([^"]*)"', body.group(0))) if body else {}
    if "images" not in attrs:
        raise RuntimeError(f"the check script did not run: {dom.stderr[-500:]}")
    if screenshot is not None:
        screenshot.parent.mkdir(parents=True, exist_ok=True)
        subprocess.run(base + [f"--screenshot={screenshot}", page.as_uri()], capture_output=True, timeout=120)
    return attrs


def first_screen_problems(got: dict[str, str]) -> list[str]:
    """What a reader would miss: broken images, script errors, outside fetches, a summary not on the first screen."""
    problems = []
    if got.get("broken", "0") != "0":
        problems.append(f"{got['broken']} of {got['images']} images do not load")
    if not got.get("errors", "0:").startswith("0:"):
        problems.append(f"script errors: {got['errors']}")
    if got.get("remote", "0") != "0":
        problems.append(f"{got['remote']} resources fetched from outside the page")
    screen = int(got.get("viewport", "0"))
    if not 0 <= int(got.get("summary-top", "-1")) < int(got.get("results-top", "-1")) < screen:
        problems.append(f"the summary's results are not on the first screen (top {got.get('results-top')} px, "
                        f"screen {screen} px)")
    return problems
