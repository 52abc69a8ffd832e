"""Other tools' formats written from a run folder's tables: the BlueSky scenario
(:mod:`.bluesky`), trajectories on the columns of the ``traffic`` library
(:mod:`.trajectories`), the flight path between cell-edge midpoints
(:mod:`.flightpath`), the atmosphere conversion (:mod:`.atmosphere`) and the GeoJSON
layers of a geo-referenced run (:mod:`.geojson`).

This layer reads tables and folders only; it imports no report, no SUMO and no
simulation.
"""
