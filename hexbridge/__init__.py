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
  :mod:`hexbridge.outputs` (the run and study folder layout).
"""

__version__ = "0.1.0"
