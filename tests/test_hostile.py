"""Hostile input (issue #17): every bad input gets one line on stderr naming it and exit
status 2, never a traceback, and no file outside the output path changes.

Crafted files live in tests/data/hostile/; Hypothesis fuzzes option values, controller
expressions, shape texts and goal-motion specs.  Interrupted and concurrent study runs
are checked at the end.
"""
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings, strategies as st

from mhpsim.cli import main
from mhpsim.errors import MhpsimError

DATA = Path(__file__).parent / "data" / "hostile"
FAST = ["--size", "3", "3", "3", "--distance", "8", "--duration", "5", "--trials", "2"]


def _cli(capsys, argv):
    rc = main(argv)
    cap = capsys.readouterr()
    return rc, cap.out, cap.err


def _bad(capsys, argv, words=None):
    rc, out, err = _cli(capsys, argv)
    lines = err.strip().splitlines()
    assert rc == 2, (argv, rc, err)
    assert len(lines) == 1 and lines[0].startswith("mhpsim: error:"), (argv, err)
    assert "Traceback" not in err
    if words:
        assert words in lines[0], (argv, lines[0])
    return lines[0]


H = str(DATA)
CASES = [
    (["run", "--trials", "100000000", "--duration", "1"], "--trials"),
    (["run", "--trials", "9" * 5000], "--trials"),
    (["run", "--size", "100000", "100000", "100000"], "modules"),
    (["run", "--module-size", "1e308"], "module size"),
    (["run", "--drag", "1e308", *FAST], "drag"),
    (["run", "--dt", "10", *FAST], "dt"),
    (["run", "--shape", ""], "--shape"),
    (["run", "--shape", f"{H}/binary-shape.json"], "UTF-8"),
    (["run", "--shape", f"{H}/deep-shape.json"], "nested"),
    (["run", "--shape", f"{H}/huge-cells.json"], "2^52"),
    (["run", "--shape", f"{H}/float-cells.json"], "integer"),
    (["run", "--shape", f"{H}/disconnected.json"], None),
    (["run", "--shape", f"{H}/duplicate.json"], None),
    (["run", "--shape", f"{H}/empty-cells.json"], None),
    (["run", "--shape", H], "directory"),
    (["run", "--controller", f"{H}/nested.ctl", "--size", "3", "3"], "nested"),
    (["run", "--controller", f"{H}/negations.ctl", "--size", "3", "3"], "nested"),
    (["run", "--controller", f"{H}/self-line.ctl", "--size", "3", "3"], None),
    (["run", "--goal-motion", f"waypoints:{H}/empty.csv", *FAST], "empty"),
    (["run", "--goal-motion", f"waypoints:{H}/malformed-waypoints.csv", *FAST], "line 2"),
    (["run", "--goal-motion", f"waypoints:{H}/inside-waypoint.json", *FAST], "inside the robot"),
    (["run", "--goal-motion", "linear:-1", *FAST], "speed"),
    (["run", "--goal-motion", "circle:3:0", *FAST], "period"),
    (["run", "--duration", "100000", "--record-stride", "1", "--record", "{tmp}/r.npz", "--trials", "1000"], "GiB"),
    (["run", "--record", "{tmp}/r.txt", *FAST], ".npz"),
    (["run", "--record", "{tmp}/no/such/dir/r.npz", *FAST], "does not exist"),
    (["run", "--path", "oracle", "--size", "30", "30", "30", "--trials", "1"], "at most 4096 modules"),
    (["run", "--path", "oracle", "--size", "10", "10", "10", "--trials", "6000"], "trial-faces"),
    (["analyze", "3d-2sp", "--size", "1000", "1000", "1000"], "modules"),
    (["analyze", "3d-2sp", "--size", "3", "3", "3", "--png", "{tmp}/g.txt"], ".png"),
    (["states", "3d-2sp", "--size", "1000", "1000", "1000"], "modules"),
    (["study", "run", "drag", "--trials", "99999999999999999999", "--out", "{tmp}/st"], "--trials"),
    (["study", "run", f"{H}/size-int.toml", "--out", "{tmp}/s"], "size"),
    (["study", "run", f"{H}/settings-int.toml", "--out", "{tmp}/s"], "settings"),
    (["study", "run", f"{H}/label-int.toml", "--out", "{tmp}/s"], "label"),
    (["study", "run", f"{H}/string-bool.toml", "--out", "{tmp}/s"], "quasi_static"),
    (["study", "run", f"{H}/string-number.toml", "--out", "{tmp}/s"], "drag"),
    (["study", "run", f"{H}/bad-distance.toml", "--out", "{tmp}/s"], "distance"),
    (["study", "run", "drag", "--trials", "1", "--out", ""], "--out"),
    (["study", "run", "drag", "--trials", "1", "--out", "{tmp}/s", "--scheduler", "notaurl"], "--scheduler"),
    (["study", "run", "nosuchstudy", "--out", "{tmp}/s"], "unknown study"),
    (["results"], "action"),
    (["results", "summary", "{tmp}"], "run directory"),
    (["view", f"{H}/no-meta.npz", "--out", "{tmp}/victim.html"], "lacks"),
    (["view", f"{H}/truncated.npz", "--out", "{tmp}/victim.html"], "cannot read"),
    (["view", f"{H}/declares-huge.npz", "--out", "{tmp}/victim.html"], None),
    (["animate", f"{H}/no-meta.npz", "--out", "{tmp}/victim.gif"], "lacks"),
    (["animate", f"{H}/truncated.npz", "--out", "{tmp}/victim.gif"], "cannot read"),
    (["animate", "--fps", "100000", f"{H}/no-meta.npz", "--out", "{tmp}/a.gif"], "--fps"),
    (["render", "--controller", "2d-0sp", "--size", "4", "4", "--orientation=1,0,0,0", "--out", "{tmp}/p.png"], "2D"),
    (["render", "--controller", "3d-2sp", "--size", "3", "3", "3", "--out", "{tmp}/p.txt"], ".png"),
    (["render", "--controller", "3d-2sp", "--size", "3", "3", "3", "--out", ""], "empty"),
    (["render", f"{H}/truncated.npz", "--out", "{tmp}/victim.png"], "cannot read"),
    (["calibrate", "centralized", "--out", "{tmp}/gains.txt"], ".json"),
    (["controllers", "show", "nosuch"], "unknown controller"),
]


