"""``testbed reproduce``: the paper's test matrix S1-S6, E2-E6, over seeds, hand-set and tuned,
and the comparison with the paper's four normalised figures.

Runs. Every test runs ``seeds`` times (default 5, ``--quick`` 2) in each *variant*:
``hand-set`` (every controller's defaults) and ``tuned`` (every vessel's controller with its
``scenarios/tuned/<controller>.yaml`` settings from ``testbed tune``, and the lag rule of the
tune: on the field plant the allocation's lag model is the thrusters' time constant). E3 also
runs ``hand-set+lag`` (hand-set settings, lag model on) to separate the lag model from the
tuning. Replicate r (seed r) is the scenario with seed r and, for r >= 1, every vessel's
start pose jittered (seeded, the same for every test and variant at the same seed: x, y
uniform in +-0.5 m, heading in +-0.1 rad): on the nominal plant the seed alone changes
nothing (no noise), so without the jitter the S tests' replicates would be identical; on
the field plant the seed also draws the wind gusts, sensor noise and current. Replicate 0 is
the scenario exactly as in Table II. All runs go through the sweep engine
(``testbed.studies.sweep``) into ``OUT/sweep/``: parallel (``workers``), resumable (rerun the
same command: finished runs are skipped).

Normalisation (the paper normalises each KPI to one method's value and averages with equal
weights; it does not say over which pairs). Our choice:

* S tests, baseline PI: NMPC = (S2/S1, S5/S4), FL-MPC = (S3/S1, S6/S4), KPI(method) /
  KPI(PI) over the five KPIs and all three vessels.
* E tests, baseline FL-MPC: NMPC = (E2/E3, E5/E6); PI = E4/E6 on the leader only (E4's
  follower runs FL-MPC).
* Pairs are formed within a replicate (same seed, same jitter); a KPI whose baseline value
  is 0 or not finite (guidance RMSE of a vessel without local planner is 0 by
  construction) is left out.

Statistics of one replicate's ratios, each in % of the baseline: the paper's **arithmetic
mean**; the **geometric mean** (a ratio of 4 and one of 1/4 cancel); the **median**; the
**floored mean**: the arithmetic mean of KPI / max(baseline, floor), floor = 10 % of the
median baseline value of that KPI in that comparison (all replicates), so that a near-zero
baseline cannot dominate. Across replicates: the mean and the 95 % t-interval. A claim
"A better than B" holds when the interval of the paper's statistic lies below 100 %, does
not hold when it lies above, and is inconclusive otherwise; beside it, in how many
replicates it holds, and in what fraction of pairs of tuning draws (every feasible
candidate of each controller's tune, by its score on the tuning scenarios of that plant).
"""

from __future__ import annotations

import json
import math
import time
from pathlib import Path

import numpy as np
import yaml

from testbed.sim.kpis import KPI_NAMES

PAPER = {"S": {"nmpc": 62.0, "flmpc": 65.0, "baseline": "pi"},
         "E": {"nmpc": 80.0, "pi": 141.0, "baseline": "flmpc"}}
S_TESTS = ("S1", "S2", "S3", "S4", "S5", "S6")
E_TESTS = ("E2", "E3", "E4", "E5", "E6")
S_PAIRS = {"nmpc": [("S2", "S1"), ("S5", "S4")], "flmpc": [("S3", "S1"), ("S6", "S4")]}
E_PAIRS = {"nmpc": [("E2", "E3"), ("E5", "E6")], "pi": [("E4", "E6")]}
VARIANTS = ("hand-set", "tuned")
LAG_VARIANT_TESTS = ("E3",)
NAMES = {"pi": "PI", "nmpc": "NMPC", "flmpc": "FL-MPC"}

