import json
import os
import signal
import subprocess
import sys
import time

import numpy as np
import pandas as pd
import pytest

from mhpsim.cli import main
from mhpsim.errors import MhpsimError
from mhpsim.studies.runner import builtin, chunks, load_toml, run_study

TOML = """
name = "small"
controllers = ["3d-2sp", "3d-0sp"]
trials = 12
seed = 4
[base]
size = [3, 3, 3]
distance = 8.0
duration = 60.0
[grid]
drag = [10.0, 20.0]
actuation_noise = [0.0, 0.1]
"""


@pytest.fixture()
def study(tmp_path):
    p = tmp_path / "small.toml"
    p.write_text(TOML)
    return load_toml(p)


def test_toml_grid_and_validation(tmp_path, study):
    assert len(study.settings) == 4 and study.controllers == ("3d-2sp", "3d-0sp")
    assert {s["label"] for s in study.settings} == {"actuation_noise=0, drag=10", "actuation_noise=0, drag=20",
                                                   "actuation_noise=0.1, drag=10", "actuation_noise=0.1, drag=20"}
    bad = tmp_path / "bad.toml"
    bad.write_text(TOML.replace("drag = [10.0, 20.0]", "dragg = [1.0]"))
    with pytest.raises(MhpsimError, match="dragg"):
        load_toml(bad)
    bad.write_text(TOML.replace("drag = [10.0, 20.0]", "drag = [-1.0]"))
    with pytest.raises(MhpsimError, match="drag"):
        load_toml(bad)
    bad.write_text("name = ")
    with pytest.raises(MhpsimError, match="TOML"):
        load_toml(bad)


def test_builtin_studies_match_spec():
    assert [round(s["drag"], 6) for s in builtin("drag").settings][:2] == [1.2, 1.44]
    assert len(builtin("drag").settings) == 30
    assert [s["distance"] for s in builtin("distance").settings] == [25.5, 85.5, 325.5]
    assert [s["size"][0] for s in builtin("resolution").settings] == [2, 3, 4, 5, 8, 10, 16, 20, 32, 40, 50, 64]
    assert len(builtin("actuation-noise").settings) == 21
    assert [s["sensor_noise"] for s in builtin("sensor-noise").settings][:5] == [0.0, 0.001, 0.01, 0.05, 0.1]
    assert "centralized" not in builtin("sensor-noise").controllers


def test_parallel_and_serial_tables_equal_and_rerun_is_a_noop(tmp_path, study):
    a = run_study(study, tmp_path / "a", workers=1, quiet=True, chunk_size=5)
    b = run_study(study, tmp_path / "b", workers=2, quiet=True, chunk_size=5)
    pd.testing.assert_frame_equal(a, b)
    assert len(a) == 4 * 2 * 12 and not a.duplicated(["setting", "controller", "trial"]).any()
    before = {p.name: p.stat().st_mtime_ns for p in (tmp_path / "a" / "chunks").iterdir()}
    again = run_study(study, tmp_path / "a", workers=1, quiet=True, chunk_size=5)
    pd.testing.assert_frame_equal(a, again)
    assert before == {p.name: p.stat().st_mtime_ns for p in (tmp_path / "a" / "chunks").iterdir()}
    manifest = json.loads((tmp_path / "a" / "manifest.json").read_text())
    assert manifest["complete"] and len(manifest["runs"]) == 2 and manifest["config"]["study"]["seed"] == 4


def test_changed_configuration_is_refused(tmp_path, study):
    run_study(study, tmp_path / "r", workers=1, quiet=True)
    with pytest.raises(MhpsimError, match="different configuration"):
        run_study(study.with_(trials=13), tmp_path / "r", workers=1, quiet=True)


