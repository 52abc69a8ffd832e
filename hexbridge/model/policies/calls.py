"""A policy's methods called and their results checked: ``kt(obs)`` gives a finite
number, ``following(share, kt)`` an array of the shares' shape of finite values; the
cost of a cell is then ``max(U + (1 - following(share, kt)), min_arc_cost)``
(docs/policies.md, "following"). Every failure is a one-line
:class:`~hexbridge.errors.PolicyError` naming the policy, the method, the aircraft and
the time; the policy's own exception is its ``__cause__``."""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

from ...errors import PolicyError
from .observation import Observation

_NUMBERS = (int, float, np.integer, np.floating)


def _where(aircraft: str, t: float) -> str:
    return f" (aircraft {aircraft}, t = {t:.2f} s)"


def call_kt(name: str, fn: Callable[[Observation], float], obs: Observation) -> float:
    """``fn(obs)`` as a finite float."""
    try:
        k = fn(obs)
    except Exception as exc:
        err = PolicyError(f"policy {name!r}, kt: raised {type(exc).__name__}: {exc}"
                          f"{_where(obs.aircraft, obs.t_s)}")
        raise err from exc
    if type(k) is not float:
        if isinstance(k, bool) or not isinstance(k, _NUMBERS):
            raise PolicyError(f"policy {name!r}, kt: returned {type(k).__name__} {k!r}, not a "
                              f"number{_where(obs.aircraft, obs.t_s)}")
        k = float(k)
    if not math.isfinite(k):
        raise PolicyError(f"policy {name!r}, kt: returned {k!r}; k_t must be a finite "
                          f"number{_where(obs.aircraft, obs.t_s)}")
    return k


def shares(view: np.ndarray) -> np.ndarray:
    """``T / max(sum(T), 1)`` per cell of an (n, 6, 6) routing view."""
    total = view.sum(axis=(-2, -1), keepdims=True)
    return view / np.maximum(total, 1.0)


def call_following(name: str, fn: Callable[[np.ndarray, float], np.ndarray],
                   view: np.ndarray, kt: float, aircraft: str, t: float) -> np.ndarray:
    """``fn(shares(view), kt)`` checked: a float64 array of the view's shape, finite."""
    share = shares(view)
    share.flags.writeable = False  # a pure function of its arguments: it may not change them
    try:
        out = fn(share, kt)
    except Exception as exc:
        err = PolicyError(f"policy {name!r}, following: raised {type(exc).__name__}: {exc}"
                          f"{_where(aircraft, t)}")
        raise err from exc
    try:
        arr = np.asarray(out, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise PolicyError(f"policy {name!r}, following: returned {type(out).__name__}, not "
                          f"an array of numbers{_where(aircraft, t)}") from exc
    if arr.shape != share.shape:
        raise PolicyError(f"policy {name!r}, following: returned shape {arr.shape}, the "
                          f"shares' shape is {share.shape}{_where(aircraft, t)}")
    if not np.isfinite(arr).all():
        raise PolicyError(f"policy {name!r}, following: returned non-finite values (nan or "
                          f"inf){_where(aircraft, t)}")
    return arr


def following_costs(U_cells: np.ndarray, F: np.ndarray, min_arc_cost: float,
                    closed: np.ndarray | None = None) -> np.ndarray:
    """(n, 6, 6) arc costs ``max(U + (1 - F), min_arc_cost)`` (miles), closed cells
    np.inf: the costs of ``cell_costs`` with the following term ``F``."""
    c = np.subtract(1.0, F)
    np.add(U_cells, c, out=c)
    np.maximum(c, float(min_arc_cost), out=c)
    if closed is not None:
        c[np.asarray(closed, dtype=bool)] = np.inf
    return c


def following_hold_costs(U_cell: np.ndarray, F_cell: np.ndarray, entry: int, held: int,
                         min_arc_cost: float) -> np.ndarray:
    """(6,) first-arc costs after a hold timeout (as ``hold_first_arc_costs``) with the
    following term ``F_cell`` (6, 6) of the aircraft's cell."""
    out = np.subtract(1.0, F_cell[entry, :])
    np.add(U_cell[held, :], out, out=out)
    np.maximum(out, float(min_arc_cost), out=out)
    out[held] = np.inf
    return out
