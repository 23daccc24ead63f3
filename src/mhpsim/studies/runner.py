"""Studies: grids of settings x controllers x trials, run into a resumable directory.

A :class:`Study` is data: a list of settings (each a label plus overrides of the
defaults: ``size``, ``module_size`` and any :class:`mhpsim.params.Params` field), the
controllers to run, the trials per setting and the base seed.  The paper's five
studies are built in (:func:`builtin`); users declare their own in TOML
(:func:`load_toml`, format in docs/studies.md).

Running a study (:func:`run_study`) splits it into chunks (setting, controller, a
range of trial indices).  Every chunk is a pure function of the study and its
coordinates (a trial's randomness depends only on (seed, trial index)), so chunks can
run in any order, in worker processes or on a Dask cluster, and the table is the same.
Each finished chunk is written atomically (temporary file, then rename) as Parquet
under ``DIR/chunks/``; running the same command again skips finished chunks.  The
manifest ``DIR/manifest.json`` holds the full configuration; a different
configuration under an existing directory is refused.
"""
from __future__ import annotations

import functools
import hashlib
import itertools
import json
import os
import sys
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path

from mhpsim import __version__
from mhpsim.errors import MhpsimError
from mhpsim.memo import remember
from mhpsim.model.goal import terminal_speed
from mhpsim.studies.catalog import CONTROLLERS, DEFAULTS, STUDIES, goal_speed, resolve, settings as paper_settings

PARAM_KEYS = {"drag", "distance", "duration", "dt", "actuation_noise", "sensor_noise", "contact_noise",
              "goal_radius", "substeps", "quasi_static", "goal_motion", "noise_model", "noise_hold"}
SETTING_KEYS = PARAM_KEYS | {"size", "module_size", "label", "shape", "controllers"}
CHUNK = 25
#: Most trials per setting and controller, and most settings, of one study (docs/studies.md).
MAX_STUDY_TRIALS = 10_000_000
MAX_SETTINGS = 10_000


@dataclass(frozen=True)
class Study:
    name: str
    settings: tuple
    controllers: tuple
    trials: int = 100
    seed: int = 0
    title: str = ""
    axis: str = ""            # the varied quantity, for figures ("" = categorical labels)
    axis_label: str = ""
    log_axis: bool = False
    skip: dict = field(default_factory=dict)   # controller -> reason it is not run

    def as_dict(self) -> dict:
        d = asdict(self)
        d["settings"] = [dict(s) for s in self.settings]
        d["controllers"] = list(self.controllers)
        return d

    @classmethod
    def from_dict(cls, d: dict) -> "Study":
        d = dict(d)
        d["settings"] = tuple(d["settings"])
        d["controllers"] = tuple(d["controllers"])
        return cls(**d)

    def with_(self, **kw) -> "Study":
        d = self.as_dict()
        d.update(kw)
        return Study.from_dict(d)


_AXES = {
    "drag": ("drag", "drag coefficient $c_d$", True),
    "distance": ("distance", "initial goal distance (cm)", False),
    "resolution": ("modules_per_side", "modules per side (robot 10 cm; module size 10/k cm)", True),
    "actuation-noise": ("actuation_noise", "actuation noise P", False),
    "sensor-noise": ("sensor_noise", "sensor noise P", False),
    "moving-goal": ("", "goal motion", False),
    "shapes": ("", "shape", False),
    "robust-noise": ("", "noise level and model", False),
    "synthesized": ("", "setting (the drag study to c_d = 1.2^26, the distance study)", False),
}
_TITLES = {
    "drag": "Impact of drag (paper Fig. 4)",
    "distance": "Impact of goal distance (paper Fig. 5)",
    "resolution": "Impact of modular resolution (paper Fig. 6)",
    "actuation-noise": "Impact of actuation noise (paper Fig. 7)",
    "sensor-noise": "Impact of sensor noise (paper Fig. 8)",
    "moving-goal": "Moving goals: linear, circular, a waypoint course (beyond the paper)",
    "shapes": "Non-convex robots: the shape library and 20 random polycubes (beyond the paper)",
    "robust-noise": "Controllers with memory and quorum lines under sensor and actuation noise (beyond the paper)",
    "synthesized": "The synthesized 3D-synth on the paper's drag and distance settings (beyond the paper)",
}


def _controllers(name: str) -> tuple:
    from mhpsim import controllers as registry
    if name == "moving-goal":        # every registered 3D controller
        return tuple(n for n in registry.all_names() if registry.get(n).dim == 3)
    if name == "shapes":             # every registered controller and 3D-nonconvex; each setting picks its dimension's
        from mhpsim.studies.catalog import SHAPES_CONTROLLERS
        return SHAPES_CONTROLLERS()
    if name == "robust-noise":
        from mhpsim.studies.catalog import ROBUST_CONTROLLERS
        return ROBUST_CONTROLLERS
    if name == "synthesized":
        from mhpsim.studies.catalog import SYNTH_CONTROLLERS
        return SYNTH_CONTROLLERS
    return CONTROLLERS


