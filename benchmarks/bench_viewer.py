"""Frame rates of the WebGL replay page (issue #19) in headless Chromium with software GL.

    python benchmarks/bench_viewer.py [--repeats 3] [--json FILE]

Pages: the README's recording (`mhpsim run --trials 3 --record traj.npz`: 3D-2SP, 10^3
box) and a 64^3 robot (`--size 64 64 64 --module-size 0.15625 --trials 1 --duration
300`).  Each page is opened in a fresh headless Chromium (SwiftShader, 1200x800 window)
and plays at 1x.  Two numbers per run:

* **presented fps**: frames the page drew per second of real time through
  requestAnimationFrame (the page's own counter, sampled each second for 5 s after 2 s of
  warm-up; median), i.e. what a viewer sees in this browser;
* **render throughput**: 1000 / (ms per frame) when 60 consecutive replay frames are
  drawn back to back, each waited for by reading a pixel (the drawing alone, without the
  browser's frame pacing and compositing).

A third row is the ceiling of this browser set-up: an empty three.js scene (a cleared
1200x800 canvas and nothing else) presented the same way.

Medians over ``--repeats`` runs; the machine's load average before and after.
"""
import os
import statistics
import sys
import tempfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).parent))
from _report import arguments, finish  # noqa: E402

from mhpsim.cli import main  # noqa: E402
from mhpsim.viz.browser import Browser  # noqa: E402

PAGES = {"10^3 box, 3D-2SP, 3 trials (README traj.npz)": ["--trials", "3"],
         "64^3 box, 3D-2SP, 1 trial of 300 s": ["--size", "64", "64", "64", "--module-size", "0.15625", "--trials", "1",
                                               "--duration", "300"]}


def measure(url: str) -> tuple[float, float]:
    with Browser() as b:
        b.open(url)
        b.wait(2.0)
        samples = []
        for _ in range(5):
            b.wait(1.0)
            samples.append(float(b.eval("document.body.dataset.fps")))
        ms = float(b.eval("mhpsimViewer.bench(60)"))
        if b.errors:
            raise SystemExit(f"page errors: {b.errors}")
    return statistics.median(samples), 1000.0 / ms


EMPTY = """<!DOCTYPE html><html><head><meta charset="utf-8"><style>html,body{margin:0;height:100%;overflow:hidden}</style>
</head><body data-fps="0"><script>__THREE__</script><script>
const r = new THREE.WebGLRenderer({antialias: false}); r.setSize(innerWidth, innerHeight); document.body.appendChild(r.domElement);
const s = new THREE.Scene(), c = new THREE.PerspectiveCamera(40, innerWidth / innerHeight, 0.1, 100);
let n = 0, t0 = performance.now();
function f(now) { r.render(s, c); n++; if (now - t0 >= 1000) { document.body.dataset.fps = (n * 1000 / (now - t0)).toFixed(1);
  n = 0; t0 = now; } requestAnimationFrame(f); }
requestAnimationFrame(f);
window.mhpsimViewer = {bench: function (k) { const gl = r.getContext(), px = new Uint8Array(4), t = performance.now();
  for (let i = 0; i < k; i++) { r.render(s, c); gl.readPixels(0, 0, 1, 1, gl.RGBA, gl.UNSIGNED_BYTE, px); }
  return (performance.now() - t) / k; }};
</script></body></html>"""


def run(argv=None):
    a = arguments(__doc__, argv)
    load0 = os.getloadavg()
    rows, results = [], {}
    with tempfile.TemporaryDirectory() as d:
        for label, args in PAGES.items():
            rec, page = Path(d) / "r.npz", Path(d) / "r.html"
            assert main(["run", *args, "--record", str(rec)]) == 0
            assert main(["view", str(rec), "--out", str(page)]) == 0
            pres, thr = zip(*(measure(page.as_uri()) for _ in range(a.repeats)))
            size = page.stat().st_size
            rows.append(f"{label:48s} presented {statistics.median(pres):5.1f} fps (runs {', '.join(f'{x:.1f}' for x in pres)})"
                        f"   render throughput {statistics.median(thr):5.1f} fps   page {size / 1e6:.2f} MB")
            results[label] = {"presented_fps": list(pres), "throughput_fps": list(thr), "page_bytes": size}
        from mhpsim.viz.viewer import three_js
        empty = Path(d) / "empty.html"
        empty.write_text(EMPTY.replace("__THREE__", three_js()))
        pres, thr = zip(*(measure(empty.as_uri()) for _ in range(a.repeats)))
        label = "ceiling: an empty three.js scene"
        rows.append(f"{label:48s} presented {statistics.median(pres):5.1f} fps (runs {', '.join(f'{x:.1f}' for x in pres)})"
                    f"   render throughput {statistics.median(thr):5.1f} fps")
        results[label] = {"presented_fps": list(pres), "throughput_fps": list(thr)}
    finish("replay-page benchmark", f"headless Chromium, SwiftShader WebGL, 1200x800; medians of {a.repeats} runs",
           load0, rows, results, a.json)


if __name__ == "__main__":
    run()