@pytest.fixture()
def victims(tmp_path):
    """Existing files a failing command must not touch."""
    files = {}
    for name in ("victim.html", "victim.gif", "victim.png", "r.npz"):
        p = tmp_path / name
        p.write_bytes(b"precious " + name.encode())
        files[p] = p.read_bytes()
    return files


@pytest.mark.parametrize("argv,words", CASES, ids=lambda x: " ".join(x)[:60] if isinstance(x, list) else "")
def test_bad_input_is_one_line_exit_2_and_touches_nothing(capsys, tmp_path, victims, argv, words):
    argv = [a.replace("{tmp}", str(tmp_path)) for a in argv]
    before = sorted(p.name for p in tmp_path.iterdir())
    _bad(capsys, argv, words)
    for p, data in victims.items():
        assert p.read_bytes() == data, p
    assert sorted(p.name for p in tmp_path.iterdir()) == before      # nothing created either


def test_a_failing_write_keeps_the_old_file(tmp_path, capsys):
    rec = tmp_path / "r.npz"
    assert main(["run", *FAST, "--record", str(rec)]) == 0
    capsys.readouterr()
    out = tmp_path / "v.html"
    out.write_text("precious")
    _bad(capsys, ["view", str(rec), "--out", str(out), "--trial", "5"], "trial 5")
    assert out.read_text() == "precious"
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".")]   # no temporary left behind


# ---------------------------------------------------------------- fuzzing
# derandomize: the CI run is reproducible; the fixed junk list below is also tried exhaustively per option.
_SETTINGS = settings(max_examples=60, deadline=None, derandomize=True,
                     suppress_health_check=[HealthCheck.function_scoped_fixture])
_JUNK = ["nan", "-inf", "1e309", "-0", "0x10", "1_000", "", " ", "1e-320", "9" * 50, "-1", "3.5", "\x00", "1e18",
         "-" + "9" * 40, "0", "1e-9"]
_junk = st.one_of(st.text(max_size=30), st.sampled_from(_JUNK))
_RUN_OPTIONS = ["--drag", "--distance", "--duration", "--dt", "--trials", "--seed", "--actuation-noise",
                "--sensor-noise", "--module-size", "--substeps", "--orientation", "--goal-motion", "--batch-size",
                "--record-stride", "--noise-model", "--noise-hold", "--threads"]


