"""The bootstrap interval of the best k_t per volume (hexbridge.report.calibration.report)."""

from __future__ import annotations

import numpy as np
import pandas as pd

from hexbridge.report.calibration.report import best_kt_intervals


def _runs(times: dict[float, list[float]], volume: int = 10) -> pd.DataFrame:
    rows = []
    for kt, ts in times.items():
        for seed, t in enumerate(ts, start=1):
            rows.append({"volume": volume, "kt": kt, "seed": seed, "ok": True,
                         "time_mean_s": t})
    return pd.DataFrame(rows)


def test_a_clear_best_kt_has_a_point_interval():
    runs = _runs({0.0: [100, 101, 99, 100], 3.0: [200, 201, 199, 202]})
    iv = best_kt_intervals(runs).iloc[0]
    assert (iv.best_kt_lo, iv.best_kt_hi, iv.best_kt_share) == (0.0, 0.0, 1.0)
    assert iv.bootstrap_seeds == 4


def test_seeds_that_disagree_widen_the_interval_and_the_draws_are_paired():
    # seed by seed, k_t = 3 wins on seeds 1-2 and k_t = 0 on seeds 3-4: resampled seeds
    # pick either; the point estimate (means 150 against 151) is k_t = 0
    runs = _runs({0.0: [200, 200, 100, 100], 3.0: [101, 101, 201, 201]})
    iv = best_kt_intervals(runs).iloc[0]
    assert (iv.best_kt_lo, iv.best_kt_hi) == (0.0, 3.0)
    assert 0.2 < iv.best_kt_share < 0.8
    # the same runs give the same interval (a fixed random stream)
    assert best_kt_intervals(runs).equals(best_kt_intervals(runs))


def test_one_seed_or_a_failed_run_gives_no_interval():
    one = best_kt_intervals(_runs({0.0: [100], 3.0: [200]})).iloc[0]
    assert np.isnan(one.best_kt_lo) and one.bootstrap_seeds == 1
    runs = _runs({0.0: [100, 100, 100], 3.0: [200, 200, 200]})
    runs.loc[(runs["kt"] == 3.0) & (runs["seed"] == 2), "ok"] = False  # seed 2 drops out
    iv = best_kt_intervals(runs).iloc[0]
    assert iv.bootstrap_seeds == 2 and iv.best_kt_lo == iv.best_kt_hi == 0.0
