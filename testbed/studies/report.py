"""Analysis of a sweep (testbed/studies/sweep.py) into ``out_dir/report.md`` with figures.

Per case (scenario / controller) and metric, averaged over seeds:

* ``oat``: a tornado chart (``tornado_<case>.png``, one panel per metric): for each parameter
  the change of the metric from the nominal run at each level, the outermost levels as light
  bars and inner ones dark, parameters sorted by the largest |change|; plus the table;
* ``grid``: heat maps (``heatmap_<case>_<metric>.png``) of the metric over the first two
  parameters (mean over the others and the seeds), and of the pass rate;
* ``lhs``/``mc``: histograms (``dist_<case>.png``) with the mean and its 95 % confidence
  interval (percentile bootstrap, 2000 resamples, seeded; the t-interval is in the table),
  Spearman rank correlations of each parameter with each metric, and the probability of
  failing each threshold with its 95 % Wilson interval.

Every design lists the failing runs with their kept MCAP files.
"""

from __future__ import annotations

import math
import re
import sqlite3
from pathlib import Path

import numpy as np


def wilson(k: int, n: int, z: float = 1.959964) -> tuple[float, float]:
    """95 % Wilson score interval of a proportion k/n."""
    if n == 0:
        return (math.nan, math.nan)
    p = k / n
    den = 1 + z * z / n
    c = (p + z * z / (2 * n)) / den
    h = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / den
    return (max(0.0, c - h), min(1.0, c + h))


def t_interval(x: np.ndarray) -> tuple[float, float]:
    from scipy import stats

    x = x[np.isfinite(x)]
    if len(x) < 2:
        return (math.nan, math.nan)
    m, s = float(np.mean(x)), float(np.std(x, ddof=1))
    h = stats.t.ppf(0.975, len(x) - 1) * s / math.sqrt(len(x))
    return (m - h, m + h)


def bootstrap_ci(x: np.ndarray, n_boot: int = 2000, seed: int = 0) -> tuple[float, float]:
    x = x[np.isfinite(x)]
    if len(x) < 2:
        return (math.nan, math.nan)
    rng = np.random.default_rng(seed)
    means = rng.choice(x, size=(n_boot, len(x)), replace=True).mean(axis=1)
    return (float(np.percentile(means, 2.5)), float(np.percentile(means, 97.5)))


def _safe(s: str) -> str:
    return re.sub(r"[^A-Za-z0-9_.+-]+", "_", s)


def _fmt(x) -> str:
    if x is None or (isinstance(x, float) and not math.isfinite(x)):
        return "-"
    if isinstance(x, float):
        return f"{x:.4g}"
    return str(x)