def test_sigkill_then_resume_equals_uninterrupted(tmp_path, study):
    toml = tmp_path / "small.toml"
    cmd = [sys.executable, "-m", "mhpsim.cli", "study", "run", str(toml), "--out", str(tmp_path / "k"), "--workers", "1",
           "--quiet"]
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    chunk_dir = tmp_path / "k" / "chunks"
    deadline = time.time() + 120
    while time.time() < deadline:
        if chunk_dir.exists() and len(list(chunk_dir.glob("*.parquet"))) >= 3:
            break
        time.sleep(0.05)
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    n_done = len(list(chunk_dir.glob("*.parquet")))
    assert 3 <= n_done < len(chunks(study))               # really interrupted mid-way
    rc = subprocess.run(cmd).returncode
    assert rc == 0
    resumed = pd.read_parquet(tmp_path / "k" / "results.parquet")
    clean = run_study(study, tmp_path / "clean", workers=1, quiet=True)
    pd.testing.assert_frame_equal(resumed, clean)
    assert not list(chunk_dir.glob(".*tmp"))                   # no half-written file left behind


def test_forked_workers_of_the_command_give_the_serial_table(tmp_path, study):
    """The ``mhpsim`` command, a process without other threads, starts its workers by fork
    (runner._start_method): the same table as one process; a process with a thread spawns them."""
    import threading
    from mhpsim.studies import runner
    cmd = [sys.executable, "-m", "mhpsim", "study", "run", str(tmp_path / "small.toml"), "--out",
           str(tmp_path / "f"), "--workers", "2", "--quiet"]
    assert subprocess.run(cmd).returncode == 0
    clean = run_study(study, tmp_path / "clean", workers=1, quiet=True)
    pd.testing.assert_frame_equal(pd.read_parquet(tmp_path / "f" / "results.parquet"), clean)
    stop = threading.Event()
    t = threading.Thread(target=stop.wait)
    t.start()
    try:
        assert runner._start_method() == "spawn"
    finally:
        stop.set()
        t.join()
    if sys.platform.startswith("linux") and threading.active_count() == 1:
        assert runner._start_method() == "fork"


def test_dask_local_cluster_equals_single_process(tmp_path, study):
    pytest.importorskip("distributed")
    a = run_study(study, tmp_path / "serial", workers=1, quiet=True)
    b = run_study(study, tmp_path / "dask", dask_local=2, quiet=True)
    pd.testing.assert_frame_equal(a, b)


def test_cli_study_commands(tmp_path, capsys):
    p = tmp_path / "small.toml"
    p.write_text(TOML.replace("trials = 12", "trials = 4"))
    out = tmp_path / "run"
    assert main(["study", "run", str(p), "--out", str(out), "--workers", "1", "--quiet"]) == 0
    assert (out / "fig-small.png").stat().st_size > 10000 and (out / "fig-small.svg").exists()
    (out / "fig-small.png").unlink()
    assert main(["study", "plot", str(out)]) == 0 and (out / "fig-small.png").exists()
    csv = tmp_path / "s.csv"
    assert main(["results", "summary", str(out), "--csv", str(csv)]) == 0
    text = capsys.readouterr().out
    assert "drag=10" in text and len(pd.read_csv(csv)) == 8
    assert main(["study", "list"]) == 0 and "resolution" in capsys.readouterr().out
    assert main(["results", "summary", str(tmp_path / "nothing")]) == 2
    assert main(["study", "run", "nonsense", "--out", str(tmp_path / "x")]) == 2


def test_pruned_run_directory_reads_its_combined_table(tmp_path, study):
    import shutil
    from mhpsim.studies.runner import load_results
    df = run_study(study, tmp_path / "p", workers=1, quiet=True)
    shutil.rmtree(tmp_path / "p" / "chunks")
    pd.testing.assert_frame_equal(load_results(tmp_path / "p"), df)
    (tmp_path / "p" / "results.parquet").unlink()
    with pytest.raises(MhpsimError, match="holds no results"):
        load_results(tmp_path / "p")


