"""Which machine a benchmark ran on (benchmarks report it beside their figures)."""

from __future__ import annotations

import os
import platform


def machine_info() -> dict:
    import mujoco

    info = {"platform": platform.platform(), "python": platform.python_version(),
            "processor": platform.processor() or platform.machine(), "mujoco": mujoco.__version__,
            "cpu": platform.processor() or platform.machine(), "cpus": os.cpu_count()}
    try:
        with open("/proc/cpuinfo") as fh:
            for line in fh:
                if line.startswith("model name"):
                    info["cpu"] = line.split(":", 1)[1].strip()
                    break
    except OSError:
        pass
    return info
