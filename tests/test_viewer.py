"""The WebGL replay page (issue #19): self-contained, vendored three.js with its licence,
size bounded by frames x trials, and in a real headless Chromium (DevTools protocol):
no errors, no request beyond the page, not blank, the robot moves on screen, trials
switch, a moving goal's path is drawn.  A screenshot per browser test is kept in the
test's temporary directory."""
import json
import re

import pytest

import mhpsim
from mhpsim.cli import main
from mhpsim.engine.recording import load
from mhpsim.viz import viewer
from mhpsim.viz.browser import Browser, chromium

CHROMIUM = chromium()
needs_chromium = pytest.mark.skipif(CHROMIUM is None, reason="no chromium on this machine (Debian package "
                                                              "'chromium'; .ci/run installs it)")


@pytest.fixture(scope="module")
def pages(tmp_path_factory):
    d = tmp_path_factory.mktemp("view")
    out = {}
    for name, argv in {"box": ["--trials", "2", "--size", "5", "4", "3", "--distance", "12", "--duration", "80"],
                       "aligned": ["--size", "5", "4", "3", "--distance", "12", "--duration", "80",
                                   "--orientation=0,0,0,1"],            # face 1 towards the goal: it moves at once
                       "moving": ["--trials", "1", "--size", "3", "3", "3", "--distance", "10", "--duration", "60",
                                  "--goal-motion", "circle:3:40"],
                       "flat": ["--trials", "1", "--controller", "2d-1sp", "--size", "6", "4", "--distance", "12",
                                "--duration", "60"]}.items():
        rec = d / f"{name}.npz"
        assert main(["run", *argv, "--record", str(rec)]) == 0
        assert main(["view", str(rec), "--out", str(d / f"{name}.html")]) == 0
        out[name] = d / f"{name}.html"
    return out


def test_page_is_self_contained_and_ships_three_with_its_licence(pages):
    text = pages["box"].read_text()
    assert 'id="data"' in text and "globalThis.THREE" in text
    assert not re.search(r"""(src|href)\s*=\s*["']?[a-z]+:""", text)                # no external resources
    assert not re.search(r"https://", text)
    assert set(re.findall(r"http://[^\"' ]+", text)) <= {"http://www.w3.org/1999/xhtml"}   # a namespace, not a request
    lic = (viewer.resources.files("mhpsim.viz") / "vendor" / "LICENSE").read_text()
    assert "MIT License" in lic and "three.js authors" in lic.lower()
    prov = json.loads((viewer.resources.files("mhpsim.viz") / "vendor" / "provenance.json").read_text())
    assert prov["version"] == viewer.three_version() and f"r{prov['version'].split('.')[1]}" in viewer.three_js()[:200]


def _data(html_text):
    return json.loads(re.search(r'<script id="data" type="application/json">(.*?)</script>', html_text, re.S).group(1))


def test_size_grows_with_frames_and_trials_not_with_modules_times_frames(tmp_path):
    sizes = {}
    for n in (4, 16):
        rec = mhpsim.rollout(mhpsim.box([n, n, n]), "3d-2sp", mhpsim.Params(distance=4 * n + 5, duration=200),
                             trials=2, stride=10)
        html_text = mhpsim.viz.show(rec).html
        d = _data(html_text)
        frames = sum(t["frames"] for t in d["trials"])
        per_frame = sum(len(t[k]) for t in d["trials"] for k in ("t", "pos", "quat", "goal", "pattern", "lines"))
        sizes[n] = (len(d["faces"]), per_frame / frames, len(d["patterns"]))
    # per-frame bytes are the same for 64 and 4096 modules; only the faces (once) and the patterns grow
    assert abs(sizes[4][1] - sizes[16][1]) < 2
    assert sizes[16][0] > 10 * sizes[4][0]