def test_changed_controller_definition_is_refused_on_resume(tmp_path):
    """A run directory records a digest of each controller's definition: resuming after the
    equations changed is refused (naming the controller); a comment-only edit is not a change."""
    ctl = tmp_path / "mine.ctl"
    text = "name: mine\ndim: 3\np1 = ~c1 d3\n" + "".join(f"p{i} = ~c{i}\n" for i in range(2, 7))
    ctl.write_text(text)
    toml = tmp_path / "s.toml"
    toml.write_text(TOML.replace('controllers = ["3d-2sp", "3d-0sp"]', f'controllers = ["{ctl}"]')
                    .replace("trials = 12", "trials = 2"))
    st = load_toml(toml)
    run_study(st, tmp_path / "r", workers=1, quiet=True)
    manifest = json.loads((tmp_path / "r" / "manifest.json").read_text())
    assert set(manifest["controllers"]) == {str(ctl)}
    ctl.write_text("# a comment\n" + text)
    run_study(st, tmp_path / "r", workers=1, quiet=True)                 # same equations: resumes
    ctl.write_text(text.replace("~c1 d3", "~c1 d4"))
    with pytest.raises(MhpsimError, match="another definition of controller"):
        run_study(st, tmp_path / "r", workers=1, quiet=True)
    manifest["controllers"] = 5                                            # a hostile manifest
    (tmp_path / "r" / "manifest.json").write_text(json.dumps(manifest))
    with pytest.raises(MhpsimError, match="not a valid manifest"):
        run_study(st, tmp_path / "r", workers=1, quiet=True)


def test_results_equal_the_concatenated_chunk_frames(tmp_path):
    """load_results reads the chunks as one Arrow table: the same frame as concatenating each
    chunk's own DataFrame (its former definition), also where a column is all missing in some
    chunks (``contact_region`` of chunks where no trial reached the goal) and not in others: an
    object column whose missing values are None (the concatenation mixed None and NaN)."""
    import pyarrow.parquet as pq
    from mhpsim.studies.runner import load_results
    p = tmp_path / "mixed.toml"
    p.write_text(TOML.replace("drag = [10.0, 20.0]", "duration = [5.0, 60.0]"))      # 5 s: nothing reached
    study = load_toml(p)
    df = run_study(study, tmp_path / "r", workers=1, quiet=True)
    files = sorted((tmp_path / "r" / "chunks").glob("*.parquet"))
    frames = [pq.read_table(f).to_pandas() for f in files]
    assert any(f["contact_region"].isna().all() for f in frames) and any(f["contact_region"].notna().any() for f in frames)
    ref = pd.concat(frames, ignore_index=True)
    order = {c: i for i, c in enumerate(study.controllers)}
    ref = ref.assign(_c=ref["controller"].map(order)).sort_values(["setting", "_c", "trial"], kind="stable")
    ref = ref.drop(columns="_c").reset_index(drop=True)
    ref["contact_region"] = ref["contact_region"].where(ref["contact_region"].notna(), None)   # NaN or None: None
    got = load_results(tmp_path / "r")
    pd.testing.assert_frame_equal(got, ref)
    pd.testing.assert_frame_equal(got, df)


SHARED = """
name = "shared"
controllers = ["3d-0sp", "3d-robust"]
trials = 6
seed = 2
[base]
size = [3, 3, 3]
distance = 8.0
duration = 40.0
[[settings]]
label = "a"
[[settings]]
label = "b (flip, no noise)"
noise_model = "flip"
[[settings]]
label = "c (actuation 0.2)"
actuation_noise = 0.2
[[settings]]
label = "d (burst, no noise)"
noise_model = "burst"
noise_hold = 0.5
"""


