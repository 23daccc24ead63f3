"""The paper's five simulation studies, and the studies beyond the paper, as data (docs/studies.md).

A study is a list of settings; a setting is a dict of overrides of the defaults
(``size``, ``module_size`` and any :class:`mhpsim.params.Params` field).  Running
them with files, resumption and figures is the job of the study runner; this module
only says what the paper varied.
"""
from __future__ import annotations

DEFAULTS = {"size": (10, 10, 10), "module_size": 1.0, "drag": 20.0, "distance": 85.5, "duration": 1200.0}
CONTROLLERS = ("3d-0sp", "3d-2sp", "3d-5sp", "centralized")
RESOLUTIONS = (2, 3, 4, 5, 8, 10, 16, 20, 32, 40, 50, 64)


def _noise_levels():
    return [round(0.05 * i, 10) for i in range(21)]


#: moving-goal study: linear goal speeds as fractions of v_inf = 1/sqrt(c_d), circle radii in
#: body lengths and their speeds, the waypoint course (docs/moving-goals.md)
GOAL_SPEEDS = (0.0, 0.05, 0.1, 0.2, 0.3, 0.5, 0.7, 0.9)
CIRCLES = ((2, 0.25), (2, 0.5), (8, 0.25), (8, 0.5))
BODY_LENGTH = 10.0
COURSE = ((40.0, 0.0, 0.0), (40.0, 40.0, 0.0), (40.0, 40.0, 40.0), (80.0, 40.0, 40.0), (80.0, 80.0, 40.0))
COURSE_DURATION = 3000.0


def _moving_goal() -> list[dict]:
    import json
    import math
    v = 1.0 / math.sqrt(DEFAULTS["drag"])
    out = [{"label": f"linear {f:g} v_inf", "goal_motion": f"linear:{f * v!r}"} for f in GOAL_SPEEDS]
    for bl, f in CIRCLES:
        r = bl * BODY_LENGTH
        out.append({"label": f"circle r={bl} BL, {f:g} v_inf", "goal_motion": f"circle:{r!r}:{2 * math.pi * r / (f * v)!r}"})
    out.append({"label": "5 waypoints, 4 BL apart", "duration": COURSE_DURATION,
                "goal_motion": "waypoints:" + json.dumps([list(p) for p in COURSE])})
    return out


def settings(study: str) -> list[dict]:
    """The settings of a study, each with a short label."""
    if study == "drag":
        return [{"label": f"c_d=1.2^{k}", "drag": 1.2**k} for k in range(1, 31)]
    if study == "distance":
        return [{"label": f"{n} body lengths", "distance": d, "duration": t}
                for n, d, t in ((2, 25.5, 300.0), (8, 85.5, 1200.0), (32, 325.5, 4800.0))]
    if study == "resolution":
        return [{"label": f"{k}^3 modules", "size": (k, k, k), "module_size": 10.0 / k} for k in RESOLUTIONS]
    if study == "actuation-noise":
        return [{"label": f"P={p:g}", "actuation_noise": p} for p in _noise_levels()]
    if study == "sensor-noise":
        levels = [0.0, 0.001, 0.01] + _noise_levels()[1:]
        return [{"label": f"P={p:g}", "sensor_noise": p} for p in levels]
    if study == "moving-goal":
        return _moving_goal()
    if study == "shapes":
        return _shapes()
    if study == "robust-noise":
        return _robust_noise()
    if study == "synthesized":
        # issue #15's target grid: the drag study's c_d = 1.2^1 .. 1.2^26 and the distance study's three
        # settings (controllers.synthesis.grid(3, "target") in the study's own labels)
        return settings("drag")[:26] + [{**s, "label": f"{s['label']} (c_d=20)"} for s in settings("distance")]
    raise KeyError(study)


#: shapes study: the random polycubes (N modules, seed; half orthogonally convex) and the
#: controllers of each dimension (docs/shapes.md, docs/studies.md)
RANDOM_SHAPES = tuple((n, seed, oc) for n, seed in zip(range(100, 1001, 100), range(1, 11)) for oc in (False, True))


