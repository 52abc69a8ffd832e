"""The model, engine-free: hex geometry, the traffic pattern map, arc costs, the
router, adaptive k_t, entropy, the traffic draws and the scenario's parameters
(:mod:`.config`); ``_speedups.c`` holds the router's and the costs' hot kernels in C,
``_entropy.c`` the entropy tracker's sums.

Nothing here imports another hexbridge layer, nor libsumo, traci or sumolib
(tests/test_layers.py).
"""
