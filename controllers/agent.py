"""One agent per vessel: guidance (leader or follower global planner) -> optional MILP local
planner -> low-level controller -> thrust, plus the outgoing message.

An agent holds only what it is given: its own observation, the messages it received
(``step(obs, messages, t)``), its route / formation settings and the static point masses.
It never reads another agent's objects.

Time grids (all on the controller's ts). The local planner plans ``plan_horizon`` steps
(default 10 = 5 s, the paper's NMPC horizon; None = the controller's horizon, at least
``min_plan_horizon``). The guidance runs over the reference horizon
H = max(plan_horizon, controller.horizon). The controller receives the first
``controller.horizon + 1`` rows of the reference: the local plan for rows 0..Np and beyond
it the global reference shifted by the plan's final offset,
p(k+i) = p~(k+i) + (p(k+Np) - p~(k+Np)) for Np < i <= H (headings by eq. 12 from those
positions). The continuation is collision-aware only as far as the planner sees (Np steps);
the plan is re-made every step, so the controller's far end is corrected Np steps before it
matters. With the local planner off, the reference is the global reference.

Other vessels' predictions are re-sampled onto this agent's grid t + i ts from each message's
stamp and dt (linear interpolation; before the first / after the last prediction the
message's first / last point is held, or extrapolated at constant velocity with
``others_extrapolation = "extrapolate"``). A vessel whose newest message is older than
``max_message_age`` stays an obstacle, held at the last point it was predicted to reach.

Neighbour margin (``neighbour_margin = "measured"``, an extension; "none" is the paper). The
planner keeps d_safe from where another vessel *says* it will be, but a vessel whose
controller tracks its plan loosely (PI, FL-MPC), whose plan changed since it was shared, or
whose messages are late, is not there. Each time a newer message of vessel j arrives, the
agent measures e_j = |pose in the new message - position j's previous message predicted for
that stamp| (the one-step error of j's shared prediction, from data j itself sent). The
local planner's MILP then keeps d_safe_vessel + its margin + min(max e_j over the last
``neighbour_margin_window`` s, ``neighbour_margin_max``) from j's predictions (its braking
exits keep d_safe_vessel: ``LocalPlanner.plan``). A vessel that keeps its word costs no
distance; one that does not is given room in proportion. A leader adds no margin for the
followers of its own fleet (``LeaderPlanner.has_right_of_way_over``: they yield to it, and
their own planners carry the margin): with it, a leader on the field plant dodged its
loosely tracking FL-MPC followers (fault_thruster: the leader's thrust effort 22 -> 112 N,
heading RMSE 0.035 -> 0.42 rad); without it the leader sails as before. Measured on the six formation
changes that touched in the 200-variant campaign (scenarios/campaign_failures/): with the
margin and the follower planner's consistent yield order none touches; with the yield order
alone campaign_0005 still does.

Uncertainty margin (``uncertainty_margin`` k, an extension; 0 is the paper). With sensors the
agent knows only its filter's estimate; the planner's d_safe is kept from where the vessel
*thinks* it is. Its own position uncertainty, as a per-axis std s_own:
  * with an integrity filter (``controllers.navigation.Navigator``: a second EKF whose
    covariance is honest on the plant), s_own = |p_control - p_integrity| / k + s_int, so
    that k s_own = the offset of the control estimate from the better one + k of that
    one's per-axis std (s_int = sqrt(trace P_xy / 2));
  * without one, s_own = sqrt(trace P_xy / 2) of the control filter itself.
The MILP keeps k s_own more from every static point (their radii are raised by it; the
agent's ``Estimate.own_margin``) and k sqrt(s_own^2 + s_j^2) more from vessel j, whose
sqrt(2) s_j comes in j's messages (``Message.position_sigma``; the errors are independent).
With RTK GNSS the margin is ~0.1 m (the offset between the filters); in a GNSS dropout it
grows with the dead-reckoning error the integrity filter states. The braking exits keep
their stated bound without it, as with the neighbour margin. Without sensors (the nominal
plant) s = 0.

Outgoing message: pose = the observed pose; predicted positions = the controller's
``predicted_eta`` when it covers the reference horizon H, otherwise the reference the agent
tracked (local plan + continuation, or the global reference when the local planner is off),
H + 1 rows at spacing ts: the shared predictions cover the controller's horizon.
"""

from __future__ import annotations

import dataclasses
import math
import time
from collections import deque

import numpy as np