def builtin(name: str, trials: int = 100, seed: int = 0) -> Study:
    """A built-in study: the paper's five, then ours (docs/studies.md)."""
    if name not in STUDIES:
        raise MhpsimError(f"unknown study {name!r} (built in: {', '.join(STUDIES)}, or a .toml file)")
    sets = []
    for s in paper_settings(name):
        s = dict(s)
        if "size" in s:
            s["size"] = list(s["size"])
        sets.append(s)
    skip = {"centralized": "the centralized controller has no sensors"} if name == "sensor-noise" else {}
    ctls = tuple(c for c in _controllers(name) if c not in skip)
    axis, label, log = _AXES[name]
    return Study(name=name, settings=tuple(sets), controllers=ctls, trials=trials, seed=seed,
                 title=_TITLES[name], axis=axis, axis_label=label, log_axis=log, skip=skip)


def load_toml(path) -> Study:
    """A user study from TOML: ``name``, ``controllers``, ``trials``, ``seed``, optional
    ``[base]`` overrides, and ``[[settings]]`` entries and/or a ``[grid]`` table whose
    lists are combined (cartesian product)."""
    try:
        import tomllib
    except ModuleNotFoundError:  # Python 3.10
        import tomli as tomllib
    from mhpsim.fileio import read_text
    p = Path(path)
    try:
        data = tomllib.loads(read_text(path, "study file", 1 << 20))
    except tomllib.TOMLDecodeError as e:
        raise MhpsimError(f"{path}: not valid TOML: {e}") from None
    except RecursionError:
        raise MhpsimError(f"{path}: TOML nested too deeply") from None
    from mhpsim import controllers as registry
    for key, kind in (("name", str), ("title", str), ("settings", list), ("base", dict), ("grid", dict)):
        if key in data and not isinstance(data[key], kind):
            raise MhpsimError(f"{path}: '{key}' must be a {_KIND_NAMES[kind]}, got {_show(data[key])}")
    name = data.get("name", p.stem)
    ctls = data.get("controllers")
    if not isinstance(ctls, list) or not ctls or not all(isinstance(c, str) for c in ctls):
        raise MhpsimError(f"{path}: 'controllers' must be a non-empty list of controller names")
    for c in ctls:
        registry.get(c)
    trials, seed = data.get("trials", 100), data.get("seed", 0)
    if isinstance(trials, bool) or not isinstance(trials, int) or not 1 <= trials <= MAX_STUDY_TRIALS:
        raise MhpsimError(f"{path}: 'trials' must be an integer in [1, {MAX_STUDY_TRIALS}], got {_show(trials)}")
    if isinstance(seed, bool) or not isinstance(seed, int) or not 0 <= seed < 2**64:
        raise MhpsimError(f"{path}: 'seed' must be an integer in [0, 2^64), got {_show(seed)}")
    base = data.get("base", {})
    _check_keys(path, "base", base)
    sets = []

    def label(own: dict) -> str:
        return ", ".join(f"{k}={_fmt(v)}" for k, v in own.items() if k != "label") or "default"

    for i, s in enumerate(data.get("settings", [])):
        if not isinstance(s, dict):
            raise MhpsimError(f"{path}: settings[{i}] must be a table ([[settings]]), got {_show(s)}")
        _check_keys(path, f"settings[{i}]", s)
        sets.append({**base, "label": label(s), **s})
    grid = data.get("grid", {})
    _check_keys(path, "grid", grid)
    if grid:
        keys = sorted(grid)
        for k in keys:
            if not isinstance(grid[k], list) or not grid[k]:
                raise MhpsimError(f"{path}: grid.{k} must be a non-empty list")
        n_combos = 1
        for k in keys:
            n_combos *= len(grid[k])
            for v in grid[k]:
                _check_value(path, f"grid.{k}", k, v)
        if n_combos > MAX_SETTINGS:
            raise MhpsimError(f"{path}: the grid has {n_combos:,} settings; at most {MAX_SETTINGS:,} are allowed")
        for combo in itertools.product(*[grid[k] for k in keys]):
            own = dict(zip(keys, combo))
            sets.append({**base, **own, "label": label(own)})
    if not sets:
        sets = [{**base, "label": "default"}]
    if len(sets) > MAX_SETTINGS:
        raise MhpsimError(f"{path}: {len(sets):,} settings; at most {MAX_SETTINGS:,} are allowed")
    for s in sets:
        _, params = resolve_setting(s)   # validate now: a bad value is an error before anything runs
        if "goal_motion" in s:           # a waypoint file's contents, not its name, define the study
            s["goal_motion"] = params.goal_motion.spec
    unknown = {k for k in data} - {"name", "title", "controllers", "trials", "seed", "base", "settings", "grid"}
    if unknown:
        raise MhpsimError(f"{path}: unknown key(s) {', '.join(sorted(unknown))}")
    return Study(name=str(name), settings=tuple(sets), controllers=tuple(ctls), trials=trials, seed=seed,
                 title=str(data.get("title", name)))


def _fmt(v):
    return "x".join(map(str, v)) if isinstance(v, list) else f"{v:g}" if isinstance(v, float) else str(v)


_KIND_NAMES = {str: "string", list: "list", dict: "table", bool: "boolean (true or false)", int: "integer",
               float: "number"}