def report(out_dir: str | Path, study_path: str | Path | None = None) -> Path:
    """Write out_dir/report.md (+ PNGs) from out_dir/records.sqlite. The study is re-planned from
    ``study_path`` (default: the path stored by the sweep) so labels and levels come from the plan."""
    import matplotlib

    matplotlib.use("Agg")
    from testbed.studies.study import plan as make_plan
    from testbed.studies.sweep import plan_rows, read_records

    out_dir = Path(out_dir)
    db = out_dir / "records.sqlite"
    if study_path is None:
        con = sqlite3.connect(db)
        try:
            row = con.execute("SELECT value FROM meta WHERE key='study_path'").fetchone()
            cv = con.execute("SELECT value FROM meta WHERE key='code_version'").fetchone()
        finally:
            con.close()
        study_path = row[0]
    else:
        cv = None
    pl = make_plan(study_path, code_version=cv[0] if cv else None)
    rows = plan_rows(pl, read_records(db))
    st = pl.study
    lines = [f"# Study {st.name}", "", st.description, "",
             f"Design: **{st.design.kind}**" + (f", {st.design.samples} samples (seed {st.design.seed})"
                                                 if st.design.samples else "") +
             f"; {len(pl.runs)} planned runs, {len(rows)} with a record; code version `{pl.code_version}`.", "",
             "Parameters: " + "; ".join(
                 f"`{p.name}` -> {', '.join(p.targets)} " +
                 (f"scale {p.scale}" if p.scale else f"values {p.values}" if p.values else f"range {list(p.range)}")
                 for p in st.parameters), "",
             "Overrides of every run: " + (", ".join(f"`{o}`" for o in st.overrides) or "none"), ""]
    if len(rows) < len(pl.runs):
        lines += [f"**Incomplete:** {len(pl.runs) - len(rows)} planned runs have no record yet.", ""]
    cases = list(dict.fromkeys((r["scenario"], r["case"]) for r in rows))
    metrics = [m.name for m in st.metrics]
    figs = []
    for scen, case in cases:
        cr = [r for r in rows if r["scenario"] == scen and r["case"] == case]
        title = f"{scen} / {case}"
        lines += [f"## {title}", "", f"{len(cr)} runs, {sum(not r['passed'] for r in cr)} failing, "
                  f"{sum(r['status'] != 'ok' for r in cr)} with status != ok.", ""]
        if st.design.kind == "oat":
            lines += _oat(pl, cr, metrics, scen, case, out_dir, figs)
        elif st.design.kind == "grid":
            lines += _grid(pl, cr, metrics, scen, case, out_dir, figs)
        elif st.design.kind == "cases":
            lines += _cases(cr, metrics)
        else:
            lines += _mc(pl, cr, metrics, scen, case, out_dir, figs)
        lines += _thresholds(st, cr)
    fails = [r for r in rows if not r["passed"]]
    lines += ["## Failing runs", ""]
    if fails:
        lines += ["| run | status | failed thresholds | MCAP |", "|---|---|---|---|"]
        for r in fails:
            ft = [st.thresholds[i] for i in range(len(st.thresholds)) if not r.get(f"t.{i}", False)]
            lines.append(f"| {r['label']} | {r['status']} | {'; '.join(ft) or '-'} | {r['mcap'] or '-'} |")
    else:
        lines.append("None.")
    lines.append("")
    crashed = [r for r in rows if r["status"] == "crashed"]
    if crashed:
        recs = read_records(db)
        lines += ["## Crashed runs", "",
                  "The worker process died during these runs (a signal or an exit without a result); the "
                  "sweep went on with a fresh worker, and a resume does not retry them unless given "
                  "`--retry-crashed`. Each reproduces with its command (the scenario as run is in "
                  "`crashed/<run id>.yaml`).", "",
                  "| run | worker died | reproduce |", "|---|---|---|"]
        for r in crashed:
            c = recs[r["run_id"]].get("crash") or {}
            lines.append(f"| {r['label']} | {r['crash'] or '-'} | `{c.get('reproduce', '-')}` |")
        lines.append("")
    path = out_dir / "report.md"
    path.write_text("\n".join(lines))
    return path


def _cases(cr: list[dict], metrics: list[str]) -> list[str]:
    """Design 'cases': the metrics of each run (one per seed), mean and 95 % t-interval."""
    if not metrics:
        return []
    lines = ["| metric | mean | 95 % interval | runs |", "|---|---|---|---|"]
    for m in metrics:
        x = np.array([r.get(f"m.{m}", math.nan) for r in cr], dtype=float)
        x = x[np.isfinite(x)]
        if not x.size:
            lines.append(f"| {m} | n/a | | 0 |")
            continue
        lo, hi = t_interval(x) if x.size > 1 else (math.nan, math.nan)
        lines.append(f"| {m} | {_fmt(float(x.mean()))} | [{_fmt(lo)}, {_fmt(hi)}] | {x.size} |")
    return lines + [""]


def _mean_by_point(cr: list[dict], metric: str) -> dict[str, float]:
    out: dict[str, list] = {}
    for r in cr:
        out.setdefault(r["point_label"], []).append(r[f"m.{metric}"])
    return {k: float(np.nanmean(v)) if np.isfinite(v).any() else math.nan for k, v in out.items()}


