"""One agent per vessel: guidance (leader or follower global planner) -> optional MILP local
planner -> low-level controller -> thrust, plus the outgoing message.

An agent holds only what it is given: its own observation, the messages it received
(``step(obs, messages, t)``), its route / formation settings and the static point masses.
It never reads another agent's objects.

Time grids. The guidance and the local planner run over ``plan_horizon`` steps of the
controller's ts (default: the controller's horizon, at least ``min_plan_horizon`` so a
horizon-1 controller such as PI still gets a useful local plan and shares useful
predictions); the controller receives the first ``controller.horizon + 1`` rows.

Other vessels' predictions are re-sampled onto this agent's grid t + i ts from each message's
stamp and dt (linear interpolation; before the first / after the last prediction the
message's first / last point is held, or extrapolated at constant velocity with
``others_extrapolation = "extrapolate"``). Messages older than ``max_message_age`` are ignored.

Outgoing message: pose = the observed pose; predicted positions = the controller's
``predicted_eta`` when it has one covering the plan horizon, otherwise the reference the agent
tracked (the local plan, or the global reference when the local planner is off), spacing ts.
"""

from __future__ import annotations

import dataclasses
import time

import numpy as np

from controllers.guidance._util import check_bool, check_choice, coerce_float, coerce_int
from controllers.guidance.local_planner import LocalPlanner
from controllers.protocol import AgentOutput, Controller, Diagnostics, Message, Observation


@dataclasses.dataclass(frozen=True)
class AgentSettings:
    """Settings of an agent (plumbing only; the components have their own settings)."""

    local_planner: bool = True
    """Run the MILP local planner (Table II "local planner on")."""
    min_plan_horizon: int = 10
    """Minimum guidance / local-planner horizon in steps, in [1, 200]."""
    plan_horizon: int | None = None
    """Guidance / local-planner horizon in steps (None: max(controller.horizon, min_plan_horizon))."""
    max_message_age: float = 5.0
    """Other vessels' messages older than this are ignored by the local planner, s (> 0)."""
    others_extrapolation: str = "extrapolate"
    """Beyond another vessel's predictions: "hold" the last point or "extrapolate" (const. velocity)."""
    prefer_controller_prediction: bool = True
    """Share the controller's predicted_eta when it covers the plan horizon (else the plan)."""

    def __post_init__(self) -> None:
        check_bool(self, "local_planner")
        coerce_int(self, "min_plan_horizon", 1, 200)
        if self.plan_horizon is not None:
            coerce_int(self, "plan_horizon", 1, 200)
        coerce_float(self, "max_message_age", 0.0, None, lo_open=True)
        check_choice(self, "others_extrapolation", ("hold", "extrapolate"))
        check_bool(self, "prefer_controller_prediction")


def resample_prediction(msg: Message, t: float, n: int, ts: float, extrapolate: bool) -> np.ndarray:
    """The message's predicted positions at t + i ts, i = 0..n: (n+1, 2)."""
    pred = np.asarray(msg.predicted, dtype=float).reshape(-1, 2)
    if len(pred) == 0:
        pred = np.asarray(msg.pose, dtype=float)[None, :2]
    tt = msg.stamp + msg.dt * np.arange(len(pred)) if len(pred) > 1 else np.array([msg.stamp])
    q = t + ts * np.arange(n + 1)
    out = np.column_stack([np.interp(q, tt, pred[:, 0]), np.interp(q, tt, pred[:, 1])])
    if extrapolate and len(pred) >= 2 and msg.dt > 0:
        vel = (pred[-1] - pred[-2]) / msg.dt
        late = q > tt[-1]
        out[late] = pred[-1] + (q[late] - tt[-1])[:, None] * vel
    return out


class Agent:
    """One vessel's guidance, local planner and controller (see the module docstring)."""

    def __init__(self, vessel_id: str, guidance, controller: Controller,
                 local_planner: LocalPlanner | None = None, static_points=None,
                 settings: AgentSettings | None = None) -> None:
        self.vessel_id = vessel_id
        self.guidance = guidance
        self.controller = controller
        self.settings = settings or AgentSettings()
        if local_planner is None and self.settings.local_planner:
            local_planner = LocalPlanner()
        self.local_planner = local_planner if self.settings.local_planner else None
        self.static_points = (np.zeros((0, 2)) if static_points is None
                              else np.asarray(static_points, dtype=float).reshape(-1, 2))
        self._latest: dict[str, Message] = {}

    @property
    def plan_horizon(self) -> int:
        st = self.settings
        if st.plan_horizon is not None:
            return max(st.plan_horizon, self.controller.horizon)
        return max(self.controller.horizon, st.min_plan_horizon)

    def reset(self) -> None:
        self._latest.clear()
        self.guidance.reset()
        if self.local_planner is not None:
            self.local_planner.reset()
        self.controller.reset()

    def step(self, obs: Observation, messages: list[Message], t: float) -> AgentOutput:
        st = self.settings
        ts = float(self.controller.ts)
        N = self.plan_horizon
        diags: dict[str, Diagnostics] = {}
        msgs = [m for m in messages if m.vessel_id != self.vessel_id]
        for m in msgs:
            old = self._latest.get(m.vessel_id)
            if old is None or m.stamp >= old.stamp:
                self._latest[m.vessel_id] = m
        eta = np.asarray(obs.eta, dtype=float)

        t0 = time.perf_counter()
        self.guidance.update(msgs)
        gref = self.guidance.reference(t, eta, N, ts)
        diags["guidance"] = Diagnostics(solve_time_s=time.perf_counter() - t0,
                                        status=getattr(self.guidance, "status", "ok"))

        ref = gref
        if self.local_planner is not None:
            others = [resample_prediction(m, t, N, ts, st.others_extrapolation == "extrapolate")
                      for m in self._latest.values() if t - m.stamp <= st.max_message_age]
            others = [o for o in others if np.all(np.isfinite(o))]
            plan = self.local_planner.plan(eta, gref, ts, others, self.static_points)
            ref = plan.eta_d
            diags["milp"] = plan.diagnostics

        nc = self.controller.horizon
        ref_c = ref[:nc + 1]
        out = self.controller.compute(obs, ref_c)
        diags[getattr(self.controller, "name", "controller")] = out.diagnostics

        pe = out.predicted_eta
        if st.prefer_controller_prediction and pe is not None and len(pe) >= N + 1:
            pred = np.asarray(pe, dtype=float)[:N + 1]
            if not np.all(np.isfinite(pred)):
                pred = ref
        else:
            pred = ref
        msg = Message(vessel_id=self.vessel_id, stamp=float(t), pose=eta.copy(),
                      predicted=np.array(pred[:, :2]), predicted_psi=np.array(pred[:, 2]), dt=ts)
        return AgentOutput(u=np.asarray(out.u, dtype=float), message=msg, reference=ref_c,
                           global_reference=gref[:nc + 1], diagnostics=diags)