from controllers.guidance._util import check_bool, check_choice, coerce_float, coerce_int
from controllers.fault_tolerance import healthy, reallocate
from controllers.fossen import FossenParams
from controllers.guidance.local_planner import LocalPlanner
from controllers.protocol import (AgentOutput, ControlOutput, Controller, Diagnostics, Estimate,  # noqa: F401
                                  Measurements, Message, Observation, ThrusterStatus, resample_prediction)


@dataclasses.dataclass(frozen=True)
class AgentSettings:
    """Settings of an agent (plumbing only; the components have their own settings)."""

    local_planner: bool = True
    """Run the MILP local planner (Table II "local planner on")."""
    min_plan_horizon: int = 10
    """Minimum local-planner horizon when plan_horizon is None, in [1, 200]."""
    plan_horizon: int | None = 10
    """Local-planner horizon Np in steps, in [1, 200] (default 10 = 5 s at ts 0.5 s; None:
    max(controller.horizon, min_plan_horizon)). The MILP cost grows with Np; a longer
    controller horizon is completed by the shifted global reference (module docstring)."""
    max_message_age: float = 5.0
    """Other vessels' messages older than this are ignored by the local planner, s (> 0)."""
    others_extrapolation: str = "extrapolate"
    """Beyond another vessel's predictions: "hold" the last point or "extrapolate" (const. velocity)."""
    prefer_controller_prediction: bool = True
    """Share the controller's predicted_eta when it covers the plan horizon (else the plan)."""
    neighbour_margin: str = "measured"
    """How far the local planner trusts another vessel's shared prediction (module docstring,
    "Neighbour margin"): "measured" (default) keeps an extra distance equal to the largest
    error of that vessel's recent predictions; "none" trusts them exactly (the paper)."""
    neighbour_margin_window: float = 10.0
    """"measured": the errors of the predictions received in the last this many seconds
    count, s (> 0)."""
    neighbour_margin_max: float = 1.0
    """"measured": cap of the extra distance, m (>= 0)."""
    priority_error_limit: float | None = 1.0
    """With the planner's ``plan_consistency``: a vessel that yields to this one but whose
    measured prediction error (``neighbour_margin = "measured"``, last window, uncapped) is at
    least this, m, is planned around as one this vessel yields to (it is not held for it and
    keeps the extra from it); None = off. 1.0 by measurement (README, "Formations at scale":
    a vessel that cannot keep to its predictions, e.g. with a dead thruster, is not one to
    hold a plan for)."""

    uncertainty_margin: float = 2.0
    """k of the uncertainty margin (module docstring, "Uncertainty margin"), in [0, 10]; 0 =
    off. The local planner keeps k s_own more from every static point and k sqrt(s_own^2 +
    s_j^2) more from vessel j: s_own is this vessel's per-axis position std (with an
    integrity filter, offset / k + its std, so that k s_own = offset + k std), s_j the one j
    shares. 2 by default: with a consistent filter a 2-sigma band per axis. Without sensors
    (the nominal plant) s = 0 and nothing changes."""

    fault_accommodation: bool = True
    """When told a thruster failed (``thruster_status``), re-allocate the controller's wrench
    onto the thrusters that work (``controllers.fault_tolerance``); False: keep sending the
    controller's thrust as it is (a fault-unaware vessel)."""

    def __post_init__(self) -> None:
        check_bool(self, "local_planner")
        check_bool(self, "fault_accommodation")
        coerce_int(self, "min_plan_horizon", 1, 200)
        if self.plan_horizon is not None:
            coerce_int(self, "plan_horizon", 1, 200)
        coerce_float(self, "max_message_age", 0.0, None, lo_open=True)
        check_choice(self, "others_extrapolation", ("hold", "extrapolate"))
        check_bool(self, "prefer_controller_prediction")
        check_choice(self, "neighbour_margin", ("measured", "none"))
        coerce_float(self, "neighbour_margin_window", 0.0, None, lo_open=True)
        coerce_float(self, "neighbour_margin_max", 0.0, 100.0)
        if self.priority_error_limit is not None:
            coerce_float(self, "priority_error_limit", 0.0, 100.0, lo_open=True)
        coerce_float(self, "uncertainty_margin", 0.0, 10.0)


def _shared_sigma(m: Message) -> float:
    """A message's position_sigma, m (0 when missing, negative or not finite)."""
    s = float(m.position_sigma)
    return s if (math.isfinite(s) and s > 0) else 0.0


