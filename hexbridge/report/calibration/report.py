"""Calibration of the adaptive k_t curve (docs/model.md sections 8 and 10).

A calibration study (``kind = "calibration"``) runs, for each constant traffic
volume N and each fixed k_t, the ``constant`` traffic of the controller: N aircraft
released at t = 0 and a new one whenever one leaves, until ``traffic.duration_s``.
This module reads the finished runs and:

* measures, per run, the aircraft that entered between ``traffic.warmup_s`` and
  ``traffic.duration_s`` (earlier ones fill an empty airspace, later ones fly while it
  drains): their mean travel time if they all arrived; since gridlocks happen at high
  volumes, the measure used to choose k_t is their mean time in the airspace with the
  ones that never arrived counted up to the run end (equal to the mean travel time
  when everybody arrived, and a penalty otherwise);
* averages per (N, k_t) over seeds and takes the best k_t per density
  ``rho = N / grid.reference_area`` (aircraft per square mile; ties go to the
  smaller k_t), with a bootstrap interval over the seeds (:func:`best_kt_intervals`);
* fits ``k_t = K / (1 + exp(-(rho / a - b)))`` with ``scipy.optimize.curve_fit`` and
  writes ``[kt] k_max = K, slope = a, intercept = b`` as a TOML snippet.

Outputs go to ``STUDY_DIR/calibration/``: ``runs.csv``, ``sweep.csv``,
``best_kt.csv``, ``kt-fit.toml``, ``calibration.png`` and ``report.html``.
"""

from __future__ import annotations

import html
import math
import time
import warnings
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from ..._version import __version__
from ...errors import CalibrationError
from ...model.config import load_toml, scenario_from_dict
from ...model.config.kt import KtConfig
from ...model.kt import KtCurve
from ...outputs import (
    RESOLVED_CONFIG,
    STUDY_TABLE,
    atomic_write_text,
    is_finished,
    read_marker,
    refused_run,
    run_name,
    study_run_dir,
)
from ...results.spec import Study, read_study_dir


@dataclass(frozen=True)
class Fit:
    """Fitted constants of ``K / (1 + exp(-(rho / a - b)))`` (rho in aircraft / sq mi)."""

    k_max: float
    slope: float
    intercept: float
    rmse: float
    n_points: int

    def __call__(self, rho: Any) -> Any:
        return sigmoid(np.asarray(rho, float), self.k_max, self.slope, self.intercept)

    def toml(self, comment: str = "") -> str:
        lines = [f"# {ln}" for ln in comment.splitlines()] if comment else []
        lines += ["# k_t = k_max / (1 + exp(-(rho / slope - intercept))), rho in aircraft per "
                  "square mile", "[kt]", f"k_max = {self.k_max!r}", f"slope = {self.slope!r}",
                  f"intercept = {self.intercept!r}"]
        return "\n".join(lines) + "\n"


@dataclass
class CalibrationResult:
    runs: pd.DataFrame
    sweep: pd.DataFrame
    best: pd.DataFrame
    fit: Fit | None
    fit_message: str
    files: dict[str, Path] = field(default_factory=dict)
    warnings: tuple[str, ...] = ()  # what the fit cannot tell (fit_warnings)
    damaged: list[str] = field(default_factory=list)  # refused runs, one line each


def fit_warnings(fit: Fit | None, kt_values: Any, k_upper: float) -> tuple[str, ...]:
    """What a fit cannot tell, one sentence each: an exactly determined fit (as many
    densities as its 3 parameters: it passes through every point), a k_max above the
    largest k_t tried (the sweep does not reach the curve's ceiling), a k_max on the
    fit's upper bound ``k_upper``."""
    if fit is None:
        return ()
    out = []
    if fit.n_points <= 3:
        out.append(f"the fit is exactly determined: {fit.n_points} densities for 3 "
                   f"parameters, so it passes through every point; add volumes or seeds")
    top = float(max(kt_values))
    if fit.k_max > top * (1 + 1e-9):
        out.append(f"k_max = {fit.k_max:.4g} is above the largest k_t tried ({top:g}): the "
                   f"sweep does not reach the curve's ceiling")
    if fit.k_max >= k_upper * (1 - 1e-6):
        out.append(f"k_max sits on the fit's upper bound ({k_upper:g}): the data do not "
                   f"pin it")
    return tuple(out)


