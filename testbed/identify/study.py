"""The identification study (``testbed identify-study``): the figures of issue 9 in one command.

1. **Nominal recovery**: a 300 s multisine excitation (``--excitation-seed``) replayed on the
   nominal plant, true states logged at 10 Hz; equation-error LS and output error; error of
   each Table I parameter.
2. **Coverage under sensor noise**: ``--seeds`` runs (default 20), run i with excitation
   seed i and its own noise generator (``numpy.random.default_rng(10_000 + i)``); the logged
   positions are RTK-GNSS and the heading a compass, as ``testbed/world/sensors.py`` models them
   (GNSSSettings.rtk: 0.01 m white per axis + a Gauss-Markov bias of 5 mm std, 60 s;
   CompassSettings: 1 deg white), at 10 Hz, no velocities logged. Output-error fit; count of
   runs whose 95 % interval covers the true value, per parameter (plus the LS bootstrap's
   coverage, and the output-error coverage of the alternative interval recipes).
3. **Field plant bias**: the same excitation replayed with the field preset's current only,
   wind only, thruster dynamics only and all three (``testbed replay --plant field
   --field-effects``, disturbance seed ``--excitation-seed``), true states, no noise; the bias
   of each estimate against Table I.
4. **S3 with the fitted model**: ``testbed run S3`` with the Table I design model, with the
   nominal fit and with the field (all effects) fit as every vessel's ``design_model``; the
   KPIs of kpis.json side by side. S3's closed loop is chaotic (a 1e-9 change of one design
   parameter moves follower KPIs by tens of %), so three control runs with m11, m22 or Nr
   changed by 1e-9 (relative) measure the floor below which a KPI change says nothing.

Writes DIR/report.md, DIR/study.json, DIR/nominal/ and DIR/field_all/ (``testbed identify``
outputs whose params.json the S3 runs use) and DIR/s3_*/ (the runs).
"""

from __future__ import annotations

import json
import math
import time
from pathlib import Path

import numpy as np

from testbed.identify.fit import BASE, IdLog, Model, identify
from testbed.workers import pmap
from testbed.identify.report import _jsonable

FIELD_CASES = (("current", ("current",)), ("wind", ("wind",)), ("thruster lag", ("thrusters",)),
               ("all", None))
NOISE_DESCRIPTION = ("RTK-GNSS position (testbed/world/sensors.py GNSSSettings.rtk: 0.01 m white noise per axis "
                     "+ Gauss-Markov bias 5 mm std, 60 s correlation) and compass heading (CompassSettings: "
                     "1 deg = 0.0175 rad white), 10 Hz, no velocities logged")


def excitation_log(seed: int, duration: float = 300.0, plant: str = "nominal", effects=None,
                   disturbance_seed: int = 0, dt: float = 0.1) -> tuple[IdLog, np.ndarray]:
    """(log with true states and logged velocities, replay rows) of one excitation run."""
    from testbed.identify.excitation import excitation
    from testbed.sim.replay import replay

    t, u = excitation("multisine", duration, seed, dt)
    rows, u_out = replay(t, u, duration, dt, plant, seed=disturbance_seed,
                         effects=effects if plant == "field" else None, return_thrust=True)
    n = len(t)
    eta = rows[:n, 1:4].copy()
    return IdLog(rows[:n, 0], eta, u_out[:n], rows[:n, 4:7].copy(),
                 f"excitation seed {seed}, {plant}" + (f" {','.join(effects)}" if effects else "")), rows


