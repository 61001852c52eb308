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


#: libraries whose versions decide a run's numbers or its logs
KEY_LIBRARIES = ("mujoco", "dm-control", "numpy", "scipy", "casadi", "osqp", "highspy", "cvxpy", "numba",
                 "foxglove-sdk", "mcap", "pydantic", "typer")


def git_commit() -> tuple[str, bool | None, str]:
    """(commit, has uncommitted changes, where it came from) of the running package: from git
    when the package runs from its checkout, else from the build information a wheel
    carries (``testbed/_build_info.json``, written at build time by ``hatch_build.py``),
    else ("unknown", None, "unknown")."""
    import json
    import subprocess
    from pathlib import Path

    pkg = Path(__file__).resolve().parent
    root = pkg.parent
    if (root / ".git").exists() and (root / "pyproject.toml").is_file():
        try:
            head = subprocess.run(["git", "rev-parse", "HEAD"], cwd=root, capture_output=True, text=True,
                                  timeout=5)
            if head.returncode == 0 and head.stdout.strip():
                st = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no"], cwd=root,
                                    capture_output=True, text=True, timeout=10)
                dirty = bool(st.stdout.strip()) if st.returncode == 0 else None
                return head.stdout.strip(), dirty, "git checkout"
        except (OSError, subprocess.SubprocessError):
            pass
    try:
        info = json.loads((pkg / "_build_info.json").read_text())
        return str(info.get("git_commit") or "unknown"), info.get("git_dirty"), "build info of the installed package"
    except (OSError, ValueError):
        return "unknown", None, "unknown"


def software_info() -> dict:
    """Package version, git commit and the key libraries' versions (``testbed --version``)."""
    from importlib import metadata

    import testbed

    commit, dirty, source = git_commit()
    libs = {}
    for name in KEY_LIBRARIES:
        try:
            libs[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            libs[name] = "not installed"
    return {"version": testbed.__version__, "git_commit": commit, "git_dirty": dirty, "git_source": source,
            "python": platform.python_version(), "libraries": libs}
