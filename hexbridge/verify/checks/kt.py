"""k_t (docs/model.md section 8): the k_t history follows the update period and the curve (or
the fixed value; a policy of a researcher's own, docs/policies.md: finite values); each
decision used the aircraft's current k_t."""

from __future__ import annotations

import bisect
import math
from typing import Any

from ...model.kt import KtCurve
from ...model.policies import Curve, Fixed, spec_of
from ..index import RunIndex, col


def _builtin_law(sc: Any) -> tuple[float | None, KtCurve | None]:
    """The fixed value or the curve of a run whose policy is a built-in (docs/policies.md);
    (None, None) for a policy of its own, whose k_t is only required finite."""
    name, params = spec_of(sc.kt)
    if name == "fixed":
        return Fixed(**params).value, None
    if name == "curve":
        return None, Curve(**params).curve
    return None, None


def check_kt(ix: RunIndex) -> None:
    """docs/model.md section 8: the k_t history follows the update period and the curve (or the
    fixed value); each decision used the aircraft's current k_t."""
    ix.require("aircraft", "decisions")
    sc, tol, dt = ix.sc, ix.tol, ix.dt
    by_ac = {aid: list(rows) for aid, rows in ix.kt_rows.items()}
    fixed, curve = _builtin_law(sc)
    upd = sc.kt.update_s
    kt_hist: dict[str, tuple[list[float], list[float]]] = {}
    for a in ix.order:
        rows = by_ac.pop(a.id, [])
        if a.status == "waiting":
            if rows:
                raise ix.fail("k_t", a.id, a.origin_cell, rows[0][0],
                              "never entered but has k_t updates")
            continue
        rows.sort(key=lambda r: r[0])
        if a.direct:  # docs/model.md, Extensions: k_t = 0 for good, never updated
            if rows:
                raise ix.fail("k_t", a.id, None, rows[0][0],
                              "a direct aircraft has k_t updates")
            kt_hist[a.id] = ([a.entry_s], [0.0])
            continue
        if not rows or abs(rows[0][0] - a.entry_s) > tol:
            raise ix.fail("k_t", a.id, a.origin_cell, a.entry_s,
                          "no k_t set on entering the airspace")
        # entrants admitted at the last step stand at their origin a step later
        end = a.exit_s if a.status == "arrived" else ix.t_last + dt
        for n, (t, k, rho) in enumerate(rows):
            due = a.entry_s + n * upd
            if not (due - tol <= t <= due + dt + tol) or t > end + tol:
                raise ix.fail("k_t", a.id, None, t,
                              f"k_t update {n} at {t:.3f} s, due at {due:.3f} s")
            if fixed is not None:
                if k != fixed:
                    raise ix.fail("k_t", a.id, None, t,
                                  f"k_t {k!r} in fixed mode with value {fixed!r}")
            elif curve is not None:
                if not (rho > 0 and math.isclose(k, float(curve(rho)), rel_tol=1e-12,
                                                 abs_tol=1e-15)):
                    raise ix.fail("k_t", a.id, None, t,
                                  f"k_t {k!r} is not the curve at rho = {rho!r}")
            elif not math.isfinite(k):  # a policy's own law: any finite k_t
                raise ix.fail("k_t", a.id, None, t, f"k_t {k!r} is not finite")
        if math.isfinite(end) and end - rows[-1][0] > upd + dt + tol:
            raise ix.fail("k_t", a.id, None, rows[-1][0] + upd,
                          "k_t update missing before the exit")
        kt_hist[a.id] = ([r[0] for r in rows], [r[1] for r in rows])
    for aid, rows in by_ac.items():
        raise ix.fail("k_t", aid, None, rows[0][0], "not in the aircraft table")
    de = ix.t["decisions"]
    if not len(de):
        return
    for k, (aid, t, kv) in enumerate(zip(col(de, "aircraft_id"),
                                         col(de, "t_s").astype(float),
                                         col(de, "k_t").astype(float), strict=True)):
        times, vals = kt_hist[str(aid)]
        hi = bisect.bisect_right(times, t + tol) - 1
        lo = bisect.bisect_left(times, t - tol) - 1
        ok = {float(vals[m]) for m in (lo, hi) if m >= 0}
        if float(kv) not in ok:
            raise ix.fail("k_t", str(aid), int(ix.de.cell[k]), t,
                          f"decision used k_t {float(kv)!r}, the aircraft's k_t was "
                          f"{' or '.join(map(repr, sorted(ok))) or 'never set'}")
