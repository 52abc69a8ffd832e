"""Planned looks, shared by the reports of folders that are judged look by look (a
claims folder, a regime map): which look every run has reached, and the sentence that
says at which look a page is evaluated and why."""

from __future__ import annotations

from collections.abc import Sequence

import pandas as pd

NOT_REACHED = ("pending", "not_run")  # a run not made yet: its look is not reached


def reached_look(runs: pd.DataFrame, seeds: Sequence[int], looks: Sequence[int]
                 ) -> tuple[int, bool]:
    """(seeds, planned): the largest planned look whose runs (``runs``, with ``seed``
    and ``status``) have all ended (finished or failed), and True; or, before the first
    look, the most of ``seeds`` in order (at least 2) whose runs have all ended, and
    False (0 when fewer than 2 have)."""
    ended = runs.assign(ended=~runs["status"].isin(NOT_REACHED))
    by_seed = ended.groupby("seed")["ended"].all()
    n = 0
    for s in seeds:
        if not bool(by_seed.get(s, False)):
            break
        n += 1
    planned = [k for k in looks if k <= n]
    if planned:
        return planned[-1], True
    return (n if n >= 2 else 0), False


def look_note(looks: Sequence[int], seeds: int, planned: bool, stopped: bool = False,
              decided: str = "every claim decided") -> str:
    """Which look a page is evaluated at, and why (one sentence). ``decided`` says what
    stopping before the last look means (``every cell decided`` for a regime map)."""
    shown = ", ".join(map(str, looks)) or "none"
    if planned and stopped:
        last = seeds == looks[-1]
        return (f"Evaluated at {seeds} seeds: the look at which the until-decided run "
                f"stopped ({'the last planned look' if last else decided}). "
                f"Planned looks: {shown} seeds.")
    if planned:
        later = [k for k in looks if k > seeds]
        why = (f"the largest planned look that every run has reached (the next, {later[0]} "
               f"seeds, is not complete)" if later else "the last planned look")
        return f"Evaluated at {seeds} seeds: {why}. Planned looks: {shown} seeds."
    if seeds:
        return (f"Evaluated at {seeds} seeds, which is not a planned look: no planned look "
                f"({shown} seeds) has all its runs yet, and the first {seeds} seeds have. "
                f"The level is that of the planned looks, so a verdict here is provisional.")
    return f"No seed has all its runs yet: nothing to evaluate. Planned looks: {shown} seeds."