# the paper's four normalised figures: key, setting, label, paper %, pairs, vessels
FIGURES = [
    ("S_nmpc", "S", "S: NMPC (PI = 100 %)", 62.0, S_PAIRS["nmpc"], None),
    ("S_flmpc", "S", "S: FL-MPC (PI = 100 %)", 65.0, S_PAIRS["flmpc"], None),
    ("E_nmpc", "E", "E: NMPC (FL-MPC = 100 %)", 80.0, E_PAIRS["nmpc"], None),
    ("E_pi", "E", "E: PI (FL-MPC = 100 %)", 141.0, E_PAIRS["pi"], ["leader"]),
]
# orderings "A better than B" on each plant: (plant, A, B, pairs A/B, vessels)
ORDERINGS = [
    ("nominal", "nmpc", "pi", [("S2", "S1"), ("S5", "S4")], None),
    ("nominal", "flmpc", "pi", [("S3", "S1"), ("S6", "S4")], None),
    ("nominal", "nmpc", "flmpc", [("S2", "S3"), ("S5", "S6")], None),
    ("field", "nmpc", "pi", [("E5", "E4")], ["leader"]),
    ("field", "flmpc", "pi", [("E6", "E4")], ["leader"]),
    ("field", "nmpc", "flmpc", [("E2", "E3"), ("E5", "E6")], None),
]
CLAIMS = [  # the paper's claims: (text, plant, A, B)
    ("NMPC better than PI in simulation (paper: 62 %)", "nominal", "nmpc", "pi"),
    ("FL-MPC better than PI in simulation (paper: 65 %)", "nominal", "flmpc", "pi"),
    ("NMPC better than FL-MPC in the field (paper: 80 %)", "field", "nmpc", "flmpc"),
    ("FL-MPC better than PI in the field (paper: PI at 141 %)", "field", "flmpc", "pi"),
]
FLOOR_FRACTION = 0.1
JITTER = (0.5, 0.5, 0.1)        # m, m, rad: half-widths of the start-pose jitter (replicates >= 1)
E3_EARLIER = {"filter on true thrust (issue 14 as filed)": {"min_separation": 0.74, "heading": (0.35, 0.91)},
              "filter on commanded thrust (main before issue 14)": {"min_separation": 1.11,
                                                                     "heading": (0.44, 0.81)}}


# ------------------------------------------------------------------------- statistics

def pair_rows(runs: dict, pairs, vessels_only=None, skipped: set | None = None) -> list[tuple]:
    """[(test, base, vessel, kpi, a, b)] for one replicate; runs: test -> kpis. A baseline
    of 0 or not finite is left out (and named in ``skipped``)."""
    rows = []
    for test, base in pairs:
        if test not in runs or base not in runs:
            continue
        kt, kb = runs[test]["vessels"], runs[base]["vessels"]
        for v in vessels_only or sorted(set(kt) & set(kb)):
            for k in KPI_NAMES:
                a, b = kt.get(v, {}).get(k), kb.get(v, {}).get(k)
                if a is None or b is None or not math.isfinite(a) or not math.isfinite(b) or b <= 1e-12:
                    if skipped is not None:
                        skipped.add(f"{test}/{base} {v} {k}")
                    continue
                rows.append((test, base, v, k, float(a), float(b)))
    return rows


def floors(rows_all: list[tuple]) -> dict[str, float]:
    out = {}
    for k in KPI_NAMES:
        b = [r[5] for r in rows_all if r[3] == k]
        out[k] = FLOOR_FRACTION * float(np.median(b)) if b else 0.0
    return out


def statistics(rows: list[tuple], fl: dict[str, float]) -> dict[str, float]:
    """The four statistics of one replicate's rows, in %."""
    if not rows:
        return {k: math.nan for k in ("mean", "geomean", "median", "floored")}
    r = np.array([a / b for *_, a, b in rows])
    rf = np.array([a / max(b, fl[k]) for _, _, _, k, a, b in rows])
    return {"mean": 100 * float(r.mean()),
            "geomean": 100 * float(np.exp(np.mean(np.log(np.maximum(r, 1e-9))))),
            "median": 100 * float(np.median(r)),
            "floored": 100 * float(rf.mean())}


def interval(x) -> tuple[float, float, float]:
    """(mean, lo, hi) with the 95 % t-interval over replicates (lo = hi = mean for one)."""
    from scipy import stats

    x = np.asarray([v for v in x if math.isfinite(v)], dtype=float)
    if not x.size:
        return (math.nan, math.nan, math.nan)
    m = float(x.mean())
    if x.size < 2:
        return (m, m, m)
    h = float(stats.t.ppf(0.975, x.size - 1) * x.std(ddof=1) / math.sqrt(x.size))
    return (m, m - h, m + h)


def verdict(lo: float, hi: float) -> str:
    if not (math.isfinite(lo) and math.isfinite(hi)):
        return "not run"
    if hi < 100.0:
        return "holds"
    if lo > 100.0:
        return "does not hold"
    return "inconclusive"