def _run_option_fails_cleanly(capsys, option, value):
    try:
        rc, out, err = _cli(capsys, ["run", *FAST, "--duration", "2", f"{option}={value}"])
    except SystemExit as e:         # argparse --help-like exits are not expected here
        pytest.fail(f"SystemExit {e.code}")
    assert "Traceback" not in err
    assert rc in (0, 2), (option, value, rc, err)
    if rc == 2:
        assert len(err.strip().splitlines()) == 1, (option, value, err)


def test_every_run_option_with_every_fixed_junk_value(capsys):
    for option in _RUN_OPTIONS:
        for value in _JUNK:
            _run_option_fails_cleanly(capsys, option, value)


@_SETTINGS
@given(option=st.sampled_from(_RUN_OPTIONS), value=_junk)
def test_fuzz_run_options(capsys, option, value):
    _run_option_fails_cleanly(capsys, option, value)


@_SETTINGS
@given(text=st.text(alphabet="cdbp0123456789()~!|&*+ \t=:#\n", max_size=80))
def test_fuzz_controller_text(text):
    from mhpsim.controllers import from_text
    try:
        from_text("dim: 2\n" + text, source="<fuzz>", name="fuzz")
    except MhpsimError:
        pass


@_SETTINGS
@given(text=st.text(alphabet="X.-\n# dim:23", max_size=120))
def test_fuzz_shape_text(text):
    from mhpsim.model.robot import parse_shape_text
    try:
        parse_shape_text(text)
    except MhpsimError:
        pass


@_SETTINGS
@given(spec=st.one_of(st.text(max_size=40),
                      st.builds(lambda k, a: f"{k}:{a}", st.sampled_from(["linear", "circle", "random-walk", "static",
                                                                          "waypoints"]), st.text(max_size=25))))
def test_fuzz_goal_motion(spec):
    from mhpsim.model.goal import parse
    try:
        parse(spec)
    except MhpsimError:
        pass


def test_python_api_errors_name_the_argument():
    import mhpsim
    from mhpsim.errors import ArgumentError
    r = mhpsim.box((3, 3, 3))
    for call, arg in [(lambda: mhpsim.run(r, "3d-2sp", trials=0), "trials"),
                      (lambda: mhpsim.run(r, "3d-2sp", seed=-1), "seed"),
                      (lambda: mhpsim.run("box", "3d-2sp"), "robot"),
                      (lambda: mhpsim.run(r, "2d-0sp"), "controller"),
                      (lambda: mhpsim.rollout(r, "3d-2sp", stride=0), "stride"),
                      (lambda: mhpsim.run(mhpsim.box((17, 17, 17)), "3d-2sp", trials=1, path="oracle"), "path"),
                      (lambda: mhpsim.run(mhpsim.box((10, 10, 10)), "3d-2sp", trials=6000, path="oracle"), "path"),
                      (lambda: mhpsim.box("3x3"), "size")]:
        with pytest.raises(ArgumentError) as e:
            call()
        assert e.value.argument == arg
    # the oracle's limit counts the trials that run: given orientations, ``trials`` is ignored
    one = mhpsim.run(r, "3d-2sp", mhpsim.Params(distance=8.0, duration=2.0), trials=10 ** 7,
                     orientations=[[1.0, 0.0, 0.0, 0.0]], path="oracle")
    assert len(one) == 1
    for bad in (dict(quasi_static="no"), dict(contact_noise=1), dict(drag=1e300), dict(goal_motion=5)):
        with pytest.raises(MhpsimError):
            mhpsim.Params(**bad)


# ---------------------------------------------------------------- run directories
TOML = """
name = "hostile"
controllers = ["3d-2sp", "3d-0sp"]
trials = {trials}
[base]
size = [3, 3, 3]
distance = 8.0
duration = 400.0
[grid]
drag = [10.0, 20.0, 40.0]
"""


def _study(tmp_path, trials=40):
    p = tmp_path / "s.toml"
    p.write_text(TOML.format(trials=trials))
    return p


