"""Where the package's data lives: models/ and scenarios/, from a checkout or a wheel.

In a checkout they sit beside the packages; an installed wheel carries them as package
data under ``testbed/_data`` (see pyproject.toml, force-include).
"""

from __future__ import annotations

from pathlib import Path

_HERE = Path(__file__).resolve().parent


def _data_dir(name: str) -> Path:
    for cand in (_HERE / "_data" / name, _HERE.parent / name):
        if cand.is_dir():
            return cand
    raise FileNotFoundError(f"package data folder '{name}' not found next to {_HERE}")


def models_dir() -> Path:
    return _data_dir("models")


def scenarios_dir() -> Path:
    return _data_dir("scenarios")


def vessel_dir(model: str = "roboat") -> Path:
    d = models_dir() / model
    if not d.is_dir():
        avail = sorted(p.name for p in models_dir().iterdir() if p.is_dir())
        raise FileNotFoundError(f"vessel model '{model}' not found; available: {avail}")
    return d


def map_path(name: str) -> Path:
    p = scenarios_dir() / "maps" / f"{name}.yaml"
    if not p.is_file():
        avail = sorted(q.stem for q in (scenarios_dir() / "maps").glob("*.yaml"))
        raise FileNotFoundError(f"map '{name}' not found; available: {avail}")
    return p