def sensor_noise(rows: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """Measured [x, y, psi] (psi unwrapped) at every row of a replay: RTK GNSS + compass of
    testbed/world/sensors.py, one child generator each from ``rng``. Latency 0: a log records each
    reading at its time of validity."""
    from testbed.world.sensors import GNSS, Compass, CompassSettings, GNSSSettings, SensorSuite

    g, c = rng.spawn(2)
    suite = SensorSuite([GNSS(GNSSSettings.rtk(latency=0.0), g), Compass(CompassSettings(), c)])
    eta = np.full((len(rows), 3), np.nan)
    for i, r in enumerate(rows):
        for m in suite.sample(float(r[0]), r[1:4], r[4:7]):
            if m.kind == "gnss":
                eta[i, :2] = m.value
            else:
                eta[i, 2] = m.value[0]
    eta[:, 2] = np.unwrap(eta[:, 2])
    return eta


def _truth(names) -> np.ndarray:
    m = Model.make()
    return np.array([m.nominal[n] for n in names])


def _coverage_run(seed: int, duration: float, bootstrap: int) -> dict:
    log, rows = excitation_log(seed, duration)
    eta = sensor_noise(rows[:len(log.t)], np.random.default_rng(10_000 + seed))
    noisy = IdLog(log.t, eta, log.thrust, None, f"seed {seed}, sensor noise")
    t0 = time.perf_counter()
    res = identify(noisy, output_error=True, bootstrap=bootstrap, seed=seed)
    wall = time.perf_counter() - t0
    true = _truth(BASE)
    oe, ls = res.oe, res.ls
    alt = {k: np.asarray(v) for k, v in oe.info["sd_alternatives"].items()}
    alt["gauss_newton"] = np.asarray(oe.info["gauss_newton_sd"])
    return {"seed": seed, "noise_seed": 10_000 + seed, "wall_s": wall,
            "oe": oe.theta.tolist(), "oe_lo": oe.lo.tolist(), "oe_hi": oe.hi.tolist(), "oe_sd": oe.sd.tolist(),
            "oe_covers": ((oe.lo <= true) & (true <= oe.hi)).tolist(),
            "oe_alt_covers": {k: (np.abs(oe.theta - true) <= 1.96 * v).tolist() for k, v in alt.items()},
            "ls": ls.theta.tolist(), "ls_covers": ((ls.lo <= true) & (true <= ls.hi)).tolist(),
            "window_s": res.settings["window_s"], "hac_bandwidth": oe.info["hac_bandwidth"],
            "noise_std": oe.info["noise_std"],
            "heldback": res.validation["reinitialised"]["rmse_position_m"]}


def _s3_run(label: str, params_json: str | None, out_dir: str | None, duration: float | None,
            extra: tuple = ()) -> dict:
    from testbed.sim.runner import run_scenario
    from testbed.scenario.schema import load

    ov = [] if duration is None else [f"timing.duration={duration}"]
    sc0, _ = load("S3")
    if params_json is not None:
        ov += [f"vessels.{v.name}.design_model={params_json}" for v in sc0.vessels]
    ov += [o.format(v=v.name) for v in sc0.vessels for o in extra]
    sc, text = load("S3", ov)
    t0 = time.perf_counter()
    res = run_scenario(sc, text, None if out_dir is None else Path(out_dir), write_outputs=out_dir is not None)
    return {"label": label, "design_model": params_json, "overrides": list(extra), "status": res.status,
            "kpis": res.kpis, "wall_s": time.perf_counter() - t0}


# S3's closed loop (MILP local planner, FL-MPC) is chaotic: a design model that differs from
# Table I in the 9th digit already moves the KPIs. These control runs measure that floor.
S3_CONTROLS = ("m11", "m22", "Nr")
S3_CONTROL_REL = 1e-9


def _controls(model: Model) -> list[tuple[str, tuple]]:
    return [(f"control: {p} x (1 + {S3_CONTROL_REL:g})",
             (f"vessels.{{v}}.design_params.{p}={model.nominal[p] * (1 + S3_CONTROL_REL)!r}",))
            for p in S3_CONTROLS]


KPI_KEYS = ("guidance_rmse", "control_rmse", "heading_rmse", "thrust_effort", "thrust_change")


def _pct(a: float, b: float) -> str:
    if a is None or b is None or not math.isfinite(a) or not math.isfinite(b) or b == 0:
        return "-"
    return f"{100 * (a / b - 1):+.1f} %"


def _mean_change(r: dict, base: dict) -> float:
    ch = [r["kpis"]["vessels"][v][k] / base["kpis"]["vessels"][v][k] - 1 for v in base["kpis"]["vessels"]
          for k in KPI_KEYS if base["kpis"]["vessels"][v][k]]
    return 100 * float(np.mean(ch)) if ch else float("nan")


def run_study(out: Path, seeds: int = 20, excitation_seed: int = 0, duration: float = 300.0,
              workers: int = 2, bootstrap: int = 200, s3: bool = True, s3_duration: float | None = None,
              echo=print, progress=None) -> Path:
    """The identification study into ``out`` (report.md, study.json, fits, S3 runs).
    ``echo(line)`` prints a result line; ``progress(done, total, label)`` is called after
    each fit and run (nominal, every coverage seed, every field case, every S3 run)."""
    from testbed.identify.report import write_outputs

    n_s3 = (3 + len(S3_CONTROLS)) if s3 else 0
    total = 1 + seeds + len(FIELD_CASES) + n_s3
    done = 0

    def tick(label: str) -> None:
        nonlocal done
        done += 1
        if progress is not None:
            progress(done, total, label)

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    study: dict = {"settings": {"seeds": seeds, "excitation_seed": excitation_seed, "duration_s": duration,
                                "bootstrap": bootstrap, "noise": NOISE_DESCRIPTION}}
    model = Model.make()
    true = _truth(BASE)
    t_start = time.perf_counter()

    # 1. nominal recovery
    echo(f"nominal: {duration:g} s excitation (seed {excitation_seed}) on the nominal plant")
    log, _ = excitation_log(excitation_seed, duration)
    res = identify(log, output_error=True, bootstrap=bootstrap, seed=excitation_seed)
    write_outputs(res, out / "nominal")
    ls_only = identify(log, output_error=False, bootstrap=bootstrap, seed=excitation_seed)
    write_outputs(ls_only, out / "nominal_ls")
    tick("nominal fit")
    nominal = {"ls_error_percent": dict(zip(BASE, (100 * (res.ls.theta / true - 1)).tolist())),
               "oe_error_percent": dict(zip(BASE, (100 * (res.oe.theta / true - 1)).tolist())),
               "ls": res.ls.as_dict(), "oe": res.oe.as_dict(),
               "window_s": res.settings["window_s"],
               "heldback": {"ls": ls_only.validation["free_run"] | {"reinit": ls_only.validation["reinitialised"]},
                            "oe": res.validation["free_run"] | {"reinit": res.validation["reinitialised"]}},
               "command": f"testbed excite --out ex.csv --duration {duration:g} --seed {excitation_seed} && "
                          f"testbed replay --thrust ex.csv --duration {duration:g} --out run.mcap && "
                          "testbed identify run.mcap --out DIR [--output-error]"}
    study["nominal"] = nominal
    echo("  LS error %: " + ", ".join(f"{k} {v:+.3f}" for k, v in nominal["ls_error_percent"].items()))
    echo("  OE error %: " + ", ".join(f"{k} {v:+.4f}" for k, v in nominal["oe_error_percent"].items()))

    # 2. coverage under sensor noise (process pool)
    echo(f"coverage: {seeds} seeds with sensor noise, {workers} worker(s)")
    t0 = time.perf_counter()
    runs = []
    if workers > 1 and seeds > 1:
        runs = pmap(_coverage_run, [(s, duration, bootstrap) for s in range(1, seeds + 1)], workers,
                    on_each=lambda n: tick(f"coverage seed {n}"))
    else:
        for s in range(1, seeds + 1):
            runs.append(_coverage_run(s, duration, bootstrap))
            tick(f"coverage seed {s}")
    oe = np.array([r["oe"] for r in runs])
    cov = {"runs": runs, "wall_s": time.perf_counter() - t0,
           "oe_covered": dict(zip(BASE, np.sum([r["oe_covers"] for r in runs], axis=0).tolist())),
           "ls_covered": dict(zip(BASE, np.sum([r["ls_covers"] for r in runs], axis=0).tolist())),
           "alt_covered": {k: dict(zip(BASE, np.sum([r["oe_alt_covers"][k] for r in runs], axis=0).tolist()))
                           for k in runs[0]["oe_alt_covers"]},
           "oe_mean_error_percent": dict(zip(BASE, (100 * (oe / true - 1).mean(axis=0)).tolist())),
           "oe_rms_error_percent": dict(zip(BASE, (100 * np.sqrt(((oe / true - 1) ** 2).mean(axis=0))).tolist())),
           "oe_mean_sd_percent": dict(zip(BASE, (100 * np.mean([r["oe_sd"] for r in runs], axis=0) / true).tolist())),
           "ls_mean_error_percent": dict(zip(BASE, (100 * (np.array([r["ls"] for r in runs]) / true - 1)
                                                    .mean(axis=0)).tolist())),
           "max_abs_oe_error_percent": dict(zip(BASE, (100 * np.abs(oe / true - 1).max(axis=0)).tolist()))}
    study["coverage"] = cov
    echo("  OE 95 % intervals covering the truth: " + ", ".join(f"{k} {v}/{seeds}" for k, v in cov["oe_covered"].items()))

    # 3. field plant, one effect at a time
    echo("field: current, wind, thruster lag, all")
    field = {}
    for label, eff in FIELD_CASES:
        flog, _ = excitation_log(excitation_seed, duration, "field", eff, disturbance_seed=excitation_seed)
        fres = identify(flog, output_error=True, bootstrap=bootstrap, seed=excitation_seed)
        if label == "all":
            write_outputs(fres, out / "field_all")
        field[label] = {"effects": list(eff) if eff else ["current", "wind", "thrusters"],
                        "oe": fres.oe.as_dict(), "ls": fres.ls.as_dict(),
                        "oe_bias_percent": dict(zip(BASE, (100 * (fres.oe.theta / true - 1)).tolist())),
                        "ls_bias_percent": dict(zip(BASE, (100 * (fres.ls.theta / true - 1)).tolist())),
                        "oe_ci": {n: [float(fres.oe.lo[i]), float(fres.oe.hi[i])] for i, n in enumerate(BASE)},
                        "heldback": fres.validation["reinitialised"]}
        echo(f"  {label}: OE bias % " + ", ".join(f"{k} {v:+.1f}" for k, v in field[label]["oe_bias_percent"].items()))
        tick(f"field fit {label}")
    study["field"] = field

    # 4. S3 with the fitted models
    if s3:
        echo("S3: Table I, nominal fit and field fit as the design model of every vessel")
        jobs = [("Table I", None, str(out / "s3_table1"), ()),
                ("nominal fit", str((out / "nominal" / "params.json").resolve()), str(out / "s3_nominal_fit"), ()),
                ("field fit (all effects)", str((out / "field_all" / "params.json").resolve()),
                 str(out / "s3_field_fit"), ())]
        jobs += [(label, None, None, extra) for label, extra in _controls(model)]
        args = [list(a) for a in zip(*jobs)]
        args.insert(3, [s3_duration] * len(jobs))
        s3runs = []
        if workers > 1:
            s3runs = pmap(_s3_run, list(zip(*args)), min(workers, len(jobs)))
        else:
            for a in zip(*args):
                s3runs.append(_s3_run(*a))
                tick(f"S3 {s3runs[-1]['label']}")
        study["s3"] = s3runs
        for r in s3runs:
            echo(f"  {r['label']}: status {r['status']}, wall {r['wall_s']:.0f} s")
    study["wall_s"] = time.perf_counter() - t_start
    (out / "study.json").write_text(json.dumps(_jsonable(study), indent=2) + "\n")
    (out / "report.md").write_text(_report(study, seeds, model))
    return out / "report.md"


def _report(st: dict, seeds: int, model: Model) -> str:
    s = st["settings"]
    L = ["# Identification study (issue 9)", ""]
    L.append(f"Command: `testbed identify-study --out DIR --seeds {seeds} --excitation-seed {s['excitation_seed']}"
             f" --duration {s['duration_s']:g}`; wall time {st['wall_s']:.0f} s. Excitation: `testbed excite` "
             "defaults (multisine 0.01-0.5 Hz, peak 0.3 x the thrust limit), logged at 10 Hz.")
    L.append("")
    n = st["nominal"]
    L.append(f"## 1. Nominal plant, {s['duration_s']:g} s excitation (seed {s['excitation_seed']}), no noise")
    L.append("")
    L.append(f"Reproduce: `{n['command']}`. Differentiator window {n['window_s']:g} s (automatic).")
    L.append("")
    L.append("| parameter | Table I | LS estimate | LS error | output-error estimate | OE error |")
    L.append("|---|---|---|---|---|---|")
    for k in BASE:
        L.append(f"| {k} | {model.nominal[k]:g} | {n['ls'][k]:.5g} | {n['ls_error_percent'][k]:+.3f} % | "
                 f"{n['oe'][k]:.6g} | {n['oe_error_percent'][k]:+.4f} % |")
    L.append("")
    L.append("Held-back 30 % (90 s), simulated from the logged state at its start:")
    L.append("")
    L.append("| estimator | run | RMSE position [m] | RMSE heading [rad] | fit x / y / psi [%] |")
    L.append("|---|---|---|---|---|")
    for est in ("ls", "oe"):
        h = n["heldback"][est]
        for label, m in (("free run 90 s", h), (f"re-initialised every {h['reinit']['every_s']:g} s", h["reinit"])):
            f = m["fit_percent"]
            L.append(f"| {est.upper()} | {label} | {m['rmse_position_m']:.3g} | {m['rmse_psi_rad']:.3g} | "
                     f"{f['x']:.3f} / {f['y']:.3f} / {f['psi']:.3f} |")
    L.append("")
    c = st["coverage"]
    L.append(f"## 2. Coverage over {seeds} seeds with sensor noise on")
    L.append("")
    L.append(f"Noise: {s['noise']}. Run i: excitation seed i, noise generator seed 10000 + i. Estimator: output "
             "error (multiple shooting, 10 s segments) started from the LS; interval: "
             "Newey-West-corrected Gauss-Newton covariance, estimate +- 1.96 sd.")
    L.append("")
    L.append(f"| parameter | OE intervals covering the truth | mean OE error | RMS OE error | mean reported sd | "
             "LS mean error (EIV bias) | LS bootstrap intervals covering |")
    L.append("|---|---|---|---|---|---|---|")
    for k in BASE:
        L.append(f"| {k} | **{c['oe_covered'][k]}/{seeds}** | {c['oe_mean_error_percent'][k]:+.3f} % | "
                 f"{c['oe_rms_error_percent'][k]:.3f} % | {c['oe_mean_sd_percent'][k]:.3f} % | "
                 f"{c['ls_mean_error_percent'][k]:+.2f} % | {c['ls_covered'][k]}/{seeds} |")
    L.append("")
    L.append("Other interval recipes for the same output-error estimates (count covering, per parameter "
             f"{', '.join(BASE)}):")
    L.append("")
    for k, v in c["alt_covered"].items():
        L.append(f"- {k}: " + ", ".join(str(v[p]) for p in BASE))
    L.append("")
    L.append(f"Coverage runs took {c['wall_s']:.0f} s in all.")
    L.append("")
    f = st["field"]
    L.append(f"## 3. Field plant: bias of the estimates per effect (one at a time, then all)")
    L.append("")
    L.append(f"Same excitation (seed {s['excitation_seed']}), `testbed replay --plant field --field-effects E "
             f"--seed {s['excitation_seed']}`, true states (no sensor noise), output-error estimate; bias = "
             "estimate / Table I - 1. Thruster lag = the preset's thruster dynamics (0.15 s lag, 100 N/s, 0.2 N "
             "deadband, reverse gain 0.8).")
    L.append("")
    L.append("| effect | " + " | ".join(BASE) + " | held-back RMSE position (10 s re-init) |")
    L.append("|---|" + "---|" * (len(BASE) + 1))
    for label, d in f.items():
        L.append(f"| {label} (OE) | " + " | ".join(f"{d['oe_bias_percent'][k]:+.1f} %" for k in BASE) +
                 f" | {d['heldback']['rmse_position_m']:.3f} m |")
    for label, d in f.items():
        L.append(f"| {label} (LS) | " + " | ".join(f"{d['ls_bias_percent'][k]:+.1f} %" for k in BASE) + " | |")
    L.append("")
    if "s3" in st:
        L.append("## 4. S3 with the fitted model as every vessel's design model")
        L.append("")
        runs = [r for r in st["s3"] if not r["label"].startswith("control")]
        ctrl = [r for r in st["s3"] if r["label"].startswith("control")]
        base = runs[0]
        L.append("Runs: `testbed run S3 --set vessels.<v>.design_model=DIR/<fit>/params.json` for leader, "
                 "follower1, follower2 (plant: nominal Table I), change against the Table I design model. "
                 "S3's closed loop (MILP local planner, FL-MPC, three vessels) is chaotic: the control runs "
                 "change one Table I parameter by 1e-9 (relative) in every vessel's design model, and the "
                 "'floor' column is the largest |change| they cause - a change of a fit within the floor is "
                 "not a model effect.")
        L.append("")
        L.append("| vessel | KPI | " + " | ".join(r["label"] for r in runs) + " | floor (3 controls) |")
        L.append("|---|---|" + "---|" * (len(runs) + 1))
        for v in base["kpis"]["vessels"]:
            for k in KPI_KEYS:
                b = base["kpis"]["vessels"][v].get(k)
                cells = []
                for i, r in enumerate(runs):
                    x = r["kpis"]["vessels"][v].get(k)
                    cells.append(f"{x:.4g}" if i == 0 else f"{x:.4g} ({_pct(x, b)})")
                fl = [abs(c["kpis"]["vessels"][v][k] / b - 1) for c in ctrl if b]
                cells.append(f"{100 * max(fl):.1f} %" if fl else "-")
                L.append(f"| {v} | {k} | " + " | ".join(cells) + " |")
        for k in ("min_separation", "vessel_contacts", "wall_contacts", "obstacle_contacts", "status"):
            vals = [r["kpis"].get(k) if k != "status" else r["status"] for r in runs]
            vals = [f"{x:.3f}" if isinstance(x, float) else str(x) for x in vals]
            cv = [c["kpis"].get(k) if k != "status" else c["status"] for c in ctrl]
            cv = ", ".join(f"{x:.3f}" if isinstance(x, float) else str(x) for x in cv)
            L.append(f"| all | {k} | " + " | ".join(vals) + f" | controls: {cv} |")
        L.append("")
        L.append("Mean over the vessels and the five KPIs of the change against Table I: " + ", ".join(
            f"{r['label']} {_mean_change(r, base):+.1f} %" for r in runs[1:] + ctrl) + ".")
        L.append("")
    return "\n".join(L)
