"""Reports of finished studies: summary tables with 95% intervals, tests, figures, one
HTML page (:mod:`.study.report`), the report of one run folder (:mod:`.run.report`),
and the k_t calibration (:mod:`.calibration.report`).

This layer reads tables and the study folder layout only (:mod:`hexbridge.outputs`,
:mod:`hexbridge.results`): no study code, no Dask, no SUMO, no simulation.
"""

from ..errors import CalibrationError, ReportError
from .calibration.report import CalibrationResult, Fit, fit_sigmoid, sigmoid, write_calibration
from .run.report import RunReport, is_run_dir, write_run_report
from .study.report import (
    Interval,
    Report,
    StudyData,
    comparison_table,
    cross_comparison_table,
    holm,
    load_study_data,
    mean_series,
    paired_tests,
    pattern_counts,
    summary_table,
    t_interval,
    welch_test,
    write_report,
)

__all__ = [
    "CalibrationError", "CalibrationResult", "Fit", "Interval", "Report", "ReportError",
    "RunReport", "is_run_dir", "write_run_report",
    "StudyData", "comparison_table", "cross_comparison_table", "fit_sigmoid", "holm",
    "load_study_data", "mean_series", "paired_tests", "pattern_counts", "sigmoid",
    "summary_table", "t_interval", "welch_test", "write_calibration", "write_report",
]