def _oat(pl, cr, metrics, scen, case, out_dir, figs) -> list[str]:
    import matplotlib.pyplot as plt

    st = pl.study
    lines = []
    if not metrics:
        return ["(no metrics)", ""]
    by = {m: _mean_by_point(cr, m) for m in metrics}
    if "nominal" not in next(iter(by.values())):
        return ["No nominal run recorded: no tornado chart.", ""]
    from testbed.studies.study import _levels

    ncol = min(3, len(metrics))
    nrow = math.ceil(len(metrics) / ncol)
    fig, axes = plt.subplots(nrow, ncol, figsize=(5.2 * ncol, 0.5 * len(st.parameters) * nrow + 1.6 * nrow),
                             squeeze=False)
    lines += ["Change of each metric from the nominal run (mean over seeds):", ""]
    hdr = "| metric | nominal | " + " | ".join(
        f"{p.name}@{lv:g}" for p in st.parameters for lv in _levels(p) if not (p.relative and lv == 1.0)) + " |"
    lines += [hdr, "|" + "---|" * (hdr.count("|") - 1)]
    for mi, m in enumerate(metrics):
        nom = by[m]["nominal"]
        deltas = []
        for p in st.parameters:
            lv = [x for x in _levels(p) if not (p.relative and x == 1.0)]
            d = [(x, by[m].get(f"{p.name}={x:g}", math.nan) - nom) for x in lv]
            deltas.append((p.name, d))
        lines.append(f"| {m} | {_fmt(nom)} | " + " | ".join(_fmt(dv) for _, d in deltas for _, dv in d) + " |")
        order = sorted(deltas, key=lambda t: max([abs(v) for _, v in t[1] if math.isfinite(v)] or [0.0]))
        ax = axes[mi // ncol][mi % ncol]
        for yi, (pname, d) in enumerate(order):
            xs = sorted(x for x, _ in d)
            nom_lv = 1.0
            lows = [t for t in d if t[0] < nom_lv] if any(t[0] < nom_lv for t in d) else d[:1]
            highs = [t for t in d if t[0] >= nom_lv] if any(t[0] >= nom_lv for t in d) else d[-1:]
            for group, color in ((lows, "tab:blue"), (highs, "tab:red")):
                # outermost first (light), inner on top (dark)
                g = sorted(group, key=lambda t: -abs(t[0] - nom_lv))
                for k, (x, v) in enumerate(g):
                    if not math.isfinite(v):
                        continue
                    alpha = 0.35 if (k == 0 and len(g) > 1) else 0.9
                    ax.barh(yi, v, color=color, alpha=alpha, height=0.6)
                    if k == 0:
                        ax.text(v, yi, f" x{x:g}" if pl.study.parameters[[p.name for p in st.parameters]
                                                                          .index(pname)].relative else f" {x:g}",
                                va="center", ha="left" if v >= 0 else "right", fontsize=7)
            del xs
        ax.axvline(0, color="k", lw=0.8)
        ax.set_yticks(range(len(order)), [o[0] for o in order])
        ax.set_title(f"{m} (nominal {_fmt(nom)})", fontsize=9)
        ax.set_xlabel("change from nominal")
        ax.grid(axis="x", alpha=0.3)
    for k in range(len(metrics), nrow * ncol):
        axes[k // ncol][k % ncol].axis("off")
    fig.suptitle(f"Tornado: {scen} / {case} (blue: lower level, red: higher; light = outermost level)")
    fig.tight_layout()
    name = f"tornado_{_safe(scen)}_{_safe(case)}.png"
    fig.savefig(out_dir / name, dpi=110)
    plt.close(fig)
    figs.append(name)
    return lines + ["", f"![tornado {scen} / {case}]({name})", ""]


def _grid(pl, cr, metrics, scen, case, out_dir, figs) -> list[str]:
    import matplotlib.pyplot as plt

    from testbed.studies.study import _levels

    st = pl.study
    ps = st.parameters
    if len(ps) < 2:
        lines = ["| level | " + " | ".join(metrics) + " |", "|---|" + "---|" * len(metrics)]
        for lv in _levels(ps[0]):
            sel = [r for r in cr if r[f"p.{ps[0].name}"] == lv]
            lines.append(f"| {lv:g} | " + " | ".join(_fmt(float(np.nanmean([r[f'm.{m}'] for r in sel])))
                                                    if sel else "-" for m in metrics) + " |")
        return lines + [""]
    pa, pb = ps[0], ps[1]
    la, lb = _levels(pa), _levels(pb)
    lines = [f"Heat maps over {pa.name} x {pb.name}" + (" (mean over the other parameters and seeds)"
                                                       if len(ps) > 2 else " (mean over seeds)") + ":", ""]
    for m in metrics + ["pass_rate"]:
        Z = np.full((len(lb), len(la)), np.nan)
        for i, b in enumerate(lb):
            for j, a in enumerate(la):
                sel = [r for r in cr if r[f"p.{pa.name}"] == a and r[f"p.{pb.name}"] == b]
                if sel:
                    Z[i, j] = np.mean([r["passed"] for r in sel]) if m == "pass_rate" else \
                        np.nanmean([r[f"m.{m}"] for r in sel])
        fig, ax = plt.subplots(figsize=(1.1 * len(la) + 2.5, 0.8 * len(lb) + 1.8))
        im = ax.imshow(Z, origin="lower", aspect="auto", cmap="viridis")
        for i in range(len(lb)):
            for j in range(len(la)):
                ax.text(j, i, _fmt(Z[i, j]), ha="center", va="center", fontsize=7, color="w")
        ax.set_xticks(range(len(la)), [f"{a:g}" for a in la])
        ax.set_yticks(range(len(lb)), [f"{b:g}" for b in lb])
        ax.set_xlabel(pa.name + (" (factor)" if pa.relative else ""))
        ax.set_ylabel(pb.name + (" (factor)" if pb.relative else ""))
        ax.set_title(f"{scen} / {case}: {m}", fontsize=9)
        fig.colorbar(im, ax=ax)
        fig.tight_layout()
        name = f"heatmap_{_safe(scen)}_{_safe(case)}_{_safe(m)}.png"
        fig.savefig(out_dir / name, dpi=110)
        plt.close(fig)
        figs.append(name)
        lines += [f"![{m}]({name})", ""]
    return lines


def _mc(pl, cr, metrics, scen, case, out_dir, figs) -> list[str]:
    import matplotlib.pyplot as plt
    from scipy import stats

    st = pl.study
    lines = ["| metric | n | mean | 95 % CI (bootstrap) | 95 % CI (t) | std | min | p05 | median | p95 | max |",
             "|---|---|---|---|---|---|---|---|---|---|---|"]
    if not metrics:
        return ["(no metrics)", ""]
    ncol = min(3, len(metrics))
    nrow = math.ceil(len(metrics) / ncol)
    fig, axes = plt.subplots(nrow, ncol, figsize=(4.8 * ncol, 3.2 * nrow), squeeze=False)
    for mi, m in enumerate(metrics):
        x = np.array([r[f"m.{m}"] for r in cr], dtype=float)
        xf = x[np.isfinite(x)]
        bci, tci = bootstrap_ci(x), t_interval(x)
        if len(xf):
            q = np.percentile(xf, [0, 5, 50, 95, 100])
            lines.append(f"| {m} | {len(xf)} | {_fmt(float(xf.mean()))} | [{_fmt(bci[0])}, {_fmt(bci[1])}] | "
                         f"[{_fmt(tci[0])}, {_fmt(tci[1])}] | {_fmt(float(xf.std(ddof=1)) if len(xf) > 1 else math.nan)}"
                         f" | " + " | ".join(_fmt(float(v)) for v in q) + " |")
        ax = axes[mi // ncol][mi % ncol]
        if len(xf):
            ax.hist(xf, bins=min(30, max(5, len(xf) // 5)), color="tab:blue", alpha=0.7)
            ax.axvline(xf.mean(), color="k", lw=1.2, label="mean")
            if all(map(math.isfinite, bci)):
                ax.axvspan(bci[0], bci[1], color="tab:orange", alpha=0.35, label="95 % CI of mean")
            ax.legend(fontsize=7)
        ax.set_title(m, fontsize=9)
    for k in range(len(metrics), nrow * ncol):
        axes[k // ncol][k % ncol].axis("off")
    fig.suptitle(f"KPI distributions: {scen} / {case} ({len(cr)} runs)")
    fig.tight_layout()
    name = f"dist_{_safe(scen)}_{_safe(case)}.png"
    fig.savefig(out_dir / name, dpi=110)
    plt.close(fig)
    figs.append(name)
    lines += ["", f"![distributions {scen} / {case}]({name})", ""]
    # sensitivity: Spearman rank correlation
    if len(cr) >= 5:
        lines += ["Spearman rank correlation of parameter and metric:", "",
                  "| parameter | " + " | ".join(metrics) + " |", "|---|" + "---|" * len(metrics)]
        for p in st.parameters:
            xs = np.array([r[f"p.{p.name}"] for r in cr], dtype=float)
            cells = []
            for m in metrics:
                y = np.array([r[f"m.{m}"] for r in cr], dtype=float)
                ok = np.isfinite(xs) & np.isfinite(y)
                if ok.sum() >= 5 and np.ptp(xs[ok]) > 0 and np.ptp(y[ok]) > 0:
                    rho, pv = stats.spearmanr(xs[ok], y[ok])
                    cells.append(f"{rho:+.2f}" + ("*" if pv < 0.01 else ""))
                else:
                    cells.append("-")
            lines.append(f"| {p.name} | " + " | ".join(cells) + " |")
        lines += ["", "(* p < 0.01)", ""]
    return lines


def _thresholds(st, cr) -> list[str]:
    if not st.thresholds:
        return []
    n = len(cr)
    lines = ["| threshold | failing | P(fail) | 95 % Wilson interval |", "|---|---|---|---|"]
    checks = [(t, [not r.get(f"t.{i}", False) for r in cr]) for i, t in enumerate(st.thresholds)]
    checks.append(("any (incl. status != ok)", [not r["passed"] for r in cr]))
    for t, f in checks:
        k = int(sum(f))
        lo, hi = wilson(k, n)
        lines.append(f"| `{t}` | {k}/{n} | {_fmt(k / n if n else math.nan)} | [{_fmt(lo)}, {_fmt(hi)}] |")
    return lines + [""]
