"""Follower global planner, eq. (14)-(16) of method.md 2c.

The follower keeps the leader's pose history (pose at the stamp of every received leader
message) and the leader's latest shared predictions. With headway t1j and lateral offset
y1j:

    n1j = round(t1j / ts)                                              (14)
    a   = k + i - n1j
    p~j(k+i) = p1(a) + R2(psi1(a)) [0, y1j],   psi~j(k+i) = psi1(a)    (16)

In time: a corresponds to tau = t + (i - n1j) ts. For tau <= the newest history stamp the
leader's past poses are used (linear interpolation between stamps, exact on the ts grid; the
heading interpolated continuously), for later tau the leader's latest predictions (indexed by
(tau - stamp) / dt, interpolated). R2(psi)[0, y] = [-sin psi, cos psi] y: positive y1j is to
the leader's starboard (right).

Design choices where the paper is silent (all documented settings):

* Dynamic formations: ``set_formation(headway=..., offset=...)`` changes the *targets*; the
  values used move toward them at most ``headway_rate`` s/s and ``offset_rate`` m/s (a linear,
  rate-limited ramp). The ramp is continued over the horizon: row i uses the value the ramp
  will have at t + i ts, so the reference itself is smooth. headway_rate < 1 because a
  headway growing at rate r makes the follower's reference move at (1 - r) times the leader's
  speed (r >= 1 would make it stand still or sail backwards).
  With ``round_headway`` (default, eq. 14) the ramped headway is rounded to whole steps, so
  during a headway change the reference advances in steps of one ts of leader motion; set it
  false to use the exact (interpolated) headway.
* Missing history at the start (the leader has not yet sailed n1j steps): tau earlier than
  the oldest received pose uses the oldest pose (the follower's reference waits at the
  leader's start pose + offset until the leader's history covers the headway).
* No leader message yet: the follower holds its own current pose (status "no_leader").
* Predictions: used while younger than ``max_prediction_age`` seconds (age = t - stamp).
  Beyond the end of the prediction horizon, or when the predictions are stale or missing,
  ``prediction_policy`` decides: "extrapolate" continues at constant velocity (from the last
  two predicted points, or from the last two history poses when there are no fresh
  predictions) for at most ``max_extrapolation`` s and then holds, "hold" keeps the last
  predicted point (or the newest pose). So after a long loss of the leader's messages the
  follower's reference stops and the follower waits (logged by the runner as
  "messages_stale"), and resumes when messages return.

Extension for slowing, stopping and reversing leaders (``spacing = "safe"``; ``"time"`` is
eq. (14)-(16) exactly and stays selectable). A time headway degenerates when the leader
slows down: at speed v the slot is v t1j behind the leader, and when the leader stops every
slot slides onto the leader's final pose (plus its offset), so followers with the same
offset converge on each other and on the leader. The extension measures the headway along
the leader's *track* (its pose history, then its shared predictions, as a polyline with a
signed arc length sigma: a step with a backward component, dp . [cos psi, sin psi] < 0,
counts negative, so a reversing leader retraces its track instead of running it up):

    gap_j(k+i)   = max( sigma1(k+i) - sigma1(a),  g_j ),   g_j = max(t1j v_s, g_min)   (14')
    p~j(k+i)     = track(sigma1(k+i) - gap_j(k+i)) + R2(psi_track) [0, y1j]            (16')

with sigma1(k+i) the leader's arc at k+i and sigma1(a) its arc at the paper's a = k + i -
n1j. While the leader has sailed at least t1j v_s in the last t1j seconds (mean speed >=
v_s = ``min_speed``) the first term wins and (16') *is* (16) (the same pose, computed by
the same interpolation); below it the headway becomes the distance g_j: the formation
keeps the geometry it has at speed v_s instead of collapsing. ``track(s)`` is the point of
the most recent track segment that contains arc s (linear in position and heading), and
behind the oldest known pose the track continues straight back along its heading (a
follower starting in its slot behind a leader at rest has a slot there).

Then each slot is kept ``slot_clearance`` from the predicted positions (at the same time
step) of every vessel this follower *yields to*, by sliding it back along the track in
steps of ``slide_step`` (at most ``max_slide``; if no clear point is found the farthest one
is kept and ``status`` says "slot_blocked"). Yield rules (for any two followers exactly one
yields, so two never push each other's slots; a cycle needs three followers abreast within
two bands and is not excluded): a follower yields to its own leader; to a follower of the same
fleet whose position projects ahead of its own on the leader's track (arcs of the two
positions at the same stamp: the other's message pose and this follower's own position
then, so both compute the same two arcs and exactly one yields; a pair's order, once
decided, is held while the arcs differ by at most ``yield_band``, so it does not flip with
every jostle, and an exact tie goes by name); to the vessels of
another fleet whose leader's name sorts before its own
leader's (fleet priority); and to every vessel it has no fleet information about. Vessels
it does not yield to are left to the local planner (they yield to it). ``status`` is
"distance_headway" on steps where (14') is in distance mode and "slot_slid" where a slot
slid back.
"""