def sigmoid(rho: Any, k: float, a: float, b: float) -> Any:
    """``k / (1 + exp(-(rho / a - b)))``: the k_t curve of the model
    (:class:`hexbridge.model.kt.KtCurve`) with k_max ``k``, slope ``a``, intercept ``b``."""
    return KtCurve(float(k), float(a), float(b))(np.asarray(rho, float))


def _config_values(st: Study, name: str) -> tuple[int, float]:
    ov = st.config(name).override_dict
    return int(ov["traffic.volume"]), float(ov["kt.value"])


def run_measures(st: Study, study_dir: Path, damaged: list[str] | None = None
                 ) -> pd.DataFrame:
    """One row per run of the study table: volume, k_t, seed, status and the measures of
    the aircraft that entered in [warmup_s, duration_s]. A finished run whose files no
    longer match its ``run.json`` is refused as the study report refuses it
    (:func:`hexbridge.outputs.refused_run`): not ok, status ``damaged: ...``, its line
    appended to ``damaged``."""
    try:
        table = pd.read_parquet(study_dir / STUDY_TABLE)
    except (OSError, ValueError) as exc:
        raise CalibrationError(f"{study_dir / STUDY_TABLE}: cannot read ({exc})") from None
    rows = []
    for r in table.itertuples(index=False):
        vol, kt = _config_values(st, r.config)
        rd = study_run_dir(study_dir, r.config, r.seed)
        m = read_marker(rd)
        ok = is_finished(m)
        row: dict[str, Any] = {"config": r.config, "volume": vol, "kt": kt, "seed": int(r.seed),
                               "status": r.status, "ok": ok, "aircraft": 0, "arrived": 0,
                               "travel_mean_s": math.nan, "time_mean_s": math.nan}
        line = refused_run(rd, m, run_name(r.config, r.seed)) if ok else None
        if line:
            row.update(ok=False, status="damaged: " + line.split(": ", 1)[1])
            if damaged is not None:
                damaged.append(line)
        elif ok:
            try:
                ac = pd.read_parquet(rd / "aircraft.parquet")
                cfg = load_toml(rd / RESOLVED_CONFIG)
            except (OSError, ValueError) as exc:
                row.update(ok=False, status=f"unreadable: {exc}")
                rows.append(row)
                continue
            tr = cfg.get("traffic", {})
            lo, hi = float(tr.get("warmup_s", 0.0)), float(tr.get("duration_s", math.inf))
            w = ac[(ac["entry_s"] >= lo) & (ac["entry_s"] <= hi)]
            arr = w[w["status"] == "arrived"]
            row.update(aircraft=len(w), arrived=len(arr),
                       travel_mean_s=float(arr["travel_s"].mean()) if len(arr) else math.nan,
                       time_mean_s=float(w["time_in_airspace_s"].mean()) if len(w)
                       else math.nan)
        rows.append(row)
    return pd.DataFrame(rows)


def sweep_table(runs: pd.DataFrame) -> pd.DataFrame:
    """Per (volume, k_t): run counts and the means over seeds of the per-run measures."""
    from ...stats.inference import t_interval

    rows = []
    for (vol, kt), g in runs.groupby(["volume", "kt"], sort=True):
        ok = g[g["ok"]]
        ci = t_interval(ok["time_mean_s"])
        rows.append({
            "volume": int(vol), "kt": float(kt), "runs": len(g), "runs_ok": len(ok),
            "complete": int((ok["status"] == "complete").sum()),
            "gridlock": int((ok["status"] == "gridlock").sum()),
            "stalled": int((ok["status"] == "stalled").sum()),
            "max_time": int((ok["status"] == "max_time").sum()),
            "failed": int((~g["ok"]).sum()), "aircraft": int(ok["aircraft"].sum()),
            "never_arrived": int((ok["aircraft"] - ok["arrived"]).sum()),
            "travel_mean_s": float(ok["travel_mean_s"].mean()) if len(ok) else math.nan,
            "time_mean_s": ci.mean, "time_ci_lo_s": ci.lo, "time_ci_hi_s": ci.hi,
        })
    return pd.DataFrame(rows)


