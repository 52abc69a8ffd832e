"""The report of a regime map (docs/regimes.md), in three steps each usable alone:
:mod:`.data` reads the folder, :mod:`.tables` computes the cells, answers and best
fixed k_t as DataFrames (which are also the CSV files), :mod:`.figures` draws from
them and :mod:`.page` lays out the HTML."""

from .data import RegimesData, is_regimes_dir, load_regimes
from .page import (
    RegimesReport,
    append_look,
    evaluate_regimes,
    write_regimes_report,
)
from .tables import all_decided, answers, best_fixed, cell_table, reached_look

__all__ = ["RegimesData", "RegimesReport", "all_decided", "answers", "append_look",
           "best_fixed", "cell_table", "evaluate_regimes", "is_regimes_dir",
           "load_regimes", "reached_look", "write_regimes_report"]