def _inflate(static_points: np.ndarray, by: float) -> np.ndarray:
    """Static points (P, 2) or (P, 3) [x, y, radius] as (P, 3) with every radius + by, m."""
    sp = np.asarray(static_points, dtype=float)
    if sp.shape[1] == 2:
        return np.column_stack([sp, np.full(len(sp), by)])
    out = sp.copy()
    out[:, 2] += by
    return out


def continue_plan(plan_eta: np.ndarray, gref: np.ndarray, min_step: float = 0.02) -> np.ndarray:
    """Local plan (Np+1, 3) completed to len(gref) rows by the global reference shifted by the
    plan's final offset; headings of the continuation by eq. (12) (tiny steps hold)."""
    from controllers.guidance.local_planner import headings_from_positions

    Np = len(plan_eta) - 1
    g = np.asarray(gref, dtype=float)
    off = plan_eta[Np, :2] - g[Np, :2]
    pos = np.vstack([plan_eta[:, :2], g[Np + 1:, :2] + off])
    # rows Np.. of eq. (12): the first continuation heading is the step plan(Np) -> row Np+1;
    # unwrapped near the plan's final heading
    psi_c = headings_from_positions(pos[Np:], float(plan_eta[Np, 2]), min_step)[1:]
    return np.column_stack([pos, np.concatenate([plan_eta[:, 2], psi_c])])


