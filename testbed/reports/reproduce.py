"""``testbed reproduce``: run the paper's test matrix S1-S6, E2-E6 and compare with the paper.

Normalisation (the paper normalises each KPI to one method's value and averages with equal
weights; it does not say over which pairs). Our choice, stated in the report:

* S tests, baseline PI: NMPC = mean over (S2/S1, S5/S4), FL-MPC = mean over (S3/S1, S6/S4)
  of KPI(method) / KPI(PI), over the five KPIs and all three vessels.
* E tests, baseline FL-MPC: NMPC = mean over (E2/E3, E5/E6); PI = E4/E6 on the leader only
  (E4's follower runs FL-MPC).
* A KPI whose baseline value is 0 or not finite (guidance RMSE of a vessel without local
  planner is 0 by construction) is left out of the average and listed.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np

from testbed.sim.kpis import KPI_NAMES

PAPER = {"S": {"nmpc": 62.0, "flmpc": 65.0, "baseline": "pi"},
         "E": {"nmpc": 80.0, "pi": 141.0, "baseline": "flmpc"}}
S_TESTS = ("S1", "S2", "S3", "S4", "S5", "S6")
E_TESTS = ("E2", "E3", "E4", "E5", "E6")
S_PAIRS = {"nmpc": [("S2", "S1"), ("S5", "S4")], "flmpc": [("S3", "S1"), ("S6", "S4")]}
E_PAIRS = {"nmpc": [("E2", "E3"), ("E5", "E6")], "pi": [("E4", "E6")]}


def normalised(results: dict, pairs: dict, vessels_only: dict | None = None):
    """{method: (mean %, n ratios, [(test, base, vessel, kpi, ratio)], [skipped])}."""
    out = {}
    for method, plist in pairs.items():
        ratios, rows, skipped = [], [], []
        for test, base in plist:
            if test not in results or base not in results:
                continue
            kt, kb = results[test]["vessels"], results[base]["vessels"]
            vs = (vessels_only or {}).get(method) or sorted(set(kt) & set(kb))
            for v in vs:
                for k in KPI_NAMES:
                    a, b = kt[v].get(k), kb[v].get(k)
                    if a is None or b is None or not math.isfinite(a) or not math.isfinite(b) or b <= 1e-12:
                        skipped.append((test, base, v, k))
                        continue
                    ratios.append(a / b)
                    rows.append((test, base, v, k, a / b))
        out[method] = (100.0 * float(np.mean(ratios)) if ratios else float("nan"), len(ratios), rows, skipped)
    return out


def _bar_chart(results: dict, tests, path: Path, title: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, len(KPI_NAMES), figsize=(16, 3.6))
    tests = [t for t in tests if t in results]
    for ax, k in zip(axes, KPI_NAMES):
        vessels = sorted({v for t in tests for v in results[t]["vessels"]})
        w = 0.8 / max(1, len(vessels))
        for j, v in enumerate(vessels):
            vals = [results[t]["vessels"].get(v, {}).get(k) or 0.0 for t in tests]
            ax.bar(np.arange(len(tests)) + j * w, vals, w, label=v)
        ax.set_xticks(np.arange(len(tests)) + 0.4 - w / 2)
        ax.set_xticklabels(tests)
        ax.set_title(k.replace("_", " "), fontsize=9)
    axes[0].legend(fontsize=7)
    fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


def _media(run_dir: Path, sim_time: float, video: bool, echo=print) -> tuple[str | None, str | None]:
    """(still, video) file names for the report: a PNG still of every run; an MP4 when asked.
    A rendering failure (no GL) is reported in the report, never fatal."""
    from testbed.viz.render import RenderError, render_run

    mcap = run_dir / "run.mcap"
    try:
        if video:
            render_run(mcap, run_dir / "video.mp4", size=(640, 360), fps=15, speed=8.0,
                       still_path=run_dir / "still.png")
            return "still.png", "video.mp4"
        t0 = 0.6 * sim_time     # the still: the formation well into the run
        tmp = run_dir / ".still_clip.mp4"
        render_run(mcap, tmp, size=(960, 540), fps=2, speed=1.0, still_path=run_dir / "still.png",
                   t_start=t0, t_end=t0 + 0.5)
        tmp.unlink(missing_ok=True)
        return "still.png", None
    except (RenderError, ValueError, OSError) as exc:
        echo(f"{run_dir.name}: no still/video ({exc})")
        return None, None


def reproduce(out: Path, tests=None, duration: float | None = None, video: bool = False, *,
              echo=None, progress=None) -> Path:
    """Run the tests (default S1-S6, E2-E6) into ``out`` and write report.md beside the
    paper's numbers. ``echo(line)`` prints a result line (default print); ``progress(done,
    total, label)`` is called after each test."""
    from testbed.sim.runner import run_scenario
    from testbed.scenario.schema import load

    echo = echo or (lambda line: print(line, flush=True))
    out = Path(out)
    tests = list(tests) if tests else list(S_TESTS + E_TESTS)
    ov = [f"timing.duration={duration}"] if duration else []
    loaded = {name: load(name, ov) for name in tests}     # every test refused before anything is written
    out.mkdir(parents=True, exist_ok=True)
    results, plants, media = {}, {}, {}
    for name in tests:
        sc, text = loaded[name]
        res = run_scenario(sc, text, out / name, progress=True)
        if res.status == "interrupted":      # Ctrl-C / SIGTERM: stop here, no report from a partial matrix
            print(f"{name}: interrupted; stopping (no report written)", flush=True)
            raise KeyboardInterrupt
        results[name] = res.kpis
        plants[name] = sc.plant.fidelity
        media[name] = _media(out / name, res.kpis["sim_time_s"], video, echo)
        echo(f"{name}: {res.status}, x{res.kpis['real_time_factor']:.1f} real time")
        if progress is not None:
            progress(len(results), len(tests), f"{name}: {res.status}")
    (out / "results.json").write_text(json.dumps(results, indent=2, default=float))
    _bar_chart(results, S_TESTS, out / "kpis_S.png", "S tests (simulation), cf. the paper's Fig. 6")
    _bar_chart(results, E_TESTS, out / "kpis_E.png", "E tests (field conditions), cf. the paper's Fig. 7")
    s_norm = normalised(results, S_PAIRS)
    e_norm = normalised(results, E_PAIRS, {"pi": ["leader"]})
    lines = ["# Reproduction of the paper's test matrix", "",
             "van Pampus et al., ECC 2021, Table II, run on the MuJoCo plant. "
             f"Plant fidelity per test: {', '.join(f'{t} {plants[t]}' for t in tests)}.", ""]
    if any(plants.get(t) == "nominal" for t in E_TESTS if t in plants):
        lines += ["**Note:** the E tests were field experiments; here they ran on the *nominal* plant, "
                  "because the high-fidelity plant (wind, current, waves, thruster dynamics, sensors) "
                  "is not implemented yet. Their numbers are simulation numbers with two vessels.", ""]
    lines += ["## Normalised averages beside the paper's", "",
              "| setting | method | ours | paper | ratios averaged |", "|---|---|---|---|---|"]
    for m, (pct, n, _, _) in s_norm.items():
        lines.append(f"| S (PI = 100 %) | {m.upper()} | {pct:.0f} % | {PAPER['S'][m]:.0f} % | {n} |")
    for m, (pct, n, _, _) in e_norm.items():
        lines.append(f"| E (FL-MPC = 100 %) | {m.upper()} | {pct:.0f} % | {PAPER['E'][m]:.0f} % | {n} |")
    lines += [""]
    for label, norm, paper in (("S", s_norm, PAPER["S"]), ("E", e_norm, PAPER["E"])):
        for m, (pct, n, rows, _) in norm.items():
            if not rows or not math.isfinite(pct) or abs(pct - paper[m]) <= 20:
                continue
            by_kpi = sorted(((float(np.mean([r[4] for r in rows if r[3] == k])), k) for k in KPI_NAMES
                             if any(r[3] == k for r in rows)), reverse=pct > paper[m])
            drivers = ", ".join(f"{k} ({v:.2f})" for v, k in by_kpi[:2])
            lines.append(f"- {label}: {m.upper()} at {pct:.0f} % against the paper's {paper[m]:.0f} %: "
                         f"driven most by {drivers} (mean ratio to the baseline; per-KPI table below).")
    lines += ["", "Normalisation: " + __doc__.split("Normalisation", 1)[1].split('"""')[0].strip(), ""]
    lines += ["## Per-KPI ratios (where ours differ, this is the evidence)", ""]
    for label, norm in (("S", s_norm), ("E", e_norm)):
        for m, (pct, n, rows, skipped) in norm.items():
            if not rows:
                continue
            lines += [f"### {label}: {m.upper()} against the baseline", "",
                      "| KPI | mean ratio | min | max |", "|---|---|---|---|"]
            for k in KPI_NAMES:
                r = [row[4] for row in rows if row[3] == k]
                if r:
                    lines.append(f"| {k} | {np.mean(r):.2f} | {np.min(r):.2f} | {np.max(r):.2f} |")
            if skipped:
                lines.append("")
                lines.append("Left out (baseline 0 or not finite): " +
                             ", ".join(f"{t}/{b} {v} {k}" for t, b, v, k in skipped))
            lines.append("")
    lines += ["## Per-test KPIs", "", "![S tests](kpis_S.png)", "", "![E tests](kpis_E.png)", ""]
    for t in tests:
        k = results[t]
        lines += [f"### {t}", "",
                  f"status {k['status']}; min separation {k['min_separation']:.2f} m (d_safe {k['d_safe']} m); "
                  f"min clearance {k['min_clearance'] if k['min_clearance'] is None else round(k['min_clearance'], 2)} m; "
                  f"contacts: vessel {k['vessel_contacts']}, wall {k['wall_contacts']}, obstacle {k['obstacle_contacts']}; "
                  f"real-time factor {k['real_time_factor']:.1f}", "",
                  "| vessel | " + " | ".join(KPI_NAMES) + " |", "|---" * (len(KPI_NAMES) + 1) + "|"]
        for v, vals in k["vessels"].items():
            lines.append(f"| {v} | " + " | ".join(f"{vals[n]:.3f}" if vals[n] is not None else "n/a"
                                                  for n in KPI_NAMES) + " |")
        lines += ["", "| component | median ms | p99 ms | failures | fallbacks |", "|---|---|---|---|---|"]
        for c, s in k["solver"].items():
            lines.append(f"| {c} | {s['median_ms']:.2f} | {s['p99_ms']:.2f} | {s['failures']} | {s['fallbacks']} |")
        lines += ["", f"![{t} tracks]({t}/tracks.png)", ""]
        still, vid = media.get(t, (None, None))
        if still:
            lines += [f"![{t} still]({t}/{still})" + (f" [video]({t}/{vid})" if vid else ""), ""]
    report = out / "report.md"
    report.write_text("\n".join(lines) + "\n")
    return report
