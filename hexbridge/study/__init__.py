"""Comparison and calibration studies: a study file (:mod:`.spec`) and its runs on
Dask (:mod:`.execute`), one task per (configuration, seed), resumable. The study as
its folder holds it and the per-run measures are in :mod:`hexbridge.results` (the
reports read them from there); their names are importable from here too.

Importing this package stays light: Dask and the simulation are imported when a
study runs.
"""

from ..errors import StudyError
from ..outputs import FINAL_STATUSES, STUDY_INFO, STUDY_RESOLVED, STUDY_TABLE
from ..results.measures import entropy_decreases, run_measures
from ..results.row_measures import MEASURE_COLUMNS, table_measures
from . import audit, capacity, claims, regimes  # noqa: F401 - each registers its kind (.kinds)
from .execute import (
    STUDY_COLUMNS,
    RunTask,
    StudyResult,
    code_fingerprint,
    default_study_dir,
    default_workers,
    prepare_networks,
    reusable_row,
    run_dir_for,
    run_study,
    run_task,
    study_table,
)
from .spec import (
    CalibrationSpec,
    ConfigSpec,
    Study,
    calibration_config_name,
    calibration_configs,
    check_scheduler_address,
    dump_study,
    flatten_overrides,
    load_study,
    read_study_dir,
    study_from_dict,
)

__all__ = [
    "FINAL_STATUSES", "MEASURE_COLUMNS", "STUDY_COLUMNS", "STUDY_INFO", "STUDY_RESOLVED",
    "STUDY_TABLE",
    "CalibrationSpec", "ConfigSpec", "RunTask", "Study", "StudyError", "StudyResult",
    "calibration_config_name", "calibration_configs", "check_scheduler_address",
    "code_fingerprint", "default_study_dir", "default_workers", "dump_study",
    "entropy_decreases", "flatten_overrides", "load_study",
    "prepare_networks", "read_study_dir", "reusable_row", "run_dir_for", "run_measures",
    "run_study", "run_task", "study_from_dict", "study_table", "table_measures",
]
