"""Hatchling build hook: the git commit a wheel or sdist was built from.

Writes ``testbed/_build_info.json`` ({"git_commit", "git_dirty"}) into the built wheel and
sdist (never into the source tree), so that ``testbed --version`` and the run logs' metadata
name the commit also when the package runs from an installed wheel, outside any checkout.
Building from an unpacked sdist (no git) reuses the file the sdist carries.
"""

from __future__ import annotations

import json
import subprocess
import tempfile
from pathlib import Path

from hatchling.builders.hooks.plugin.interface import BuildHookInterface

TARGET = "testbed/_build_info.json"


def _git(root: Path, *args: str) -> str | None:
    try:
        res = subprocess.run(["git", *args], cwd=root, capture_output=True, text=True, timeout=10)
    except (OSError, subprocess.SubprocessError):
        return None
    return res.stdout.strip() if res.returncode == 0 else None


class CustomBuildHook(BuildHookInterface):
    def initialize(self, version: str, build_data: dict) -> None:
        root = Path(self.root)
        carried = root / TARGET
        commit = _git(root, "rev-parse", "HEAD") if (root / ".git").exists() else None
        if commit:
            status = _git(root, "status", "--porcelain", "--untracked-files=no")
            info = {"git_commit": commit, "git_dirty": None if status is None else bool(status)}
        elif carried.is_file():
            return                  # an sdist's own build info travels on as a package file
        else:
            info = {"git_commit": "unknown", "git_dirty": None}
        self._tmp = tempfile.TemporaryDirectory()
        path = Path(self._tmp.name) / "_build_info.json"
        path.write_text(json.dumps(info) + "\n")
        build_data.setdefault("force_include", {})[str(path)] = TARGET

    def finalize(self, version: str, build_data: dict, artifact_path: str) -> None:
        tmp = getattr(self, "_tmp", None)
        if tmp is not None:
            tmp.cleanup()