def best_kt(sweep: pd.DataFrame, reference_area: float) -> pd.DataFrame:
    """Per volume, the k_t with the least mean time in the airspace (ties: smaller k_t)."""
    rows = []
    for vol, g in sweep.groupby("volume", sort=True):
        g = g[np.isfinite(g["time_mean_s"])].sort_values("kt")
        if not len(g):
            continue
        k = int(np.argmin(g["time_mean_s"].to_numpy()))
        b = g.iloc[k]
        # for comparison only: the choice by arrived aircraft alone (blind to gridlocks)
        tr = g["travel_mean_s"].to_numpy(float)
        alt = float(g["kt"].iloc[int(np.nanargmin(tr))]) if np.isfinite(tr).any() else math.nan
        rows.append({"volume": int(vol), "rho": vol / reference_area, "best_kt": float(b["kt"]),
                     "time_mean_s": float(b["time_mean_s"]),
                     "travel_mean_s": float(b["travel_mean_s"]),
                     "never_arrived": int(b["never_arrived"]),
                     "gridlock_runs": int(b["gridlock"]), "stalled_runs": int(b["stalled"]),
                     "max_time_runs": int(b["max_time"]), "best_kt_arrived_only": alt})
    return pd.DataFrame(rows, columns=["volume", "rho", "best_kt", "time_mean_s",
                                       "travel_mean_s", "never_arrived", "gridlock_runs",
                                       "stalled_runs", "max_time_runs", "best_kt_arrived_only"])


BOOTSTRAP_DRAWS = 2000
BOOTSTRAP_SEED = 20250101  # a fixed stream: the interval is the same for the same runs


def best_kt_intervals(runs: pd.DataFrame, level: float = 0.95,
                      draws: int = BOOTSTRAP_DRAWS) -> pd.DataFrame:
    """Per volume, a bootstrap interval of the best k_t over the seeds.

    The seeds are resampled with replacement, the same draw for every k_t of a volume
    (configurations share their seeds, so their runs are paired); each draw takes the
    k_t with the least mean time in the airspace (ties: smaller k_t), as
    :func:`best_kt` does. ``best_kt_lo``/``best_kt_hi`` are the draws' equal-tailed
    percentiles at ``level``, ``best_kt_share`` the share of draws that pick the point
    estimate. Needs at least 2 seeds with a finished run at every k_t of the volume
    (NaN otherwise); only those seeds are drawn from."""
    rng = np.random.default_rng(BOOTSTRAP_SEED)
    rows = []
    ok = runs[runs["ok"] & np.isfinite(runs["time_mean_s"].astype(float))]
    for vol, g in ok.groupby("volume", sort=True):
        wide = g.pivot_table(index="seed", columns="kt", values="time_mean_s",
                             aggfunc="first").sort_index(axis=1).dropna()
        row = {"volume": int(vol), "best_kt_lo": math.nan, "best_kt_hi": math.nan,
               "best_kt_share": math.nan, "bootstrap_seeds": len(wide)}
        if len(wide) >= 2 and wide.shape[1]:
            kts = wide.columns.to_numpy(float)
            vals = wide.to_numpy(float)
            point = kts[int(np.argmin(vals.mean(axis=0)))]
            pick = rng.integers(0, len(wide), size=(draws, len(wide)))
            best = kts[np.argmin(vals[pick].mean(axis=1), axis=1)]
            tail = (1.0 - level) / 2.0
            row.update(best_kt_lo=float(np.quantile(best, tail, method="inverted_cdf")),
                       best_kt_hi=float(np.quantile(best, 1.0 - tail, method="inverted_cdf")),
                       best_kt_share=float(np.mean(best == point)))
        rows.append(row)
    return pd.DataFrame(rows, columns=["volume", "best_kt_lo", "best_kt_hi", "best_kt_share",
                                       "bootstrap_seeds"])


