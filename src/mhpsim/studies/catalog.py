"""The paper's five simulation studies as data (docs/studies.md).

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


def settings(study: str) -> list[dict]:
    """The settings of a paper study, each with a short label."""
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
    raise KeyError(study)


STUDIES = ("drag", "distance", "resolution", "actuation-noise", "sensor-noise")


def resolve(setting: dict):
    """(robot, Params) for a setting."""
    from mhpsim.model.robot import box
    from mhpsim.model.params import Params

    full = {**DEFAULTS, **{k: v for k, v in setting.items() if k != "label"}}
    robot = box(tuple(full.pop("size")), module_size=full.pop("module_size"))
    return robot, Params(**full)
