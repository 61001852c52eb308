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
"""

from __future__ import annotations

import dataclasses
import math
from collections import deque

import numpy as np

from controllers.guidance._util import check_bool, check_choice, coerce_float, unwrap_near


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


def _toward(cur: float, target: float, max_step: np.ndarray | float) -> np.ndarray:
    """cur moved toward target by at most max_step (vectorised over max_step)."""
    return np.asarray(cur + np.clip(target - cur, -np.asarray(max_step), np.asarray(max_step)))


class FollowerPlanner:
    """Global reference of a follower from the leader's shared history and predictions."""

    def __init__(self, leader_id: str, settings: FollowerSettings | None = None) -> None:
        self.leader_id = leader_id
        self.settings = settings or FollowerSettings()
        self.reset()

    def reset(self) -> None:
        st = self.settings
        self._stamps: deque[float] = deque()
        self._poses: deque[np.ndarray] = deque()
        self._pred = None  # (stamp, dt, positions (M,2), psi (M,))
        self.headway = st.headway
        """Headway currently used (after the rate limit), s."""
        self.offset = st.offset
        """Lateral offset currently used (after the rate limit), m."""
        self.headway_target = st.headway
        self.offset_target = st.offset
        self._t_last: float | None = None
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
        """Store the leader's pose (at its stamp) and predictions from received messages."""
        for m in sorted((m for m in messages if m.vessel_id == self.leader_id), key=lambda m: m.stamp):
            pose = np.asarray(m.pose, dtype=float).copy()
            if pose.shape != (3,) or not np.all(np.isfinite(pose)):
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
            pred = np.asarray(m.predicted, dtype=float)
            if pred.ndim == 2 and len(pred) >= 1 and m.dt > 0 and np.all(np.isfinite(pred)):
                psi = np.asarray(m.predicted_psi, dtype=float)
                if psi.shape != (len(pred),):
                    psi = np.full(len(pred), pose[2])
                self._pred = (float(m.stamp), float(m.dt), pred[:, :2].copy(),
                              unwrap_near(psi, pose[2]))
        if self._stamps:
            cut = self._stamps[-1] - self.settings.history_length
            while len(self._stamps) > 2 and self._stamps[1] < cut:
                self._stamps.popleft()
                self._poses.popleft()

    # --- the leader's pose at any time ----------------------------------------------------
    def leader_pose(self, tau: np.ndarray, t: float) -> np.ndarray:
        """Leader pose(s) [x, y, psi] at times tau, from history and predictions (module doc)."""
        tau = np.atleast_1d(np.asarray(tau, dtype=float))
        S = np.fromiter(self._stamps, float, len(self._stamps))
        P = np.array(self._poses)
        out = np.empty((len(tau), 3))
        t_new = S[-1]
        past = tau <= t_new + 1e-9
        if np.any(past):
            tp = tau[past]
            out[past] = np.column_stack([np.interp(tp, S, P[:, c]) for c in range(3)])
        fut = ~past
        if not np.any(fut):
            return out
        tf = tau[fut]
        pol = self.settings.prediction_policy
        pred = self._pred
        fresh = pred is not None and (t - pred[0]) <= self.settings.max_prediction_age + 1e-9
        if fresh:
            stamp, dt, pos, psi = pred
            tt = stamp + dt * np.arange(len(pos))
            # join newest history pose and the predictions into one time series
            if tt[0] > t_new + 1e-9:
                tt = np.concatenate([[t_new], tt])
                pos = np.vstack([P[-1, :2], pos])
                psi = np.concatenate([[P[-1, 2]], psi])
        else:
            tt, pos, psi = S[-2:], P[-2:, :2], P[-2:, 2]
        res = np.column_stack([np.interp(tf, tt, pos[:, 0]), np.interp(tf, tt, pos[:, 1]),
                               np.interp(tf, tt, psi)])
        beyond = tf > tt[-1]
        if np.any(beyond) and pol == "extrapolate" and len(tt) >= 2 and tt[-1] - tt[-2] > 1e-9:
            vel = (pos[-1] - pos[-2]) / (tt[-1] - tt[-2])
            # extrapolate at most max_extrapolation s past the newest information, then hold:
            # with the leader's messages lost for long, the follower's reference stops and
            # waits instead of sailing on a guess (fault scenario fault_leader_comm)
            ahead = np.minimum(tf[beyond] - tt[-1], self.settings.max_extrapolation)
            res[beyond, :2] = pos[-1] + ahead[:, None] * vel
            res[beyond, 2] = psi[-1]
        out[fut] = res
        return out

    # --- the reference (eq. 14-16) ----------------------------------------------------------
    def reference(self, t: float, eta: np.ndarray | None, horizon: int, ts: float) -> np.ndarray:
        """Global reference p~j(k+i) = [x, y, psi], i = 0..horizon: (horizon+1, 3)."""
        st = self.settings
        dt = 0.0 if self._t_last is None else max(float(t) - self._t_last, 0.0)
        self._t_last = float(t)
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
        c, s = np.cos(lp[:, 2]), np.sin(lp[:, 2])
        ref = np.column_stack([lp[:, 0] - s * y, lp[:, 1] + c * y, lp[:, 2]])
        ref[:, 2] = unwrap_near(ref[:, 2], 0.0)
        return ref
