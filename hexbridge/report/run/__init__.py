"""The report of one run folder (:mod:`.report`) and its lon/lat pattern figure
(:mod:`.geo`)."""
