"""hexbridge: SUMO co-simulation of self-organising air traffic on a hexagonal airspace.

Layers (each a package; tests/test_layers.py checks the arrows):

* :mod:`hexbridge.model`: the engine-free model (geometry, pattern map, costs,
  router, adaptive k_t, entropy, traffic draws, the scenario's parameters);
* :mod:`hexbridge.sumo`: the SUMO coupling (edge ids, network generator, the
  vehicle-kernel facade, replay files), the only package that imports libsumo/traci;
* :mod:`hexbridge.sim`: the run loop, its tables and ``run_scenario``;
* :mod:`hexbridge.verify`: the invariants checked on a run's tables;
* :mod:`hexbridge.study`, :mod:`hexbridge.report` (calibration included) and
  :mod:`hexbridge.cli`;
* beside them :mod:`hexbridge.errors` (the user-facing errors) and
  :mod:`hexbridge.outputs` (the run and study folder layout), and the Python API
  (:mod:`hexbridge.api`): ``hexbridge.run``, ``hexbridge.load_run``,
  ``hexbridge.run_study``, ``hexbridge.run_until_decided``, ``hexbridge.make_report``,
  ``hexbridge.netgen``.
"""

from ._version import __version__

# the Python API (hexbridge.api, docs/api.md), imported on first use so that
# ``import hexbridge`` stays light
__all__ = ["Run", "__version__", "load_run", "make_report", "netgen", "run", "run_study",
           "run_until_decided", "scenario"]


def __getattr__(name: str):
    if name in __all__:
        from . import api

        exports = {"Run": api.Run, "load_run": api.load_run, "netgen": api.netgen,
                   "run": api.run, "run_study": api.run_study, "scenario": api.scenario,
                   "make_report": api.make_report,
                   "run_until_decided": api.run_until_decided}
        if name in exports:
            return exports[name]
    raise AttributeError(f"module 'hexbridge' has no attribute {name!r}")