class Agent:
    """One vessel's guidance, local planner and controller (see the module docstring)."""

    def __init__(self, vessel_id: str, guidance, controller: Controller,
                 local_planner: LocalPlanner | None = None, static_points=None,
                 settings: AgentSettings | None = None, navigation=None,
                 params: FossenParams | None = None) -> None:
        self.vessel_id = vessel_id
        params = params if params is not None else getattr(controller, "params", None)
        self.params = params if isinstance(params, FossenParams) else None
        """The vessel's design model (thrust map and limits), for fault accommodation (None:
        not known, a reported fault is then not accommodated)."""
        self.navigation = navigation
        """``controllers.navigation.Navigator`` when the vessel has sensors (the agent is then
        given ``Measurements``), else None (it is given the true state)."""
        self.guidance = guidance
        self.controller = controller
        self.settings = settings or AgentSettings()
        if local_planner is None and self.settings.local_planner:
            local_planner = LocalPlanner()
        self.local_planner = local_planner if self.settings.local_planner else None
        # (P, 2) point masses, or (P, 3) [x, y, radius] (circular obstacles as one point)
        sp = np.zeros((0, 2)) if static_points is None else np.asarray(static_points, dtype=float)
        self.static_points = sp if (sp.ndim == 2 and sp.shape[1] in (2, 3)) else sp.reshape(-1, 2)
        self._latest: dict[str, Message] = {}
        self._pred_err: dict[str, deque[tuple[float, float]]] = {}
        """vessel -> [(stamp, error of its previous message's prediction at that stamp, m)]."""
        self._thrusters: ThrusterStatus | None = None
        """The latest thruster report (``thruster_status``); None: all working."""

    @property
    def plan_horizon(self) -> int:
        """Local-planner horizon Np (steps)."""
        st = self.settings
        if st.plan_horizon is not None:
            return int(st.plan_horizon)
        return max(self.controller.horizon, st.min_plan_horizon)

    @property
    def reference_horizon(self) -> int:
        """Guidance / shared-prediction horizon H = max(Np, controller horizon) (steps)."""
        return max(self.plan_horizon, int(self.controller.horizon))

    def commanded(self, u) -> None:
        """The thrust actually sent for this control instant, when something outside the
        agent replaced the one ``step`` returned (an outside policy driving this vessel,
        testbed FormationEnv): the navigation filter then assumes this thrust, as the
        thrusters produce it under the latest report (not re-allocated: it is someone
        else's command)."""
        if self.navigation is not None:
            u = np.asarray(u, dtype=float).reshape(4)
            self.navigation.commanded(u if self._thrusters is None else self._thrusters.produced(u))

    def thruster_status(self, status: ThrusterStatus) -> None:
        """A report on this vessel's thrusters (its motor drivers): from the next control
        instant on, the controller's wrench is re-allocated onto the working ones when
        ``fault_accommodation`` is on (``controllers.fault_tolerance``)."""
        if not isinstance(status, ThrusterStatus):
            raise TypeError(f"thruster_status: expected a ThrusterStatus, got {type(status).__name__}")
        self._thrusters = None if healthy(status) else status
        tell = getattr(self.controller, "thruster_status", None)
        if tell is not None and self.settings.fault_accommodation:
            tell(status)        # it plans within what the working thrusters produce

    def _compute(self, obs: Observation, ref: np.ndarray) -> ControlOutput:
        """The controller's answer; a controller that raises, or returns thrust of the wrong
        shape, is treated as a failed solve: zero thrust (the vessel coasts), with the
        exception in the diagnostics' status, so that one bad call never ends a run."""
        t0 = time.perf_counter()
        try:
            out = self.controller.compute(obs, ref)
            u = np.asarray(out.u, dtype=float)
            if u.shape != (4,):
                raise ValueError(f"thrust of shape {u.shape}, expected (4,)")
            return out
        except Exception as exc:          # noqa: BLE001 - any controller, including outside code
            msg = f"exception: {type(exc).__name__}: {exc}"[:200]
            return ControlOutput(u=np.zeros(4), diagnostics=Diagnostics(
                solve_time_s=time.perf_counter() - t0, status=msg, fallback="zero_thrust", failed=True))

    def set_formation(self, headway=None, offset=None) -> None:
        """A commanded formation change (followers; eq. 14-16 settings, rate-limited)."""
        self.guidance.set_formation(headway=headway, offset=offset)

    def neighbour_margins(self, t: float, errors: dict[str, float] | None = None) -> dict[str, float]:
        """The extra separation per other vessel at time t (``neighbour_margin``), m;
        ``errors``: ``prediction_errors(t)`` when the caller has it already."""
        st = self.settings
        errors = self.prediction_errors(t) if errors is None else errors
        out = {}
        right_of_way = getattr(self.guidance, "has_right_of_way_over", None)
        for vid in self._latest:
            if st.neighbour_margin == "none" or (right_of_way is not None and right_of_way(vid)):
                out[vid] = 0.0        # a vessel that yields to this one by rule: its job
                continue
            out[vid] = min(errors.get(vid, 0.0), st.neighbour_margin_max)
        return out

    def prediction_errors(self, t: float) -> dict[str, float]:
        """The largest measured prediction error of each other vessel over the last
        ``neighbour_margin_window`` s (uncapped), m."""
        w = self.settings.neighbour_margin_window
        return {vid: max((e for s, e in buf if s >= t - w - 1e-9), default=0.0) for vid, buf in self._pred_err.items()}

    def _note_prediction_error(self, old: Message, new: Message, ts: float) -> None:
        """Record how far ``old`` predicted ``new``'s sender would be at ``new``'s stamp."""
        pose = np.asarray(new.pose, dtype=float)[:2]
        if not np.isfinite(pose).all() or new.stamp <= old.stamp:
            return
        p = resample_prediction(old, float(new.stamp), 0, ts, True)[0]
        if not np.isfinite(p).all():
            return
        buf = self._pred_err.setdefault(new.vessel_id, deque())
        buf.append((float(new.stamp), float(np.hypot(*(pose - p)))))
        cut = float(new.stamp) - self.settings.neighbour_margin_window - 1e-9
        while buf and buf[0][0] < cut:
            buf.popleft()

    def reset(self) -> None:
        self._thrusters = None
        self._latest.clear()
        self._pred_err.clear()
        if self.navigation is not None:
            self.navigation.reset()
        self.guidance.reset()
        if self.local_planner is not None:
            self.local_planner.reset()
        self.controller.reset()

    def step(self, obs: Observation | Measurements, messages: list[Message], t: float) -> AgentOutput:
        st = self.settings
        estimate = None
        sigma_own = 0.0
        navigated = isinstance(obs, Measurements)
        if navigated:
            if self.navigation is None:
                raise ValueError(f"{self.vessel_id}: given measurements but the agent has no navigation filter")
            obs, sigma = self.navigation.observe(obs)
            sigma_own = float(sigma) if math.isfinite(sigma) else 0.0
        # own position uncertainty as a per-axis std s_own (module docstring, "Uncertainty margin")
        k_u = st.uncertainty_margin
        s_own = sigma_own / math.sqrt(2.0)
        unc = self.navigation.uncertainty() if navigated else None
        if unc is not None and k_u > 0 and all(math.isfinite(v) for v in unc):
            s_own = unc[0] / k_u + unc[1] / math.sqrt(2.0)
        r_own = k_u * s_own
        shared_sigma = math.sqrt(2.0) * s_own if k_u > 0 else sigma_own
        if navigated:
            estimate = Estimate(obs.eta.copy(), obs.nu.copy(), sigma_own, r_own)
        ts = float(self.controller.ts)
        Np = self.plan_horizon
        N = self.reference_horizon
        diags: dict[str, Diagnostics] = {}
        msgs = [m for m in messages if m.vessel_id != self.vessel_id]
        for m in sorted(msgs, key=lambda m: m.stamp):
            old = self._latest.get(m.vessel_id)
            if old is None or m.stamp >= old.stamp:
                if old is not None and st.neighbour_margin == "measured":
                    self._note_prediction_error(old, m, ts)
                self._latest[m.vessel_id] = m
        eta = np.asarray(obs.eta, dtype=float)

        t0 = time.perf_counter()
        self.guidance.update(msgs)
        gref = self.guidance.reference(t, eta, N, ts)
        diags["guidance"] = Diagnostics(solve_time_s=time.perf_counter() - t0,
                                        status=getattr(self.guidance, "status", "ok"))

        ref = gref
        if self.local_planner is not None:
            # fresh messages: predictions (extrapolated past their end if so set); stale ones
            # (older than max_message_age): the vessel is kept as an obstacle held at the last
            # point it was predicted to reach; a vessel that stops talking does not vanish
            latest = sorted(self._latest.values(), key=lambda m: m.vessel_id)
            others = [resample_prediction(m, t, Np, ts,
                                          st.others_extrapolation == "extrapolate"
                                          and t - m.stamp <= st.max_message_age)
                      for m in latest]
            errors = self.prediction_errors(t)
            margins = self.neighbour_margins(t, errors)
            keep = [k for k, o in enumerate(others) if np.isfinite(o).all()]
            extra = [margins[latest[k].vessel_id] for k in keep]
            static = self.static_points
            if k_u > 0:
                extra = [e + k_u * math.hypot(s_own, _shared_sigma(latest[k]) / math.sqrt(2.0))
                         for e, k in zip(extra, keep)]
                if r_own > 0 and len(static):
                    static = _inflate(static, r_own)
            priority_over = getattr(self.guidance, "priority_over", None)
            prio = None if priority_over is None else [priority_over(latest[k].vessel_id) for k in keep]
            if prio is not None and st.priority_error_limit is not None:
                # a vessel that should yield but is this far off its own predictions cannot be
                # counted on to plan around this one: this one keeps the extra from it instead
                prio = [-1 if (p > 0 and errors.get(latest[k].vessel_id, 0.0) >= st.priority_error_limit) else p
                        for p, k in zip(prio, keep)]
            others = [others[k] for k in keep]
            nu = np.asarray(obs.nu, dtype=float)
            c, s = np.cos(eta[2]), np.sin(eta[2])
            v0 = np.array([c * nu[0] - s * nu[1], s * nu[0] + c * nu[1]])   # NED velocity (eq. 2)
            plan = self.local_planner.plan(eta, gref[:Np + 1], ts, others, static, v0=v0,
                                           other_margins=extra, other_priority=prio)
            ref = plan.eta_d
            if N > Np:
                ref = continue_plan(plan.eta_d, gref, self.local_planner.settings.heading_min_step)
            diags["milp"] = plan.diagnostics

        nc = self.controller.horizon
        ref_c = ref[:nc + 1]
        out = self._compute(obs, ref_c)
        diags[getattr(self.controller, "name", "controller")] = out.diagnostics

        pe = out.predicted_eta
        if st.prefer_controller_prediction and pe is not None and len(pe) >= N + 1:
            pred = np.asarray(pe, dtype=float)[:N + 1]
            if not np.isfinite(pred).all():
                pred = ref
        else:
            pred = ref
        msg = Message(vessel_id=self.vessel_id, stamp=float(t), pose=eta.copy(),
                      predicted=np.array(pred[:, :2]), predicted_psi=np.array(pred[:, 2]), dt=ts,
                      position_sigma=shared_sigma)
        u = produced = np.asarray(out.u, dtype=float)
        if self._thrusters is not None and st.fault_accommodation:
            if self.params is None:
                diags["reallocation"] = Diagnostics(status="not accommodated: the agent has no design model")
            else:
                t1 = time.perf_counter()
                u, produced, resid = reallocate(self.params, u, self._thrusters)
                miss = float(np.hypot(resid[0], resid[1]))
                diags["reallocation"] = Diagnostics(
                    solve_time_s=time.perf_counter() - t1,
                    status=f"working {np.flatnonzero(self._thrusters.effectiveness > 0) + 1}: "
                           f"force missed {miss:.2f} N, moment missed {abs(resid[2]):.2f} N m")
        if self.navigation is not None:
            self.navigation.commanded(produced)
        return AgentOutput(u=u, message=msg, reference=ref_c, global_reference=gref[:nc + 1],
                           diagnostics=diags, estimate=estimate)
