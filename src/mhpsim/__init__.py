"""mhpsim: decentralized pose control of modular hydraulic-propulsion robots.

The public API (docs/api.md)::

    import mhpsim
    robot = mhpsim.box((10, 10, 10))                 # or mhpsim.shape("my.json" | cells)
    ctl = mhpsim.controller("3d-2sp")                 # or a path to a .ctl file
    df = mhpsim.run(robot, ctl, mhpsim.Params(drag=20.0), trials=100, seed=0)
    ro = mhpsim.rollout(robot, ctl, trials=3, stride=10)   # arrays (trials, steps, ...)
    mhpsim.check_controller(ctl)

Sub-packages: ``model`` (robot, params, rotation), ``physics`` (sensing, contact,
actuation, drag, dynamics, quasistatic: the NumPy oracle's laws and set-up
computations), ``controllers`` (notation, Boolean, centralized, registry),
``engine`` (plan, kernels, rng, trials, recording, oracle), ``analysis``,
``studies``, ``viz``; ``cli`` is the ``mhpsim`` command.  Names are loaded lazily so
that ``import mhpsim`` stays light.
"""
__version__ = "0.2.0"

__all__ = ["box", "shape", "controller", "Params", "run", "rollout", "check_controller", "MhpsimError",
           "ArgumentError", "__version__"]


def __getattr__(name):
    if name in ("MhpsimError", "ArgumentError"):
        from mhpsim import errors
        return getattr(errors, name)
    if name in __all__:
        from mhpsim import api
        return getattr(api, name)
    raise AttributeError(f"module 'mhpsim' has no attribute {name!r}")
