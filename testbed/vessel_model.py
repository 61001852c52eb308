"""One vessel's MJCF, with the plant parameters written into it from params.yaml.

The plant's parameters and the design model's come from the same file
(models/<model>/params.yaml): :class:`VesselParams` holds all of it (Table I, the
rigid/added split, hull and thruster geometry); ``controllers.fossen.FossenParams`` reads
the design-model subset of the same file.
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path
from typing import Any, Mapping

import numpy as np
import yaml
from dm_control import mjcf

from testbed import resources


@dataclasses.dataclass(frozen=True)
class VesselParams:
    """Plant parameters of one hull (SI units). Fields as in models/roboat/params.yaml."""

    m11: float          # kg, surge mass incl. added mass (Table I)
    m22: float          # kg, sway mass incl. added mass (Table I)
    m33: float          # kg m^2, yaw inertia incl. added inertia (Table I)
    Xu: float           # N s/m (Table I)
    Yv: float           # N s/m (Table I)
    Nr: float           # N m s/rad (Table I)
    a: float            # m, eq. (32)
    b: float            # m, eq. (32)
    thrust_min: float   # N
    thrust_max: float   # N
    rigid_mass: float   # kg
    hull_length: float  # m
    hull_beam: float    # m
    hull_height: float  # m
    draft: float        # m
    water_density: float  # kg/m^3
    Xuu: float          # N s^2/m^2 (optional quadratic surge drag)
    crossflow_cd: float  # - (optional cross-flow drag)
    name: str = "roboat_quarter"

    @property
    def rigid_izz(self) -> float:
        """Yaw inertia of the rigid hull, kg m^2: homogeneous box m (L^2 + B^2) / 12."""
        return self.rigid_mass * (self.hull_length ** 2 + self.hull_beam ** 2) / 12.0

    @property
    def added_mass(self) -> tuple[float, float, float]:
        """(surge, sway, yaw) added mass = Table I total minus rigid, kg, kg, kg m^2."""
        return (self.m11 - self.rigid_mass, self.m22 - self.rigid_mass, self.m33 - self.rigid_izz)

    @property
    def crossflow_k(self) -> float:
        """0.5 rho Cd T, N s^2/m^3: cross-flow drag per unit hull length per (m/s)^2."""
        return 0.5 * self.water_density * self.crossflow_cd * self.draft

    def validate(self, source: str = "params") -> None:
        for f in dataclasses.fields(self):
            if f.name == "name":
                continue
            val = getattr(self, f.name)
            if not math.isfinite(val):
                raise ValueError(f"{source}: {f.name} = {val!r}: must be finite")
        for f in ("m11", "m22", "m33", "a", "b", "rigid_mass", "hull_length", "hull_beam",
                  "hull_height", "draft", "water_density"):
            if not getattr(self, f) > 0:
                raise ValueError(f"{source}: {f} = {getattr(self, f)!r}: must be > 0")
        for f in ("Xu", "Yv", "Nr", "Xuu", "crossflow_cd"):
            if getattr(self, f) < 0:
                raise ValueError(f"{source}: {f} = {getattr(self, f)!r}: must be >= 0")
        if not self.thrust_min < self.thrust_max:
            raise ValueError(f"{source}: thrust_min must be < thrust_max")
        am = self.added_mass
        if am[0] < 0 or am[1] < 0 or am[2] < 0:
            raise ValueError(
                f"{source}: rigid_mass {self.rigid_mass} kg / rigid Izz {self.rigid_izz:.4f} kg m^2 "
                f"exceed Table I totals (m11 {self.m11}, m22 {self.m22}, m33 {self.m33}); "
                "added mass must be >= 0")
        if self.m22 < self.m11:
            raise ValueError(f"{source}: the plant model needs m22 >= m11 (sway tendon armature "
                             f"m22 - m11 >= 0); got m11 {self.m11}, m22 {self.m22}")

    @classmethod
    def from_mapping(cls, data: Mapping[str, Any], source: str = "params") -> "VesselParams":
        names = [f.name for f in dataclasses.fields(cls)]
        missing = [n for n in names if n not in data and n != "name"]
        if missing:
            raise ValueError(f"{source}: missing field(s) {missing}")
        kw = {n: (str(data[n]) if n == "name" else float(data[n])) for n in names if n in data}
        p = cls(**kw)
        p.validate(source)
        return p

    @classmethod
    def load(cls, model: str = "roboat") -> "VesselParams":
        path = resources.vessel_dir(model) / "params.yaml"
        return cls.from_mapping(yaml.safe_load(path.read_text()), str(path))

    def replace(self, **changes) -> "VesselParams":
        p = dataclasses.replace(self, **changes)
        p.validate("params (perturbed)")
        return p

    def design_mapping(self) -> dict[str, float]:
        """The subset ``controllers.fossen.FossenParams`` takes."""
        return {k: getattr(self, k) for k in ("m11", "m22", "m33", "Xu", "Yv", "Nr", "a", "b",
                                              "thrust_min", "thrust_max")}


def vessel_xml_path(model: str = "roboat") -> Path:
    return resources.vessel_dir(model) / f"{model}.xml"


def build_vessel(name: str, params: VesselParams, model: str = "roboat",
                 thruster_dynamics: bool = False) -> mjcf.RootElement:
    """The vessel MJCF with ``params`` written into it; ``name`` becomes its name prefix.

    ``thruster_dynamics``: the four ``motor`` actuators become ``general`` actuators with one
    activation state each (dyntype/biastype ``user``, see testbed/thrusters.py)."""
    root = mjcf.from_path(str(vessel_xml_path(model)))
    root.model = name
    L, B, H, T = params.hull_length, params.hull_beam, params.hull_height, params.draft
    hull = root.find("body", "hull")
    hull.inertial.mass = params.rigid_mass
    izz = params.rigid_izz
    hull.inertial.diaginertia = [params.rigid_mass * (B ** 2 + H ** 2) / 12,
                                 params.rigid_mass * (L ** 2 + H ** 2) / 12, izz]
    am = params.added_mass
    root.find("joint", "surge_x").armature = am[0]
    root.find("joint", "sway_y").armature = am[0]
    root.find("joint", "yaw").armature = am[2]
    root.find("tendon", "sway_added_mass").armature = params.m22 - params.m11
    # hull box: waterline at z = 0, keel at z = -draft
    zc = H / 2 - T
    for g in ("hull_collision", "hull_deck"):
        geom = root.find("geom", g)
        geom.size = [L / 2, B / 2, H / 2]
        geom.pos = [0, 0, zc]
    root.find("geom", "hull_bow_mark").pos = [0.42 * L, 0, H - T]
    # thrusters, eq. (32), NED body (x fwd, y stbd) -> FLU body (X fwd, Y port)
    a, b = params.a, params.b
    zt = -T / 2
    ned = {"thruster_1": (-L / 3, -a / 2), "thruster_2": (-L / 3, a / 2),
           "thruster_3": (b / 2, 0.0), "thruster_4": (-b / 2, 0.0)}
    for site, (x, y) in ned.items():
        root.find("site", site).pos = [x, -y, zt]
    for act in ("u1", "u2", "u3", "u4"):
        el = root.find("actuator", act)
        el.ctrlrange = [params.thrust_min, params.thrust_max]
        if thruster_dynamics:
            site, gear = el.site, list(el.gear)
            el.remove()
            root.actuator.add("general", name=act, site=site, gear=gear,
                              ctrlrange=[params.thrust_min, params.thrust_max], ctrllimited=True,
                              dyntype="user", gaintype="fixed", gainprm=[0.0], biastype="user")
    return root


def wrench_map_from_moments(moment_rows: np.ndarray) -> np.ndarray:
    """(4, 3) actuator moments on (X, Y, theta) world DOFs at theta = 0 -> (3, 4) NED wrench map."""
    return (moment_rows * np.array([1.0, -1.0, -1.0])).T


def load_params_yaml(model: str = "roboat") -> dict:
    return yaml.safe_load((resources.vessel_dir(model) / "params.yaml").read_text())