#: the type of every setting key (numbers: int or float, never a boolean or a string)
_VALUE_KINDS = {"label": str, "goal_motion": str, "noise_model": str, "contact_noise": bool, "quasi_static": bool, "substeps": int,
                "size": list, "shape": str, "controllers": list}


def _show(v) -> str:
    text = repr(v)
    return text if len(text) <= 60 else text[:57] + "..."


def _check_value(path, where, key, v):
    kind = _VALUE_KINDS.get(key, float)
    if kind is float:
        ok = isinstance(v, (int, float)) and not isinstance(v, bool)
    elif kind is int:
        ok = isinstance(v, int) and not isinstance(v, bool)
    else:
        ok = isinstance(v, kind)
    if not ok:
        raise MhpsimError(f"{path}: {where}: '{key}' must be a {_KIND_NAMES[kind]}, got {_show(v)}")
    if key == "controllers" and not all(isinstance(c, str) for c in v):
        raise MhpsimError(f"{path}: {where}: 'controllers' must be a list of controller names, got {_show(v)}")
    if key == "size" and (not 2 <= len(v) <= 3 or not all(isinstance(x, int) and not isinstance(x, bool) and x >= 1
                                                        for x in v)):
        raise MhpsimError(f"{path}: {where}: 'size' must be a list of 2 or 3 positive integers, got {_show(v)}")


def _check_keys(path, where, table):
    if not isinstance(table, dict):
        raise MhpsimError(f"{path}: {where} must be a table")
    bad = set(table) - SETTING_KEYS
    if bad:
        raise MhpsimError(f"{path}: {where}: unknown option(s) {', '.join(sorted(bad))} "
                          f"(allowed: {', '.join(sorted(SETTING_KEYS))})")
    for k, v in table.items():
        if where.startswith("grid"):
            if not isinstance(v, list) or not v:
                raise MhpsimError(f"{path}: grid.{k} must be a non-empty list, got {_show(v)}")
        else:
            _check_value(path, where, k, v)


def resolve_setting(setting: dict):
    s = dict(setting)
    if "size" in s:
        s["size"] = tuple(s["size"])
    return resolve(s)


# ---------------------------------------------------------------- chunks
@dataclass(frozen=True)
class Chunk:
    setting: int
    controller: str
    first: int
    n: int

    @property
    def key(self) -> str:
        return f"s{self.setting:03d}-{self.controller.replace('/', '_')}-t{self.first:05d}"


def controllers_of(study: Study, i: int) -> tuple:
    """The controllers run on setting i: the study's, or the setting's own ``controllers``
    (those of the study it lists, in the study's order)."""
    own = study.settings[i].get("controllers")
    return study.controllers if own is None else tuple(c for c in study.controllers if c in own)


def chunks(study: Study, size: int = CHUNK) -> list[Chunk]:
    out = []
    for i in range(len(study.settings)):
        for c in controllers_of(study, i):
            for a in range(0, study.trials, size):
                out.append(Chunk(i, c, a, min(size, study.trials - a)))
    return out


_RESOLVED: dict = {}


def _resolved(setting: dict):
    """(robot, params) of a setting, kept per process: a worker builds each robot once, and
    the engine's plan for it (cached per robot object) is reused by every chunk."""
    key = json.dumps(setting, sort_keys=True, default=str)
    hit = _RESOLVED.get(key)
    if hit is None:
        hit = remember(_RESOLVED, key, resolve_setting(setting), 64)
    return hit


def run_chunk(study_dict: dict, chunk: tuple, threads: int | None = None) -> list[dict]:
    """Rows of one chunk (a top-level function, so worker processes can import it).

    ``threads``: threads of the engine (1 in worker processes, which already
    use every core between them; the rows do not depend on it)."""
    from mhpsim import controllers as registry
    from mhpsim.engine.trials import run_trials
    study = Study.from_dict(study_dict)
    i, cname, first, n = chunk
    robot, params = _resolved(study.settings[i])
    rows = run_trials(robot, registry.get(cname), params, trials=n, seed=study.seed, first_trial=first,
                      threads=threads)
    return _decorated(study, i, rows)


def _decorated(study: Study, i: int, rows: list[dict]) -> list[dict]:
    """The engine's trial rows of setting i with the study's own columns (study, setting, label, the
    shape's geometry, size, goal speed) and the setting's parameters (:meth:`Params.as_dict`)."""
    setting = study.settings[i]
    robot, params = _resolved(setting)
    speed = goal_speed(params)
    geometry = {}
    if "shape" in setting:
        from mhpsim.analysis.geometry import describe
        d = robot.__dict__.get("_geometry") or robot.__dict__.setdefault("_geometry", describe(robot))
        geometry = {"shape": setting["shape"], "convex": d["convex"], "orthoconvex": d["orthoconvex"],
                    "hull_deficiency": d["hull_deficiency"], "occludable_faces": d["occludable_faces"]}
    extra = {"study": study.name, "setting": i, "label": setting["label"], **geometry,
             "size": [int(v) for v in robot.extent[: robot.dim]],
             "modules_per_side": int(robot.extent[0]),
             "goal_speed": speed, "goal_speed_vinf": speed / terminal_speed(params.drag)}
    own = params.as_dict()
    # a copied row (TrialStore) holds another study's columns: replaced in place (a key keeps its first place)
    return [{**extra, **r, **extra, **own} for r in rows]


