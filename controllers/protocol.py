"""The small protocol between the runner (testbed/) and the agents (controllers/).

The runner never imports a particular controller: it builds agents through
``controllers.registry`` from names in the scenario and then only calls
``Agent.step(observation, messages, t)``. Everything crossing the boundary is one of the
plain data types below (numpy arrays, NED frame, SI units).
"""

from __future__ import annotations

import dataclasses
from typing import Protocol, runtime_checkable

import numpy as np


@dataclasses.dataclass(frozen=True)
class Observation:
    """What an agent is given about its own vessel at time t (NED)."""

    t: float
    """Time, s."""
    eta: np.ndarray
    """Pose [x, y, psi]: m, m, rad (NED, psi clockwise from north)."""
    nu: np.ndarray
    """Body velocity [u, v, r]: m/s, m/s, rad/s."""


@dataclasses.dataclass(frozen=True)
class Message:
    """What one agent shares with the others (guidance layer)."""

    vessel_id: str
    stamp: float
    """Time the message was created, s (sender's clock)."""
    pose: np.ndarray
    """Current pose [x, y, psi] (NED)."""
    predicted: np.ndarray
    """Predicted positions, shape (Np + 1, 2): [x, y] at stamp + i * dt, i = 0..Np."""
    predicted_psi: np.ndarray
    """Predicted headings, shape (Np + 1,), rad."""
    dt: float
    """Spacing of the predictions, s."""


@dataclasses.dataclass
class Diagnostics:
    """Per-component diagnostics of one call (a planner or a controller)."""

    solve_time_s: float = 0.0
    iterations: int = 0
    status: str = "ok"
    fallback: str | None = None
    """None when the nominal solution was used, else the name of the fallback taken."""
    failed: bool = False
    """True when the solver failed (the fallback, if any, was used instead)."""


@dataclasses.dataclass
class ControlOutput:
    """A low-level controller's answer."""

    u: np.ndarray
    """Thruster forces (4,), N, within the thruster limits."""
    diagnostics: Diagnostics
    predicted_eta: np.ndarray | None = None
    """Predicted poses over the controller's horizon, (N + 1, 3), if the controller has them."""


@dataclasses.dataclass
class AgentOutput:
    """What an agent returns to the runner each control period."""

    u: np.ndarray
    """Thruster forces (4,), N."""
    message: Message | None
    """Message to broadcast (None if the agent sends nothing this period)."""
    reference: np.ndarray
    """The reference eta_d over the horizon (N + 1, 3) the controller tracked (after the local planner)."""
    global_reference: np.ndarray
    """The global planner's reference p~ over the horizon (N + 1, 3), before the local planner."""
    diagnostics: dict[str, Diagnostics]
    """Per component: e.g. {"milp": ..., "nmpc": ...}."""


class ForcedFailure(RuntimeError):
    """Raised inside a controller's compute() while the testbed injects a solver failure
    (``inject_failure(True)``); the controller handles it like any solver failure."""


@runtime_checkable
class Controller(Protocol):
    """Low-level controller: tracks a reference trajectory eta_d(k+i), i = 0..N."""

    name: str
    horizon: int
    """Number of steps N of reference it wants (reference has N + 1 rows)."""
    ts: float
    """Sampling time, s."""

    def reset(self) -> None: ...

    def compute(self, obs: Observation, reference: np.ndarray) -> ControlOutput: ...

    # Optional: ``inject_failure(active: bool)``: while active, every solve fails and the
    # controller's documented fallback is used (fault scenarios). The runner calls it when
    # the controller has it.


@runtime_checkable
class AgentProtocol(Protocol):
    vessel_id: str

    def step(self, obs: Observation, messages: list[Message], t: float) -> AgentOutput: ...


class CommChannel(Protocol):
    """How messages travel between agents. The ideal one delivers everything at once."""

    def send(self, msg: Message, t: float) -> None: ...

    def receive(self, vessel_id: str, t: float) -> list[Message]:
        """Messages available to ``vessel_id`` at time t (never its own)."""
        ...
