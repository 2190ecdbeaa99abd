"""The HTML report opens in a real browser (headless Chromium): its text is there, and every
figure renders as a non-blank image of the size the page states."""

from __future__ import annotations

import html
import json
import os
import re
import shutil
import subprocess

import numpy as np
import pytest

import bearingrs as br

PROBE = """
<script>
window.addEventListener("load", () => {
  const out = [];
  for (const img of document.querySelectorAll("img")) {
    const c = document.createElement("canvas");
    c.width = img.naturalWidth; c.height = img.naturalHeight;
    const g = c.getContext("2d");
    g.drawImage(img, 0, 0);
    const px = g.getImageData(0, 0, c.width, c.height).data;
    let lo = 255, hi = 0;
    for (let k = 0; k < px.length; k += 4) {
      const v = (px[k] + px[k + 1] + px[k + 2]) / 3;
      if (v < lo) lo = v;
      if (v > hi) hi = v;
    }
    out.push({name: img.dataset.name, natural: [img.naturalWidth, img.naturalHeight],
              stated: [Number(img.getAttribute("width")), Number(img.getAttribute("height"))],
              complete: img.complete, lo: lo, hi: hi});
  }
  const pre = document.createElement("pre");
  pre.id = "probe";
  pre.textContent = JSON.stringify(out);
  document.body.appendChild(pre);
});
</script>
"""


def _chromium() -> str:
    for name in ("chromium", "chromium-browser", "google-chrome"):
        path = shutil.which(name)
        if path:
            return path
    message = "headless Chromium is needed (Debian: apt-get install chromium)"
    if os.environ.get("CI"):
        pytest.fail(message + "; scripts/test.sh installs it")
    pytest.skip(message)


def _browser(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run(
        [_chromium(), "--headless", "--no-sandbox", "--disable-gpu", "--hide-scrollbars", *args],
        capture_output=True,
        text=True,
        timeout=120,
    )


@pytest.fixture(scope="module")
def report(tmp_path_factory):
    sc = br.scenarios.seed_example_certified()
    res = sc.simulate(2.0, 1e-3, 40, progress=False)
    path = tmp_path_factory.mktemp("report") / "report.html"
    res.report(path, safety_distance=2.0)
    return sc, res, path


def test_the_report_is_one_file_that_needs_nothing_else(report):
    _, _, path = report
    page = path.read_text()
    # no resource from elsewhere: every src is inline data, no link or script tag, no URL
    # outside the inline data (whose base64 may spell anything)
    assert re.findall(r'src="(?!data:)', page) == []
    text = re.sub(r"data:[a-z/]+;base64,[A-Za-z0-9+/=]+", "", page)
    assert "<link" not in text and "<script" not in text
    assert "http:" not in text and "https:" not in text and "url(" not in text


def test_the_report_renders_in_chromium_with_every_figure(report, tmp_path):
    _, res, path = report
    probed = tmp_path / "probed.html"
    probed.write_text(path.read_text().replace("</body>", PROBE + "</body>"))
    dom = _browser("--virtual-time-budget=20000", "--dump-dom", probed.as_uri())
    assert dom.returncode == 0, dom.stderr[-2000:]
    text = html.unescape(re.sub(r"<[^>]+>", " ", dom.stdout))
    for needle in (
        "Assumptions of the paper",
        "every assumption holds",
        "Proposition 1 certificate",
        "paper condition:   holds",
        "sharper condition: holds",
        f"{len(res.t)} samples to t = 2",
    ):
        assert needle in text, needle
    found = json.loads(re.search(r'<pre id="probe">(.*?)</pre>', dom.stdout, re.S).group(1))
    names = [f["name"] for f in found]
    assert names == [
        "graph",
        "formation_profile",
        "position_errors",
        "min_distance",
        "observer_states",
        "lyapunov",
        "formation",
    ]
    for f in found:
        assert f["complete"], f
        assert f["natural"] == f["stated"] and min(f["natural"]) > 100, f
        assert f["hi"] - f["lo"] > 100, f  # not blank: dark ink on a light page
    shot = tmp_path / "shot.png"
    taken = _browser("--window-size=1200,2400", f"--screenshot={shot}", path.as_uri())
    assert taken.returncode == 0 and shot.exists(), taken.stderr[-2000:]
    data = shot.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n"
    assert tuple(np.frombuffer(data[16:24], dtype=">u4")) == (1200, 2400)


def test_a_result_without_its_scenario_cannot_be_reported(tmp_path):
    sc = br.scenarios.seed_example_certified()
    res = sc.simulate(0.01, 1e-3, progress=False)
    bare = br.Result(
        {k: getattr(res, k) for k in br.Result._ARRAYS}
        | {"theta_hat_stacked": res.theta_hat.stacked, "n_params": np.diff(res.theta_hat.offsets)}
    )
    with pytest.raises(br.InvalidInput, match="carries no scenario"):
        bare.report(tmp_path / "r.html")
