"""What run and study folders hold, read back for the workers and the reports alike:
the study of a study folder (:mod:`.spec`: :class:`~.spec.Study`,
:func:`~.spec.read_study_dir`), the per-run measures claims are judged on
(:mod:`.measures`) and each run's measures in its row of ``study.parquet``
(:mod:`.row_measures`).

Below both :mod:`hexbridge.study` (which runs studies) and :mod:`hexbridge.report`
(which reads them): this layer imports the model and :mod:`hexbridge.outputs` only.
"""