# ---------------------------------------------------------------- the same trials, computed once
def trial_key(study: Study, chunk: Chunk) -> str:
    """What a chunk's trials are a function of (docs/studies.md "The same trials once"): the robot
    (size or shape, module size), every parameter, the controller (name and definition digest), the
    seed and the trial indices.  With no sensor and no actuation noise the noise model and hold time
    change nothing and are left out (``test_noise_model_without_noise_changes_no_trial``)."""
    from mhpsim import controllers as registry
    s = _setting_key(json.dumps(study.settings[chunk.setting], sort_keys=True, default=str))
    ctl = registry.get(chunk.controller)
    return f"{s}|{chunk.controller}|{_digest_of(ctl)}|{study.seed}|{chunk.first}|{chunk.n}"


_DIGESTS: dict = {}


def _digest_of(ctl) -> str:
    """controller_digest, kept per controller object (a registry entry is built once)."""
    hit = _DIGESTS.get(id(ctl))
    if hit is None or hit[0] is not ctl:
        if len(_DIGESTS) >= 256:            # controllers read from files are new objects each time
            _DIGESTS.clear()
        hit = _DIGESTS[id(ctl)] = (ctl, controller_digest(ctl))
    return hit[1]


@functools.lru_cache(maxsize=4096)
def _setting_key(setting_json: str) -> str:
    from mhpsim.model.params import Params
    setting = json.loads(setting_json)
    full = {**DEFAULTS, **{k: v for k, v in setting.items() if k not in ("label", "controllers")}}
    robot = {"module_size": full.pop("module_size"), "size": list(full.pop("size"))}
    if "shape" in full:
        robot = {"module_size": robot["module_size"], "shape": full.pop("shape")}
    p = Params(**full).as_dict()
    if not p["actuation_noise"] and not p["sensor_noise"]:
        del p["noise_model"], p["noise_hold"]
    return json.dumps([robot, p], sort_keys=True, default=str)


class TrialStore:
    """Rows of finished chunks kept in memory for the chunks still to come with the same
    :func:`trial_key` (in one study, or in the later studies of ``reproduce``): those are copied
    (:func:`_decorated` with their own study's columns) instead of run again.  ``expect(keys)``
    counts the uses to come, so rows are kept only as long as some chunk will read them."""

    def __init__(self):
        self.uses: dict = {}
        self.rows: dict = {}

    def expect(self, keys) -> None:
        for k in keys:
            self.uses[k] = self.uses.get(k, 0) + 1

    def offer(self, key: str, rows: list[dict]) -> None:
        """Rows of a chunk just written (the use it was itself counted for is spent)."""
        left = self.uses.get(key, 1) - 1
        self.uses[key] = left
        if left > 0:
            self.rows[key] = rows
        else:
            self.rows.pop(key, None)

    def take(self, key: str):
        """The rows of an earlier chunk with this key (spending one use), or None."""
        rows = self.rows.get(key)
        if rows is not None:
            self.offer(key, rows)
        return rows


# ---------------------------------------------------------------- run directory
def config_of(study: Study, chunk_size: int) -> dict:
    return {"study": study.as_dict(), "chunk_size": chunk_size, "defaults": DEFAULTS}


def _digest(cfg: dict) -> str:
    return hashlib.sha256(json.dumps(cfg, sort_keys=True).encode()).hexdigest()[:16]


def _differences(old, new, where="") -> list[str]:
    """The fields where two configurations differ (``study.trials: 100 -> 20``)."""
    if isinstance(old, dict) and isinstance(new, dict):
        out = []
        for k in sorted(set(old) | set(new), key=str):
            out += _differences(old.get(k, "<absent>"), new.get(k, "<absent>"), f"{where}.{k}" if where else str(k))
        return out
    if isinstance(old, list) and isinstance(new, list) and len(old) == len(new):
        return [d for i, (a, b) in enumerate(zip(old, new)) for d in _differences(a, b, f"{where}[{i}]")]
    if old != new:
        show = lambda v: (repr(v) if len(repr(v)) <= 40 else repr(v)[:37] + "...")
        return [f"{where}: {show(old)} -> {show(new)}"]
    return []


def controller_digest(ctl) -> str:
    """A digest of what a controller computes (its equations, state and quorum declarations,
    or the centralized controller's gains), not of its comments: a run directory records one
    per controller, and resuming with a controller whose definition changed is refused."""
    if hasattr(ctl, "equations"):
        what = [ctl.dim, sorted((k, e.text) for k, e in ctl.equations.items()),
                list(ctl.state_names), list(ctl.state_init), [str(q) for q in ctl.quorum]]
    else:
        what = [ctl.dim, type(ctl).__name__, sorted((k, float(v)) for k, v in getattr(ctl, "gains", {}).items())]
    return hashlib.sha256(json.dumps(what, sort_keys=True).encode()).hexdigest()[:16]


