"""The report of a finished study: read the folder (:mod:`.data`), tidy tables
(:mod:`.tables`), figures (:mod:`.figures`, :mod:`.fleet`), the page (:mod:`.html`),
composed by :mod:`.report`."""
