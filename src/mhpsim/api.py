"""The public Python API (re-exported by ``import mhpsim``).

* :func:`box`, :func:`shape`: robots; :func:`controller`: a registered controller or a
  ``.ctl`` file; :class:`Params`: trial settings (docs/model.md);
* :func:`run`: trials -> a :class:`pandas.DataFrame`, one row per trial;
* :func:`rollout`: trials with their strided trajectories, arrays shaped
  ``(trials, steps, ...)`` (like MuJoCo's ``rollout``);
* :func:`check_controller`: is a controller usable by the engine (like Gymnasium's
  ``check_env``).

Bad arguments raise :class:`mhpsim.errors.ArgumentError` (a :class:`MhpsimError`)
naming the argument.
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from mhpsim.errors import ArgumentError, MhpsimError
from mhpsim.model.params import Params
from mhpsim.model.robot import Robot

__all__ = ["box", "shape", "controller", "Params", "run", "rollout", "check_controller", "Rollout",
           "COLUMNS"]

#: Column dtypes of :func:`run`'s DataFrame (the docs/model.md "Trials" record, then the settings).
COLUMNS = {
    "trial": "int64", "seed": "uint64", "q0": "object", "success": "bool", "reached": "bool",
    "time": "float64", "contact_faces": "object", "contact_region": "object", "pump_seconds": "float64",
    "final_distance": "float64", "waypoints_reached": "int64", "waypoint_times": "object",
    "controller": "object", "dim": "int64", "robot": "object", "modules": "int64",
    "module_size": "float64",
}


def _wrap(argument: str, fn, *args, **kw):
    try:
        return fn(*args, **kw)
    except ArgumentError:
        raise
    except MhpsimError as e:
        raise ArgumentError(argument, str(e)) from None


def box(size, module_size: float = 1.0) -> Robot:
    """An ``a1 x a2`` (2D) or ``a1 x a2 x a3`` (3D) box robot of modules of side ``module_size`` cm."""
    from mhpsim.model.robot import box as _box
    if isinstance(size, (str, bytes)) or not hasattr(size, "__len__"):
        raise ArgumentError("size", f"needs 2 or 3 positive integers, got {size!r}")
    return _wrap("size", _box, tuple(size), module_size)


def shape(path_or_cells, module_size: float = 1.0, dim: int | None = None, name: str | None = None) -> Robot:
    """A robot from a library name (``mhpsim shapes list``, ``NAME@K`` scaled), a shape file
    (``.json`` or the text format, docs/shapes.md) or a list of
    integer cells ``[[x, y(, z)], ...]`` (``dim``: 2 or 3; default from the cells' length)."""
    from mhpsim.model.library import resolve
    if isinstance(path_or_cells, (str, Path)):
        if not str(path_or_cells).strip():
            raise ArgumentError("path_or_cells", "empty path")
        return _wrap("path_or_cells", resolve, path_or_cells, module_size)
    try:
        cells = np.asarray(path_or_cells)
    except (TypeError, ValueError):
        raise ArgumentError("path_or_cells", "expected a path or a list of integer cells") from None
    if cells.ndim != 2 or cells.shape[1] not in (2, 3) or len(cells) == 0:
        raise ArgumentError("path_or_cells", f"cells must be a non-empty (N, 2) or (N, 3) list, got shape {cells.shape}")
    if not np.issubdtype(cells.dtype, np.integer):
        raise ArgumentError("path_or_cells", f"cells must be integers, got {cells.dtype}")
    d = dim if dim is not None else cells.shape[1]
    return _wrap("path_or_cells", Robot, cells, d, module_size, name or "")


def controller(name_or_path: str):
    """A registered controller by name (``mhpsim controllers list``) or a ``.ctl`` file."""
    from mhpsim import controllers
    return _wrap("name_or_path", controllers.get, name_or_path)


def _check_run_args(robot, seed, threads, orientations, first_trial, trials):
    """(the argument that sets the number of trials, that number): ``orientations`` where given
    (then ``trials`` is ignored), else ``trials``."""
    from mhpsim.engine import rng
    from mhpsim.engine.trials import _count, check_orientations, check_threads
    _wrap("seed", rng.check_seed, seed)
    _wrap("threads", check_threads, threads)
    q0 = None if orientations is None else _wrap("orientations", check_orientations, robot, orientations)
    if isinstance(first_trial, bool) or not isinstance(first_trial, (int, np.integer)) or not 0 <= first_trial < 2**62:
        raise ArgumentError("first_trial", f"must be a non-negative integer, got {first_trial!r}")
    if q0 is not None:
        return "orientations", len(q0)
    return "trials", _wrap("trials", _count, "trials", trials)


def _check_call(robot, ctl, params):
    if not isinstance(robot, Robot):
        raise ArgumentError("robot", f"expected a robot (mhpsim.box or mhpsim.shape), got {type(robot).__name__}")
    if isinstance(ctl, str):
        ctl = controller(ctl)
    if not hasattr(ctl, "kind") or not hasattr(ctl, "dim"):
        raise ArgumentError("controller", f"expected a controller (mhpsim.controller), got {type(ctl).__name__}")
    if ctl.dim != robot.dim:
        raise ArgumentError("controller", f"{ctl.name} is {ctl.dim}D but the robot {robot.name} is {robot.dim}D")
    if params is None:
        params = Params()
    if not isinstance(params, Params):
        raise ArgumentError("params", f"expected mhpsim.Params, got {type(params).__name__}")
    return ctl, params


def run(robot: Robot, controller, params: Params | None = None, *, trials: int = 10, seed: int = 0,
        orientations=None, first_trial: int = 0, threads: int | None = None, path: str = "engine"):
    """Run trials; a DataFrame with one row per trial (columns: :data:`COLUMNS`, then every
    :class:`Params` field, ``substeps_used``, ``path``, ``version``).  ``time`` is NaN
    when the goal was not reached.  The rows do not depend on ``threads``."""
    from mhpsim.engine.trials import run_trials
    ctl, params = _check_call(robot, controller, params)
    what, n = _check_run_args(robot, seed, threads, orientations, first_trial, trials)
    if path == "oracle":
        from mhpsim.engine import oracle
        _wrap("path", oracle.check_size, robot, n)                  # its limits, before anything runs
    rows = _wrap(what, run_trials, robot, ctl, params, trials=trials, seed=seed, orientations=orientations,
                 first_trial=first_trial, threads=threads, path=path)
    return _frame(rows)


def _frame(rows):
    """DataFrame of trial records: one column per key, dtypes from :data:`COLUMNS` (others inferred)."""
    import pandas as pd
    if not rows:
        return pd.DataFrame({k: pd.Series(dtype=v) for k, v in COLUMNS.items()})
    data = {}
    for key in rows[0]:
        vals = [r[key] for r in rows]
        dt = COLUMNS.get(key)
        if key == "time":
            data[key] = np.array([np.nan if v is None else v for v in vals], dtype=np.float64)
        elif dt == "object" or isinstance(vals[0], (list, str)) or vals[0] is None:
            col = np.empty(len(vals), dtype=object)
            for i, v in enumerate(vals):        # element by element: lists stay lists
                col[i] = v
            data[key] = col
        else:
            data[key] = np.array(vals, dtype=dt) if dt else np.array(vals)
    return pd.DataFrame(data, copy=False)


@dataclass(frozen=True)
class Rollout:
    """Trials with their trajectories: every field is a NumPy array whose first axis is
    the trial (n trials, T recorded steps: every ``stride``-th control step; F actuated
    outer faces in ``robot.ext_active`` order; M lines).

    trial (n,) indices; q0 (n, 4) initial orientation; t (n, T) time of each recorded
    step, s; valid (n, T) the trial was still running (control applied); pos (n, T, 3)
    world frame, cm; quat (n, T, 4) body -> world (w, x, y, z); vel (n, T, 3) world, cm/s;
    omega (n, T, 3) body, rad/s; pumps (n, T, F), d (n, T, F), lines (n, T, M) bool (after
    noise; F = 0 in a rollout of poses only, ``faces=False``); goal (n, T, 3) the goal's position, world frame, cm; success, reached (n,) bool; time (n,) contact time, NaN if not reached;
    pump_seconds, final_distance (n,).  ``records`` is :func:`run`'s DataFrame for the
    same trials (identical to it) and ``stride`` the recording stride; neither is a field.
    """

    trial: np.ndarray
    q0: np.ndarray
    t: np.ndarray
    valid: np.ndarray
    pos: np.ndarray
    quat: np.ndarray
    vel: np.ndarray
    omega: np.ndarray
    pumps: np.ndarray
    d: np.ndarray
    lines: np.ndarray
    goal: np.ndarray
    success: np.ndarray
    reached: np.ndarray
    time: np.ndarray
    pump_seconds: np.ndarray
    final_distance: np.ndarray

    @property
    def records(self):
        return _frame(self.__dict__["_rows"])

    @property
    def stride(self) -> int:
        return self.__dict__["_stride"]


def rollout(robot: Robot, controller, params: Params | None = None, *, trials: int = 1, seed: int = 0,
            stride: int = 10, orientations=None, first_trial: int = 0, threads: int | None = None,
            max_bytes: int | None = None, faces: bool = True) -> Rollout:
    """Run trials on the engine and keep every ``stride``-th control step (:class:`Rollout`);
    refused before running when the arrays would exceed ``max_bytes`` (default 2 GiB).
    ``faces=False`` records poses only (``pumps`` and ``d`` then have no columns, F = 0): the same
    trials at the cost per step of an unrecorded run, for analyses of the motion alone."""
    from mhpsim.engine.trials import rollout as _rollout
    ctl, params = _check_call(robot, controller, params)
    if isinstance(stride, bool) or not isinstance(stride, (int, np.integer)) or not 1 <= stride <= params.n_steps + 1:
        raise ArgumentError("stride", f"must be an integer in [1, {params.n_steps + 1}], got {stride!r}")
    if not isinstance(faces, (bool, np.bool_)):
        raise ArgumentError("faces", f"must be True or False, got {faces!r}")
    what, _ = _check_run_args(robot, seed, threads, orientations, first_trial, trials)
    rows, rec = _wrap(what, _rollout, robot, ctl, params, trials=trials, seed=seed, stride=int(stride),
                      orientations=orientations, first_trial=first_trial, threads=threads, max_bytes=max_bytes,
                      faces=bool(faces))
    n, T = rec.valid.shape
    t = np.broadcast_to(np.arange(T) * stride * params.dt, (n, T))
    col = lambda k, dt: np.array([r[k] for r in rows], dtype=dt)
    ro = Rollout(col("trial", np.int64), np.array([r["q0"] for r in rows], dtype=float), t, rec.valid, rec.pos,
                 rec.quat, rec.vel, rec.omega, rec.pumps, rec.d, rec.lines, rec.goal, col("success", bool),
                 col("reached", bool), np.array([np.nan if r["time"] is None else r["time"] for r in rows]),
                 col("pump_seconds", float), col("final_distance", float))
    ro.__dict__["_rows"] = rows
    ro.__dict__["_stride"] = int(stride)
    ro.__dict__.update(_robot=robot, _controller=ctl, _params=params)      # for mhpsim.viz.show
    return ro


def _check_program(c) -> None:
    """A controller with state or quorum lines: its per-equation tables against direct evaluation
    on 2,000 random module words."""
    sup_ptr, sup_pos, tab_ptr, tab = c.program
    nf, S, M = c.n_faces, c.num_state, c.num_lines
    rng = np.random.default_rng(0)
    for _ in range(2000):
        w = int(rng.integers(0, 1 << (2 * nf + S + M)))
        bit = lambda p: (w >> p) & 1                       # noqa: E731
        cc = np.array([bit(i) for i in range(nf)], bool)
        dd = np.array([bit(nf + i) for i in range(nf)], bool)
        ss = np.array([bit(2 * nf + j) for j in range(S)], bool)
        ll = np.array([bit(2 * nf + S + k) for k in range(M)], bool)
        direct = np.concatenate([c.evaluate_module(cc, dd, ss)] + list(c.evaluate_module(cc, dd, ss, ll))[::-1])
        got = []
        for e in range(len(sup_ptr) - 1):
            j = sum(bit(int(p)) << t for t, p in enumerate(sup_pos[sup_ptr[e]:sup_ptr[e + 1]]))
            got.append(bool(tab[tab_ptr[e] + j]))
        # program order: lines, next states, pumps; direct: lines, then (pumps, next) reversed
        if got != [bool(x) for x in direct]:
            bad = c.targets()[next(i for i, (a, b) in enumerate(zip(got, direct)) if a != bool(b))]
            raise ArgumentError("controller", f"the table of {bad} disagrees with its equation")


def check_controller(controller) -> None:
    """Raise :class:`ArgumentError` if ``controller`` breaks the controller protocol.

    Checks: ``name``, ``dim`` (2 or 3), ``num_lines``, ``kind`` ("boolean" or
    "centralized"); for Boolean controllers the truth tables' shapes and dtypes, the
    tables against direct evaluation of the equations on every input, ``lines`` and
    ``pumps`` shapes; and that a short run gives the same trials in one batch as in
    several (determinism across batch sizes).
    """
    from mhpsim.controllers.boolexpr import evaluate_array
    c = controller
    for attr in ("name", "dim", "num_lines", "kind"):
        if not hasattr(c, attr):
            raise ArgumentError("controller", f"has no attribute {attr!r}")
    if c.dim not in (2, 3):
        raise ArgumentError("controller", f"dim must be 2 or 3, got {c.dim!r}")
    if isinstance(c.num_lines, bool) or not isinstance(c.num_lines, int) or not 0 <= c.num_lines <= 8:
        raise ArgumentError("controller", f"num_lines must be an integer in [0, 8], got {c.num_lines!r}")
    if c.kind not in ("boolean", "centralized"):
        raise ArgumentError("controller", f"kind must be 'boolean' or 'centralized', got {c.kind!r}")
    nf, M = 2 * c.dim, c.num_lines
    if c.kind == "boolean" and not getattr(c, "reactive", True):
        _check_program(c)
    elif c.kind == "boolean":
        lt, pt = np.asarray(c.line_table), np.asarray(c.pump_table)
        if lt.shape != (1 << (2 * nf),) or lt.dtype != np.uint8:
            raise ArgumentError("controller", f"line_table must be uint8 of shape ({1 << (2 * nf)},), got {lt.dtype} {lt.shape}")
        if pt.shape != (1 << (2 * nf + M),) or pt.dtype != np.uint8:
            raise ArgumentError("controller", f"pump_table must be uint8 of shape ({1 << (2 * nf + M)},), got {pt.dtype} {pt.shape}")
        idx = np.arange(1 << (2 * nf + M))
        env = {f"c{i + 1}": (idx >> i) & 1 == 1 for i in range(nf)}
        env.update({f"d{i + 1}": (idx >> (nf + i)) & 1 == 1 for i in range(nf)})
        env.update({ln: (idx >> (2 * nf + k)) & 1 == 1 for k, ln in enumerate(c.line_names)})
        for k, ln in enumerate(c.line_names):
            want = evaluate_array(c.equations[ln].expr, env, idx.shape)
            if not np.array_equal((lt[idx & ((1 << (2 * nf)) - 1)] >> k) & 1 == 1, want):
                raise ArgumentError("controller", f"line_table disagrees with the equation of {ln}")
        for i in range(nf):
            want = evaluate_array(c.equations[f"p{i + 1}"].expr, env, idx.shape)
            if not np.array_equal((pt >> i) & 1 == 1, want):
                raise ArgumentError("controller", f"pump_table disagrees with the equation of p{i + 1}")
        rng = np.random.default_rng(0)
        cc, dd = rng.random((5, 3, nf)) < 0.5, rng.random((5, 3, nf)) < 0.5
        if c.lines(cc, dd).shape != (5, 3, M):
            raise ArgumentError("controller", "lines(c, d) must return shape (..., M)")
        if c.pumps(cc, dd, rng.random((5, 3, M)) < 0.5).shape != (5, 3, nf):
            raise ArgumentError("controller", "pumps(c, d, b) must return shape (..., 2N)")
    from mhpsim.engine.trials import run_trials
    r = box((3, 2, 2) if c.dim == 3 else (3, 2))
    p = Params(distance=6.0, duration=20.0, sensor_noise=0.05, actuation_noise=0.05)
    one = run_trials(r, c, p, trials=4, seed=1)
    split = run_trials(r, c, p, trials=4, seed=1, batch_size=3, threads=1)
    if one != split:
        raise ArgumentError("controller", "results depend on the batch size")