def _controller_digests(study: Study) -> dict:
    from mhpsim import controllers as registry
    return {c: controller_digest(registry.get(c)) for c in study.controllers}


def _prepare(out: Path, cfg: dict, study: Study | None = None) -> dict:
    out.mkdir(parents=True, exist_ok=True)
    (out / "chunks").mkdir(exist_ok=True)
    mpath = out / "manifest.json"
    digest = _digest(cfg)
    if mpath.exists():
        try:
            manifest = json.loads(mpath.read_text())
            manifest["digest"]
        except (ValueError, KeyError, TypeError):
            raise MhpsimError(f"{mpath} is not a valid manifest; remove the directory or use another --out") from None
        if manifest.get("digest") != digest:
            diff = _differences(manifest.get("config", {}), json.loads(json.dumps(cfg)))
            shown = "; ".join(diff[:3]) + (f"; and {len(diff) - 3} more" if len(diff) > 3 else "")
            raise MhpsimError(
                f"run directory {out} holds a different configuration ({shown or 'digest ' + str(manifest.get('digest'))}); "
                "use another --out instead of mixing results")
        if study is not None:
            now = _controller_digests(study)
            old = manifest.get("controllers")
            if old is not None and not (isinstance(old, dict) and all(isinstance(v, str) for v in old.values())):
                raise MhpsimError(f"{mpath} is not a valid manifest (its 'controllers' entry is not a table of "
                                  "digests); remove the directory or use another --out")
            changed = [c for c in now if old is not None and c in old and old[c] != now[c]]
            if changed:
                raise MhpsimError(f"run directory {out} was made with another definition of controller "
                                  f"{changed[0]!r} (digest {old[changed[0]]}, now {now[changed[0]]}); "
                                  "use another --out instead of mixing results")
            manifest["controllers"] = now       # an older run directory (none recorded) gets them now
        manifest.setdefault("runs", []).append({"started": _now(), "version": __version__})
    else:
        manifest = {"digest": digest, "config": cfg, "version": __version__, "created": _now(),
                    "runs": [{"started": _now(), "version": __version__}],
                    "python": sys.version.split()[0]}
        if study is not None:
            manifest["controllers"] = _controller_digests(study)
    _atomic_text(mpath, json.dumps(manifest, indent=1))
    return manifest


class _Lock:
    """``DIR/.lock`` holding the owner's PID: a second runner on the same directory is refused;
    a lock whose process is gone (a killed run) is taken over."""

    def __init__(self, out: Path):
        self.path = out / ".lock"

    def __enter__(self):
        for _ in range(2):
            try:
                fd = os.open(self.path, os.O_CREAT | os.O_EXCL | os.O_WRONLY, 0o644)
            except FileExistsError:
                try:
                    pid = int(self.path.read_text().strip() or 0)
                except (OSError, ValueError):
                    pid = 0
                if pid and pid != os.getpid() and _alive(pid):
                    raise MhpsimError(f"run directory {self.path.parent} is in use by process {pid} "
                                      f"(lock {self.path}); wait for it or stop it") from None
                self.path.unlink(missing_ok=True)          # stale: its owner is gone
                continue
            with os.fdopen(fd, "w") as fh:
                fh.write(str(os.getpid()))
            return self
        raise MhpsimError(f"cannot lock run directory {self.path.parent}")

    def __exit__(self, *exc):
        try:
            if self.path.read_text().strip() == str(os.getpid()):
                self.path.unlink()
        except OSError:
            pass


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def validate(study: Study) -> None:
    """Every setting builds a robot and parameters every controller can run (before any file
    is written), so a bad study never leaves a manifest behind."""
    from mhpsim import controllers as registry
    for i, s in enumerate(study.settings):
        ctls = [registry.get(c) for c in controllers_of(study, i)]
        for c in s.get("controllers") or ():
            registry.get(c)
        robot, params = resolve_setting(s)
        try:
            params.check_distance(robot)
            params.check_step(robot)
        except MhpsimError as e:
            raise MhpsimError(f"study {study.name}: setting {i} ({s.get('label', '')}): {e}") from None
        for c in ctls:
            if c.dim != robot.dim:
                raise MhpsimError(f"study {study.name}: controller {c.name} is {c.dim}D but setting {i} "
                                  f"({s.get('label', '')}) has a {robot.dim}D robot")


def _now() -> str:
    return time.strftime("%Y-%m-%dT%H:%M:%S%z")


def _atomic_text(path: Path, text: str) -> None:
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    tmp.write_text(text)
    os.replace(tmp, path)


def rows_frame(rows: list[dict]):
    """Rows as a DataFrame with stable column types (``time`` is NaN when not reached)."""
    import pandas as pd
    df = pd.DataFrame(rows)
    df["time"] = pd.to_numeric(df["time"], errors="coerce").astype("float64")
    df["contact_region"] = df["contact_region"].astype("object")
    return df


#: the Arrow schema (types and pandas metadata) that pandas' conversion gives rows of one
#: :func:`_row_kinds`, so that later chunks of the same kinds skip the DataFrame
_CHUNK_SCHEMAS: dict = {}


