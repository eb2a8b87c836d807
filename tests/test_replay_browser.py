"""The replay page in a real browser (Debian's headless Chromium, installed here when missing):
no console errors, no network, the robot moves with the slider, and it is drawn."""

from __future__ import annotations

import json
import re
import subprocess

import matplotlib.image as mpimg
import numpy as np

from palplan.cli import main

FLAGS = ["--headless", "--no-sandbox", "--disable-gpu", "--use-angle=swiftshader", "--enable-unsafe-swiftshader",
         "--disable-background-networking", "--disable-component-update", "--disable-sync", "--no-first-run",
         "--disable-default-apps", "--hide-scrollbars", "--window-size=1000,700", "--virtual-time-budget=10000",
         # any request that leaves the machine goes to a dead proxy and fails
         "--proxy-server=http://127.0.0.1:9", "--proxy-bypass-list=<-loopback>"]


def _run(chromium, tmp_path, url, *extra) -> subprocess.CompletedProcess:
    profile = tmp_path / f"profile-{len(list(tmp_path.iterdir()))}"
    return subprocess.run([chromium, *FLAGS, f"--user-data-dir={profile}", *extra, url], capture_output=True,
                          text=True, timeout=120)


def test_page_is_self_contained(plan_dir):
    page = (plan_dir / "replay.html").read_text()
    assert len(page) < 5_000_000
    assert not re.search(r"""(src|href)\s*=\s*["']https?:""", page)


def test_selftest_in_the_browser(chromium, plan_dir, tmp_path, cell):
    run = _run(chromium, tmp_path, (plan_dir / "replay.html").as_uri() + "#selftest", "--dump-dom")
    found = re.search(r'<pre id="selftest-result">(.*?)</pre>', run.stdout, re.S)
    assert found, run.stderr[-2000:]
    result = json.loads(found.group(1).replace("&quot;", '"').replace("&amp;", "&"))
    assert result["errors"] == []
    assert result["webgl"]
    assert np.allclose(result["atStart"], [0.48, 0.0, 0.91], atol=1e-6)  # home, computed by hand
    assert np.linalg.norm(np.subtract(result["atMiddle"], result["atStart"])) > 0.05  # the slider moved it
    assert all(r.startswith(("blob:", "data:", "file:")) for r in result["resources"])
    assert result["segment"] != "-" and result["event"] != "-"


def test_screenshots_differ_and_are_not_blank(chromium, plan_dir, plan_json, tmp_path):
    held = next(s for s in plan_json["segments"] if s["kind"] == "transit" and s["box"] >= 0)
    shots = []
    for name, t in (("start", 0.0), ("held", (held["start_s"] + held["end_s"]) / 2)):
        target = tmp_path / f"{name}.png"
        _run(chromium, tmp_path, (plan_dir / "replay.html").as_uri() + f"#t={t:.3f}", f"--screenshot={target}")
        image = mpimg.imread(target)[..., :3]
        assert image.std() > 0.05  # not a blank canvas
        shots.append(image)
    assert np.abs(shots[0] - shots[1]).mean() > 0.002


def test_replay_command(plan_dir, tmp_path):
    out = tmp_path / "page.html"
    assert main(["replay", str(plan_dir / "trajectory.json"), "--out", str(out)]) == 0
    assert out.read_bytes() == (plan_dir / "replay.html").read_bytes()