def fit_sigmoid(rho: Any, kt: Any, k_upper: float | None = None) -> tuple[Fit | None, str]:
    """Least-squares fit of ``K / (1 + exp(-(rho/a - b)))`` with ``curve_fit``.

    Internally the curve is ``K / (1 + exp(-(x - m) / w))`` in ``x = rho / max(rho)``
    (midpoint ``m = a b / max(rho)``, width ``w = a / max(rho)``), which is well scaled;
    bounds: ``0 <= K <= k_upper`` (default twice the largest best k_t), ``1e-4 <= w <= 10``,
    ``-1 <= m <= 3``. It starts from every midpoint between neighbouring densities and
    three widths and keeps the least squared error. Returns (fit, message); fit is None
    with fewer than 3 points or when no start converges."""
    from scipy.optimize import OptimizeWarning, curve_fit

    x = np.asarray(rho, float)
    y = np.asarray(kt, float)
    keep = np.isfinite(x) & np.isfinite(y)
    x, y = x[keep], y[keep]
    if len(x) < 3:
        return None, f"{len(x)} densities with a best k_t; the fit needs at least 3"
    order = np.argsort(x)
    x, y = x[order], y[order]
    scale = float(x.max())
    if not scale > 0:
        return None, "every density is 0"
    xs = x / scale
    k0 = float(y.max()) if y.max() > 0 else 1.0
    ku = float(k_upper) if k_upper is not None else 2.0 * k0
    ku = max(ku, k0 * 1.01, 1e-6)

    def g(xv: Any, k: float, w: float, m: float) -> Any:
        return k / (1.0 + np.exp(np.clip(-(xv - m) / w, -700.0, 700.0)))

    mids = sorted(set(np.round(np.concatenate([(xs[1:] + xs[:-1]) / 2.0, [np.median(xs)]]),
                               12)))
    best: tuple[float, np.ndarray] | None = None
    last_err = ""
    for m0 in mids:
        for w0 in (0.02, 0.1, 0.3):
            try:
                with warnings.catch_warnings():  # flat data: no covariance, fine here
                    warnings.simplefilter("ignore", OptimizeWarning)
                    popt, _ = curve_fit(g, xs, y, p0=[min(k0, 0.999 * ku), w0, m0],
                                        bounds=([0.0, 1e-4, -1.0], [ku, 10.0, 3.0]),
                                        method="trf", maxfev=4000)
            except (RuntimeError, ValueError) as exc:
                last_err = " ".join(str(exc).split())
                continue
            sse = float(np.sum((g(xs, *popt) - y) ** 2))
            if best is None or sse < best[0] - 1e-12:
                best = (sse, popt)
    if best is None:
        return None, f"curve_fit did not converge: {last_err}"
    k, w, m = (float(v) for v in best[1])
    a = w * scale
    b = m / w
    rmse = float(np.sqrt(best[0] / len(x)))
    return Fit(k, a, b, rmse, len(x)), "ok"


def _figure(sweep: pd.DataFrame, best: pd.DataFrame, fit: Fit | None, area: float,
            path: Path) -> Path:
    from matplotlib import colormaps

    from ..figures import new_figure, save_figure

    fig = new_figure(11.0, 4.4)
    ax1, ax2 = fig.subplots(1, 2)
    vols = sorted(sweep["volume"].unique())
    cmap = colormaps["viridis"]
    for k, vol in enumerate(vols):
        g = sweep[sweep["volume"] == vol].sort_values("kt")
        c = cmap(k / max(1, len(vols) - 1))
        ax1.plot(g["kt"], g["time_mean_s"], "-o", color=c, ms=3, lw=1, label=f"N={vol}")
        bad = g[(g["gridlock"] > 0) | (g["stalled"] > 0) | (g["max_time"] > 0)
                | (g["failed"] > 0)]
        if len(bad):
            ax1.plot(bad["kt"], bad["time_mean_s"], "x", color="red", ms=7)
    ax1.set_xlabel("fixed k_t")
    ax1.set_ylabel("mean time in airspace (s)")
    ax1.set_yscale("log")
    ax1.set_title("Mean time in the airspace of the counted aircraft\n(red x: a run gridlocked, "
                  "stalled, timed out or failed)", fontsize=9)
    ax1.grid(alpha=0.3)
    ax1.legend(fontsize=7, ncol=2)
    if len(best):
        ax2.plot(best["rho"], best["best_kt"], "o", color="k", label="best k_t (measured)")
        for row in best.itertuples(index=False):
            ax2.annotate(f"{row.volume}", (row.rho, row.best_kt), xytext=(3, 3),
                         textcoords="offset points", fontsize=7)
        xs = np.linspace(0.0, float(best["rho"].max()) * 1.1, 400)
        if fit is not None:
            ax2.plot(xs, fit(xs), "-", color="C0",
                     label=f"fit: {fit.k_max:.3g}/(1+exp(-(rho/{fit.slope:.3g}-"
                           f"{fit.intercept:.3g})))")
        d = KtConfig()
        ax2.plot(xs, sigmoid(xs, d.k_max, d.slope, d.intercept), "--", color="0.5",
                 label="publication curve (docs/model.md, section 8)")
    ax2.set_xlabel(f"density rho = N / {area:.1f} sq mi (aircraft per sq mi)")
    ax2.set_ylabel("k_t")
    ax2.set_title("Best fixed k_t per density and the fitted sigmoid", fontsize=9)
    ax2.grid(alpha=0.3)
    ax2.legend(fontsize=7)
    return save_figure(fig, path)


