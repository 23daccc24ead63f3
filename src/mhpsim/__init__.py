"""mhpsim: decentralized pose control of modular hydraulic-propulsion robots.

Main entry points:

* :mod:`mhpsim.lattice`: ``box(size, module_size)``, ``load_shape(path)``, :class:`Robot`
* :mod:`mhpsim.controllers`: ``get(name)``, the registry of Boolean controllers
* :mod:`mhpsim.params`: :class:`Params` (drag, distance, duration, dt, noise)
* :mod:`mhpsim.trials`: ``run_trials(robot, controller, params, trials, seed)``
"""
__version__ = "0.1.0"
