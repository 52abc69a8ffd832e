"""The claims report: read the folder (:mod:`.data`), evaluate the verdicts
(:mod:`.evaluate`), figures (:mod:`.figures`), the page (:mod:`.report`)."""