from __future__ import annotations

import dataclasses
import math
from collections import deque

import numpy as np

from controllers.guidance import track_kernels
from controllers.guidance._util import check_bool, check_choice, coerce_float, unwrap_near
from controllers.protocol import resample_prediction


_NO_POS, _NO_PSI = np.zeros((1, 2)), np.zeros(1)     # leader_pose's prediction arguments when there is none


@dataclasses.dataclass(frozen=True)
class FollowerSettings:
    """Settings of the follower global planner (eq. 14-16)."""

    headway: float = 5.0
    """Initial headway t1j behind the leader, s (>= 0)."""
    offset: float = 2.0
    """Initial lateral offset y1j, m (positive = leader's starboard)."""
    headway_rate: float = 0.1
    """Max rate of change of the headway during a formation change, s/s, in (0, 1)."""
    offset_rate: float = 0.2
    """Max rate of change of the lateral offset during a formation change, m/s (> 0)."""
    round_headway: bool = True
    """True: n1j = round(t1j / ts) as eq. (14); False: exact headway, interpolated."""
    prediction_policy: str = "extrapolate"
    """Beyond / without fresh predictions: "extrapolate" (constant velocity) or "hold"."""
    max_prediction_age: float = 2.0
    """Predictions older than this (t - stamp) are ignored as stale, s (> 0)."""
    max_extrapolation: float = 3.0
    """Constant-velocity extrapolation stops this long after the newest leader information
    (last prediction, or last pose when predictions are stale); then the leader is held, s (>= 0)."""
    history_length: float = 120.0
    """Seconds of leader pose history kept (> headway + 1 s)."""
    spacing: str = "safe"
    """"safe" (default): the extension of the module docstring (distance headway below
    ``min_speed``, slots kept clear of the vessels yielded to). "time": eq. (14)-(16) as
    published."""
    min_speed: float = 0.3
    """"safe": leader speed v_s, m/s (> 0), below which the headway t1j becomes the distance
    t1j v_s along the leader's track (eq. 14'). The scenario builder (testbed/sim/build.py)
    sets it to the route speed of the follower's leader unless the scenario gives it, so a
    slowing leader leaves the formation in its cruise geometry."""
    min_gap: float = 0.0
    """"safe": smallest along-track gap behind the leader g_min, m (>= 0); e.g. for headway 0."""
    slot_clearance: float = 1.9
    """"safe": distance a slot keeps from the predicted positions of the vessels this follower
    yields to, m (>= 0; 0 = no sliding). The scenario builder sets it to d_safe + the local
    planner's margin unless the scenario gives it: a slot is then a reference the local
    planner can follow exactly, and slots of a formation spaced wider than that never slide
    at cruise (measured: with 2.5 m, slots 2.2 m apart slid at every step, and the jitter of
    the references fed the FL-MPC followers' tracking errors)."""
    max_slide: float = 40.0
    """"safe": farthest a slot slides back along the track, m (> 0)."""
    slide_step: float = 0.25
    """"safe": resolution of the slide, m (> 0)."""
    yield_band: float = 1.0
    """"safe": two followers of a fleet whose arcs on the track differ by at most this are
    abreast and keep the order decided before (the one behind yields; a pair swapping
    offsets at the same headway keeps one order instead of flipping it with every jostle),
    m (>= 0)."""
    offset_heading: str = "leader"
    """"safe": direction the offset y1j is taken from and the slot's heading: "leader" (default:
    the leader's heading psi1(a) as eq. 16, interpolated along the track in distance mode) or
    "track" (the course of the leader's track at the slot, a central difference over
    +-``course_half_width`` of arc). They coincide while the leader sails along its heading;
    "track" keeps the slots on the path when the leader's heading oscillates (FL-MPC on the
    field plant swings by up to 0.8 rad, which swings an offset of 2 m by 1.4 m). Measured on
    the field plant, 300 s: E3 min separation 2.77 m (track) / 2.52 m (leader), S3 1.75 / 1.42 m
    but S3's clearance to the moored boat 0.69 / 1.18 m; not the default for want of a clear
    gain."""
    course_half_width: float = 0.5
    """"safe", offset_heading "track": half-width of the course's central difference, m (> 0)."""

    def __post_init__(self) -> None:
        coerce_float(self, "headway", 0.0, 600.0)
        coerce_float(self, "offset", -100.0, 100.0)
        coerce_float(self, "headway_rate", 0.0, 1.0, lo_open=True, hi_open=True)
        coerce_float(self, "offset_rate", 0.0, None, lo_open=True)
        check_bool(self, "round_headway")
        check_choice(self, "prediction_policy", ("extrapolate", "hold"))
        coerce_float(self, "max_prediction_age", 0.0, None, lo_open=True)
        coerce_float(self, "max_extrapolation", 0.0, 600.0)
        coerce_float(self, "history_length", self.headway + 1.0, None)
        check_choice(self, "spacing", ("time", "safe"))
        coerce_float(self, "min_speed", 0.0, 10.0, lo_open=True)
        coerce_float(self, "min_gap", 0.0, 100.0)
        coerce_float(self, "slot_clearance", 0.0, 100.0)
        coerce_float(self, "max_slide", 0.0, 1000.0, lo_open=True)
        coerce_float(self, "slide_step", 0.0, 10.0, lo_open=True)
        coerce_float(self, "yield_band", 0.0, 100.0)
        check_choice(self, "offset_heading", ("track", "leader"))
        coerce_float(self, "course_half_width", 0.0, 50.0, lo_open=True)


