"""The report of one run folder, in steps: read the folder and make the tidy tables
(:mod:`.data`), draw the figures (:mod:`.figures`, the animation :mod:`.animation`, the
lon/lat pattern map :mod:`.geo`), compose the page (:mod:`.report`)."""
