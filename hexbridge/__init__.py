"""hexbridge: SUMO co-simulation of self-organising air traffic on a hexagonal airspace.

The model (geometry, pattern map, costs, router, adaptive k_t, entropy) is
engine-free numpy code; the SUMO coupling lives in :mod:`hexbridge.sumo_adapter`.
"""

__version__ = "0.1.0"