def comparison(by_seed: dict[int, dict], pairs, vessels_only=None) -> dict:
    """Per-replicate statistics and rows of one comparison; by_seed: seed -> {test: kpis}."""
    skipped: set = set()
    rows = {s: pair_rows(runs, pairs, vessels_only, skipped) for s, runs in by_seed.items()}
    fl = floors([r for rs in rows.values() for r in rs])
    per = {s: statistics(rs, fl) for s, rs in rows.items() if rs}
    return {"rows": rows, "floors": fl, "per_seed": per, "skipped": sorted(skipped),
            "summary": {k: interval([p[k] for p in per.values()]) for k in ("mean", "geomean", "median", "floored")}}


def draws_ordering(tuned: dict[str, dict], plant: str, a: str, b: str, top: int | None = None) -> float | None:
    """Fraction of pairs (draw of a, draw of b) with a's tuning score on that plant's tuning
    scenarios below b's; draws = feasible candidates of each tune (best ``top`` if given)."""
    key = "J_nominal" if plant == "nominal" else "J_field"
    da = [d[key] for d in (tuned.get(a) or {}).get("draws", []) if d.get(key) is not None]
    db = [d[key] for d in (tuned.get(b) or {}).get("draws", []) if d.get(key) is not None]
    if top:
        da, db = sorted(da)[:top], sorted(db)[:top]
    if not da or not db:
        return None
    return float(np.mean([x < y for x in da for y in db]))


# ------------------------------------------------------------------------------ runs

def jitter_overrides(sc, seed: int) -> list[str]:
    if seed == 0:
        return []
    rng = np.random.default_rng([int(seed), 14])
    out = []
    for v in sc.vessels:
        dx, dy, dp = (rng.uniform(-h, h) for h in JITTER)
        out += [f"vessels.{v.name}.initial.x={v.initial.x + dx!r}", f"vessels.{v.name}.initial.y={v.initial.y + dy!r}",
                f"vessels.{v.name}.initial.psi={v.initial.psi + dp!r}"]
    return out


def _case_label(sc) -> str:
    return "+".join(dict.fromkeys(v.controller.name or v.controller.spec() for v in sc.vessels))


def plan_runs(out: Path, tests, seeds: int, duration: float | None, tuned_dir, variants=VARIANTS):
    """Write one standalone scenario per (test, variant, replicate) and the study that runs
    them; returns (study path, {(test, variant, seed): (wrapper stem, label)}, missing tuned)."""
    from testbed.scenario.schema import load
    from testbed.studies.tune import lag_overrides, tuned_overrides

    sdir = out / "scenarios"
    sdir.mkdir(parents=True, exist_ok=True)
    base_ov = ([f"timing.duration={float(duration)!r}", f"timing.kpi_warmup={min(60.0, duration / 3.0)!r}"]
               if duration else [])
    index, paths, missing, keep = {}, [], {}, []
    for t in tests:
        sc0, _ = load(t, base_ov)
        var = list(variants) + (["hand-set+lag"] if t in LAG_VARIANT_TESTS and "hand-set" in variants else [])
        for v in var:
            ov = list(base_ov)
            if v == "tuned":
                extra, miss = tuned_overrides(t, base_ov, tuned_dir)
                ov += extra
                for m in miss:
                    missing.setdefault(m, []).append(t)
            elif v == "hand-set+lag":
                ov += lag_overrides(sc0)
            for s in range(seeds):
                ovs = ov + jitter_overrides(sc0, s) + [f"seed={s}"]
                sc, text = load(t, ovs)
                stem = f"{t}__{v.replace('+', '_')}__r{s}"
                p = sdir / f"{stem}.yaml"
                body = f"# generated by testbed reproduce: {t}, {v}, replicate {s}\n" + text
                if not p.is_file() or p.read_text() != body:
                    p.write_text(body)
                label = f"{stem}/{_case_label(sc)}/nominal/s{s}"
                index[(t, v, s)] = (stem, label)
                paths.append(str(p.resolve()))
                if s == 0 and v in ("hand-set", "tuned"):
                    keep.append(label)
    study = {"name": "reproduce", "description": "generated by testbed reproduce (testbed/reports/reproduce.py)",
             "scenarios": paths, "design": {"kind": "cases"},
             "metrics": [{"name": "control_rmse", "path": "vessels.*.control_rmse", "agg": "mean"},
                         {"name": "thrust_change", "path": "vessels.*.thrust_change", "agg": "mean"}],
             "thresholds": ["min_separation >= d_safe", "vessel_contacts == 0", "wall_contacts == 0",
                            "obstacle_contacts == 0"],
             "keep_mcap": keep, "mcap": "none"}
    sp = out / "study.yaml"
    text = yaml.safe_dump(study, sort_keys=False)
    if not sp.is_file() or sp.read_text() != text:
        sp.write_text(text)
    return sp, index, missing


