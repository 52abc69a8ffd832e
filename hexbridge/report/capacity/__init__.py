"""The capacity report of a capacity study (:mod:`.report`)."""
