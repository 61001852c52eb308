"""Randomised safety campaigns (``testbed campaign``): sampled formation scenarios run on the
sweep engine, reported as a safety table.

A campaign samples ``variants`` scenarios from a :class:`CampaignSpec` (every field is a
range or a set to sample from): the map (canal_bridge, marineterrein), the number of
vessels, the route (canal: straight through the bridge opening with a lane shift;
basin: a polyline of 2-3 legs with turns), the route speed, whether the route ends in a stop
inside the run, the formation (line astern, two or three columns, echelon; rows spaced so
that slots are at least ``min_slot_spacing`` apart at the route speed), a formation change
(offsets mirrored, or a change to line astern with new headways) at a random time, the
controller of every vessel, start jitter and the seed. Variant i is drawn from its own
generator ``numpy.random.default_rng([seed, i])``, so a variant does not depend on how many
are drawn.

Each variant is written as a self-contained scenario file ``out/variants/<name>.yaml`` (no
``extends``; the campaign's ``overrides`` baked in), so ``testbed run
out/variants/<name>.yaml`` reproduces it anywhere. The campaign then writes a study
(``out/campaign_study.yaml``: the variants as its scenarios, their nominal point only) and
runs it with :func:`testbed.studies.sweep.sweep`: a process pool or Dask, resumable (a
rerun of the same command skips finished runs; records in ``out/records.sqlite``, Parquet
in ``out/records.parquet``), MCAP kept for failing runs. :func:`write_report` writes
``out/report.md`` and ``out/summary.json``: per run the contacts, minimum separation
against d_safe, time below d_safe and the local planner's fallbacks by kind; the share of
runs without a hull-hull contact; and for each failure the command that reproduces it.

A run *fails* the campaign when it has a hull-hull contact, a contact with a wall or an
obstacle, or its status is not "ok"; the separation figures are reported beside.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Literal, Optional

import yaml
from pydantic import BaseModel, ConfigDict, Field, ValidationError, model_validator

from testbed.errors import TestbedError, load_yaml

MAPS = ("canal_bridge", "marineterrein")
CONTROLLERS = ("nmpc", "flmpc", "pi")


class CampaignError(TestbedError):
    """Bad campaign input: the message names the field."""


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class CampaignSpec(_Strict):
    """What a campaign samples (units SI)."""

    name: str = Field("campaign", pattern=r"^[A-Za-z0-9_.-]+$", description="Campaign name (labels, report)")
    variants: int = Field(200, ge=1, le=100000, description="Number of sampled scenario variants")
    seed: int = Field(0, ge=0, description="Seed of the sampling (variant i uses default_rng([seed, i]))")
    vessels: tuple[int, int] = Field((3, 10), description="Number of vessels [min, max], uniform")
    maps: list[Literal["canal_bridge", "marineterrein"]] = Field(list(MAPS), min_length=1,
                                                                  description="Maps to sample from")
    duration: tuple[float, float] = Field((60.0, 120.0), description="Run length [min, max], s")
    speed: tuple[float, float] = Field((0.3, 0.6), description="Route speed [min, max], m/s")
    stop_fraction: float = Field(0.5, ge=0, le=1, description="Share of variants whose route ends in a stop "
                                                              "inside the run")
    change_fraction: float = Field(0.4, ge=0, le=1, description="Share of variants with a formation change")
    controllers: dict[str, float] = Field({"nmpc": 1.0, "flmpc": 1.0, "pi": 1.0},
                                          description="Controller mix: registry name -> weight")
    row_headway: tuple[float, float] = Field((3.0, 8.0), description="Headway step between formation rows "
                                                                     "[min, max], s (raised to keep "
                                                                     "min_slot_spacing)")
    min_slot_spacing: float = Field(2.2, gt=0, description="Smallest distance between two slots at the route "
                                                           "speed, m (a formation a user would define)")
    start_jitter: float = Field(0.5, ge=0, description="Start positions: uniform in a disc of this radius "
                                                       "around the slot, m; heading +-0.1 rad")
    overrides: list[str] = Field(default_factory=list, description="dotted.key=value set on every variant "
                                                                   "(e.g. guidance.follower.spacing=time)")
    mcap: Literal["failing", "all", "none"] = Field("failing", description="Which runs keep run.mcap")

    @model_validator(mode="after")
    def _ranges(self):
        for k in ("vessels", "duration", "speed", "row_headway"):
            lo, hi = getattr(self, k)
            if not lo <= hi:
                raise ValueError(f"{k}: [{lo}, {hi}] is empty (needs min <= max)")
        if self.vessels[0] < 2 or self.vessels[1] > 20:
            raise ValueError("vessels: must lie in [2, 20]")
        if self.duration[0] <= 0 or self.speed[0] <= 0:
            raise ValueError("duration and speed must be > 0")
        if self.speed[1] > 1.2:
            raise ValueError("speed: at most 1.2 m/s (the local planner's v_max is 1.5 m/s)")
        if not self.controllers or any(w < 0 for w in self.controllers.values()) or \
                sum(self.controllers.values()) <= 0:
            raise ValueError("controllers: needs positive weights")
        return self


def load_spec(path: str | Path | None = None, **fields) -> CampaignSpec:
    """A CampaignSpec from a YAML file (optional) with ``fields`` on top (None values ignored)."""
    data: dict = {}
    if path is not None:
        path = Path(path)
        data = load_yaml(path, CampaignError, "a campaign YAML") or {}
        if not isinstance(data, dict):
            raise CampaignError(f"{path}: expected a mapping of campaign fields, got {type(data).__name__}")
    data.update({k: v for k, v in fields.items() if v is not None})
    try:
        spec = CampaignSpec.model_validate(data)
    except ValidationError as exc:
        from testbed.scenario.schema import describe_validation_error

        raise CampaignError(f"{path or 'campaign'}: {describe_validation_error(exc, 'top level')}") from None
    from controllers import registry as creg

    for c in spec.controllers:
        try:
            creg.lookup(c)
        except creg.ControllerSpecError as exc:
            raise CampaignError(f"controllers: {exc}") from None
    return spec


# ------------------------------------------------------------------------------ sampling

def _slots(rng, n_f: int, speed: float, spec: CampaignSpec, max_offset: float):
    """(pattern, [(headway, offset)] * n_f) with slots >= min_slot_spacing apart at ``speed``."""
    import numpy as np

    pats = ["line", "two_columns", "three_columns", "echelon"]
    pat = pats[int(rng.integers(len(pats)))]
    if pat == "echelon" and 2.0 * n_f > max_offset:
        pat = "three_columns"
    dmin = spec.min_slot_spacing
    dh = float(rng.uniform(*spec.row_headway))
    out = []
    if pat == "line":
        dh = max(dh, dmin / speed)
        out = [((k + 1) * dh, 0.0) for k in range(n_f)]
    elif pat == "two_columns":
        dh = max(dh, dmin / speed)
        out = [((k // 2 + 1) * dh, 2.0 if k % 2 == 0 else -2.0) for k in range(n_f)]
    elif pat == "three_columns":
        # rows: (+2, -2) at odd rows, 0 at even rows; diagonal neighbours sqrt((v dh)^2 + 4)
        dh = max(dh, math.sqrt(max(dmin ** 2 - 4.0, 0.0)) / speed, 1.0)
        row, k = 1, 0
        while k < n_f:
            for y in ((2.0, -2.0) if row % 2 == 1 else (0.0,)):
                if k < n_f:
                    out.append((row * dh, y))
                    k += 1
            row += 1
    else:  # echelon to starboard or port
        side = 1.0 if rng.random() < 0.5 else -1.0
        dh = max(dh, math.sqrt(max(dmin ** 2 - 4.0, 0.0)) / speed, 1.0)
        out = [((k + 1) * dh, side * 2.0 * (k + 1)) for k in range(n_f)]
    return pat, [(round(h, 2), y) for h, y in out]


def _canal_route(rng, speed, length, back, half_width):
    """Straight canal route (x increasing) with an optional lane shift; ``back``: fleet length."""
    x0 = float(rng.uniform(back + 3.0, max(back + 3.0, 60.0)))
    x_end = min(x0 + length, 195.0)
    y0 = float(rng.uniform(-1.0, 1.0))
    y1 = float(rng.uniform(-1.0, 1.0)) if rng.random() < 0.5 else y0
    pts = [[x0, y0]]
    if y1 != y0 and x_end - x0 > 30:
        xm = x0 + 0.3 * (x_end - x0)
        pts += [[xm, y0], [xm + 10.0, y1]]
    pts.append([x_end, y1])
    return [[round(a, 2), round(b, 2)] for a, b in pts], 0.0


def _basin_route(rng, length, cmap, margin, back):
    """A polyline of 2-3 legs with turns <= 60 deg in the Marineterrein basin, with the
    whole path (and ``back`` m straight behind its start) at least ``margin`` from walls."""
    import numpy as np

    for _ in range(200):
        p = np.array([rng.uniform(10.0, 60.0), rng.uniform(10.0, 110.0)])
        psi = float(rng.uniform(-math.pi, math.pi))
        n_leg = int(rng.integers(2, 4)) if length >= 30.0 else 1
        legs = 10.0 * (n_leg > 1) + rng.dirichlet(np.ones(n_leg)) * (length - 10.0 * n_leg * (n_leg > 1))
        pts = [p.copy()]
        head = psi
        for k, L in enumerate(legs):
            if k:
                head += float(rng.uniform(-math.pi / 3, math.pi / 3))
            p = p + L * np.array([math.cos(head), math.sin(head)])
            pts.append(p.copy())
        pts = np.array(pts)
        behind = pts[0] - np.linspace(0, back + 2.0, 8)[:, None] * np.array([math.cos(psi), math.sin(psi)])
        samples = [behind]
        for a, b in zip(pts[:-1], pts[1:]):
            samples.append(a + np.linspace(0, 1, 25)[:, None] * (b - a))
        sam = np.vstack(samples)
        if np.any(sam[:, 0] < 0) or np.any(sam[:, 0] > 74) or np.any(sam[:, 1] < 0) or np.any(sam[:, 1] > 120):
            continue
        if min(cmap.clearance(q) for q in sam) >= margin:
            return [[round(float(a), 2), round(float(b), 2)] for a, b in pts], psi
    return None, None


def sample_variant(spec: CampaignSpec, i: int) -> dict:
    """The scenario mapping of variant i (module docstring); deterministic in (spec, i)."""
    import numpy as np

    from testbed import resources
    from testbed.plant.canal_map import load_map

    rng = np.random.default_rng([spec.seed, i])
    for attempt in range(50):
        mp = spec.maps[int(rng.integers(len(spec.maps)))]
        n = int(rng.integers(spec.vessels[0], spec.vessels[1] + 1))
        speed = round(float(rng.uniform(*spec.speed)), 3)
        duration = float(round(float(rng.uniform(*spec.duration)) * 2) / 2)
        stop = bool(rng.random() < spec.stop_fraction)
        change = bool(rng.random() < spec.change_fraction)
        max_off = 2.0 if mp == "canal_bridge" else 8.0
        pattern, slots = _slots(rng, n - 1, speed, spec, max_off)
        back = max(h for h, _ in slots) * speed + 2.0
        width = max(abs(y) for _, y in slots)
        length = speed * duration * (float(rng.uniform(0.35, 0.7)) if stop else 1.3) + 5.0
        cmap = load_map(resources.map_path(mp))
        if mp == "canal_bridge":
            wps, psi = _canal_route(rng, speed, length, back, width)
        else:
            wps, psi = _basin_route(rng, length, cmap, width + 3.0, back)
            if wps is None:
                continue
        if mp == "canal_bridge":
            psi = math.atan2(wps[1][1] - wps[0][1], wps[1][0] - wps[0][0])
        c, s = math.cos(psi), math.sin(psi)
        x0, y0 = wps[0]
        ctrl_names = sorted(spec.controllers)
        w = np.array([spec.controllers[k] for k in ctrl_names], dtype=float)
        w = w / w.sum()
        ctrls = [ctrl_names[int(rng.choice(len(ctrl_names), p=w))] for _ in range(n)]
        vessels = [{"name": "leader", "role": "leader", "controller": {"name": ctrls[0]},
                    "initial": {"x": x0, "y": y0, "psi": round(psi, 4)}}]
        starts = [np.array([x0, y0])]
        ok = True
        for k, (h, y) in enumerate(slots):
            for _ in range(30):
                r = spec.start_jitter * math.sqrt(rng.random())
                a = rng.uniform(0, 2 * math.pi)
                px = x0 - speed * h * c - s * y + r * math.cos(a)
                py = y0 - speed * h * s + c * y + r * math.sin(a)
                p = np.array([px, py])
                if min(np.linalg.norm(p - q) for q in starts) >= 1.6 and cmap.clearance(p) >= 1.5:
                    break
            else:
                ok = False
                break
            starts.append(p)
            vessels.append({"name": f"f{k + 1}", "role": "follower", "controller": {"name": ctrls[k + 1]},
                            "initial": {"x": round(px, 3), "y": round(py, 3),
                                        "psi": round(psi + float(rng.uniform(-0.1, 0.1)), 4)},
                            "formation": {"headway": h, "offset": y}})
        if not ok:
            continue
        change_kind = None
        if change:
            t_c = round(float(rng.uniform(0.3, 0.6)) * duration, 1)
            if pattern == "line" or rng.random() < 0.5:
                change_kind = "mirror" if pattern != "line" else "to_two_columns"
            else:
                change_kind = "to_line"
            dh_line = max(spec.min_slot_spacing / speed, 3.0)
            for k, v in enumerate(vessels[1:]):
                h, y = v["formation"]["headway"], v["formation"]["offset"]
                if change_kind == "mirror":
                    ch = {"t": t_c, "offset": -y}
                elif change_kind == "to_line":
                    ch = {"t": t_c, "offset": 0.0, "headway": round((k + 1) * dh_line, 2)}
                else:
                    ch = {"t": t_c, "offset": 2.0 if k % 2 == 0 else -2.0,
                          "headway": round((k // 2 + 1) * dh_line, 2)}
                v["formation"]["changes"] = [ch]
        name = f"{spec.name}_{i:04d}"
        sc = {
            "name": name,
            "description": (f"campaign {spec.name} #{i}: {n} vessels, {mp}, {pattern}, speed {speed} m/s, "
                            f"{'stop' if stop else 'no stop'}, change {change_kind or 'none'}"),
            "map": {"name": mp},
            "route": {"waypoints": wps, "speed": speed, "closed": False},
            "vessels": vessels,
            "guidance": {"d_safe": 1.5, "point_spacing": 1.0},
            "timing": {"physics_dt": 0.004, "control_period": 0.5, "duration": duration,
                       "kpi_warmup": min(30.0, duration / 2)},
            "seed": int(rng.integers(0, 2 ** 31 - 1)),
            "outputs": {"mcap": True, "plots": False, "video": False},
        }
        meta = {"variant": i, "map": mp, "vessels": n, "pattern": pattern, "speed": speed,
                "duration": duration, "stop": stop, "change": change_kind or "none",
                "controllers": "+".join(sorted(set(ctrls))), "attempts": attempt + 1}
        return {"scenario": sc, "meta": meta}
    raise CampaignError(f"variant {i}: no valid variant after 50 attempts (ranges too tight?)")


def write_variants(spec: CampaignSpec, out_dir: Path, only: Optional[list[str]] = None) -> list[dict]:
    """Sample the variants, apply the overrides, validate each (scenario.load) and write
    ``out_dir/variants/<name>.yaml``; returns [{name, path, meta}]."""
    from testbed.scenario.schema import ScenarioError, apply_overrides, load

    vdir = out_dir / "variants"
    vdir.mkdir(parents=True, exist_ok=True)
    out = []
    for i in range(spec.variants):
        v = sample_variant(spec, i)
        sc = apply_overrides(v["scenario"], spec.overrides, "campaign")
        name = sc["name"]
        if only and name not in only and str(i) not in only:
            continue
        path = vdir / f"{name}.yaml"
        text = (f"# {sc['description']}\n# sampled by `testbed campaign` (spec in ../campaign.json); "
                f"reproduce: testbed run {path}\n" + yaml.safe_dump(sc, sort_keys=False, width=110))
        if not path.is_file() or path.read_text() != text:
            tmp = path.with_name(f".{path.name}.tmp")
            tmp.write_text(text)
            tmp.replace(path)
        try:
            load(str(path))
        except ScenarioError as exc:
            raise CampaignError(f"variant {name}: {exc} (check --set)") from None
        out.append({"name": name, "path": path, "meta": v["meta"]})
    if only and not out:
        raise CampaignError(f"--only {','.join(only)}: no such variant (names {spec.name}_0000 ... or indices)")
    return out


STUDY_METRICS = [
    {"name": "vessel_contacts", "path": "vessel_contacts"},
    {"name": "wall_contacts", "path": "wall_contacts"},
    {"name": "obstacle_contacts", "path": "obstacle_contacts"},
    {"name": "min_separation", "path": "min_separation"},
]


def write_study(spec: CampaignSpec, variants: list[dict], out_dir: Path) -> Path:
    """The study the sweep runs: the variants as scenarios, each with its own controllers and
    nothing perturbed (design 'cases')."""
    study = {
        "name": spec.name,
        "description": f"testbed campaign {spec.name}: {len(variants)} sampled variants",
        "scenarios": [f"variants/{v['path'].name}" for v in variants],
        "design": {"kind": "cases"},
        "metrics": STUDY_METRICS,
        "thresholds": ["vessel_contacts == 0", "wall_contacts == 0", "obstacle_contacts == 0"],
        "mcap": spec.mcap,
    }
    path = out_dir / "campaign_study.yaml"
    text = "# written by `testbed campaign`; run by the sweep engine (testbed/studies/sweep.py)\n" + \
        yaml.safe_dump(study, sort_keys=False, width=110)
    if not path.is_file() or path.read_text() != text:
        path.write_text(text)
    return path


def run_campaign(spec: CampaignSpec, out_dir: str | Path, workers: int | None = 1, scheduler=None,
                 progress: bool = True, max_runs: int | None = None, only: Optional[list[str]] = None):
    """Write the variants and the study, run them on the sweep engine, write the report.
    Returns (SweepResult, summary dict)."""
    from testbed.studies.sweep import sweep

    import shutil

    out_dir = Path(out_dir)
    fresh = not out_dir.exists()
    out_dir.mkdir(parents=True, exist_ok=True)
    try:
        (out_dir / "campaign.json").write_text(json.dumps(spec.model_dump(mode="json"), indent=2))
        variants = write_variants(spec, out_dir, only)
        study = write_study(spec, variants, out_dir)
        res = sweep(study, out_dir, workers=workers, scheduler=scheduler, progress=progress, max_runs=max_runs)
    except TestbedError:
        if fresh:                     # refused input (a bad --set, --only, study): leave nothing behind
            shutil.rmtree(out_dir, ignore_errors=True)
        raise
    summary = write_report(out_dir, variants, res.records, spec)
    return res, summary


# ------------------------------------------------------------------------------ report

def safety_rows(variants: list[dict], records: list[dict], out_dir: Path) -> list[dict]:
    by_scen = {}
    for r in records:
        by_scen[r.get("scenario") or r["label"].split("/")[0]] = r
    rows = []
    for v in variants:
        rec = by_scen.get(v["name"])
        if rec is None:
            continue
        k = rec.get("kpis") or {}
        d_safe = k.get("d_safe", 1.5)
        ms = k.get("min_separation")
        fb = k.get("fallbacks_by_kind") or {}
        vc, wc, oc = (k.get(x) for x in ("vessel_contacts", "wall_contacts", "obstacle_contacts"))
        failed = rec["status"] != "ok" or bool(vc) or bool(wc) or bool(oc)
        rows.append({
            "name": v["name"], **v["meta"], "status": rec["status"],
            "vessel_contacts": vc, "wall_contacts": wc, "obstacle_contacts": oc,
            "min_separation": ms, "d_safe": d_safe,
            "min_sep_margin": (ms - d_safe) if isinstance(ms, (int, float)) else None,
            "min_separation_at_s": k.get("min_separation_at_s"), "min_separation_pair": k.get("min_separation_pair"),
            "time_below_d_safe_s": k.get("time_below_d_safe_s"),
            "fallbacks": {kk.split("/", 1)[1] if kk.startswith("milp/") else kk: n for kk, n in fb.items()},
            "real_time_factor": k.get("real_time_factor"), "wall_time_s": rec.get("wall_time_s"),
            "failed": failed, "error": (rec.get("error") or "").strip().splitlines()[-1:] or None,
            "mcap": rec.get("mcap"),
            "command": f"testbed run {v['path']} --out runs/{v['name']}",
        })
    return rows


def _f(x, nd=2):
    return "-" if x is None else (f"{x:.{nd}f}" if isinstance(x, float) else str(x))


def write_report(out_dir: Path, variants: list[dict], records: list[dict], spec: CampaignSpec) -> dict:
    import numpy as np

    out_dir = Path(out_dir)
    rows = safety_rows(variants, records, out_dir)
    n = len(rows)
    no_contact = sum(1 for r in rows if not r["vessel_contacts"] and r["status"] == "ok")
    below = [r for r in rows if isinstance(r["min_separation"], (int, float)) and r["min_separation"] < r["d_safe"]]
    below_01 = [r for r in rows if isinstance(r["min_separation"], (int, float)) and
                r["min_separation"] < r["d_safe"] - 0.1]
    fb_tot: dict[str, int] = {}
    for r in rows:
        for k, c in r["fallbacks"].items():
            fb_tot[k] = fb_tot.get(k, 0) + c
    failures = [r for r in rows if r["failed"]]
    ms = np.array([r["min_separation"] for r in rows if isinstance(r["min_separation"], (int, float))])
    summary = {
        "campaign": spec.name, "variants": spec.variants, "runs": n,
        "runs_without_vessel_contact": no_contact,
        "share_without_vessel_contact": (no_contact / n) if n else None,
        "acceptance_99pct": (no_contact / n >= 0.99) if n else None,
        "runs_with_vessel_contact": sum(1 for r in rows if r["vessel_contacts"]),
        "vessel_contacts_total": int(sum(r["vessel_contacts"] or 0 for r in rows)),
        "wall_contacts_total": int(sum(r["wall_contacts"] or 0 for r in rows)),
        "obstacle_contacts_total": int(sum(r["obstacle_contacts"] or 0 for r in rows)),
        "runs_below_d_safe": len(below), "runs_below_d_safe_minus_0.1": len(below_01),
        "min_separation_min": float(ms.min()) if ms.size else None,
        "min_separation_p5": float(np.percentile(ms, 5)) if ms.size else None,
        "time_below_d_safe_total_s": float(sum(r["time_below_d_safe_s"] or 0.0 for r in rows)),
        "fallbacks_by_kind": dict(sorted(fb_tot.items())),
        "wall_time_of_runs_s": float(sum(r["wall_time_s"] or 0.0 for r in rows)),
        "failures": [{k: r[k] for k in ("name", "status", "vessel_contacts", "wall_contacts", "obstacle_contacts",
                                        "min_separation", "command", "mcap")} for r in failures],
        "overrides": list(spec.overrides),
    }
    (out_dir / "summary.json").write_text(json.dumps(summary, indent=2))
    L = [f"# Campaign {spec.name}", "",
         f"{n} of {spec.variants} variants have a record. Overrides on every variant: "
         f"{', '.join(spec.overrides) or 'none'}.", "",
         "| figure | value |", "|---|---|",
         f"| runs without a hull-hull contact | {no_contact} / {n} ({100 * no_contact / max(n, 1):.1f} %) |",
         f"| hull-hull contacts (events, all runs) | {summary['vessel_contacts_total']} |",
         f"| wall / obstacle contacts | {summary['wall_contacts_total']} / {summary['obstacle_contacts_total']} |",
         f"| runs with min separation < d_safe | {len(below)} |",
         f"| runs with min separation < d_safe - 0.1 m | {len(below_01)} |",
         f"| smallest min separation | {_f(summary['min_separation_min'], 3)} m |",
         f"| 5th percentile of min separation | {_f(summary['min_separation_p5'], 3)} m |",
         f"| time below d_safe, all runs | {summary['time_below_d_safe_total_s']:.1f} s |",
         f"| local-planner fallbacks by kind | {', '.join(f'{k} {v}' for k, v in fb_tot.items()) or 'none'} |",
         f"| wall time of the runs (sum) | {summary['wall_time_of_runs_s']:.0f} s |", ""]
    L += ["## Failures", ""]
    if failures:
        L += ["| variant | status | contacts v/w/o | min sep (m) | reproduce |", "|---|---|---|---|---|"]
        for r in failures:
            L.append(f"| {r['name']} | {r['status']} | {r['vessel_contacts']}/{r['wall_contacts']}/"
                     f"{r['obstacle_contacts']} | {_f(r['min_separation'], 3)} | `{r['command']}` |")
    else:
        L.append("none")
    L += ["", "## Safety table", "",
          "| variant | map | n | pattern | speed | stop | change | controllers | contacts v/w/o | min sep (m) | "
          "at (s) | below d_safe (s) | fallbacks | RTF |",
          "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        L.append(f"| {r['name']} | {r['map']} | {r['vessels']} | {r['pattern']} | {r['speed']} | "
                 f"{'yes' if r['stop'] else 'no'} | {r['change']} | {r['controllers']} | {r['vessel_contacts']}/"
                 f"{r['wall_contacts']}/{r['obstacle_contacts']} | {_f(r['min_separation'], 3)} | "
                 f"{_f(r['min_separation_at_s'], 1)} | {_f(r['time_below_d_safe_s'], 1)} | "
                 f"{', '.join(f'{k} {v}' for k, v in r['fallbacks'].items()) or '-'} | "
                 f"{_f(r['real_time_factor'], 1)} |")
    (out_dir / "report.md").write_text("\n".join(L) + "\n")
    return summary