def _row_kinds(rows: list[dict]):
    """The column names and, per column, the set of its values' Python types (of a list's or an
    array's elements too): everything pandas' type inference in :func:`rows_frame` looks at.
    None where the rows do not all have the same columns in the same order."""
    import numpy as np
    names = tuple(rows[0])
    if any(len(r) != len(names) or tuple(r) != names for r in rows):
        return None
    kinds = []
    for c in names:
        seen = set()
        for r in rows:
            v = r[c]
            t = type(v)
            if t is list or t is tuple:
                seen.add((t, frozenset(map(type, v))))
            elif t is np.ndarray:
                seen.add((t, v.dtype.str, v.ndim))
            else:
                seen.add(t)
        kinds.append(frozenset(seen))
    return names, tuple(kinds)


def chunk_table(rows: list[dict]):
    """The Arrow table of ``rows_frame(rows)`` as pandas converts it (``Table.from_pandas``,
    no index), built column by column from the rows with the schema pandas gave the first
    chunk of the same :func:`_row_kinds` (``from_pandas=True``: NaN is a missing value, as
    pandas' conversion makes it): the same table, without a DataFrame for every chunk
    (tested byte for byte against pandas)."""
    import pyarrow as pa
    key = _row_kinds(rows) if rows else None
    schema = _CHUNK_SCHEMAS.get(key) if key is not None else None
    if schema is None:
        table = pa.Table.from_pandas(rows_frame(rows), preserve_index=False)
        if key is not None and len(_CHUNK_SCHEMAS) < 256:
            _CHUNK_SCHEMAS[key] = table.schema
        return table
    cols = [pa.array([r[f.name] for r in rows], type=f.type, from_pandas=True) for f in schema]
    return pa.Table.from_arrays(cols, schema=schema)


def _write_chunk(out: Path, chunk: Chunk, rows: list[dict]):
    """Write a chunk's rows to ``chunks/<key>.parquet`` (atomically, synced); returns the Arrow
    table written, which is what reading the file gives back.  The same bytes as
    ``rows_frame(rows).to_parquet(path, index=False)`` (pandas' own conversion and compression,
    tested), without pandas' writer's per-call cost (:func:`chunk_table`)."""
    import pyarrow.parquet as pq
    final = out / "chunks" / f"{chunk.key}.parquet"
    tmp = final.with_name(f".{final.name}.{os.getpid()}.tmp")
    table = chunk_table(rows)
    pq.write_table(table, str(tmp), compression="snappy")
    with open(tmp, "rb") as fh:
        os.fsync(fh.fileno())
    os.replace(tmp, final)
    return table


def _chunk_ok(path: Path) -> bool:
    """A finished chunk: a Parquet file with its magic bytes at both ends (a truncated or
    zero-byte file, e.g. from a full disk, is not one)."""
    try:
        size = path.stat().st_size
        if size < 12:
            return False
        with open(path, "rb") as fh:
            head = fh.read(4)
            fh.seek(-4, os.SEEK_END)
            return head == b"PAR1" and fh.read(4) == b"PAR1"
    except OSError:
        return False


def _done(out: Path, repair: bool = False) -> set:
    """Keys of the finished chunks; with ``repair``, corrupt chunk files are reported and
    removed (their trials are computed again)."""
    done = set()
    for p in (out / "chunks").glob("*.parquet"):
        if _chunk_ok(p):
            done.add(p.name[: -len(".parquet")])
        elif repair:
            print(f"mhpsim: {p} is corrupt (not a complete Parquet file); its trials are run again",
                  file=sys.stderr, flush=True)
            p.unlink(missing_ok=True)
    return done


def _progress(total: int, quiet: bool):
    if quiet:
        return None
    if sys.stderr.isatty():
        from tqdm import tqdm
        return tqdm(total=total, unit="trial", dynamic_ncols=True, file=sys.stderr)
    return None


def _cost(study: Study, chunk: Chunk) -> float:
    """Rough relative cost of a chunk (steps x faces x trials), to schedule long ones first."""
    s = {**DEFAULTS, **study.settings[chunk.setting]}
    size = s["size"]
    faces = 2 * (size[0] * size[1] + size[0] * size[2] + size[1] * size[2]) if len(size) == 3 else 2 * sum(size)
    if "shape" in s:            # a shape: its own module count decides (occluded sight lines cost more)
        faces = 20 * _resolved(s)[0].n_modules
    noisy = 4.0 if s.get("sensor_noise", 0) else 1.0
    return s["duration"] / s.get("dt", 0.1) * (faces + 200) * noisy * chunk.n


def run_study(study: Study, out, workers: int | None = None, scheduler: str | None = None,
              dask_local: int | None = None, quiet: bool = False, chunk_size: int = CHUNK,
              store: TrialStore | None = None):
    """Run (or resume) a study into directory ``out``; returns the results DataFrame.

    Chunks with the same trials (:func:`trial_key`) are computed once and copied; ``store`` (a
    :class:`TrialStore` whose ``expect`` has counted them) carries the rows across the studies of
    one run (``reproduce``), else one is made for this study."""
    if out is None or not str(out).strip():
        raise MhpsimError("run directory: empty path")
    if store is not None and not isinstance(store, TrialStore):
        raise MhpsimError(f"store must be a runner.TrialStore or None, got {type(store).__name__} {store!r:.40}")
    out = Path(out)
    validate(study)
    cfg = config_of(study, chunk_size)
    out.mkdir(parents=True, exist_ok=True)
    with _Lock(out):
        return _run_locked(study, out, cfg, workers, scheduler, dask_local, quiet, chunk_size, store)


