import json
import os
import subprocess
import sys

import pytest

from mhpsim.cli import main

FAST = ["--size", "3", "3", "3", "--distance", "8", "--duration", "20", "--trials", "2"]


def run_cli(capsys, *argv):
    rc = main(list(argv))
    out, err = capsys.readouterr()
    return rc, out, err


@pytest.mark.parametrize("argv, bad", [
    (["--controller", "nope"], "nope"),
    (["--size", "0", "3", "3"], "'0'"),
    (["--size", "3", "3", "3", "3"], "3 3 3 3"),
    (["--size", "3"], "3"),
    (["--size", "x", "3", "3"], "'x'"),
    (["--size", "3", "3"], "--size 3 3"),                 # 2D size for the default 3D controller
    (["--module-size", "-1"], "'-1'"),
    (["--module-size", "0"], "'0'"),
    (["--module-size", "nan"], "'nan'"),
    (["--drag", "-1"], "'-1'"),
    (["--drag", "inf"], "'inf'"),
    (["--drag", "abc"], "'abc'"),
    (["--distance", "5"], "5"),
    (["--distance", "-3"], "'-3'"),
    (["--distance", "nan"], "'nan'"),
    (["--duration", "0"], "'0'"),
    (["--duration", "nan"], "'nan'"),
    (["--dt", "0"], "'0'"),
    (["--dt", "-0.1"], "'-0.1'"),
    (["--dt", "inf"], "'inf'"),
    (["--dt", "50", "--duration", "10"], "50"),
    (["--trials", "0"], "'0'"),
    (["--trials", "2.5"], "'2.5'"),
    (["--seed", "-1"], "'-1'"),
    (["--seed", "x"], "'x'"),
    (["--actuation-noise", "1.5"], "'1.5'"),
    (["--actuation-noise", "-0.1"], "'-0.1'"),
    (["--actuation-noise", "nan"], "'nan'"),
    (["--sensor-noise", "2"], "'2'"),
    (["--sensor-noise", "nan"], "'nan'"),
    (["--orientation=1,2"], "'1,2'"),
    (["--orientation=0,0,0,0"], "'0,0,0,0'"),
    (["--orientation=nan,0,0,0"], "'nan,0,0,0'"),
    (["--orientation=a,b,c,d"], "'a,b,c,d'"),
    (["--controller", "2d-1sp", "--orientation=1,0,0,0"], "1,0,0,0"),
    (["--orientation=0.5"], "0.5"),                       # a heading for a 3D robot
    (["--substeps", "-1"], "'-1'"),
    (["--batch-size", "0"], "'0'"),
    (["--shape", "/no/such/shape.txt"], "/no/such/shape.txt"),
    (["--bogus"], "--bogus"),
    (["--path", "fast"], "'fast'"),
    (["--path", "oracle", "--record", "never-written.npz"], "--record needs --path engine"),
    (["--path", "aggregated"], "'aggregated'"),
])
def test_bad_input_exits_2_with_one_line(capsys, argv, bad):
    rc, out, err = run_cli(capsys, "run", *argv)
    assert rc == 2
    assert out == ""
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("mhpsim: error:")
    assert bad in lines[0]
    assert "Traceback" not in err


def test_malformed_controller_file(capsys, tmp_path):
    p = tmp_path / "broken.ctl"
    p.write_text("dim: 3\np1 = ~c1 &\n")
    rc, out, err = run_cli(capsys, "run", "--controller", str(p), *FAST)
    assert rc == 2 and f"{p}:2:" in err and len(err.strip().splitlines()) == 1


def test_bad_shape_file(capsys, tmp_path):
    p = tmp_path / "apart.txt"
    p.write_text("X.X\n")
    rc, out, err = run_cli(capsys, "run", "--controller", "2d-0sp", "--shape", str(p), "--distance", "9")
    assert rc == 2 and "disconnected" in err


def test_json_lines(capsys):
    rc, out, err = run_cli(capsys, "run", *FAST, "--json", "--orientation=-0.5,0.5,0.5,0.5",
                           "--orientation=0,0,0,1")
    assert rc == 0
    rows = [json.loads(line) for line in out.strip().splitlines()]
    assert len(rows) == 2
    need = {"trial", "seed", "q0", "success", "reached", "time", "contact_faces", "contact_region",
            "pump_seconds", "final_distance"}
    assert all(need <= set(r) for r in rows)
    assert rows[0]["q0"] == [-0.5, 0.5, 0.5, 0.5]


def test_summary_and_controllers(capsys, tmp_path):
    rc, out, _ = run_cli(capsys, "run", *FAST)
    assert rc == 0 and "Wilson" in out and "success" in out and "median" in out
    rc, out, _ = run_cli(capsys, "controllers", "list")
    assert rc == 0 and all(n in out for n in ["2d-0sp", "2d-1sp", "2d-2sp", "3d-0sp", "3d-2sp"])
    rc, out, _ = run_cli(capsys, "controllers", "show", "3d-2sp")
    assert rc == 0 and "b2 = d5 | d6" in out and "of 16384 inputs" in out
    shape = tmp_path / "u.txt"
    shape.write_text("X.X\nX.X\nXXX\n")
    rc, out, _ = run_cli(capsys, "run", "--controller", "2d-0sp", "--shape", str(shape), "--distance", "9",
                         "--duration", "10", "--trials", "1")
    assert rc == 0 and "2D shape" in out
    rc, out, _ = run_cli(capsys, "run", "--controller", "2d-1sp", "--size", "4", "3", "--distance", "9",
                         "--duration", "10", "--orientation=-1.5", "--json")
    assert rc == 0 and json.loads(out)["dim"] == 2


