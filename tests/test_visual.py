import numpy as np
import pytest
from matplotlib.image import imread

from mhpsim.cli import main


def colour_pixels(img, hex_colour, tol=0.08):
    rgb = np.array([int(hex_colour[i:i + 2], 16) / 255 for i in (1, 3, 5)])
    return (np.abs(img[..., :3] - rgb) < tol).all(axis=-1).sum()


@pytest.mark.parametrize("argv,blue", [
    (["--orientation=0.9,0.1,0.3,0.3"], 200),
    (["--controller", "2d-0sp", "--size", "6", "4", "--orientation=2.2"], 200),
    (["--controller", "3d-5sp", "--size", "32", "32", "32", "--orientation=0.5,0.5,0.5,0.5"], 50),  # one edge
])
def test_render_pose_has_pumps_sensors_and_goal_line(tmp_path, argv, blue):
    out = tmp_path / "p.png"
    assert main(["render", "--out", str(out), *argv]) == 0
    img = imread(out)
    assert img.shape[0] >= 500 and img.shape[1] >= 500
    assert colour_pixels(img, "#1f5fbf") > blue         # blue pumps
    assert colour_pixels(img, "#f2c418") > 200          # yellow faces that see the goal
    assert colour_pixels(img, "#f07f12") > 20           # orange goal line


def test_render_from_recording(tmp_path):
    rec = tmp_path / "r.npz"
    assert main(["run", "--trials", "1", "--size", "4", "4", "4", "--distance", "12", "--duration", "60",
                 "--record", str(rec)]) == 0
    out = tmp_path / "r.png"
    assert main(["render", "--recording", str(rec), "--time", "5", "--out", str(out)]) == 0
    assert imread(out).shape[0] >= 500
    assert main(["render", "--recording", str(rec), "--trial", "3", "--out", str(out)]) == 2
    assert main(["render", "--recording", str(tmp_path / "missing.npz"), "--out", str(out)]) == 2


def test_animate_gif(tmp_path):
    from PIL import Image
    rec = tmp_path / "r.npz"
    assert main(["run", "--trials", "1", "--controller", "2d-2sp", "--size", "5", "3", "--distance", "12",
                 "--duration", "80", "--record", str(rec)]) == 0
    gif = tmp_path / "a.gif"
    assert main(["animate", str(rec), "--out", str(gif), "--fps", "5", "--seconds", "2"]) == 0
    im = Image.open(gif)
    assert im.n_frames == 10
    im.seek(5)
    frame = np.asarray(im.convert("RGB")) / 255.0
    assert colour_pixels(frame, "#f07f12", tol=0.12) > 5 or colour_pixels(frame, "#1f5fbf", tol=0.12) > 50
    assert main(["animate", str(rec), "--out", str(tmp_path / "a.mp4")]) == 2


def test_gallery_figures(tmp_path):
    from mhpsim.viz.gallery import make
    paths = make(tmp_path, animate_too=False)
    assert [p.name for p in paths] == ["fig1-2d-0sp-scenarios.png", "fig2-2d-1sp-translate-rotate.png",
                                       "fig3-3d-2sp-sequence.png"]
    for p in paths:
        img = imread(p)
        assert img.shape[1] >= 900
        assert colour_pixels(img, "#1f5fbf") > 500 and colour_pixels(img, "#f2c418") > 500


@pytest.mark.parametrize("dim", [2, 3])
def test_the_goal_is_always_drawn_at_contact_and_when_far(dim):
    """Issue #19: the goal is drawn on top of the robot at the moment of contact, and as a
    marker at the view's edge when it is outside; both dimensions share one legend."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from mhpsim.model.robot import box
    from mhpsim.viz.pictures import snapshot
    r = box([4, 3] if dim == 2 else [4, 3, 3])
    q = np.array([1.0, 0, 0, 0])
    labels = None
    for goal in (np.array([-2.5, 0.0, 0.0]), np.array([60.0, 5.0, 0.0])):      # touching face 1; far away
        ax = snapshot(r, np.zeros(3), q, goal)
        marks = [a for a in ax.get_children() if a.get_zorder() == 5 and not isinstance(a, matplotlib.text.Text)]
        assert marks, (dim, goal)                      # a goal mark drawn above the robot (zorder 5)
        names = [t.get_text() for t in ax.get_legend().get_texts()]
        assert any(n.startswith("goal") for n in names)
        labels = labels or names
        assert names == labels
        plt.close(ax.figure)


def test_box_plots_mark_each_samples_quartiles_median_whiskers_and_outliers():
    """The study figures' box plots (``figures.box_plot``, collections instead of Matplotlib's
    ``boxplot`` artists) against NumPy's percentiles and Tukey's 1.5-IQR rule written out here."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.collections import LineCollection, PolyCollection
    from mhpsim.studies.figures import box_plot
    rng = np.random.default_rng(3)
    data = [rng.normal(10, 2, 40), np.r_[rng.normal(5, 1, 30), 30.0, -20.0], np.array([7.0])]
    pos, width = [0.0, 1.2, 2.0], 0.4
    fig, ax = plt.subplots()
    box_plot(ax, data, pos, width, ["#1b9e77", "#d95f02", "#7570b3"])
    boxes = [c for c in ax.collections if isinstance(c, PolyCollection)][0]
    lines = [c for c in ax.collections if isinstance(c, LineCollection)]
    whisk, meds = lines[0].get_segments(), lines[1].get_segments()
    out_x, out_y = [], []
    for i, (x, d) in enumerate(zip(pos, data)):
        q1, med, q3 = np.percentile(d, [25, 50, 75])
        verts = boxes.get_paths()[i].vertices
        assert np.allclose(sorted(set(np.round(verts[:, 1], 12))), sorted({round(q1, 12), round(q3, 12)}))
        assert np.isclose(verts[:, 0].min(), x - width / 2) and np.isclose(verts[:, 0].max(), x + width / 2)
        assert np.allclose(meds[i][:, 1], med)
        inside = d[(d >= q1 - 1.5 * (q3 - q1)) & (d <= q3 + 1.5 * (q3 - q1))]
        w = whisk[4 * i: 4 * i + 4]
        assert np.isclose(w[0][1, 1], inside.min()) and np.isclose(w[1][1, 1], inside.max())
        assert np.allclose(w[2][:, 1], inside.min()) and np.isclose(np.ptp(w[2][:, 0]), width / 2)
        beyond = d[(d < inside.min()) | (d > inside.max())]
        out_x += [x] * len(beyond)
        out_y += list(beyond)
    fx, fy = ax.lines[0].get_data()
    assert {-20.0, 30.0} <= set(fy) and sorted(zip(fx, fy)) == sorted(zip(out_x, out_y))
    assert ax.get_xlim() == (-0.5, 2.5)
    plt.close(fig)


@pytest.mark.parametrize("suffix", [".svg", ".pdf", ".png"])
def test_the_same_picture_is_the_same_bytes(tmp_path, suffix):
    """`mhpsim render` of one pose twice: byte-identical files (no date in an SVG or a PDF, SVG ids
    from a fixed salt; mhpsim.viz.files.save_figure)."""
    import time
    outs = [tmp_path / f"a{suffix}", tmp_path / f"b{suffix}"]
    for out in outs:
        assert main(["render", "--out", str(out), "--orientation=0.9,0.1,0.3,0.3", "--size", "3", "3", "3"]) == 0
        if suffix == ".pdf":
            time.sleep(1.1)                 # a PDF date has whole seconds
    assert outs[0].read_bytes() == outs[1].read_bytes()
