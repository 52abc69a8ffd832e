"""The audit report: read the folder (:mod:`.data`), the page (:mod:`.report`)."""
