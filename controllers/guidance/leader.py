"""Leader global planner (method.md 2a): a waypoint route followed in time at a desired speed.

The route is a polyline parametrised by arc length s (m). Each control period the planner
returns the global reference p~(k+i) = [x, y, psi], i = 0..Np, spaced ts apart in time, at the
desired speed along the path.

How the arc position advances (``LeaderSettings.advance``; the paper's leader follows a user
trajectory in *time*, so ``"time"`` is the default):

* ``"time"``: s(k+i) = S(t + i ts - t_start), where S is the speed profile of the route
  (constant desired speed, then the stop ramp of an open route) and t_start the time of the
  first call (or ``LeaderSettings.start_time``). A vessel that falls behind sees the
  reference run away from it, as with a user-given trajectory.
* ``"projection"``: the vessel's position is projected onto the path (searched in a window of
  ``projection_window`` metres around the previous arc position, so self-crossing routes do
  not jump), giving s0; then s(k+i) = S(T(s0) + i ts) with T the inverse of S. The
  reference always starts at the vessel and runs ahead of it at the desired speed.

Heading: psi(k+i) is the direction of the path tangent at s(k+i) in the sense of eq. (12),
atan2(dy, dx) of the central difference path(s + h) - path(s - h) with h =
``heading_half_width`` (this rounds the heading over polyline corners over a length 2h), and
the sequence is unwrapped (continuous) along the horizon, its first element in (-pi, pi].

Closed routes wrap around (s is kept unwrapped; positions are taken modulo the route
length). Open routes stop cleanly: over the last ``stop_distance`` metres the speed ramps down
with constant deceleration a = v^2 / (2 stop_distance) to zero exactly at the final waypoint;
afterwards the reference stays at the final point and keeps the final tangent heading.

Giving way (several fleets, issue 18): with a fleet map (vessel -> the leader of its fleet,
given by the scenario builder) and ``give_way`` > 0, the leader's reference waits before it
would come within ``give_way`` of where a vessel it gives way to will be: a vessel of a
fleet whose leader's name sorts before its own (fleet priority, the same rule as the
followers' slots) or a vessel without fleet information. The test looks
``give_way_horizon`` seconds ahead along the route (beyond the other's shared prediction it
is extrapolated at constant velocity) and counts a step i of the route as blocked when the
other is within ``give_way`` of it at any step j with |i - j| ts <= ``give_way_window`` (a
crossing is blocked for a while before and after the other passes). The rows from the first
blocked step on repeat the row before it, and when the very next step is blocked the schedule
pauses (in "time" mode the start time moves on by the time waited), so the leader waits
before a crossing instead of meeting the other fleet in it, and sails on at its speed,
without catching up, once the way is clear. Vessels of its own fleet never make it wait.
``status`` is "giving_way" while the reference waits.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from controllers.guidance._util import check_choice, coerce_float, unwrap
from controllers.protocol import resample_prediction


@dataclasses.dataclass(frozen=True)
class Route:
    """A waypoint path in NED followed at a constant desired speed."""

    waypoints: np.ndarray
    """Waypoints (K, 2) [x, y] in m (NED), K >= 2; consecutive duplicates are dropped."""
    speed: float = 1.0
    """Desired speed along the path, m/s (> 0)."""
    closed: bool = False
    """True: the route returns from the last waypoint to the first and repeats."""

    def __post_init__(self) -> None:
        wp = np.asarray(self.waypoints, dtype=float)
        if wp.ndim != 2 or wp.shape[1] != 2 or not np.isfinite(wp).all():
            raise ValueError(f"Route.waypoints: must be a finite (K, 2) array, got shape {wp.shape}")
        keep = np.ones(len(wp), dtype=bool)
        keep[1:] = np.linalg.norm(np.diff(wp, axis=0), axis=1) > 1e-9
        wp = wp[keep]
        if self.closed and len(wp) > 1 and np.linalg.norm(wp[-1] - wp[0]) > 1e-9:
            wp = np.vstack([wp, wp[:1]])
        elif self.closed and len(wp) > 1:
            wp[-1] = wp[0]
        if len(wp) < 2:
            raise ValueError("Route.waypoints: need at least 2 distinct waypoints")
        object.__setattr__(self, "waypoints", wp)
        coerce_float(self, "speed", 0.0, None, lo_open=True)
        if not isinstance(self.closed, (bool, np.bool_)):
            raise ValueError(f"Route.closed = {self.closed!r}: must be true or false")
        seg = np.diff(wp, axis=0)
        seglen = np.linalg.norm(seg, axis=1)
        object.__setattr__(self, "_seg", seg)
        object.__setattr__(self, "_seglen", seglen)
        object.__setattr__(self, "_cum", np.concatenate([[0.0], np.cumsum(seglen)]))

    @property
    def length(self) -> float:
        """Total arc length, m (for a closed route: one lap)."""
        return float(self._cum[-1])

    def _norm_s(self, s: np.ndarray) -> np.ndarray:
        s = np.asarray(s, dtype=float)
        if self.closed:
            return np.mod(s, self.length)
        return np.clip(s, 0.0, self.length)

    def point_at(self, s) -> np.ndarray:
        """Position(s) at arc length s (scalar or array): (..., 2)."""
        s = self._norm_s(s)
        idx = np.clip(np.searchsorted(self._cum, s, side="right") - 1, 0, len(self._seglen) - 1)
        frac = (s - self._cum[idx]) / self._seglen[idx]
        return self.waypoints[idx] + frac[..., None] * self._seg[idx]

    def tangent_heading(self, s, half_width: float) -> np.ndarray:
        """Path direction atan2(dy, dx) (eq. 12 style) from a central difference of +-half_width."""
        s = np.asarray(s, dtype=float)
        if half_width <= 0:
            half_width = 1e-6
        if self.closed:
            lo, hi = s - half_width, s + half_width
        else:
            lo = np.clip(s - half_width, 0.0, self.length - 2 * min(half_width, self.length / 2))
            hi = np.clip(s + half_width, 2 * min(half_width, self.length / 2), self.length)
        d = self.point_at(hi) - self.point_at(lo)
        return np.arctan2(d[..., 1], d[..., 0])

    def project(self, p: np.ndarray, s_lo: float = -np.inf, s_hi: float = np.inf) -> float:
        """Arc length of the point on the path closest to p, searched in [s_lo, s_hi].

        For a closed route the returned s is unwrapped to the lap nearest to the window centre.
        """
        p = np.asarray(p, dtype=float)[:2]
        L = self.length
        laps = [0.0]
        if self.closed and np.isfinite(s_lo) and np.isfinite(s_hi):
            centre = 0.5 * (s_lo + s_hi)
            base = math.floor(centre / L) * L
            laps = [base - L, base, base + L]
        rel = p - self.waypoints[:-1]
        tt = np.clip(np.einsum("ij,ij->i", rel, self._seg) / self._seglen ** 2, 0.0, 1.0)
        foot = self.waypoints[:-1] + tt[:, None] * self._seg
        dist = np.linalg.norm(foot - p, axis=1)
        s_local = self._cum[:-1] + tt * self._seglen
        best_s, best_d = None, np.inf
        for lap in laps:
            s_all = s_local + lap
            ok = (s_all >= s_lo) & (s_all <= s_hi)
            # a segment partially inside the window: clamp its foot point into the window
            if not np.any(ok):
                continue
            j = int(np.argmin(np.where(ok, dist, np.inf)))
            if dist[j] < best_d:
                best_d, best_s = dist[j], float(s_all[j])
        if best_s is None:  # window holds no foot point: clamp the window centre
            c = 0.5 * (s_lo + s_hi) if np.isfinite(s_lo + s_hi) else 0.0
            return float(c if self.closed else np.clip(c, 0.0, L))
        return best_s


@dataclasses.dataclass(frozen=True)
class LeaderSettings:
    """Settings of the leader global planner."""

    advance: str = "time"
    """How the arc position advances: "time" (s = S(t - t_start), the paper's user
    trajectory in time) or "projection" (start at the vessel's projection on the path)."""
    stop_distance: float = 5.0
    """Open routes: distance before the final waypoint over which the speed ramps linearly
    in time (constant deceleration) from the desired speed to 0, m (>= 0; 0 = abrupt stop)."""
    heading_half_width: float = 0.5
    """Half-width of the central difference giving the tangent heading, m (> 0); polyline
    corners are rounded over 2x this length."""
    projection_window: float = 10.0
    """"projection" mode: search window either side of the previous arc position, m (> 0)."""
    start_time: float | None = None
    """"time" mode: time at which the leader is at the first waypoint, s; None = first call."""
    give_way: float = 3.0
    """Distance the reference keeps from the predicted positions of the vessels this leader
    gives way to (module docstring), m (>= 0; 0 = off). Only with a fleet map."""
    give_way_horizon: float = 20.0
    """Giving way: how far ahead along the route the way is checked, s (> 0)."""
    give_way_window: float = 4.0
    """Giving way: a route step is blocked when the other is near it up to this long before or
    after, s (>= 0)."""
    max_prediction_age: float = 2.0
    """Giving way: messages older than this are extrapolated no further, s (> 0)."""

    def __post_init__(self) -> None:
        check_choice(self, "advance", ("time", "projection"))
        coerce_float(self, "stop_distance", 0.0)
        coerce_float(self, "heading_half_width", 0.0, lo_open=True)
        coerce_float(self, "projection_window", 0.0, lo_open=True)
        if self.start_time is not None:
            coerce_float(self, "start_time")
        coerce_float(self, "give_way", 0.0, 100.0)
        coerce_float(self, "give_way_horizon", 0.0, 600.0, lo_open=True)
        coerce_float(self, "give_way_window", 0.0, 600.0)
        coerce_float(self, "max_prediction_age", 0.0, None, lo_open=True)


class LeaderPlanner:
    """Global reference of the leader along a ``Route`` (see the module docstring)."""

    def __init__(self, route: Route, settings: LeaderSettings | None = None, fleets: dict | None = None,
                 vessel_id: str | None = None) -> None:
        self.route = route
        self.settings = settings or LeaderSettings()
        self.fleets = None if fleets is None else dict(fleets)
        """vessel -> the leader of its fleet; None: the leader gives way to no one."""
        self.vessel_id = vessel_id
        self.status = "ok"
        self.reset()

    def gives_way_to(self, other: str) -> bool:
        """True when this leader's reference waits for vessel ``other`` (module docstring)."""
        if self.fleets is None or other == self.vessel_id:
            return False
        fleet = self.fleets.get(other)
        if fleet is None:
            return True
        return fleet != self.vessel_id and fleet < (self.vessel_id or "")

    def has_right_of_way_over(self, other: str) -> bool:
        """True for the followers of this leader's own fleet (they yield to it: their slots
        keep clear of it); False for every other vessel and without a fleet map."""
        if self.fleets is None or other == self.vessel_id:
            return False
        return self.fleets.get(other) == self.vessel_id

    def priority_over(self, other: str) -> int:
        """+1: ``other`` yields to this leader (a follower of its fleet, or a vessel of a fleet
        whose leader's name sorts after this one's); -1: this leader gives way to it (another
        fleet sorting before, or a vessel without fleet information); 0 without a fleet map."""
        if self.fleets is None or other == self.vessel_id:
            return 0
        if self.has_right_of_way_over(other):
            return 1
        return -1 if self.gives_way_to(other) else 1

    def reset(self) -> None:
        self._others: dict = {}
        self._t_last: float | None = None
        self._t_start = self.settings.start_time
        self._s_prev: float | None = None
        self.arc_position = 0.0
        """Arc length s(k) of the latest reference's first row, m (unwrapped on closed routes)."""

    # --- speed profile S(t) and its inverse T(s) -----------------------------------------------
    def _profile(self):
        v = self.route.speed
        L = self.route.length
        d = min(self.settings.stop_distance, L)
        return v, L, d

    def arc_at_time(self, tau) -> np.ndarray:
        """S(tau): arc length after sailing tau seconds from the first waypoint."""
        tau = np.maximum(np.asarray(tau, dtype=float), 0.0)
        v, L, d = self._profile()
        if self.route.closed:
            return v * tau
        s_c = L - d
        t_c = s_c / v
        if d <= 0:
            return np.minimum(v * tau, L)
        a = v * v / (2 * d)
        t_end = t_c + v / a
        dt = np.clip(tau - t_c, 0.0, v / a)
        s = np.where(tau <= t_c, v * tau, s_c + v * dt - 0.5 * a * dt * dt)
        return np.where(tau >= t_end, L, s)

    def time_at_arc(self, s: float) -> float:
        """T(s): inverse of S on the route (open routes: s clamped to [0, L])."""
        v, L, d = self._profile()
        if self.route.closed:
            return max(s, 0.0) / v
        s = float(np.clip(s, 0.0, L))
        s_c = L - d
        if s <= s_c or d <= 0:
            return s / v
        a = v * v / (2 * d)
        disc = max(v * v - 2 * a * (s - s_c), 0.0)
        return s_c / v + (v - math.sqrt(disc)) / a

    def speed_at_arc(self, s) -> np.ndarray:
        """Desired speed along the path at arc length s, m/s."""
        v, L, d = self._profile()
        s = np.asarray(s, dtype=float)
        if self.route.closed:
            return np.full(s.shape, v)
        if d <= 0:
            return np.where(s >= L, 0.0, v)
        return v * np.sqrt(np.clip((L - s) / d, 0.0, 1.0))

    # --- the reference -----------------------------------------------------------------------
    def reference(self, t: float, eta: np.ndarray | None, horizon: int, ts: float) -> np.ndarray:
        """Global reference p~(k+i) = [x, y, psi], i = 0..horizon, spacing ts: (horizon+1, 3)."""
        st = self.settings
        if st.advance == "time" or eta is None:
            if self._t_start is None:
                self._t_start = float(t)
            tau0 = float(t) - self._t_start
        else:
            if self._s_prev is None:
                s0 = self.route.project(eta)
            else:
                s0 = self.route.project(eta, self._s_prev - st.projection_window,
                                        self._s_prev + st.projection_window)
            self._s_prev = s0
            lap = 0.0
            if self.route.closed:
                lap = math.floor(s0 / self.route.length) * self.route.length
            tau0 = self.time_at_arc(s0 - lap) + lap / self.route.speed
        taus = tau0 + ts * np.arange(horizon + 1)
        s = self.arc_at_time(taus)
        self.status = "finished" if (not self.route.closed and s[0] >= self.route.length - 1e-9) else "ok"
        if self._others and st.give_way > 0:
            s = self._give_way(t, tau0, s, horizon, ts)
        self._t_last = float(t)
        self.arc_position = float(s[0])
        pos = self.route.point_at(s)
        psi = unwrap(self.route.tangent_heading(s, st.heading_half_width))
        psi = psi - 2 * np.pi * np.round(psi[0] / (2 * np.pi))
        return np.column_stack([pos, psi])

    def _give_way(self, t: float, tau0: float, s: np.ndarray, horizon: int, ts: float) -> np.ndarray:
        st = self.settings
        n = max(int(math.ceil(st.give_way_horizon / ts - 1e-9)), horizon)
        if st.advance == "time":
            s_ext = self.arc_at_time(tau0 + ts * np.arange(n + 1))
        else:
            s_ext = np.concatenate([s, self.arc_at_time(tau0 + ts * np.arange(horizon + 1, n + 1))])
        pos = self.route.point_at(s_ext)
        w = int(round(st.give_way_window / ts))
        blocked = np.zeros(n + 1, dtype=bool)
        for vid, m in sorted(self._others.items()):
            o = resample_prediction(m, t, n, ts, t - m.stamp <= st.max_prediction_age + 1e-9)
            if not np.isfinite(o).all():
                continue
            near = np.hypot(pos[:, None, 0] - o[None, :, 0], pos[:, None, 1] - o[None, :, 1]) < st.give_way
            ij = np.abs(np.arange(n + 1)[:, None] - np.arange(n + 1)[None, :]) <= w
            blocked |= (near & ij).any(axis=1)
        blocked[0] = False
        if not blocked.any():
            return s
        r = int(np.argmax(blocked))
        if r > horizon:
            return s
        s = s.copy()
        s[r:] = s[r - 1]
        self.status = "giving_way"
        if r == 1 and st.advance == "time" and self._t_last is not None and self._t_start is not None:
            self._t_start += max(float(t) - self._t_last, 0.0)    # the schedule pauses
        return s

    def update(self, messages) -> None:
        """The route ignores the others; with a fleet map and ``give_way``, the newest message
        of every vessel this leader gives way to is kept."""
        if self.fleets is None or self.settings.give_way <= 0:
            return None
        for m in messages:
            if self.gives_way_to(m.vessel_id):
                old = self._others.get(m.vessel_id)
                if old is None or m.stamp >= old.stamp:
                    self._others[m.vessel_id] = m
        return None
