import re
import shutil
import subprocess

import pytest

from mhpsim.cli import main

CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")


@pytest.fixture(scope="module")
def page(tmp_path_factory):
    d = tmp_path_factory.mktemp("view")
    rec = d / "r.npz"
    assert main(["run", "--trials", "1", "--size", "5", "4", "3", "--distance", "12", "--duration", "80",
                 "--record", str(rec)]) == 0
    out = d / "v.html"
    assert main(["view", str(rec), "--out", str(out)]) == 0
    return out


def test_page_is_self_contained(page):
    text = page.read_text()
    assert "<canvas" in text and '"frames"' in text
    assert not re.search(r"(src|href)\s*=\s*[\"']?(https?:)?//", text)        # no external resources
    assert "http://" not in text and "https://" not in text


@pytest.mark.skipif(CHROMIUM is None, reason="no chromium on this machine (Debian package 'chromium'; .ci/run installs it)")
def test_page_loads_and_plays_in_headless_chromium(page, tmp_path):
    cmd = [CHROMIUM, "--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
           "--disable-background-networking", "--disable-component-update", "--disable-sync",
           f"--user-data-dir={tmp_path / 'profile'}", "--virtual-time-budget=4000", "--dump-dom", page.as_uri()]
    dom = subprocess.run(cmd, capture_output=True, text=True, timeout=120).stdout
    body = re.search(r"<body[^>]*>", dom).group(0)
    assert 'data-errors=""' in body                      # no script errors
    assert 'data-status="ok"' in body                    # the canvas is not blank
    painted = int(re.search(r'data-painted="(\d+)"', body).group(1))
    assert painted > 20                                  # it kept painting while playing (25 per second)
    assert "t = 0.0 s" not in dom                        # and the clock moved
