"""Canal maps: quay walls (polylines) and static obstacles (polygons, circles), NED.

A map file is YAML in ``scenarios/maps/``::

    name: straight_canal
    description: ...
    walls:                      # quay walls, each a polyline of NED points [x, y] in m
      - name: west_quay
        points: [[0, -10], [200, -10]]
    obstacles:                  # static obstacles
      - name: moored_barge
        polygon: [[50, 3], [62, 3], [62, 6], [50, 6]]      # NED points, m
      - name: mooring_post
        circle: {center: [80, 0], radius: 0.5}              # m
    wall_thickness: 0.5         # m, optional
    wall_height: 1.0            # m above the waterline, optional
    water: {x: [-10, 210], y: [-15, 15]}                    # NED extent drawn as water, m

This module only reads and checks map data; testbed/plant/scene.py turns it into MJCF geoms.
"""

from __future__ import annotations

import dataclasses
import functools
import math
from pathlib import Path

import numba
import numpy as np
import yaml

from testbed.errors import TestbedError


class MapError(TestbedError):
    """A map file is invalid; the message names the file and the field."""


@dataclasses.dataclass(frozen=True)
class Wall:
    name: str
    points: np.ndarray  # (N, 2) NED, m


@dataclasses.dataclass(frozen=True)
class Obstacle:
    name: str
    polygon: np.ndarray | None = None   # (N, 2) NED, m, counter-clockwise or clockwise
    center: np.ndarray | None = None    # (2,) NED, m (circle)
    radius: float = 0.0                 # m (circle)

    def outline(self, n: int = 24) -> np.ndarray:
        """Closed outline as (N, 2) NED points."""
        if self.polygon is not None:
            return self.polygon
        ang = np.linspace(0.0, 2 * np.pi, n, endpoint=False)
        return self.center + self.radius * np.stack([np.cos(ang), np.sin(ang)], axis=1)


@dataclasses.dataclass(frozen=True)
class CanalMap:
    name: str
    walls: tuple[Wall, ...]
    obstacles: tuple[Obstacle, ...]
    wall_thickness: float = 0.5
    wall_height: float = 1.0
    water_x: tuple[float, float] = (-50.0, 50.0)
    water_y: tuple[float, float] = (-50.0, 50.0)
    description: str = ""

    def point_masses(self, spacing: float = 1.0) -> np.ndarray:
        """Point masses (K, 3) [x, y, radius] NED for the local planner: walls and polygon
        outlines sampled at about ``spacing`` m (radius 0), each circular obstacle as one
        point at its centre with its radius (exact, and one disjunction instead of many)."""
        pts = [sample_polyline(w.points, spacing) for w in self.walls]
        for ob in self.obstacles:
            if ob.polygon is not None:
                pts.append(sample_polyline(np.vstack([ob.polygon, ob.polygon[:1]]), spacing))
        pts = [np.c_[p, np.zeros(len(p))] for p in pts]
        pts += [np.array([[ob.center[0], ob.center[1], ob.radius]]) for ob in self.obstacles
                if ob.polygon is None]
        return np.vstack(pts) if pts else np.zeros((0, 3))

    @functools.cached_property
    def _segments(self) -> tuple:
        """(wall segment starts (K, 2), ends (K, 2), per obstacle: ("polygon", starts, ends,
        outline) or ("circle", centre, radius)), built once per map."""
        if self.walls:
            wa = np.vstack([w.points[:-1] for w in self.walls])
            wb = np.vstack([w.points[1:] for w in self.walls])
        else:
            wa = wb = np.zeros((0, 2))
        obs = []
        for ob in self.obstacles:
            if ob.polygon is not None:
                ring = np.vstack([ob.polygon, ob.polygon[:1]])
                obs.append(("polygon", ring[:-1], ring[1:], np.asarray(ob.polygon, dtype=float)))
            else:
                obs.append(("circle", np.asarray(ob.center, dtype=float), float(ob.radius)))
        return wa, wb, obs

    @functools.cached_property
    def _field(self) -> tuple:
        """Every boundary segment of the map in one array, for :meth:`clearances`: (starts
        (K, 2), ends (K, 2), group start indices (G,), per group the offset subtracted from
        its distance (walls: half the wall thickness) or None for a polygon (signed by
        inside/outside), polygon edges for the crossing test (x1, y1, x2, y2) each (E,) and
        their polygon index (E,), circle centres (C, 2), radii (C,)). Group 0 is all walls
        (if any), then one group per polygon, in map order."""
        wa, wb, obs = self._segments
        starts, ends, groups, offsets = [], [], [], []
        k = 0
        if len(wa):
            starts.append(wa)
            ends.append(wb)
            groups.append(k)
            offsets.append(self.wall_thickness / 2)
            k += len(wa)
        ex1, ey1, ex2, ey2, eid = [], [], [], [], []
        centres, radii = [], []
        npoly = 0
        for ob in obs:
            if ob[0] == "polygon":
                starts.append(ob[1])
                ends.append(ob[2])
                groups.append(k)
                offsets.append(None)
                k += len(ob[1])
                poly = ob[3]
                nxt = np.roll(poly, -1, axis=0)      # the edges point_in_polygon walks
                ex1.append(poly[:, 0])
                ey1.append(poly[:, 1])
                ex2.append(nxt[:, 0])
                ey2.append(nxt[:, 1])
                eid.append(np.full(len(poly), npoly))
                npoly += 1
            else:
                centres.append(ob[1])
                radii.append(ob[2])
        cat = (lambda xs, shape: np.concatenate(xs) if xs else np.zeros(shape))
        return (cat(starts, (0, 2)), cat(ends, (0, 2)), np.array(groups, dtype=int), tuple(offsets),
                tuple(cat(e, (0,)) for e in (ex1, ey1, ex2, ey2)), cat(eid, (0,)).astype(int), npoly,
                np.array(centres, dtype=float).reshape(-1, 2), np.array(radii, dtype=float))

    @functools.cached_property
    def _kernel_args(self) -> tuple:
        """:attr:`_field` as the flat arrays of :func:`_clearances_kernel`."""
        a, b, groups, offsets, (x1, y1, x2, y2), eid, npoly, centres, radii = self._field
        gstart = np.append(np.asarray(groups, dtype=np.int64), len(a))
        goff = np.array([np.nan if o is None else o for o in offsets], dtype=float)
        gpoly = np.cumsum([o is None for o in offsets], dtype=np.int64) - 1
        gpoly = np.where(np.isnan(goff), gpoly, -1).astype(np.int64)
        f = lambda v: np.ascontiguousarray(v, dtype=float)  # noqa: E731
        return (f(a.reshape(-1, 2)), f(b.reshape(-1, 2)), gstart, goff, gpoly, f(x1), f(y1), f(x2), f(y2),
                np.ascontiguousarray(eid, dtype=np.int64), int(npoly), f(centres.reshape(-1, 2)), f(radii))

    def clearances(self, points) -> np.ndarray:
        """:meth:`clearance` of many NED points (N, 2) at once: (N,), m. One compiled pass
        (:func:`_clearances_kernel`) over every wall and polygon segment and every circle of
        the map (:attr:`_field`), with the same arithmetic per segment as :meth:`clearance`,
        so the same figures (tests/test_clearance.py compares them on random points and on a
        run's KPIs)."""
        P = np.ascontiguousarray(np.asarray(points, dtype=float).reshape(-1, 2))
        return _clearances_kernel(P, *self._kernel_args)

    def clearance(self, p) -> float:
        """Smallest distance from NED point p to any wall segment or obstacle boundary, m.

        Negative inside an obstacle polygon/circle.
        """
        p = np.asarray(p, dtype=float)
        best = np.inf
        for w in self.walls:
            best = min(best, _dist_polyline(p, w.points) - self.wall_thickness / 2)
        for ob in self.obstacles:
            if ob.polygon is not None:
                d = _dist_polyline(p, np.vstack([ob.polygon, ob.polygon[:1]]))
                best = min(best, -d if point_in_polygon(p, ob.polygon) else d)
            else:
                best = min(best, float(np.linalg.norm(p - ob.center)) - ob.radius)
        return float(best)