def SHAPES_CONTROLLERS() -> tuple:
    """The shapes study's controllers: every registered one and 3D-nonconvex (designed for it)."""
    from mhpsim import controllers as registry
    return registry.all_names() + ("3d-nonconvex",)


def shape_distance_duration(robot) -> tuple[float, float]:
    """(D, T) of the shapes study for any robot: D = 8 body lengths from face 1 (D = 8 L + L/2
    + r_g, L the largest extent; the paper's 85.5 cm for its 10 cm box) and T = 1200 s x D /
    85.5 cm (at least 300 s), the distance study's 8-body-length setting scaled to the shape."""
    import math
    L = float(robot.extent.max() * robot.module_size)
    d = 8 * L + L / 2 + 0.5
    d = max(d, math.ceil((robot.bounding_radius + 0.5) * 10 + 1) / 10)
    return round(d, 6), max(300.0, round(1200.0 * d / 85.5, 1))


def shape_setting(name: str, module_size: float = 1.0) -> dict:
    """A setting for one shape (``shape_distance_duration``) with its dimension's controllers."""
    from mhpsim.model.library import load
    r = load(name, module_size)
    d, t = shape_distance_duration(r)
    from mhpsim import controllers as registry
    ctls = [c for c in SHAPES_CONTROLLERS() if registry.get(c).dim == r.dim]
    return {"label": name, "shape": name, "distance": round(d, 6), "duration": t, "controllers": list(ctls)}


def _shapes() -> list[dict]:
    from mhpsim.model.library import names
    out = [shape_setting(n) for n in names()]
    out += [shape_setting(f"random-{n}-s{seed}{'-oc' if oc else ''}") for n, seed, oc in RANDOM_SHAPES]
    return out


#: The paper's studies, then ours (same runner, report and figures).
PAPER_STUDIES = ("drag", "distance", "resolution", "actuation-noise", "sensor-noise")
STUDIES = PAPER_STUDIES + ("moving-goal", "shapes", "robust-noise", "synthesized")
#: synthesized study: the registered synthesized controller (docs/synthesis.md "Own goal sensors")
SYNTH_CONTROLLERS = ("3d-synth",)

#: robust-noise study: the noise levels, the noise models and the controllers (docs/controllers.md "3D-robust")
ROBUST_SENSOR = (0.0, 0.001, 0.01, 0.05) + tuple(round(0.1 * i, 10) for i in range(1, 9)) + (0.85, 0.9, 1.0)
ROBUST_ACTUATION = tuple(round(0.1 * i, 10) for i in range(11))
ROBUST_MODELS = ("replace", "held")
ROBUST_CONTROLLERS = ("3d-0sp", "3d-2sp", "3d-5sp", "3d-robust")


def _robust_noise() -> list[dict]:
    out = []
    for model in ROBUST_MODELS:
        out += [{"label": f"sensor P={p:g} ({model})", "sensor_noise": p, "noise_model": model}
                for p in ROBUST_SENSOR]
        out += [{"label": f"actuation P={p:g} ({model})", "actuation_noise": p, "noise_model": model} for p in ROBUST_ACTUATION]
    return out


def goal_speed(params) -> float:
    """The goal's nominal speed, cm/s (linear, random walk: its speed; circle: 2 pi r / |period|;
    static 0; waypoints NaN)."""
    m = params.goal_motion
    return float("nan") if m.kind == "waypoints" else m.nominal_speed


def resolve(setting: dict):
    """(robot, Params) for a setting."""
    from mhpsim.model.robot import box
    from mhpsim.model.params import Params

    full = {**DEFAULTS, **{k: v for k, v in setting.items() if k not in ("label", "controllers")}}
    size, module_size = full.pop("size"), full.pop("module_size")
    if "shape" in full:
        from mhpsim.model.library import resolve as resolve_shape
        robot = resolve_shape(full.pop("shape"), module_size=module_size)
    else:
        robot = box(tuple(size), module_size=module_size)
    return robot, Params(**full)
