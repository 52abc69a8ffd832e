"""The pure statistics the reports call: t intervals, Welch and paired tests, Holm's
correction (:mod:`.inference`), and the verdict rule of a claim: per-seed log ratios,
their intervals, the decision, levels, seeds needed, ICC and design effect
(:mod:`.verdicts`), and the cells of a regime map: their level, verdict, seeds needed,
a row's answer and the bootstrap of the best option (:mod:`.regimes`).

numpy and scipy only: no pandas, no files, no other hexbridge layer.
"""
