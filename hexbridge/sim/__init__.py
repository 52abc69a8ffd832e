"""A run: the controller's loop coupled to SUMO (:mod:`.controller`), its tables
(:mod:`.tables`) and :func:`run_scenario` (:mod:`.run`), which writes a run folder.

Imports neither the studies, the reports nor the command line.
"""