def _computed(study, chunk_size):
    """Every chunk run on the engine (run_chunk), in the runner's row order: the reference for copies."""
    from mhpsim.studies.runner import rows_frame, run_chunk
    rows = [r for c in chunks(study, chunk_size) for r in run_chunk(study.as_dict(), (c.setting, c.controller, c.first, c.n))]
    df = rows_frame(rows)
    order = {c: i for i, c in enumerate(study.controllers)}
    df = df.assign(_c=df["controller"].map(order)).sort_values(["setting", "_c", "trial"], kind="stable")
    df = df.drop(columns="_c").reset_index(drop=True)
    df["contact_region"] = df["contact_region"].where(df["contact_region"].notna(), None)
    return df


def test_noise_model_without_noise_changes_no_trial():
    """trial_key leaves the noise model out when no noise is on: every model gives the same trials then
    (Boolean, stateful and centralized controllers, a box and a shape)."""
    import mhpsim
    engine_cols = ["success", "reached", "time", "pump_seconds", "final_distance", "contact_faces", "q0"]
    for robot in (mhpsim.box((3, 3, 3)), mhpsim.shape("cup")):
        for ctl in ("3d-0sp", "3d-robust", "centralized"):
            ref = None
            for model, hold in (("replace", 0.0), ("flip", 0.0), ("held", 0.0), ("burst", 0.5), ("burst", 30.0)):
                p = mhpsim.Params(distance=8.0, duration=60.0, noise_model=model, noise_hold=hold)
                df = mhpsim.run(robot, ctl, p, trials=4, seed=3)[engine_cols]
                if ref is None:
                    ref = df
                pd.testing.assert_frame_equal(df, ref)


def test_shared_trials_are_computed_once_and_copied_exactly(tmp_path, monkeypatch):
    """Chunks with the same trials (settings a, b, d: no noise, so the noise model does not count) are
    run once and copied with their own labels and parameters; the table equals running every chunk,
    in one study and across the studies of one run (a shared TrialStore, as reproduce uses)."""
    from mhpsim.studies import runner
    p = tmp_path / "shared.toml"
    p.write_text(SHARED)
    study = load_toml(p)
    ran = []
    real = runner.run_chunk
    monkeypatch.setattr(runner, "run_chunk", lambda sd, c, threads=None: ran.append(c) or real(sd, c, threads))
    df = run_study(study, tmp_path / "one", workers=1, quiet=True, chunk_size=3)
    assert len(ran) == 2 * 2 * 2              # settings a and c, two controllers, two chunks each
    ref = _computed(study, 3)
    pd.testing.assert_frame_equal(df, ref)
    assert set(df[df.setting == 1]["noise_model"]) == {"flip"} and set(df[df.setting == 3]["noise_hold"]) == {0.5}
    # two studies of one run: the second computes nothing it shares with the first
    other = study.with_(name="shared-2", settings=study.settings[2:])
    store = runner.TrialStore()
    for st in (study, other):
        store.expect(runner.trial_key(st, c) for c in chunks(st, 3))
    ran.clear()
    a = run_study(study, tmp_path / "a", workers=1, quiet=True, chunk_size=3, store=store)
    b = run_study(other, tmp_path / "b", workers=1, quiet=True, chunk_size=3, store=store)
    assert len(ran) == 8 and not store.rows
    pd.testing.assert_frame_equal(a, ref)
    ran.clear()
    pd.testing.assert_frame_equal(b, _computed(other, 3))
    assert set(b["study"]) == {"shared-2"} and list(b["label"].unique()) == ["c (actuation 0.2)", "d (burst, no noise)"]
    # worker processes, and a resumed run whose chunks' sources are on disk only: the same table
    monkeypatch.setattr(runner, "run_chunk", real)        # (workers import it by name)
    pd.testing.assert_frame_equal(run_study(study, tmp_path / "two", workers=2, quiet=True, chunk_size=3), ref)
    for key in ("s001-3d-0sp-t00000", "s000-3d-robust-t00003"):   # a copy and a computed chunk
        (tmp_path / "two" / "chunks" / f"{key}.parquet").unlink()
    pd.testing.assert_frame_equal(run_study(study, tmp_path / "two", workers=1, quiet=True, chunk_size=3), ref)