def sample_polyline(points: np.ndarray, spacing: float) -> np.ndarray:
    out = [points[0]]
    for a, b in zip(points[:-1], points[1:]):
        n = max(1, int(np.ceil(np.linalg.norm(b - a) / spacing)))
        for k in range(1, n + 1):
            out.append(a + (b - a) * k / n)
    return np.asarray(out)


def _dist_polyline(p: np.ndarray, pts: np.ndarray) -> float:
    a, b = pts[:-1], pts[1:]
    ab = b - a
    L2 = np.maximum((ab ** 2).sum(axis=1), 1e-18)
    t = np.clip(((p - a) * ab).sum(axis=1) / L2, 0.0, 1.0)
    proj = a + t[:, None] * ab
    return float(np.min(np.linalg.norm(p - proj, axis=1)))


@numba.njit(cache=True)
def _clearances_kernel(P, a, b, gstart, goff, gpoly, x1, y1, x2, y2, eid, npoly, centres, radii):
    """Signed clearance of each point of P (N, 2) (:meth:`CanalMap.clearances`): per group of
    segments gstart[g]:gstart[g+1] of a-b the least distance (:func:`_dist_polyline`'s
    arithmetic per segment), minus goff[g] (walls: half their thickness), or for a polygon
    (goff NaN, polygon gpoly[g]) negated inside it (the crossing number of
    :func:`point_in_polygon` over its edges x1, y1 -> x2, y2 of polygon eid); circles: the
    distance to the centre minus the radius. (N,), m."""
    n = P.shape[0]
    out = np.empty(n)
    inside = np.zeros(max(npoly, 1), dtype=np.int64)
    for i in range(n):
        px, py = P[i, 0], P[i, 1]
        inside[:] = 0
        for e in range(x1.shape[0]):
            if (y1[e] > py) != (y2[e] > py):
                xc = x1[e] + (py - y1[e]) * (x2[e] - x1[e]) / (y2[e] - y1[e])
                if px < xc:
                    inside[eid[e]] ^= 1
        best = np.inf
        for g in range(goff.shape[0]):
            dmin = np.inf
            for k in range(gstart[g], gstart[g + 1]):
                abx, aby = b[k, 0] - a[k, 0], b[k, 1] - a[k, 1]
                L2 = max(abx * abx + aby * aby, 1e-18)
                t = ((px - a[k, 0]) * abx + (py - a[k, 1]) * aby) / L2
                t = min(max(t, 0.0), 1.0)
                dx, dy = px - (a[k, 0] + t * abx), py - (a[k, 1] + t * aby)
                d = math.sqrt(dx * dx + dy * dy)
                if d < dmin:
                    dmin = d
            if math.isnan(goff[g]):
                if inside[gpoly[g]]:
                    dmin = -dmin
            else:
                dmin = dmin - goff[g]
            if dmin < best:
                best = dmin
        for c in range(radii.shape[0]):
            dx, dy = px - centres[c, 0], py - centres[c, 1]
            d = math.sqrt(dx * dx + dy * dy) - radii[c]
            if d < best:
                best = d
        out[i] = best
    return out