def _run_locked(study, out, cfg, workers, scheduler, dask_local, quiet, chunk_size, store):
    _prepare(out, cfg, study)
    for stale in (out / "chunks").glob(".*.tmp"):       # half-written by a killed run: redone below
        stale.unlink(missing_ok=True)
    finished_keys = _done(out, repair=True)
    todo = [c for c in chunks(study, chunk_size) if c.key not in finished_keys]
    todo.sort(key=lambda c: -_cost(study, c))      # longest first: shorter tail in parallel
    keys = {c: trial_key(study, c) for c in todo}
    if store is None:
        store = TrialStore()
        store.expect(keys.values())
    copies: dict = {}                   # the chunks whose trials an earlier chunk of this run computes
    run, first = [], {}
    for c in todo:
        k = keys[c]
        if k in store.rows or k in first:
            copies.setdefault(k, []).append(c)
        else:
            first[k] = c
            run.append(c)
    total = study.trials * sum(len(controllers_of(study, i)) for i in range(len(study.settings)))
    done_trials = total - sum(c.n for c in todo)
    bar = _progress(total, quiet)
    if bar is not None:
        bar.update(done_trials)
    t0 = time.perf_counter()
    count = [done_trials]
    tables = {}                         # chunk file name -> the Arrow table written this run

    def written(chunk, rows):
        tables[f"{chunk.key}.parquet"] = _write_chunk(out, chunk, rows)
        count[0] += chunk.n
        if bar is not None:
            bar.update(chunk.n)
        elif not quiet:
            el = time.perf_counter() - t0
            print(f"[{study.name}] {count[0]}/{total} trials ({chunk.key} done, {el:.0f} s)", file=sys.stderr, flush=True)

    def copy(k):
        for c in copies.pop(k, ()):
            rows = store.take(k)            # (None only from a store that did not expect this chunk: run it)
            written(c, _decorated(study, c.setting, rows) if rows is not None
                    else run_chunk(study.as_dict(), (c.setting, c.controller, c.first, c.n)))

    def finished(chunk, rows):
        written(chunk, rows)
        k = keys[chunk]
        store.offer(k, rows)
        copy(k)

    for k in [k for k in copies if k in store.rows]:   # computed by an earlier study of this run
        copy(k)
    todo = run
    sd = study.as_dict()
    if todo:
        if scheduler or dask_local:
            _run_dask(sd, todo, finished, scheduler, dask_local)
        elif worker_count(workers) > 1 and len(todo) > 1:
            _run_processes(sd, todo, finished, worker_count(workers))
        else:
            for c in todo:
                finished(c, run_chunk(sd, (c.setting, c.controller, c.first, c.n)))
    if bar is not None:
        bar.close()
    df = load_results(out, tables)
    manifest = json.loads((out / "manifest.json").read_text())
    manifest["runs"][-1]["ended"] = _now()
    manifest["complete"] = len(_done(out)) == len(chunks(study, chunk_size))
    _atomic_text(out / "manifest.json", json.dumps(manifest, indent=1))
    df.to_parquet(out / "results.parquet.tmp", index=False)
    os.replace(out / "results.parquet.tmp", out / "results.parquet")
    return df


_POOL: dict = {}


def worker_count(workers: int | None) -> int:
    """The worker processes a study runs on: ``workers``, or every CPU when it is None (or 0)."""
    return workers or os.cpu_count() or 1


def worker_pool(workers: int):
    """A process pool kept for the life of this process (``reproduce`` runs all its studies on
    one pool, so workers keep their compiled kernels, robots and plans); shut down at exit."""
    from concurrent.futures import ProcessPoolExecutor
    import atexit
    import multiprocessing as mp
    ex = _POOL.get(workers)
    if ex is None:
        ex = ProcessPoolExecutor(max_workers=workers, mp_context=mp.get_context(_start_method()),
                                 initializer=_watch_parent, initargs=(os.getpid(),))
        _POOL[workers] = ex
        atexit.register(ex.shutdown, wait=False, cancel_futures=True)
    return ex


def _start_method() -> str:
    """How worker processes start: ``fork`` on Linux when this process runs no other thread (the
    workers then begin with this process's imports instead of importing NumPy, pandas, Numba and
    mhpsim again, about 0.6 s of CPU each; forking a process with threads is what is unsafe), else
    ``spawn`` (the workers import the main script: docs/studies.md)."""
    import multiprocessing as mp
    import threading
    if sys.platform.startswith("linux") and threading.active_count() == 1 and "fork" in mp.get_all_start_methods():
        return "fork"
    return "spawn"