def test_a_store_that_expected_nothing_still_gives_every_chunk(tmp_path):
    """A TrialStore passed without ``expect`` keeps no rows: the chunks it cannot copy are run."""
    from mhpsim.studies import runner
    p = tmp_path / "shared.toml"
    p.write_text(SHARED)
    study = load_toml(p)
    df = run_study(study, tmp_path / "r", workers=1, quiet=True, chunk_size=3, store=runner.TrialStore())
    pd.testing.assert_frame_equal(df, _computed(study, 3))
    with pytest.raises(MhpsimError, match="store must be a runner.TrialStore"):
        run_study(study, tmp_path / "bad", store={"rows": {}})
    assert not (tmp_path / "bad").exists()                 # refused before the directory is made


def test_chunk_files_are_the_bytes_pandas_writes(tmp_path):
    """A chunk is written through Arrow directly (runner._write_chunk): the same bytes as pandas'
    ``to_parquet(index=False)`` of the chunk's frame, and the table it returns is the file's."""
    import pyarrow.parquet as pq
    from mhpsim.studies.runner import Chunk, _write_chunk, rows_frame, run_chunk
    p = tmp_path / "mixed.toml"
    p.write_text(TOML.replace("drag = [10.0, 20.0]", "duration = [5.0, 60.0]"))
    sd = load_toml(p).as_dict()
    (tmp_path / "chunks").mkdir()
    for setting in (0, 1):                       # 5 s: no trial reaches the goal (a column all missing)
        rows = run_chunk(sd, (setting, "3d-2sp", 0, 3))
        ch = Chunk(setting, "3d-2sp", 0, 3)
        table = _write_chunk(tmp_path, ch, rows)
        rows_frame(rows).to_parquet(tmp_path / "ref.parquet", index=False)
        got = (tmp_path / "chunks" / f"{ch.key}.parquet").read_bytes()
        assert got == (tmp_path / "ref.parquet").read_bytes()
        assert table.equals(pq.read_table(tmp_path / "chunks" / f"{ch.key}.parquet"))
        assert table.schema.metadata == pq.read_table(tmp_path / "chunks" / f"{ch.key}.parquet").schema.metadata
    # the second chunk of the same kinds of rows is built from the first one's schema: still pandas' bytes
    rows = run_chunk(sd, (1, "3d-2sp", 3, 6))
    assert runner_kinds(rows) in runner_schemas()
    _write_chunk(tmp_path, Chunk(1, "3d-2sp", 3, 6), rows)
    rows_frame(rows).to_parquet(tmp_path / "ref.parquet", index=False)
    assert (tmp_path / "chunks" / f"{Chunk(1, '3d-2sp', 3, 6).key}.parquet").read_bytes() == (tmp_path / "ref.parquet").read_bytes()


def runner_kinds(rows):
    from mhpsim.studies.runner import _row_kinds
    return _row_kinds(rows)


def runner_schemas():
    from mhpsim.studies.runner import _CHUNK_SCHEMAS
    return _CHUNK_SCHEMAS


COLUMN_VALUES = [
    [1.5, float("nan"), 2.0],                      # a float column with NaN (missing, as pandas makes it)
    [1.5, None, 2.0],                              # ... with None
    [1, 2, 3],                                     # integers
    [1, None, 3],                                  # integers with a gap (pandas: float64)
    [True, False, True],
    [True, None, False],                           # booleans with a gap (pandas: object)
    ["a", None, "c"],                              # strings with a gap
    [None, None, None],                            # entirely missing
    [[1.0, float("nan")], [], None],               # lists, with NaN inside and a missing list
    [[1, 2], [3], [4]],                            # lists of integers
    [[1.5, 2.0], [3.0], [4.0]],                    # lists of floats
    [np.float64(2.0), np.float64("nan"), np.float64(1.0)],   # NumPy scalars
    [np.array([1, 2]), np.array([3]), None],       # arrays (pandas: lists)
    [1, 2.5, 3],                                   # integers and floats mixed
]