def write_calibration(study_dir: str | Path, out: str | Path | None = None) -> CalibrationResult:
    """Measure, choose, fit and write the calibration outputs of a calibration study folder."""
    from ..html import html_img, html_table, plural, refused_note

    d = Path(study_dir)
    if not (d / STUDY_TABLE).is_file():
        raise CalibrationError(f"{d}: not a study folder (no {STUDY_TABLE}); run hexbridge "
                               f"calibrate STUDY_FILE first")
    st = read_study_dir(d)
    if st.kind != "calibration" or st.calibration is None:
        raise CalibrationError(f"{d}: not a calibration study (kind = {st.kind!r})")
    area = scenario_from_dict({**st.base, "seed": 1}).make_grid().reference_area
    damaged: list[str] = []
    runs = run_measures(st, d, damaged)
    sweep = sweep_table(runs)
    best = best_kt(sweep, area)
    if len(best):
        best = best.merge(best_kt_intervals(runs), on="volume", how="left")
    k_upper = 2.0 * max(st.calibration.kt_values)
    fit, msg = fit_sigmoid(best["rho"], best["best_kt"], k_upper)
    warn = fit_warnings(fit, st.calibration.kt_values, k_upper)
    outd = Path(out) if out is not None else d / "calibration"
    outd.mkdir(parents=True, exist_ok=True)
    files = {"runs": outd / "runs.csv", "sweep": outd / "sweep.csv", "best": outd / "best_kt.csv"}
    atomic_write_text(files["runs"], runs.to_csv(index=False))
    atomic_write_text(files["sweep"], sweep.to_csv(index=False))
    atomic_write_text(files["best"], best.to_csv(index=False))
    if fit is not None:
        files["toml"] = outd / "kt-fit.toml"
        atomic_write_text(files["toml"], fit.toml(
            f"fitted by hexbridge {__version__} calibrate from {d} ({fit.n_points} densities, "
            f"seeds {', '.join(map(str, st.seeds))}; rmse {fit.rmse:.3g})"
            + "".join(f"\nwarning: {w}" for w in warn)))
    files["figure"] = _figure(sweep, best, fit, area, outd / "calibration.png")
    fit_html = (f"<pre>{html.escape(fit.toml())}</pre>" if fit is not None
                else f"<p>no fit: {html.escape(msg)}</p>")
    fit_html += "".join(f"<p><b>warning:</b> {html.escape(w)}</p>" for w in warn)
    page = "\n".join([
        "<!DOCTYPE html><html><head><meta charset='utf-8'><title>hexbridge calibration</title>"
        "<style>body{font-family:system-ui,sans-serif;margin:1.5em}table{border-collapse:"
        "collapse;font-size:.8em}th,td{border:1px solid #ccc;padding:2px 6px;text-align:right}"
        "img{max-width:100%}</style></head><body>",
        f"<h1>hexbridge calibration: {html.escape(st.name)}</h1>",
        f"<p>hexbridge {__version__}, {time.strftime('%Y-%m-%d %H:%M:%S')}; "
        f"{len(st.calibration.volumes)} volumes x {len(st.calibration.kt_values)} k_t values x "
        f"{plural(len(st.seeds), 'seed')}; {int(runs['ok'].sum())} of {len(runs)} runs "
        f"finished. Counted "
        f"aircraft: those that entered between traffic.warmup_s and traffic.duration_s; k_t is "
        f"chosen by their mean time in the airspace (non-arrived ones up to the run end).</p>",
        refused_note(damaged), "<h2>Fit</h2>", fit_html, html_img(files["figure"], "calibration"),
        "<h2>Best k_t per volume</h2>", html_table(best),
        "<h2>Sweep</h2>", html_table(sweep), "</body></html>"])
    files["html"] = outd / "report.html"
    atomic_write_text(files["html"], page)
    return CalibrationResult(runs, sweep, best, fit, msg, files, warn, damaged)
