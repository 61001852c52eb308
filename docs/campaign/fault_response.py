"""Thruster faults over seeds, with and without the vessel being told (issue 18): the
fault-aware response of ``controllers.fault_tolerance`` against a vessel that does not know.

    python docs/campaign/fault_response.py [--workers 2] [--seeds 10] [--out docs/campaign/fault_response.md]

Runs ``fault_thruster`` (field plant, FL-MPC, 3 vessels, 150 s) with the fault variants
below at seeds 0..N-1, each twice: ``report_delay`` 0.5 s (the default: the motor driver's
fault flag reaches the agent half a second after the fault) and ``null`` (never told).
Writes a Markdown table and a JSON file beside it; nothing when interrupted.
"""

from __future__ import annotations

import argparse
import json
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

VARIANTS = {
    # name: (faults as YAML flow, the faulty vessel)
    "u1 dead, follower1, 60 s (the scenario)": ("[{t: 60.0, vessel: follower1, thruster: 1, kind: dead}]", "follower1"),
    "u2 dead, follower2, 40 s": ("[{t: 40.0, vessel: follower2, thruster: 2, kind: dead}]", "follower2"),
    "u3 stuck, follower1, 60 s": ("[{t: 60.0, vessel: follower1, thruster: 3, kind: stuck}]", "follower1"),
    "u4 gain 0.3, follower1, 60 s": ("[{t: 60.0, vessel: follower1, thruster: 4, kind: gain, gain: 0.3}]", "follower1"),
    "u1 dead, leader, 50 s": ("[{t: 50.0, vessel: leader, thruster: 1, kind: dead}]", "leader"),
    "u1 and u3 dead, follower1, 60 s": ("[{t: 60.0, vessel: follower1, thruster: 1, kind: dead}, "
                                        "{t: 60.0, vessel: follower1, thruster: 3, kind: dead}]", "follower1"),
}


def _with_delay(flow: str, delay: str) -> str:
    return flow.replace("}", f", report_delay: {delay}}}")


def _one(job):
    variant, seed, told, extra = job
    import testbed

    flow, vessel = VARIANTS[variant]
    ov = [f"seed={seed}", f"plant.thruster_faults={_with_delay(flow, '0.5' if told else 'null')}",
          "outputs.mcap=false", "outputs.plots=false", "outputs.video=false", *extra]
    t0 = time.perf_counter()
    res = testbed.run("fault_thruster", overrides=ov)
    k = res.kpis
    v = k.get("vessels", {}).get(vessel, {})
    return {"variant": variant, "seed": seed, "told": told, "status": res.status,
            "vessel_contacts": k.get("vessel_contacts"), "obstacle_contacts": k.get("obstacle_contacts"),
            "wall_contacts": k.get("wall_contacts"), "min_separation": k.get("min_separation"),
            "faulty_guidance_rmse": v.get("guidance_rmse"), "wall_s": time.perf_counter() - t0}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--seeds", type=int, default=10)
    ap.add_argument("--out", type=Path, default=Path(__file__).with_name("fault_response.md"))
    ap.add_argument("--set", action="append", default=[], help="An override for every run (key=value).")
    ap.add_argument("--told-only", action="store_true", help="Only the runs whose vessel is told.")
    a = ap.parse_args(argv)
    modes = (True,) if a.told_only else (True, False)
    jobs = [(v, s, told, tuple(a.set)) for v in VARIANTS for told in modes for s in range(a.seeds)]
    t0 = time.perf_counter()
    with ProcessPoolExecutor(max_workers=a.workers) as ex:
        rows = list(ex.map(_one, jobs))
    wall = time.perf_counter() - t0
    lines = ["# Thruster faults over seeds: told against not told", "",
             f"`python docs/campaign/fault_response.py --workers {a.workers} --seeds {a.seeds}"
             + "".join(f" --set {x}" for x in a.set) + (" --told-only" if a.told_only else "") + "`; "
             f"{len(rows)} runs of `fault_thruster` (field plant, 150 s), {wall / 60:.1f} min wall. "
             "Told: `report_delay` 0.5 s (default); not told: `report_delay: null`.", "",
             "| fault | told | runs with a contact | hull-hull / obstacle / wall contacts | smallest separation m | faulty vessel guidance RMSE m (median) |",
             "|---|---|---|---|---|---|"]
    for v in VARIANTS:
        for told in modes:
            rs = [r for r in rows if r["variant"] == v and r["told"] == told]
            bad = [r["seed"] for r in rs if (r["vessel_contacts"] or 0) + (r["obstacle_contacts"] or 0)
                   + (r["wall_contacts"] or 0) > 0]
            tot = [sum(r[k] or 0 for r in rs) for k in ("vessel_contacts", "obstacle_contacts", "wall_contacts")]
            sep = min(r["min_separation"] for r in rs)
            g = sorted(r["faulty_guidance_rmse"] for r in rs if r["faulty_guidance_rmse"] is not None)
            gm = f"{g[len(g) // 2]:.2f}" if g else "-"
            seeds = f" (seeds {', '.join(map(str, bad))})" if bad else ""
            lines.append(f"| {v} | {'yes' if told else 'no'} | {len(bad)} / {len(rs)}{seeds} | "
                         f"{tot[0]} / {tot[1]} / {tot[2]} | {sep:.2f} | {gm} |")
    text = "\n".join(lines) + "\n"
    tmp = a.out.with_suffix(".md.tmp")
    tmp.write_text(text)
    a.out.with_suffix(".json").write_text(json.dumps({"wall_s": wall, "rows": rows}, indent=1))
    tmp.replace(a.out)
    print(text)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