def _toward(cur: float, target: float, max_step: np.ndarray | float) -> np.ndarray:
    """cur moved toward target by at most max_step (vectorised over max_step)."""
    return np.asarray(cur + np.clip(target - cur, -np.asarray(max_step), np.asarray(max_step)))


class FollowerPlanner:
    """Global reference of a follower from the leader's shared history and predictions."""

    def __init__(self, leader_id: str, settings: FollowerSettings | None = None,
                 fleets: dict | None = None, vessel_id: str | None = None) -> None:
        self.leader_id = leader_id
        self.settings = settings or FollowerSettings()
        self.fleets = dict(fleets or {})
        """vessel -> the leader of its fleet (a leader maps to itself), for the yield rules of
        ``spacing = "safe"``; vessels not in it are yielded to."""
        self.vessel_id = vessel_id
        track_kernels.warm_up()     # compiled once per process, not inside a control period
        self.reset()

    def reset(self) -> None:
        st = self.settings
        self._stamps: deque[float] = deque()
        self._poses: deque[np.ndarray] = deque()
        self._hist = None   # (stamps, poses) arrays of the two deques, made on first use
        self._pred = None  # (stamp, dt, positions (M,2), psi (M,))
        self.headway = st.headway
        """Headway currently used (after the rate limit), s."""
        self.offset = st.offset
        """Lateral offset currently used (after the rate limit), m."""
        self.headway_target = st.headway
        self.offset_target = st.offset
        self._t_last: float | None = None
        self._others: dict = {}
        self._order: dict[str, bool] = {}
        """Same-fleet vessel -> whether this follower yielded to it at its last decision."""
        self._own: deque = deque()
        """(t, [x, y]) of this follower's own positions given to ``reference`` (the last 30 s)."""
        self.status = "no_leader"

    # --- inputs ---------------------------------------------------------------------------
    def set_formation(self, headway: float | None = None, offset: float | None = None) -> None:
        """New formation targets; reached through the rate-limited ramp."""
        if headway is not None:
            if not (math.isfinite(headway) and 0 <= headway < self.settings.history_length - 1.0):
                raise ValueError(f"headway = {headway!r}: must be in [0, history_length - 1 s)")
            self.headway_target = float(headway)
        if offset is not None:
            if not (math.isfinite(offset) and abs(offset) <= 100.0):
                raise ValueError(f"offset = {offset!r}: must be in [-100, 100] m")
            self.offset_target = float(offset)

    def update(self, messages) -> None:
        """Store the leader's pose (at its stamp) and predictions from received messages (and,
        for ``spacing = "safe"``, the newest message of every other vessel)."""
        if self.settings.spacing == "safe":
            for m in messages:
                if m.vessel_id in (self.leader_id, self.vessel_id):
                    continue
                old = self._others.get(m.vessel_id)
                if old is None or m.stamp >= old.stamp:
                    self._others[m.vessel_id] = m
        for m in sorted((m for m in messages if m.vessel_id == self.leader_id), key=lambda m: m.stamp):
            pose = np.asarray(m.pose, dtype=float).copy()
            if pose.shape != (3,) or not np.isfinite(pose).all():
                continue  # corrupt message: ignored
            if self._stamps and m.stamp <= self._stamps[-1] + 1e-9:
                if abs(m.stamp - self._stamps[-1]) > 1e-9:
                    continue  # older than what we have: ignore (out of order)
            else:
                if self._poses:  # keep the heading continuous in the history
                    prev = self._poses[-1][2]
                    pose[2] = prev + (pose[2] - prev + math.pi) % (2 * math.pi) - math.pi
                self._stamps.append(float(m.stamp))
                self._poses.append(pose)
                self._hist = None
            pred = np.asarray(m.predicted, dtype=float)
            if pred.ndim == 2 and len(pred) >= 1 and m.dt > 0 and np.isfinite(pred).all():
                psi = np.asarray(m.predicted_psi, dtype=float)
                if psi.shape != (len(pred),):
                    psi = np.full(len(pred), pose[2])
                self._pred = (float(m.stamp), float(m.dt), np.array(pred[:, :2]),
                              np.array(unwrap_near(psi, pose[2]), dtype=float))
        if self._stamps:
            cut = self._stamps[-1] - self.settings.history_length
            while len(self._stamps) > 2 and self._stamps[1] < cut:
                self._stamps.popleft()
                self._poses.popleft()
                self._hist = None

    def _history(self) -> tuple[np.ndarray, np.ndarray]:
        """The leader's pose history as arrays: stamps (n,), poses (n, 3); read-only, made
        once per change of the history (the reference reads it several times a period)."""
        if self._hist is None:
            S = np.fromiter(self._stamps, float, len(self._stamps))
            P = np.array(self._poses)
            S.setflags(write=False)
            P.setflags(write=False)
            self._hist = (S, P)
        return self._hist

    # --- the leader's pose at any time ----------------------------------------------------
    def leader_pose(self, tau: np.ndarray, t: float) -> np.ndarray:
        """Leader pose(s) [x, y, psi] at times tau, from history and predictions (module doc;
        compiled: ``track_kernels.leader_pose``)."""
        tau = np.array(tau, dtype=float, ndmin=1)      # a writable contiguous copy (one kernel signature)
        S, P = self._history()
        st = self.settings
        pred = self._pred
        fresh = pred is not None and (t - pred[0]) <= st.max_prediction_age + 1e-9
        if fresh:
            stamp, dt, pos, psi = pred
        else:
            stamp, dt, pos, psi = 0.0, 0.0, _NO_POS, _NO_PSI
        return track_kernels.leader_pose(tau, S, P, fresh, stamp, dt, pos, psi,
                                         st.prediction_policy == "extrapolate", float(st.max_extrapolation))

    # --- the reference (eq. 14-16) ----------------------------------------------------------
    def reference(self, t: float, eta: np.ndarray | None, horizon: int, ts: float) -> np.ndarray:
        """Global reference p~j(k+i) = [x, y, psi], i = 0..horizon: (horizon+1, 3)."""
        st = self.settings
        dt = 0.0 if self._t_last is None else max(float(t) - self._t_last, 0.0)
        self._t_last = float(t)
        if eta is not None and st.spacing == "safe":
            e = np.asarray(eta, dtype=float)[:2]
            if np.isfinite(e).all():
                self._own.append((float(t), e.copy()))
                while len(self._own) > 2 and self._own[0][0] < float(t) - 30.0:
                    self._own.popleft()
        self.headway = float(_toward(self.headway, self.headway_target, st.headway_rate * dt))
        self.offset = float(_toward(self.offset, self.offset_target, st.offset_rate * dt))
        i = np.arange(horizon + 1)
        if not self._stamps:
            self.status = "no_leader"
            e = np.zeros(3) if eta is None else np.asarray(eta, dtype=float)
            return np.tile(e, (horizon + 1, 1))
        h = _toward(self.headway, self.headway_target, st.headway_rate * i * ts)
        y = _toward(self.offset, self.offset_target, st.offset_rate * i * ts)
        if st.round_headway:
            h = np.round(h / ts) * ts  # eq. (14): n1j = round(t1j / ts)
        tau = t + i * ts - h
        self.status = "ok" if tau[0] >= self._stamps[0] - 1e-9 else "short_history"
        lp = self.leader_pose(tau, t)
        if st.spacing == "safe":
            lp = self._safe_slots(t, eta, ts, i, tau, h, y, lp)
        c, s = np.cos(lp[:, 2]), np.sin(lp[:, 2])
        ref = np.column_stack([lp[:, 0] - s * y, lp[:, 1] + c * y, lp[:, 2]])
        ref[:, 2] = unwrap_near(ref[:, 2], 0.0)
        return ref

    # --- the extension (spacing = "safe", module docstring) -------------------------------
    def _track(self, t: float, t_end: float, ts: float):
        """Knots of the leader's track: times T, poses X (heading continuous), signed arc sig."""
        S, P = self._history()
        n_f = int(math.floor((t_end - t) / ts + 1e-9)) + 1
        tf = t + ts * np.arange(n_f)
        tf = tf[tf > S[-1] + 1e-9]
        if len(tf):
            T = np.concatenate([S, tf])
            X = np.vstack([P, self.leader_pose(tf, t)])
        else:
            T, X = S, P
        dp = np.diff(X[:, :2], axis=0)
        L = np.hypot(dp[:, 0], dp[:, 1])
        pm = 0.5 * (X[:-1, 2] + X[1:, 2])
        fwd = dp[:, 0] * np.cos(pm) + dp[:, 1] * np.sin(pm)
        sig = np.concatenate([[0.0], np.cumsum(np.where(fwd < 0.0, -L, L))])
        return T, X, sig

    @staticmethod
    def _track_points(X, sig, k_now, s_q) -> np.ndarray:
        """Poses [x, y, psi] of the track at arcs s_q: from the most recent segment (ending at
        or before knot k_now, an int or one per query) containing each; behind the smallest arc
        reached by then, straight back along the heading of the knot where it is reached;
        ahead of the largest, that knot (compiled: ``track_kernels.track_points``)."""
        s_q = np.array(s_q, dtype=float, ndmin=1)      # copies: writable, contiguous (one kernel signature)
        k = np.array(np.broadcast_to(np.asarray(k_now, dtype=np.int64), s_q.shape))
        return track_kernels.track_points(X, sig, k, s_q)

    def _course(self, X, sig, k_now, s_q, psi_near) -> np.ndarray:
        """Course [rad] of the track at arcs s_q (central difference over +-course_half_width),
        continuous near psi_near; the heading psi_near where the track does not move."""
        hw = self.settings.course_half_width
        s_q = np.atleast_1d(np.asarray(s_q, dtype=float))
        k = np.broadcast_to(np.asarray(k_now, dtype=int), s_q.shape)
        a = self._track_points(X, sig, k, s_q - hw)
        b = self._track_points(X, sig, k, s_q + hw)
        d = b[:, :2] - a[:, :2]
        psi_near = np.broadcast_to(np.asarray(psi_near, dtype=float), s_q.shape)
        moved = np.hypot(d[:, 0], d[:, 1]) > 1e-6
        c = np.where(moved, np.arctan2(d[:, 1], d[:, 0]), psi_near)
        return psi_near + np.remainder(c - psi_near + np.pi, 2 * np.pi) - np.pi

    @staticmethod
    def _progress(X, sig, k_now: int, p) -> np.ndarray:
        """Arcs of the points of the track (up to knot k_now) nearest to positions p (M, 2); the
        track continues straight back behind its first knot (negative arcs), as the slots do
        (compiled: ``track_kernels.progress``)."""
        p = np.array(np.atleast_2d(np.asarray(p, dtype=float))[:, :2])       # a writable contiguous copy
        return track_kernels.progress(X, sig, int(k_now), p)

    def _own_position(self, stamp: float, eta, own=None) -> np.ndarray:
        """This follower's own position at ``stamp`` (from the positions given to ``reference``,
        interpolated; the newest one when the stamp is outside them or there are none).
        ``own``: (T, P) of those positions as arrays (``_own_arrays``), to reuse over calls."""
        if not self._own:
            return np.asarray(eta, dtype=float)[:2] if eta is not None else np.full(2, np.nan)
        T, P = own if own is not None else self._own_arrays()
        if stamp < T[0] - 1e-9 or stamp > T[-1] + 1e-9:
            return (np.asarray(eta, dtype=float)[:2] if eta is not None else self._own[-1][1]).copy()
        return np.array([np.interp(stamp, T, P[:, 0]), np.interp(stamp, T, P[:, 1])])

    def _own_arrays(self):
        """(times (n,), positions (n, 2)) of ``_own``."""
        return (np.fromiter((q[0] for q in self._own), float, len(self._own)),
                np.array([q[1] for q in self._own]))

    def yields_to(self, other: str, s_other: float, s_self: float) -> bool:
        """The yield rule of ``spacing = "safe"`` (module docstring): True when this follower
        keeps its slot clear of vessel ``other`` (s_*: their arcs on the leader's track)."""
        mine = self.leader_id
        if other == mine:
            return True
        fleet = self.fleets.get(other)
        if fleet is None:
            return True                       # no fleet information: yield
        if fleet == mine:                     # same fleet: the one ahead on the track goes first
            d = s_other - s_self
            prev = self._order.get(other)
            if prev is None or abs(d) > self.settings.yield_band or not math.isfinite(d):
                # a new pair, or a clear order: the one behind yields (exact tie: by name)
                r = bool(d > 0) if (math.isfinite(d) and d != 0.0) else other < (self.vessel_id or "")
            else:
                r = prev                      # abreast (within the band): the order held so far
            self._order[other] = r
            return r
        return fleet < mine                   # another fleet: fleet priority by leader name

    def priority_over(self, other: str) -> int:
        """The yield rule's last decision for the pair: +1 when ``other`` yields to this follower,
        -1 when this follower yields to it (its own leader, a vessel without fleet information,
        a fleet sorting before, a same-fleet follower ahead), 0 when undecided (a same-fleet
        follower not yet ordered, or ``spacing = "time"``, which has no yield rule)."""
        if other == self.leader_id:
            return -1
        if self.settings.spacing != "safe":
            return 0
        fleet = self.fleets.get(other)
        if fleet is None:
            return -1
        if fleet == self.leader_id:
            r = self._order.get(other)
            return 0 if r is None else (-1 if r else 1)
        return -1 if fleet < self.leader_id else 1

    def _safe_slots(self, t, eta, ts, i, tau, h, y, lp):
        """Leader poses of eq. (16') at the rows (module docstring), in place of those of (16)."""
        st = self.settings
        H = len(i) - 1
        T, X, sig = self._track(t, t + H * ts, ts)
        t_rows = t + i * ts
        s_now = np.interp(t_rows, T, sig)
        s_tau = np.interp(tau, T, sig)
        g = np.maximum(np.asarray(h, dtype=float) * st.min_speed, st.min_gap) * np.ones(len(i))
        gap_t = s_now - s_tau
        dist_mode = gap_t < g - 1e-9
        gap = np.where(dist_mode, g, gap_t)
        out = lp.copy()
        k_rows = np.minimum(np.searchsorted(T, t_rows - 1e-9), len(T) - 1)
        if dist_mode.any():
            r = np.nonzero(dist_mode)[0]
            out[r] = self._track_points(X, sig, k_rows[r], s_now[r] - gap[r])
        status = "distance_headway" if dist_mode.any() else None
        track = st.offset_heading == "track"
        if track:
            out[:, 2] = self._course(X, sig, k_rows, s_now - gap, out[:, 2])
        if st.slot_clearance > 0 and self._others:
            k0 = int(k_rows[0])
            # the slots (before any slide): vessels whose last pose is farther from all of them
            # than slot_clearance + 2 m/s x (horizon + message age) cannot reach them
            c_, s_ = np.cos(out[:, 2]), np.sin(out[:, 2])
            slots = np.column_stack([out[:, 0] - s_ * y, out[:, 1] + c_ * y])
            lo_b, hi_b = slots.min(axis=0), slots.max(axis=0)
            # the order of two followers is decided on the poses both of them shared at the same
            # stamp (the other's message pose, this follower's own position at that stamp), so
            # both sides compute the same two arcs and exactly one of them yields; decided for
            # every vessel heard (near or not), so the order held in the band is the same on
            # both sides
            vids = sorted(self._others)
            msgs = [self._others[vid] for vid in vids]
            p_o = np.array([np.asarray(m.pose, dtype=float)[:2] for m in msgs])
            own = self._own_arrays() if self._own else None
            p_s = np.array([self._own_position(m.stamp, eta, own) for m in msgs])
            prog = self._progress(X, sig, k0, np.vstack([p_o, p_s]))
            n_m = len(msgs)
            obs = []
            for vid, m, s_o, s_s in zip(vids, msgs, prog[:n_m], prog[n_m:]):
                if not self.yields_to(vid, float(s_o), float(s_s)):
                    continue
                reach = st.slot_clearance + 2.0 * (H * ts + max(t - m.stamp, 0.0))
                gap_b = np.maximum(np.maximum(lo_b - m.pose[:2], m.pose[:2] - hi_b), 0.0)
                if math.hypot(gap_b[0], gap_b[1]) > reach:
                    continue                  # cannot reach the slots within the horizon
                pred = resample_prediction(m, t, H, ts, t - m.stamp <= st.max_prediction_age + 1e-9)
                if np.isfinite(pred).all():
                    obs.append(pred)
            # the leader itself: its predicted positions on this grid
            lead_now = self.leader_pose(t_rows, t)[:, :2]
            obs.append(lead_now)
            O = np.stack(obs, axis=1)                         # (H+1, n, 2)
            n_step = max(int(math.floor(st.max_slide / st.slide_step + 1e-9)), 1)
            # the rows' slots (as the row loop computes them), tested at once; only the rows
            # too close to a vessel slide
            cs = [(math.cos(a), math.sin(a)) for a in out[:, 2].tolist()]
            pts0 = np.array([[out[r, 0] - cs[r][1] * y[r], out[r, 1] + cs[r][0] * y[r]] for r in range(len(i))])
            near = ~(np.min(np.hypot(O[:, :, 0] - pts0[:, 0:1], O[:, :, 1] - pts0[:, 1:2]), axis=1)
                     >= st.slot_clearance)
            for r in np.nonzero(near)[0].tolist():
                cand_s = s_now[r] - gap[r] - st.slide_step * np.arange(1, n_step + 1)
                cand = self._track_points(X, sig, int(k_rows[r]), cand_s)
                if track:
                    cand[:, 2] = self._course(X, sig, int(k_rows[r]), cand_s, cand[:, 2])
                cc, ss = np.cos(cand[:, 2]), np.sin(cand[:, 2])
                pts = np.column_stack([cand[:, 0] - ss * y[r], cand[:, 1] + cc * y[r]])
                d = np.min(np.linalg.norm(pts[:, None, :] - O[r][None, :, :], axis=2), axis=1)
                ok = np.nonzero(d >= st.slot_clearance)[0]
                out[r] = cand[ok[0]] if len(ok) else cand[-1]
                if not len(ok):
                    status = "slot_blocked"
                elif status != "slot_blocked":
                    status = "slot_slid"
        if status is not None and self.status == "ok":
            self.status = status
        return out