def test_corrupt_chunk_is_recomputed_and_config_change_names_the_field(tmp_path, capsys):
    from mhpsim.studies.runner import load_results, load_toml, run_study
    study = load_toml(_study(tmp_path, 10))
    ref = run_study(study, tmp_path / "a", workers=1, quiet=True)
    chunk = sorted((tmp_path / "a" / "chunks").glob("*.parquet"))[0]
    chunk.write_bytes(chunk.read_bytes()[:50])                        # truncated by a full disk, say
    with pytest.raises(MhpsimError, match="corrupt"):
        load_results(tmp_path / "a")
    again = run_study(study, tmp_path / "a", workers=1, quiet=True)
    assert "corrupt" in capsys.readouterr().err
    import pandas as pd
    pd.testing.assert_frame_equal(ref, again)
    with pytest.raises(MhpsimError, match=r"study\.trials: 10 -> 11"):
        run_study(study.with_(trials=11), tmp_path / "a", workers=1, quiet=True)


def test_second_runner_on_a_directory_is_refused(tmp_path):
    from mhpsim.studies.runner import _Lock
    out = tmp_path / "d"
    out.mkdir()
    with _Lock(out):
        p = subprocess.run([sys.executable, "-m", "mhpsim", "study", "run", str(_study(tmp_path, 2)), "--out", str(out),
                            "--workers", "1", "--quiet"], capture_output=True, text=True)
    assert p.returncode == 2 and "in use by process" in p.stderr and len(p.stderr.strip().splitlines()) == 1
    (out / ".lock").write_text("999999999")                           # a stale lock (its process is gone)
    with _Lock(out):
        assert (out / ".lock").read_text() == str(os.getpid())


def _survivors(pgid: int) -> list[str]:
    ps = subprocess.run(["ps", "-eo", "pid,pgid,stat,cmd"], capture_output=True, text=True).stdout.splitlines()[1:]
    return [x for x in ps if x.split()[1] == str(pgid) and not x.split()[2].startswith("Z")]


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGKILL], ids=["ctrl-c", "sigkill"])
def test_interrupted_study_stops_fast_keeps_chunks_and_resumes_identically(tmp_path, sig):
    from mhpsim.studies.runner import load_toml, run_study
    toml = _study(tmp_path, 200)
    out = tmp_path / "run"
    p = subprocess.Popen([sys.executable, "-m", "mhpsim", "study", "run", str(toml), "--out", str(out), "--workers", "2",
                          "--quiet"], start_new_session=True, stderr=subprocess.PIPE, text=True)
    deadline = time.time() + 60
    while time.time() < deadline and len(list((out / "chunks").glob("*.parquet")) if (out / "chunks").exists() else []) < 3:
        time.sleep(0.2)
    assert p.poll() is None, "the study finished before it could be interrupted"
    done_before = {f.name for f in (out / "chunks").glob("*.parquet")}
    t0 = time.time()
    os.kill(p.pid, sig)
    p.wait(timeout=10)
    assert time.time() - t0 < 5.0          # seconds, not the minutes a hung pool would take (CI runs tests in parallel)
    time.sleep(2.0)
    assert _survivors(p.pid) == []
    done_after = {f.name for f in (out / "chunks").glob("*.parquet")}
    assert done_before <= done_after                                  # no finished chunk lost
    study = load_toml(toml)
    resumed = run_study(study, out, workers=1, quiet=True)
    fresh = run_study(study, tmp_path / "fresh", workers=1, quiet=True)
    import pandas as pd
    pd.testing.assert_frame_equal(resumed, fresh)


@pytest.mark.skipif(sys.platform != "linux", reason="address-space limit via setrlimit")
def test_memory_stays_bounded_under_an_address_space_limit(tmp_path):
    import resource

    def limit():
        resource.setrlimit(resource.RLIMIT_AS, (3 << 30, 3 << 30))
    for args in (["run", "--duration", "100000", "--record-stride", "1", "--record", str(tmp_path / "x.npz"),
                  "--trials", "100"],
                 ["run", "--size", "2000", "2000", "200"],
                 ["states", "3d-2sp", "--size", "1000", "1000", "1000"],
                 ["run", "--goal-motion", "waypoints:" + str([[20.0 + i, 0, 0] for i in range(5000)]).replace(" ", ""),
                  "--trials", "5000", "--duration", "1"]):
        r = subprocess.run([sys.executable, "-m", "mhpsim", *args], preexec_fn=limit, capture_output=True, text=True,
                           timeout=120)
        assert r.returncode == 2 and len(r.stderr.strip().splitlines()) == 1 and "Traceback" not in r.stderr, \
            (args[:3], r.stderr[-300:])