def test_installed_command_exit_status():
    exe = [sys.executable, "-m", "mhpsim.cli"]
    bad = subprocess.run(exe + ["run", "--drag", "-1"], capture_output=True, text=True)
    assert bad.returncode == 2 and bad.stdout == "" and len(bad.stderr.strip().splitlines()) == 1
    ok = subprocess.run(exe + ["run", *FAST, "--json"], capture_output=True, text=True)
    assert ok.returncode == 0 and len(ok.stdout.strip().splitlines()) == 2


@pytest.mark.parametrize("name", ["3d-5sp", "centralized"])
def test_new_controllers_take_every_run_option(capsys, name):
    argv = ["run", "--controller", name, "--size", "3", "3", "3", "--module-size", "0.8", "--drag", "25",
            "--distance", "8", "--duration", "20", "--dt", "0.1", "--seed", "3", "--actuation-noise", "0.1",
            "--sensor-noise", "0.05", "--orientation=0.5,-0.5,0.5,-0.5", "--orientation=0,0,0,1", "--json"]
    rc, out, err = run_cli(capsys, *argv)
    assert rc == 0
    rows = [json.loads(x) for x in out.strip().splitlines()]
    assert len(rows) == 2 and rows[0]["controller"] == name and rows[0]["seed"] == 3
    assert rows[0]["actuation_noise"] == 0.1 and rows[0]["module_size"] == 0.8
    assert ("has no sensors" in err) == (name == "centralized")


def test_unwritable_output_is_a_clean_error(capsys):
    rc = main(["study", "run", "drag", "--trials", "1", "--out", "/proc/forbidden/run"])
    err = capsys.readouterr().err
    assert rc == 2 and err.startswith("mhpsim: error:") and "Traceback" not in err


@pytest.mark.parametrize("argv, bad", [(["--jobs", "0"], "'0'"), (["--jobs", "x"], "'x'"),
                                       (["--mode", "nope"], "'nope'")])
def test_compile_refuses_bad_input_with_one_line(capsys, argv, bad):
    rc, out, err = run_cli(capsys, "compile", *argv)
    assert rc == 2 and bad in err and len(err.strip().splitlines()) == 1 and "Traceback" not in err


def test_compile_loads_or_compiles_a_mode(capsys):
    from mhpsim.engine.warm import compile_all
    from mhpsim.errors import MhpsimError
    times = compile_all(jobs=1, modes=["table"], quiet=True)     # a process of its own (spawned)
    assert list(times) == ["table"] and times["table"] >= 0.0
    with pytest.raises(MhpsimError, match="jobs"):
        compile_all(jobs=True)
    with pytest.raises(MhpsimError, match="'tab'"):
        compile_all(jobs=1, modes="tab")
    assert compile_all(jobs=1, modes=[]) == {}
    rc, out, err = run_cli(capsys, "compile", "--jobs", "1", "--mode", "table_moving")
    assert rc == 0 and "1 kernel modes" in out and "table_moving" in err


def test_cold_kernels_reads_the_cache_and_a_cold_reproduction_compiles_first(tmp_path, monkeypatch):
    """``warm.cold_kernels`` names the trial kernels with nothing cached (an empty cache directory,
    in a subprocess: nothing is compiled to find out) and none once the cache is filled (this
    session's, filled by the controller before the workers or by earlier tests); ``reproduce``
    compiles every mode it runs first when one is cold and it has two or more workers, else not."""
    import subprocess
    from mhpsim.engine import warm
    from mhpsim.studies import report
    env = dict(os.environ, NUMBA_CACHE_DIR=str(tmp_path / "empty"))
    out = subprocess.run([sys.executable, "-c", "from mhpsim.engine import warm; print(warm.cold_kernels())"],
                         env=env, capture_output=True, text=True, timeout=120)
    assert out.stdout.strip() == "['run_boolean', 'run_stateful', 'run_central']", out.stderr
    warm.compile_all(jobs=1, modes=["boolean", "stateful", "central"], quiet=True)
    assert warm.cold_kernels() == []
    calls = []
    monkeypatch.setattr(warm, "compile_all", lambda **kw: calls.append(kw))
    monkeypatch.setattr(warm, "cold_kernels", lambda: ["run_boolean"])
    report._compile_if_cold(2, True)
    assert calls == [{"jobs": 2, "modes": list(warm.REPRODUCE_MODES), "quiet": True}]
    assert "envs" not in warm.REPRODUCE_MODES and "boolean" in warm.REPRODUCE_MODES
    report._compile_if_cold(1, True)                  # one worker: nothing compiles twice
    monkeypatch.setattr(warm, "cold_kernels", lambda: [])
    report._compile_if_cold(2, True)
    assert len(calls) == 1