def point_in_polygon(p, poly: np.ndarray) -> bool:
    x, y = float(p[0]), float(p[1])
    inside = False
    n = len(poly)
    for i in range(n):
        x1, y1 = poly[i]
        x2, y2 = poly[(i + 1) % n]
        if (y1 > y) != (y2 > y):
            xc = x1 + (y - y1) * (x2 - x1) / (y2 - y1)
            if x < xc:
                inside = not inside
    return inside


def _points(val, where: str, min_len: int) -> np.ndarray:
    try:
        arr = np.asarray(val, dtype=float)
    except (TypeError, ValueError):
        raise MapError(f"{where}: expected a list of [x, y] points in m, got {val!r}") from None
    if arr.ndim != 2 or arr.shape[1] != 2 or arr.shape[0] < min_len:
        raise MapError(f"{where}: expected at least {min_len} points [x, y] (m), got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise MapError(f"{where}: points must be finite numbers")
    return arr


def map_from_dict(data: dict, source: str = "<map>") -> CanalMap:
    if not isinstance(data, dict):
        raise MapError(f"{source}: expected a mapping")
    allowed = {"name", "description", "walls", "obstacles", "wall_thickness", "wall_height", "water"}
    unknown = set(data) - allowed
    if unknown:
        raise MapError(f"{source}: unknown field(s) {sorted(unknown)}; allowed: {sorted(allowed)}")
    walls = []
    for i, w in enumerate(data.get("walls") or []):
        if not isinstance(w, dict) or "points" not in w:
            raise MapError(f"{source}: walls[{i}]: expected {{name, points}}")
        walls.append(Wall(str(w.get("name", f"wall_{i}")),
                          _points(w["points"], f"{source}: walls[{i}].points", 2)))
    obstacles = []
    for i, o in enumerate(data.get("obstacles") or []):
        where = f"{source}: obstacles[{i}]"
        if not isinstance(o, dict):
            raise MapError(f"{where}: expected a mapping with 'polygon' or 'circle'")
        name = str(o.get("name", f"obstacle_{i}"))
        if "polygon" in o:
            poly = _points(o["polygon"], f"{where}.polygon", 3)
            obstacles.append(Obstacle(name, polygon=poly))
        elif "circle" in o:
            c = o["circle"]
            try:
                center = np.asarray(c["center"], dtype=float).reshape(2)
                radius = float(c["radius"])
            except (KeyError, TypeError, ValueError):
                raise MapError(f"{where}.circle: expected {{center: [x, y], radius: r}} in m") from None
            if not radius > 0:
                raise MapError(f"{where}.circle.radius = {radius}: must be > 0 m")
            obstacles.append(Obstacle(name, center=center, radius=radius))
        else:
            raise MapError(f"{where}: expected 'polygon' or 'circle'")
    names = [w.name for w in walls] + [o.name for o in obstacles]
    dup = {n for n in names if names.count(n) > 1}
    if dup:
        raise MapError(f"{source}: duplicate wall/obstacle names {sorted(dup)}")
    water = data.get("water") or {}
    kw = {}
    for key in ("wall_thickness", "wall_height"):
        if key in data:
            val = float(data[key])
            if not val > 0:
                raise MapError(f"{source}: {key} = {val}: must be > 0 m")
            kw[key] = val
    if water:
        kw["water_x"] = tuple(float(v) for v in water["x"])
        kw["water_y"] = tuple(float(v) for v in water["y"])
    return CanalMap(name=str(data.get("name", Path(source).stem)), walls=tuple(walls),
                    obstacles=tuple(obstacles), description=str(data.get("description", "")), **kw)


def load_map(path: str | Path) -> CanalMap:
    path = Path(path)
    try:
        data = yaml.safe_load(path.read_text())
    except yaml.YAMLError as exc:
        raise MapError(f"{path}: not valid YAML: {exc}") from None
    return map_from_dict(data, str(path))


def empty_map(half_size: float = 100.0) -> CanalMap:
    """Open water, no walls."""
    return CanalMap("open_water", (), (), water_x=(-half_size, half_size),
                    water_y=(-half_size, half_size))