def test_readme_recording_page_is_at_most_3_mb(tmp_path):
    rec = tmp_path / "traj.npz"          # three trials of the full 1,200 s at the default stride, noisy sensors
    assert main(["run", "--trials", "3", "--controller", "3d-0sp", "--sensor-noise", "0.1", "--distance", "400",
                 "--record", str(rec)]) == 0
    assert main(["view", str(rec), "--out", str(tmp_path / "t.html")]) == 0
    r = load(rec)
    assert r["valid"].sum() == 3 * 1200                # none ends early (the goal is out of reach in 1,200 s)
    assert (tmp_path / "t.html").stat().st_size <= 3_000_000


def test_show_in_a_notebook_is_an_iframe_of_the_same_page(tmp_path):
    ro = mhpsim.rollout(mhpsim.box([3, 3, 3]), "3d-2sp", mhpsim.Params(distance=10, duration=30), trials=2)
    rep = mhpsim.viz.show(ro, trial=1, height=500)
    tag = rep._repr_html_()
    assert tag.startswith("<iframe srcdoc=") and "height:500px" in tag and "&lt;script" in tag
    assert len(_data(rep.html)["trials"]) == 1
    rep.save(tmp_path / "r.html")
    assert (tmp_path / "r.html").read_text() == rep.html
    with pytest.raises(mhpsim.MhpsimError, match="show needs"):
        mhpsim.viz.show(42)
    with pytest.raises(mhpsim.MhpsimError, match="height"):
        mhpsim.viz.show(ro, height=5)
    with pytest.raises(mhpsim.MhpsimError, match="trial 7"):
        mhpsim.viz.show(ro, trial=7)


@needs_chromium
def test_replay_in_headless_chromium(pages, tmp_path):
    url = pages["aligned"].as_uri()
    with Browser() as b:
        b.open(url)
        seen, frames = set(), set()
        for _ in range(12):                                           # 3 s of playing at 1x, sampled
            b.wait(0.25)
            seen.add(b.eval("document.body.dataset.robotScreen"))
            frames.add(b.eval("document.body.dataset.frame"))
        ds = b.eval("JSON.stringify(document.body.dataset)")
        b.screenshot(tmp_path / "aligned.png")
        state = json.loads(ds)
        assert state["errors"] == "" and not b.errors, (state["errors"], b.errors)
        assert b.requests == [url]                                    # nothing but the page itself
        assert state["status"] == "ok"                                # the canvas is not blank
        assert int(state["painted"]) > 10 and float(state["fps"]) > 1
        assert len(frames) >= 3, frames                               # the replay advanced
        xy = [tuple(map(float, v.split(","))) for v in seen if v]
        spread = max(abs(a[0] - b_[0]) + abs(a[1] - b_[1]) for a in xy for b_ in xy)
        assert spread > 5, seen                                       # and the robot moved on screen
    url = pages["box"].as_uri()
    with Browser() as b:
        b.open(url)
        b.wait(1.0)
        b.screenshot(tmp_path / "box.png")
        assert not b.errors and b.requests == [url]
        assert b.eval("mhpsimViewer.trials") == 2
        b.eval("mhpsimViewer.setTrial(1)")
        b.wait(0.5)
        assert b.eval("document.body.dataset.trial") == "1"
        assert b.eval("document.getElementById('overlay').textContent").count("trial 1") == 1
        assert (tmp_path / "box.png").stat().st_size > 10_000 and (tmp_path / "aligned.png").stat().st_size > 10_000


@needs_chromium
@pytest.mark.parametrize("name", ["moving", "flat"])
def test_moving_goal_and_2d_pages_load(pages, tmp_path, name):
    with Browser() as b:
        b.open(pages[name].as_uri())
        b.wait(2.0)
        state = json.loads(b.eval("JSON.stringify(document.body.dataset)"))
        b.screenshot(tmp_path / f"{name}.png")
        assert state["errors"] == "" and not b.errors and state["status"] == "ok"
        assert b.requests == [pages[name].as_uri()]
        assert b.eval("mhpsimViewer.goalPath()") == (name == "moving")