# --------------------------------------------------------------------------- figures

def _num(x) -> float:
    return float(x) if isinstance(x, (int, float)) and math.isfinite(x) else math.nan


def _nanmean(xs) -> float:
    a = np.array([_num(x) for x in xs], dtype=float)
    return float(np.mean(a[np.isfinite(a)])) if np.isfinite(a).any() else math.nan


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _bar_chart(results: dict, tests, path: Path, title: str) -> None:
    """Mean KPI per test and vessel over replicates (one variant)."""
    plt = _plt()
    fig, axes = plt.subplots(1, len(KPI_NAMES), figsize=(16, 3.6))
    tests = [t for t in tests if t in results]
    for ax, k in zip(axes, KPI_NAMES):
        vessels = sorted({v for t in tests for r in results[t].values() for v in r["vessels"]})
        w = 0.8 / max(1, len(vessels))
        for j, v in enumerate(vessels):
            vals = [_nanmean([r["vessels"].get(v, {}).get(k) for r in results[t].values()]) for t in tests]
            ax.bar(np.arange(len(tests)) + j * w, np.nan_to_num(vals), w, label=v)
        ax.set_xticks(np.arange(len(tests)) + 0.4 - w / 2)
        ax.set_xticklabels(tests)
        ax.set_title(k.replace("_", " "), fontsize=9)
    axes[0].legend(fontsize=7)
    fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


