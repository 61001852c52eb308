"""Safety of every shipped scenario on the nominal and the field plant (issue 18's first
acceptance point): hull-hull contacts, wall / obstacle contacts and the minimum separation
against d_safe, full length, each scenario's own seed.

    python docs/campaign/shipped.py [--workers 2] [--out docs/campaign/shipped.md]
                                    [--seed S] [--plants nominal,field]

Runs every scenario of ``testbed list`` twice, with ``plant.fidelity=nominal`` and
``plant.fidelity=field`` (the E and fault scenarios are field scenarios already; their
"nominal" run is the same scenario with the preset switched to nominal). Writes a Markdown
table and a JSON file beside it. Nothing is written when it is interrupted. ``--seed``
runs every scenario at that seed instead of its own.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path


def _one(job):
    name, fidelity, seed, extra = job
    import testbed

    t0 = time.perf_counter()
    from testbed.errors import TestbedError

    ov = [f"plant.fidelity={fidelity}", "outputs.mcap=false", "outputs.plots=false", "outputs.video=false"]
    if seed is not None:
        ov.append(f"seed={seed}")
    ov += list(extra)
    try:
        res = testbed.run(name, overrides=ov)
    except TestbedError as exc:          # e.g. a thruster fault needs the field plant's thrusters
        return {"scenario": name, "plant": fidelity, "status": f"not run: {str(exc).split(': ', 1)[-1]}"}
    k = res.kpis
    return {"scenario": name, "plant": fidelity, "status": res.status,
            "vessels": len(k.get("vessels", {})), "duration_s": k.get("sim_time_s"),
            "vessel_contacts": k.get("vessel_contacts"), "wall_contacts": k.get("wall_contacts"),
            "obstacle_contacts": k.get("obstacle_contacts"), "d_safe": k.get("d_safe"),
            "min_separation": k.get("min_separation"), "pair": k.get("min_separation_pair"),
            "at_s": k.get("min_separation_at_s"), "time_below_d_safe_s": k.get("time_below_d_safe_s"),
            "wall_s": time.perf_counter() - t0}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--out", type=Path, default=Path(__file__).with_name("shipped.md"))
    ap.add_argument("--seed", type=int, default=None, help="Every scenario at this seed (default: its own).")
    ap.add_argument("--plants", default="nominal,field", help="Comma-separated: nominal, field.")
    ap.add_argument("--set", dest="sets", action="append", default=[], metavar="KEY=VALUE",
                    help="A scenario override for every run (repeatable), e.g. "
                         "guidance.local_planner.heading_max_turn=1.5708.")
    a = ap.parse_args(argv)
    from testbed.scenario.schema import registry

    plants = [p.strip() for p in a.plants.split(",") if p.strip()]
    if not plants or set(plants) - {"nominal", "field"}:
        ap.error(f"--plants {a.plants!r}: allowed nominal, field (comma-separated)")
    jobs = [(n, f, a.seed, tuple(a.sets)) for n in registry() for f in plants]
    t0 = time.perf_counter()
    with ProcessPoolExecutor(max_workers=a.workers) as ex:
        rows = list(ex.map(_one, jobs))
    wall = time.perf_counter() - t0
    lines = ["# Every shipped scenario, nominal and field plant", "",
             f"`python docs/campaign/shipped.py --workers {a.workers}"
             + (f" --plants {a.plants}" if a.plants != "nominal,field" else "")
             + (f" --seed {a.seed}" if a.seed is not None else "")
             + "".join(f" --set {kv}" for kv in a.sets) + f"`; {len(rows)} runs, "
             f"{wall / 60:.1f} min wall. Full length, "
             + ("each scenario's own seed." if a.seed is None else f"seed {a.seed} for every scenario."), "",
             "| scenario | plant | vessels | hull-hull contacts | wall / obstacle | min separation (d_safe) | pair, time | time below d_safe |",
             "|---|---|---|---|---|---|---|---|"]
    for r in rows:
        if "d_safe" not in r:
            lines.append(f"| {r['scenario']} | {r['plant']} | - | - | - | - | {r['status']} | - |")
            continue
        pair = "-".join(r["pair"] or []) if r["pair"] else "-"
        at = f"{r['at_s']:.0f} s" if r["at_s"] is not None else "-"
        ms = f"{r['min_separation']:.2f} m ({r['d_safe']:.1f})" if r["min_separation"] is not None else "-"
        lines.append(f"| {r['scenario']} | {r['plant']} | {r['vessels']} | {r['vessel_contacts']} | "
                     f"{r['wall_contacts']} / {r['obstacle_contacts']} | {ms} | {pair}, {at} | "
                     f"{(r['time_below_d_safe_s'] or 0.0):.1f} s |")
    nom = [r for r in rows if r["plant"] == "nominal" and "d_safe" in r]
    bad = [r["scenario"] for r in nom if r["vessel_contacts"] or
           (r["min_separation"] is not None and r["min_separation"] < r["d_safe"] - 0.1)]
    fld = [r["scenario"] for r in rows if r["plant"] == "field" and r.get("vessel_contacts")]
    lines += ["", f"Nominal plant: {len(nom) - len(bad)} of {len(nom)} with 0 hull-hull contacts and "
              f"min separation >= d_safe - 0.1 m" + (f" (not: {', '.join(bad)})" if bad else "") + ".",
              f"Field plant: {len(fld)} with hull-hull contacts" + (f" ({', '.join(fld)})" if fld else "") + "."]
    a.out.write_text("\n".join(lines) + "\n")
    a.out.with_suffix(".json").write_text(json.dumps(rows, indent=1) + "\n")
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    sys.exit(main())