def test_chunk_tables_from_a_remembered_schema_are_pandas_bytes():
    """:func:`runner.chunk_table` reuses the schema pandas gave earlier rows of the same kinds:
    for every ordered pair of the kinds of column a trial row can have, the tables of the first
    rows and of the second (built from a remembered schema where their kinds are equal, from
    pandas where they differ) are pandas' own, byte for byte once written."""
    import io
    import pyarrow as pa
    import pyarrow.parquet as pq
    from mhpsim.studies.runner import _CHUNK_SCHEMAS, chunk_table, rows_frame

    def rows_of(vals, k):
        return [{"time": float(i + k), "x": v, "contact_region": None, "label": f"s{k}"} for i, v in enumerate(vals)]

    def written(table):
        b = io.BytesIO()
        pq.write_table(table, b, compression="snappy")
        return b.getvalue()

    reused = 0
    for a in COLUMN_VALUES:
        for b in COLUMN_VALUES:
            _CHUNK_SCHEMAS.clear()
            for rows in (rows_of(a, 0), rows_of(b[::-1], 7)):
                n = len(_CHUNK_SCHEMAS)
                got = written(chunk_table(rows))
                reused += len(_CHUNK_SCHEMAS) == n
                assert got == written(pa.Table.from_pandas(rows_frame(rows), preserve_index=False)), (a, b)
    assert reused >= len(COLUMN_VALUES)          # each list with itself (reversed) at least


def _summary_by_pandas(df):
    """The summary table as plain pandas selections, one per group (the reference)."""
    from mhpsim.engine.trials import wilson
    rows = []
    for (i, label, ctl), g in df.groupby(["setting", "label", "controller"], sort=False):
        n, k = len(g), int(g["success"].sum())
        lo, hi = wilson(k, n)
        t = g.loc[g["success"], "time"]
        rows.append({"setting": int(i), "label": label, "controller": ctl, "trials": n, "success": k,
                     "success_rate": k / n, "ci_low": lo, "ci_high": hi, "reached": int(g["reached"].sum()),
                     "median_time": float(t.median()) if len(t) else float("nan"),
                     "mean_pump_seconds": float(g["pump_seconds"].mean())})
    return pd.DataFrame(rows).sort_values(["setting"], kind="stable").reset_index(drop=True)


def test_summary_table_equals_pandas_selections():
    """The one-grouping summary table (figures and report) against a pandas selection per group, on
    trials in shuffled order with ties, even and odd group sizes, failures, NaN times and pump
    times, a group with no success and a row with no label (in no group): equal to the bit."""
    from mhpsim.studies.figures import success_times, summary_table
    rng = np.random.default_rng(5)
    n = 400
    setting = rng.integers(0, 7, n)
    success = rng.random(n) < 0.6
    success[setting == 3] = False
    time = np.round(rng.random(n) * 100, 1)
    time[~success & (rng.random(n) < 0.5)] = np.nan
    pump = rng.random(n) * 1e3
    pump[rng.random(n) < 0.05] = np.nan
    label = np.array([f"L{s}" for s in setting], dtype=object)
    label[17] = None
    df = pd.DataFrame({"setting": setting, "label": label, "controller": rng.choice(["a", "bb", "c"], n),
                       "success": success, "reached": success | (rng.random(n) < 0.2), "time": time,
                       "pump_seconds": pump})
    got, want = summary_table(df), _summary_by_pandas(df)
    pd.testing.assert_frame_equal(got, want, check_exact=True)
    times = success_times(df)
    for (c, i), t in times.items():
        sel = df[(df["setting"] == i) & (df["controller"] == c) & df["success"]]["time"].to_numpy()
        assert np.array_equal(t, sel, equal_nan=True)
    assert sum(len(t) for t in times.values()) == int(success.sum())
