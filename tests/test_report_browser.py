"""Open a report in headless Chromium and check that every image loads.

Needs /usr/bin/chromium (Debian package ``chromium``: ``apt-get install -y chromium``);
skipped when it is absent.  A screenshot is kept in test-artifacts/report_browser.png.
"""

import re
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from msk_pipeline.validation import plots as P
from msk_pipeline.validation.report import Figure, ReportContent, render_report

CHROMIUM = shutil.which("chromium") or ("/usr/bin/chromium" if Path("/usr/bin/chromium").exists() else None)
pytestmark = [pytest.mark.browser,
              pytest.mark.skipif(CHROMIUM is None, reason="headless Chromium not installed "
                                 "(apt-get install -y chromium)")]
ARTIFACTS = Path(__file__).resolve().parents[1] / "test-artifacts"
FLAGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
         "--disable-background-networking", "--disable-component-update", "--disable-sync"]
CHECK = """<script>window.addEventListener('load', function () {
 var imgs = document.images, bad = 0;
 for (var i = 0; i < imgs.length; i++) { if (!imgs[i].complete || imgs[i].naturalWidth === 0) bad++; }
 document.body.setAttribute('data-images', imgs.length); document.body.setAttribute('data-broken', bad);
});</script></body>"""


def _content(extra_png: bytes | None = None) -> ReportContent:
    ang = np.arange(0, 91, 5.0)
    curves = pd.DataFrame({"movement": "abduction", "angle_deg": np.tile(ang, 2),
                           "line_id": ["AC1"] * len(ang) + ["CL1"] * len(ang),
                           "part": ["AC"] * len(ang) + ["CL"] * len(ang),
                           "quantity": "moment_arm", "value": np.concatenate([20 + ang / 5, 5 - ang / 10])})
    figs = []
    for name in ("fig8_13_moment_arm_per_line_abduction", "fig9_6_moment_arms_abduction"):
        b = P.figure_bytes(P.lines_per_part(curves, movement="abduction", quantity="moment_arm", title=name), ("png",))
        figs.append(Figure("Moment arms", name, "test figure", b["png"]))
    if extra_png is not None:
        figs.append(Figure("Moment arms", "broken", "deliberately broken", extra_png))
    empty = pd.DataFrame()
    return ReportContent(run_name="browser", date="2024-01-01", package_version="0", config_text="name: x",
                         inputs=empty, summary=empty, metrics=empty, reproduction=empty, references=empty,
                         figures=figs)


def _open(html: str, tmp: Path, screenshot: Path | None = None) -> tuple[int, int]:
    page = tmp / "report.html"
    page.write_text(html.replace("</body>", CHECK, 1))
    base = [CHROMIUM, *FLAGS, f"--user-data-dir={tmp / 'profile'}", "--virtual-time-budget=5000"]
    dom = subprocess.run(base + ["--dump-dom", page.as_uri()], capture_output=True, text=True, timeout=120)
    m = re.search(r'data-images="(\d+)" data-broken="(\d+)"', dom.stdout)
    assert m, f"the check script did not run: {dom.stderr[-500:]}"
    if screenshot is not None:
        screenshot.parent.mkdir(parents=True, exist_ok=True)
        subprocess.run(base + ["--window-size=1200,1600", f"--screenshot={screenshot}", page.as_uri()],
                       capture_output=True, timeout=120)
    return int(m.group(1)), int(m.group(2))


def test_every_image_of_the_report_loads(tmp_path):
    shot = ARTIFACTS / "report_browser.png"
    n, broken = _open(render_report(_content()), tmp_path, screenshot=shot)
    assert n == 2 and broken == 0
    import matplotlib.image as mpimg
    pixels = mpimg.imread(shot)
    assert pixels.shape[0] > 100 and np.ptp(pixels[..., :3]) > 0.5        # not a blank page


def test_a_broken_image_is_detected(tmp_path):
    """Negative control: the check must be able to fail."""
    n, broken = _open(render_report(_content(extra_png=b"not a png")), tmp_path)
    assert n == 3 and broken == 1
