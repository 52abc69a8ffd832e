"""The SUMO coupling, and the only package that imports libsumo, traci or sumolib:
edge ids and vehicle classes (:mod:`.edges`), the network generator
(:mod:`.netgen`), the vehicle-kernel facade (:mod:`.adapter`) and the replay files of
a run folder (:mod:`.replay`)."""
