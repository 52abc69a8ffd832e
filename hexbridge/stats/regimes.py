"""The statistics of a regime map (docs/regimes.md): pure functions, no files.

A cell is one policy row at one traffic volume. Its effect is that of
:mod:`hexbridge.stats.verdicts`: the per-seed log ratios ``l_s = ln(m_row(s) /
m_baseline(s))`` of the measure at the same volume and seed, ``exp(mean l) - 1`` with
the Student-t interval of ``mean l`` carried through ``exp``. Level: familywise 95% per
row, ``alpha = 0.05 / volumes / looks`` (Bonferroni over the row's volumes and the
planned looks).

Verdict of a cell (:func:`decide_cell`), effect interval ``[lo, hi]`` as fractions:
``pays`` if it lies below 0, ``costs`` if it lies above 0, ``no difference`` if it
lies inside [-2%, +2%], otherwise ``undecided``.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from .verdicts import FAMILY_ALPHA, NO_EFFECT, SEEDS_CAP, LogInterval

PAYS, COSTS, NO_DIFFERENCE, UNDECIDED = "pays", "costs", "no difference", "undecided"
CELL_VERDICTS = (PAYS, COSTS, NO_DIFFERENCE, UNDECIDED)


def cell_level(n_volumes: int, n_looks: int = 1, family: float = FAMILY_ALPHA) -> float:
    """The two-sided alpha of each cell of a row: ``family / n_volumes / n_looks``."""
    if n_volumes < 1 or n_looks < 1:
        raise ValueError(f"a row needs >= 1 volume and >= 1 look, got {n_volumes}, "
                         f"{n_looks}")
    return family / n_volumes / n_looks


def decide_cell(lo: float, hi: float) -> str:
    """``pays``, ``costs``, ``no difference`` or ``undecided`` (module docstring)."""
    if not (math.isfinite(lo) and math.isfinite(hi)):
        return UNDECIDED
    if hi < 0:
        return PAYS
    if lo > 0:
        return COSTS
    if -NO_EFFECT <= lo and hi <= NO_EFFECT:
        return NO_DIFFERENCE
    return UNDECIDED


def cell_seeds_needed(iv: LogInterval, alpha: float, cap: int = SEEDS_CAP) -> int | None:
    """The fewest seeds (more than the cell has) at which, with its observed mean and sd
    of the log ratios kept and the interval at the same ``alpha``, the cell would be
    decided; None when no count up to ``cap`` decides it, or without an sd."""
    from scipy import stats

    if not (math.isfinite(iv.mean_log) and math.isfinite(iv.sd_log)):
        return None
    start = iv.n + 1
    if start > cap:
        return None
    ns = np.arange(start, cap + 1)
    half = stats.t.ppf(1.0 - alpha / 2.0, ns - 1) * iv.sd_log / np.sqrt(ns)
    lo, hi = np.expm1(iv.mean_log - half), np.expm1(iv.mean_log + half)
    ok = (hi < 0) | (lo > 0) | ((lo >= -NO_EFFECT) & (hi <= NO_EFFECT))
    return int(ns[int(np.argmax(ok))]) if ok.any() else None


def row_answer(row: str, volumes: Sequence[int], verdicts: Sequence[str],
               effects: Sequence[float], densities: Sequence[float] | None = None) -> str:
    """One sentence: the volumes (and, given ``densities`` in aircraft per square mile,
    the densities) where ``row`` pays, costs and makes no difference against the
    baseline, with the range of its effects there; "pays from N on" when it pays at N
    and at every larger volume of the map."""
    vols = list(volumes)
    by = {v: [n for n, x in zip(vols, verdicts, strict=True) if x == v] for v in
          CELL_VERDICTS}
    eff = dict(zip(vols, effects, strict=True))
    dens = dict(zip(vols, densities, strict=True)) if densities is not None else {}

    def span(ns: list[int]) -> str:
        xs = [100 * abs(eff[n]) for n in ns if math.isfinite(eff[n])]
        if not xs:
            return ""
        lo, hi = min(xs), max(xs)
        return f" by {lo:.0f}%" if round(lo) == round(hi) else f" by {lo:.0f}-{hi:.0f}%"

    def where(ns: list[int], tail: bool = False) -> str:
        if not dens:
            return ""
        d = [1000 * dens[n] for n in ns]
        if tail:
            return f" ({d[0]:.1f} per 1,000 sq mi and above)"
        rng = f"{d[0]:.1f}" if len(d) == 1 else f"{min(d):.1f}-{max(d):.1f}"
        return f" ({rng} per 1,000 sq mi)"

    def at(ns: list[int]) -> str:
        return "at " + ", ".join(str(n) for n in ns) + " aircraft" + where(ns)

    parts = []
    pays = by[PAYS]
    if pays:
        tail = [n for n in vols if n >= pays[0]]
        if len(pays) > 1 and pays == tail:
            parts.append(f"pays from {pays[0]} aircraft on{where(pays, True)}{span(pays)}")
        elif pays == tail:
            parts.append(f"pays {at(pays)} (the largest volume){span(pays)}")
        else:
            parts.append(f"pays {at(pays)}{span(pays)}")
    if by[COSTS]:
        parts.append(f"costs {at(by[COSTS])}{span(by[COSTS])}")
    if by[NO_DIFFERENCE]:
        parts.append(f"makes no difference (within 2%) {at(by[NO_DIFFERENCE])}")
    if by[UNDECIDED]:
        parts.append(f"is undecided {at(by[UNDECIDED])}")
    return f"{row} " + ("; ".join(parts) if parts else "has no cell to judge") + "."


def best_option_bootstrap(values: np.ndarray, options: Sequence[float], level: float = 0.95,
                          draws: int = 2000, seed: int = 20250101
                          ) -> tuple[float, float, float, float]:
    """The option (a column of ``values``, seeds x options, smaller is better) with the
    least mean over seeds, and an equal-tailed bootstrap interval of that choice: the
    seeds resampled with replacement, the same draw for every option (the options share
    their seeds), ties to the first (smaller) option. Returns (best, lo, hi, share of
    draws that pick the best); nan bounds with fewer than 2 seeds."""
    v = np.asarray(values, float)
    opts = np.asarray(options, float)
    if v.ndim != 2 or v.shape[1] != len(opts) or not v.shape[0]:
        return math.nan, math.nan, math.nan, math.nan
    point = float(opts[int(np.argmin(v.mean(axis=0)))])
    if v.shape[0] < 2:
        return point, math.nan, math.nan, math.nan
    rng = np.random.default_rng(seed)
    pick = rng.integers(0, v.shape[0], size=(draws, v.shape[0]))
    best = opts[np.argmin(v[pick].mean(axis=1), axis=1)]
    tail = (1.0 - level) / 2.0
    return (point, float(np.quantile(best, tail, method="inverted_cdf")),
            float(np.quantile(best, 1.0 - tail, method="inverted_cdf")),
            float(np.mean(best == point)))
