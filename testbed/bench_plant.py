"""``testbed bench plant``: plant steps/s with hydrodynamics against the same MJCF stepped bare.

Both are measured in the same process, interleaved in rounds, so that the ratio is robust
to the load of a shared machine; the figure is the median over rounds.
"""

from __future__ import annotations

import platform
import time

import mujoco
import numpy as np

from testbed.plant import Plant, PlantOptions
from testbed.vessel_model import VesselParams


def _rate(model, data, steps: int) -> float:
    t0 = time.perf_counter()
    mujoco.mj_step(model, data, nstep=steps)
    return steps / (time.perf_counter() - t0)


def machine_info() -> dict:
    info = {"platform": platform.platform(), "python": platform.python_version(),
            "processor": platform.processor() or platform.machine(), "mujoco": mujoco.__version__}
    try:
        for line in open("/proc/cpuinfo"):
            if line.startswith("model name"):
                info["cpu"] = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    import os
    info["cpus"] = os.cpu_count()
    return info


def run(vessel_counts=(1, 3, 10), steps: int = 2000, rounds: int = 7, seed: int = 0) -> dict:
    rng = np.random.default_rng(seed)
    params = VesselParams.load()
    out = {"vessels": {}, "steps_per_round": steps, "rounds": rounds, "machine": machine_info()}
    for n in vessel_counts:
        vessels = [(f"v{i}", params) for i in range(n)]
        plant = Plant(vessels, options=PlantOptions())
        bare = Plant(vessels, options=PlantOptions(hydrodynamics=False))
        for p in (plant, bare):
            p.reset({f"v{i}": ((3.0 * i, 0.0, 0.0), (0.3, 0.0, 0.0)) for i in range(n)})
            p.data.ctrl[:] = rng.uniform(-5, 5, size=p.model.nu)
        r_plant, r_bare = [], []
        _rate(plant.model, plant.data, steps // 4)   # warm-up (JIT, caches)
        _rate(bare.model, bare.data, steps // 4)
        for _ in range(rounds):
            r_plant.append(_rate(plant.model, plant.data, steps))
            r_bare.append(_rate(bare.model, bare.data, steps))
        ratios = np.array(r_plant) / np.array(r_bare)
        out["vessels"][str(n)] = {"bare_steps_per_s": float(np.median(r_bare)),
                                  "plant_steps_per_s": float(np.median(r_plant)),
                                  "ratio": float(np.median(ratios))}
    return out