def tradeoff_figure(points: list[dict], path: Path) -> None:
    """Control RMSE against thrust change per controller, nominal and field panels; one point
    per (test, replicate, variant), averaged over the vessels that run the controller."""
    plt = _plt()
    fig, axes = plt.subplots(1, 2, figsize=(12, 4.6))
    colours = {"pi": "C0", "nmpc": "C1", "flmpc": "C2"}
    markers = {"hand-set": "o", "tuned": "s", "hand-set+lag": "^"}
    for ax, plant in zip(axes, ("nominal", "field")):
        for c in ("pi", "nmpc", "flmpc"):
            for v in ("hand-set", "hand-set+lag", "tuned"):
                pts = [p for p in points if p["plant"] == plant and p["controller"] == c and p["variant"] == v]
                if not pts:
                    continue
                xs = [p["thrust_change"] for p in pts]
                ys = [p["control_rmse"] for p in pts]
                fill = colours[c] if v == "tuned" else "none"
                ax.scatter(xs, ys, s=26, marker=markers[v], facecolors=fill, edgecolors=colours[c],
                           label=f"{NAMES[c]} {v}")
                ax.scatter([np.exp(np.mean(np.log(xs)))], [np.exp(np.mean(np.log(ys)))], s=170,
                           marker=markers[v], facecolors=colours[c] if v == "tuned" else "white",
                           edgecolors=colours[c], linewidths=2.5, zorder=3)
        ax.set_xscale("log")
        ax.set_yscale("log")
        from matplotlib.ticker import NullFormatter

        ax.xaxis.set_minor_formatter(NullFormatter())
        ax.yaxis.set_minor_formatter(NullFormatter())
        ax.set_xlabel("thrust change (eq. 37), N")
        ax.set_ylabel("control RMSE (eq. 34), m")
        ax.set_title(f"{'S tests, nominal plant' if plant == 'nominal' else 'E tests, field plant'}")
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=7)
    fig.suptitle("Tracking error against thrust change (small markers: one test and replicate; large: their "
                 "geometric mean; hollow hand-set, filled tuned, triangle hand-set with the lag model)", fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


def _tracks(mcap: Path, scenario_file: Path, out_png: Path, title: str) -> bool:
    """The sailed tracks from a kept run log (the runner's Fig. 3a, from the MCAP)."""
    try:
        from testbed.logs.log_reader import read_run
        from testbed.scenario.schema import build_map, load
        from testbed.viz.plots import draw_map

        rec = read_run(mcap)
        sc, _ = load(str(scenario_file))
        cmap = build_map(sc)
        plt = _plt()
        fig, ax = plt.subplots(figsize=(8, 6))
        draw_map(ax, cmap, sc.route)
        for i, (n, st) in enumerate(rec.states.items()):
            ax.plot(st["y"], st["x"], color=f"C{i}", lw=1.5, label=n)
            ax.plot(st["y"][0], st["x"][0], "o", color=f"C{i}", ms=4)
        ax.set_xlabel("east y [m]")
        ax.set_ylabel("north x [m]")
        ax.set_aspect("equal")
        ax.legend(loc="best", fontsize=8)
        ax.set_title(title)
        fig.tight_layout()
        fig.savefig(out_png, dpi=100)
        plt.close(fig)
        return True
    except Exception as exc:       # a picture must never cost the report
        print(f"{out_png.name}: no tracks ({type(exc).__name__}: {exc})", flush=True)
        return False


def _still(mcap: Path, out_dir: Path, sim_time: float, video: bool) -> tuple[str | None, str | None]:
    from testbed.viz.render import RenderError, render_run

    try:
        if video:
            render_run(mcap, out_dir / "video.mp4", size=(640, 360), fps=15, speed=8.0,
                       still_path=out_dir / "still.png")
            return "still.png", "video.mp4"
        t0 = 0.6 * sim_time
        tmp = out_dir / ".still_clip.mp4"
        render_run(mcap, tmp, size=(960, 540), fps=2, speed=1.0, still_path=out_dir / "still.png",
                   t_start=t0, t_end=t0 + 0.5)
        tmp.unlink(missing_ok=True)
        return "still.png", None
    except (RenderError, ValueError, OSError) as exc:
        print(f"{out_dir.name}: no still/video ({exc})", flush=True)
        return None, None


# ---------------------------------------------------------------------------- report

def _f(x, nd=0) -> str:
    return "n/a" if x is None or not math.isfinite(x) else f"{x:.{nd}f}"


def _ci(t3, nd=0, unit=" %") -> str:
    m, lo, hi = t3
    if not math.isfinite(m):
        return "n/a"
    if lo == hi:
        return f"{m:.{nd}f}{unit}"
    return f"{m:.{nd}f}{unit} [{lo:.{nd}f}, {hi:.{nd}f}]"


def reproduce(out: Path, tests=None, duration: float | None = None, video: bool = False, seeds: int = 5,
              workers: int | None = None, tuned_dir=None, variants=VARIANTS, progress: bool = True,
              command: str = "") -> Path:
    from testbed.studies.sweep import sweep
    from testbed.studies.tune import read_tuned

    t_start = time.perf_counter()
    out = Path(out)
    tests = list(tests) if tests else list(S_TESTS + E_TESTS)
    if seeds < 1:
        raise ValueError(f"seeds = {seeds}: must be >= 1")
    study, index, missing = plan_runs(out, tests, seeds, duration, tuned_dir, variants)
    res = sweep(study, out / "sweep", workers=workers, progress=progress)
    if res.interrupted:                              # Ctrl-C / SIGTERM: no report from a partial matrix
        print(f"reproduce: interrupted ({res.interrupted}); rerun the same command to resume", flush=True)
        raise KeyboardInterrupt(res.interrupted)
    by_label = {r["label"]: r for r in res.records}
    sweep_wall = res.wall_time_s
    from testbed.scenario.schema import load

    # results[variant][test][seed] = kpis; controllers per (test, variant): vessel -> name
    results: dict = {}
    ctrl_of: dict = {}
    statuses = []
    for (t, v, s), (stem, label) in index.items():
        rec = by_label.get(label)
        if rec is None or rec["status"] == "error":
            statuses.append((t, v, s, "missing" if rec is None else "error"))
            continue
        if rec["status"] != "ok":
            statuses.append((t, v, s, rec["status"]))
        results.setdefault(v, {}).setdefault(t, {})[s] = rec["kpis"]
        if (t, v) not in ctrl_of:
            sc, _ = load(str(out / "scenarios" / f"{stem}.yaml"))
            ctrl_of[(t, v)] = {x.name: x.controller.name for x in sc.vessels}
    variants_run = [v for v in list(variants) + ["hand-set+lag"] if v in results]
    variants_cmp = [v for v in variants_run if v != "hand-set+lag"]   # E3 only: not a matrix variant
    tuned = {c: read_tuned(c, tuned_dir) for c in ("pi", "nmpc", "flmpc")}

    def by_seed(v: str) -> dict[int, dict]:
        out_ = {}
        for t, per in results.get(v, {}).items():
            for s, k in per.items():
                out_.setdefault(s, {})[t] = k
        return out_

    comp = {v: {f[0]: comparison(by_seed(v), f[4], f[5]) for f in FIGURES} for v in variants_run}
    orders = {v: {(pl, a, b): comparison(by_seed(v), pairs, vs) for pl, a, b, pairs, vs in ORDERINGS}
              for v in variants_run}

    # pictures: tracks (hand-set and tuned, replicate 0), a still of the hand-set replicate 0
    media = {}
    for t in tests:
        tdir = out / t
        tdir.mkdir(exist_ok=True)
        media[t] = {}
        for v in ("hand-set", "tuned"):
            if (t, v, 0) not in index:
                continue
            stem, label = index[(t, v, 0)]
            rec = by_label.get(label)
            if rec and rec.get("mcap"):
                mc = out / "sweep" / rec["mcap"]
                png = tdir / f"tracks_{v}.png"
                if _tracks(mc, out / "scenarios" / f"{stem}.yaml", png, f"{t} ({v}, replicate 0): sailed tracks"):
                    media[t][v] = png.name
                if v == "hand-set":
                    media[t]["still"] = _still(mc, tdir, rec["kpis"].get("sim_time_s", 300.0), video)
    for v in variants_cmp:
        tag = v.replace("+", "_")
        _bar_chart(results[v], S_TESTS, out / f"kpis_S_{tag}.png", f"S tests, {v}: mean over replicates")
        _bar_chart(results[v], E_TESTS, out / f"kpis_E_{tag}.png", f"E tests, {v}: mean over replicates")
    points = []
    for v in variants_run:
        for t, per in results[v].items():
            plant = "field" if t.startswith("E") else "nominal"
            for s, k in per.items():
                for c in set(ctrl_of[(t, v)].values()):
                    vs = [n for n, cc in ctrl_of[(t, v)].items() if cc == c and n in k["vessels"]]
                    if vs:
                        cr = _nanmean([k["vessels"][n]["control_rmse"] for n in vs])
                        tc = _nanmean([k["vessels"][n]["thrust_change"] for n in vs])
                        if math.isfinite(cr) and math.isfinite(tc):
                            points.append({"test": t, "seed": s, "variant": v, "plant": plant, "controller": c,
                                           "control_rmse": cr, "thrust_change": tc})
    if points:
        tradeoff_figure(points, out / "tradeoff.png")

    # ---- report
    n_rep = seeds
    L = ["# Reproduction of the paper's comparison", "",
         "van Pampus et al., ECC 2021, Table II, run on the MuJoCo plant: S1-S6 on the nominal plant, "
         "E2-E6 on the `field` plant (wind and gusts, current, RTK-GNSS/compass/gyro through each agent's EKF, "
         f"thruster lag). {n_rep} replicates per test and variant; variants: {', '.join(variants_run)}.", ""]
    if command:
        L += [f"Command: `{command}`.", ""]
    for m, ts in missing.items():
        L += [f"**No tuned settings for {NAMES.get(m, m)}** (`testbed tune {m}` writes scenarios/tuned/{m}.yaml): "
              f"its vessels ran hand-set in the tuned variant of {', '.join(sorted(set(ts)))}.", ""]
    for c, d in tuned.items():
        if d:
            pv = d.get("provenance", {})
            L.append(f"- tuned {NAMES[c]}: `scenarios/tuned/{c}.yaml`, {pv.get('candidates')} candidates, budget "
                     f"{pv.get('budget_runs')} runs, {pv.get('date')}, code {', '.join(pv.get('code_version') or [])}")
    if any(tuned.values()):
        L.append("")
    L += ["## The paper's four normalised figures", "",
          "Mean over replicates of the paper's statistic (arithmetic mean of the normalised KPIs) with its 95 % "
          "interval; the baseline is 100 %.", "",
          "| figure | paper | " + " | ".join(variants_cmp) + " |", "|---|---|" + "---|" * len(variants_cmp)]
    for key, setting, label, paper, _, _ in FIGURES:
        L.append(f"| {label} | {paper:.0f} % | " +
                 " | ".join(_ci(comp[v][key]["summary"]["mean"]) for v in variants_cmp) + " |")
    L += ["", "## Robust statistics beside the paper's", "",
          "Each in % of the baseline, mean over replicates [95 % interval]. *mean*: the paper's (arithmetic mean "
          "of KPI ratios); *geomean*: geometric mean of the ratios; *median*: their median; *floored*: arithmetic "
          f"mean of KPI / max(baseline, floor), floor = {FLOOR_FRACTION:.0%} of the median baseline value of that "
          "KPI in that comparison.", ""]
    for v in variants_cmp:
        L += [f"### {v}", "", "| figure | paper | mean | geomean | median | floored |", "|---|---|---|---|---|---|"]
        for key, setting, label, paper, _, _ in FIGURES:
            sm = comp[v][key]["summary"]
            L.append(f"| {label} | {paper:.0f} % | " + " | ".join(_ci(sm[k]) for k in ("mean", "geomean", "median",
                                                                                        "floored")) + " |")
        L.append("")
    L += ["## The paper's claims", "",
          "A claim holds when the 95 % interval of the paper's statistic (A in % of B) lies below 100 %, does not "
          "hold when above, inconclusive otherwise. *replicates*: in how many it holds. *robust*: the verdicts "
          "of geomean / median / floored. *draws*: fraction of pairs of tuning candidates (every feasible one, and "
          "the best 5) in which A scored better than B on that plant's tuning scenarios.", ""]
    L += ["| claim | variant | A / B | verdict | replicates | robust | draws (all / best 5) |",
          "|---|---|---|---|---|---|---|"]
    verdicts = {}
    for text, plant, a, b in CLAIMS:
        for v in variants_cmp:
            c = orders[v][(plant, a, b)]
            m, lo, hi = c["summary"]["mean"]
            vd = verdict(lo, hi)
            verdicts[(text, v)] = vd
            nh = sum(1 for p in c["per_seed"].values() if p["mean"] < 100)
            rob = " / ".join(verdict(*c["summary"][k][1:]) for k in ("geomean", "median", "floored"))
            dall, d5 = draws_ordering(tuned, plant, a, b), draws_ordering(tuned, plant, a, b, 5)
            L.append(f"| {text} | {v} | {_ci((m, lo, hi))} | **{vd}** | {nh}/{len(c['per_seed'])} | {rob} | "
                     f"{_f(dall and 100 * dall)} % / {_f(d5 and 100 * d5)} % |")
    L += ["", "Every ordering on both plants (A in % of B, the paper's statistic; verdict; replicates in which "
          "it holds):", "",
          "| plant | A better than B | pairs | " + " | ".join(variants_cmp) + " |",
          "|---|---|---|" + "---|" * len(variants_cmp)]
    for pl, a, b, pairs, vs in ORDERINGS:
        cells = []
        for v in variants_cmp:
            c = orders[v][(pl, a, b)]
            m, lo, hi = c["summary"]["mean"]
            cells.append(f"{_ci((m, lo, hi))}: {verdict(lo, hi)}, {sum(p['mean'] < 100 for p in c['per_seed'].values())}"
                         f"/{len(c['per_seed'])}")
        L.append(f"| {pl} | {NAMES[a]} better than {NAMES[b]} | {', '.join(f'{x}/{y}' for x, y in pairs)}"
                 f"{' (leader)' if vs else ''} | " + " | ".join(cells) + " |")
    L += ["", "## Trade-off: tracking error against thrust change", "", "![trade-off](tradeoff.png)", ""]
    # E3
    if "E3" in tests:
        L += ["## E3 on the field plant: lag-aware allocation and tuned FL-MPC", "",
              "| E3 | min separation, m | heading RMSE leader, rad | heading RMSE follower1, rad | contacts |",
              "|---|---|---|---|---|"]
        for name, d in E3_EARLIER.items():
            L.append(f"| earlier: {name} | {d['min_separation']:.2f} | {d['heading'][0]:.2f} | "
                     f"{d['heading'][1]:.2f} | |")
        for v in ("hand-set", "hand-set+lag", "tuned"):
            per = results.get(v, {}).get("E3")
            if not per:
                continue
            ms = interval([k["min_separation"] for k in per.values()])
            hl = interval([_num(k["vessels"]["leader"]["heading_rmse"]) for k in per.values()])
            hf = interval([_num(k["vessels"]["follower1"]["heading_rmse"]) for k in per.values()])
            nc = sum(k["vessel_contacts"] + k["wall_contacts"] + k["obstacle_contacts"] for k in per.values())
            worst = min(k["min_separation"] for k in per.values())
            L.append(f"| {v} ({len(per)} replicates) | {_ci(ms, 2, '')} (worst {worst:.2f}) | {_ci(hl, 2, '')} | "
                     f"{_ci(hf, 2, '')} | {nc} |")
        L.append("")
    # per-KPI ratios
    L += ["## Per-KPI ratios (where ours differ, this is the evidence)", "",
          "Mean ratio to the baseline over pairs, vessels and replicates (min, max).", ""]
    for key, setting, label, paper, _, _ in FIGURES:
        L += [f"### {label}", "", "| KPI | " + " | ".join(variants_cmp) + " |", "|---|" + "---|" * len(variants_cmp)]
        for k in KPI_NAMES:
            cells = []
            for v in variants_cmp:
                r = [a / b for rs in comp[v][key]["rows"].values() for (_, _, _, kk, a, b) in rs if kk == k]
                cells.append(f"{np.mean(r):.2f} ({np.min(r):.2f}, {np.max(r):.2f})" if r else "n/a")
            L.append(f"| {k} | " + " | ".join(cells) + " |")
        left = sorted({x for v in variants_cmp for x in comp[v][key]["skipped"]})
        if left:
            L += ["", "Left out (baseline 0): " + ", ".join(left)]
        L.append("")
    # per test
    L += ["## Per-test KPIs", ""]
    for v in variants_cmp:
        tag = v.replace("+", "_")
        if any(t in results[v] for t in S_TESTS):
            L += [f"![S tests {v}](kpis_S_{tag}.png)", ""]
        if any(t in results[v] for t in E_TESTS):
            L += [f"![E tests {v}](kpis_E_{tag}.png)", ""]
    for t in tests:
        L += [f"### {t}", ""]
        for v in variants_run:
            per = results.get(v, {}).get(t)
            if not per:
                continue
            ms = [k["min_separation"] for k in per.values()]
            nc = [k["vessel_contacts"] + k["wall_contacts"] + k["obstacle_contacts"] for k in per.values()]
            L += [f"**{v}** ({len(per)} replicates, controllers "
                  f"{', '.join(f'{n} {c}' for n, c in ctrl_of[(t, v)].items())}): min separation "
                  f"{min(ms):.2f} m worst, {np.mean(ms):.2f} m mean (d_safe {next(iter(per.values()))['d_safe']} m); "
                  f"contacts {sum(nc)}", "",
                  "| vessel | " + " | ".join(KPI_NAMES) + " |", "|---" * (len(KPI_NAMES) + 1) + "|"]
            for vessel in next(iter(per.values()))["vessels"]:
                cells = []
                for k in KPI_NAMES:
                    x = [_num(r["vessels"][vessel][k]) for r in per.values()]
                    x = [y for y in x if math.isfinite(y)]
                    cells.append(f"{np.mean(x):.3f} ({np.min(x):.3f}-{np.max(x):.3f})" if x else "n/a")
                L.append(f"| {vessel} | " + " | ".join(cells) + " |")
            k0 = per.get(0)
            if k0:
                L += ["", "| component (replicate 0) | median ms | p99 ms | failures | fallbacks |",
                      "|---|---|---|---|---|"]
                for c, s_ in k0["solver"].items():
                    L.append(f"| {c} | {s_['median_ms']:.2f} | {s_['p99_ms']:.2f} | {s_['failures']} | "
                             f"{s_['fallbacks']} |")
            L.append("")
        for v in ("hand-set", "tuned"):
            if media.get(t, {}).get(v):
                L += [f"![{t} tracks {v}]({t}/{media[t][v]})", ""]
        still, vid = media.get(t, {}).get("still") or (None, None)
        if still:
            L += [f"![{t} still]({t}/{still})" + (f" [video]({t}/{vid})" if vid else ""), ""]
    if statuses:
        L += ["## Runs not ok", "", "| test | variant | replicate | status |", "|---|---|---|---|"]
        L += [f"| {t} | {v} | {s} | {st} |" for t, v, s, st in statuses] + [""]
    wall = time.perf_counter() - t_start
    L += ["## Method", "", __doc__.strip(), "",
          f"Runs: {res.planned} planned ({res.unique} distinct), {res.ran} computed now, {res.skipped} found finished; "
          f"sweep {sweep_wall:.0f} s, whole report {wall:.0f} s wall time "
          f"({workers or 'CPU count'} workers).", ""]
    report = out / "report.md"
    report.write_text("\n".join(L) + "\n")
    summary = {"variants": variants_run, "seeds": seeds, "tests": tests, "wall_time_s": wall,
               "figures": {v: {k: comp[v][k]["summary"] for k in comp[v]} for v in variants_run},
               "orderings": {v: {f"{pl}:{a}<{b}": orders[v][(pl, a, b)]["summary"] for pl, a, b, _, _ in ORDERINGS}
                             for v in variants_run},
               "verdicts": {f"{t} [{v}]": vd for (t, v), vd in verdicts.items()},
               "results": results}
    (out / "results.json").write_text(json.dumps(summary, indent=2, default=float))
    return report