def close_pools() -> None:
    """Stop every worker pool of this process now (the ``mhpsim`` command calls it when it is done):
    the idle workers are terminated instead of being asked to exit, which would have each tear
    down its interpreter (about 0.4 s, waited for at exit)."""
    for workers, ex in list(_POOL.items()):
        _stop_pool(workers, ex)


def _watch_parent(parent: int) -> None:
    """In a worker: exit within a second once the parent process is gone (even SIGKILLed)."""
    import threading

    def watch():
        while True:
            time.sleep(0.5)
            if os.getppid() != parent:
                os._exit(0)
    threading.Thread(target=watch, daemon=True).start()


def _stop_pool(workers: int, ex) -> None:
    """Cancel queued chunks and stop the workers at once (finished chunks are already on disk)."""
    _POOL.pop(workers, None)
    procs = list(getattr(ex, "_processes", {}).values())
    ex.shutdown(wait=False, cancel_futures=True)
    for p in procs:
        try:
            p.terminate()
        except Exception:
            pass
    for p in procs:
        p.join(timeout=1.0)


def _run_processes(sd, todo, finished, workers):
    from concurrent.futures import as_completed
    ex = worker_pool(workers)
    futs = {ex.submit(run_chunk, sd, (c.setting, c.controller, c.first, c.n), 1): c for c in todo}
    try:
        for f in as_completed(futs):
            finished(futs[f], f.result())
    except BaseException:
        for f in futs:
            f.cancel()
        _stop_pool(workers, ex)
        raise


def _run_dask(sd, todo, finished, scheduler, dask_local):
    from distributed import Client, LocalCluster, as_completed
    cluster = None
    if scheduler:
        client = Client(scheduler)
    else:
        cluster = LocalCluster(n_workers=dask_local, threads_per_worker=1, host="127.0.0.1",
                               dashboard_address=None, processes=True)
        client = Client(cluster)
    try:
        futs = {client.submit(run_chunk, sd, (c.setting, c.controller, c.first, c.n), 1, pure=False, key=c.key): c
                for c in todo}
        for f in as_completed(list(futs)):
            finished(futs[f], f.result())
    finally:
        client.close()
        if cluster is not None:
            cluster.close()


def load_results(out, written: dict | None = None):
    """All finished chunks of a run directory as one DataFrame, in a canonical order.
    ``written``: {chunk file name: Arrow table} of chunks this process has just written (what
    reading those files gives), used instead of reading them again."""
    import pyarrow as pa
    import pyarrow.parquet as pq
    out = Path(out)
    files = sorted((out / "chunks").glob("*.parquet"))
    if not files and (out / "results.parquet").exists() and (out / "manifest.json").exists():
        files = [out / "results.parquet"]     # a finished run pruned to its combined table
    if not files:
        raise MhpsimError(f"{out} holds no results (no chunks/*.parquet)")

    def read(f):
        if written and f.name in written and f.parent.name == "chunks":
            return written[f.name]
        try:
            if not _chunk_ok(f):
                raise ValueError("not a complete Parquet file")
            return pq.read_table(f)
        except Exception as e:        # pyarrow raises several types for damaged files
            raise MhpsimError(f"{f} is corrupt ({str(e).splitlines()[0][:80]}); run `mhpsim study run` "
                              "on the directory again to recompute it") from None
    from concurrent.futures import ThreadPoolExecutor
    with ThreadPoolExecutor(max_workers=4) as ex:     # a few ms of fixed cost per file: read in parallel
        tables = list(ex.map(read, files))
    # one Arrow table, then one conversion (a conversion per chunk cost most of the time); a column
    # that is all missing in some chunk (Arrow type null) becomes an object column with None, as
    # pandas.concat of the chunks' frames made it
    nullable = {fld.name for t in tables for fld in t.schema if pa.types.is_null(fld.type)}
    try:
        df = pa.concat_tables(tables, promote_options="default").to_pandas()
    except (pa.ArrowInvalid, pa.ArrowTypeError) as e:
        raise MhpsimError(f"{out}: the chunks' columns do not agree ({str(e).splitlines()[0][:80]}); run "
                          "`mhpsim study run` on a fresh directory") from None
    for col in nullable:
        if col in df.columns and df[col].dtype != object:
            df[col] = df[col].astype(object).where(df[col].notna(), None)
    try:
        manifest = json.loads((out / "manifest.json").read_text())
        manifest["config"]["study"]["controllers"]
    except (OSError, ValueError, KeyError, TypeError):
        raise MhpsimError(f"{out / 'manifest.json'} is missing or corrupt") from None
    order = {c: i for i, c in enumerate(manifest["config"]["study"]["controllers"])}
    df["_c"] = df["controller"].map(lambda c: order.get(c, len(order)))
    df = df.sort_values(["setting", "_c", "trial"], kind="stable").drop(columns="_c").reset_index(drop=True)
    return df


def study_of(out) -> Study:
    try:
        manifest = json.loads((Path(out) / "manifest.json").read_text())
        return Study.from_dict(manifest["config"]["study"])
    except (OSError, ValueError, KeyError, TypeError):
        raise MhpsimError(f"{str(out)!r} is not a run directory (its manifest.json is missing or corrupt)") from None
