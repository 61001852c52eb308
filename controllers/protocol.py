"""The small protocol between the runner (testbed/) and the agents (controllers/).

The runner never imports a particular controller: it builds agents through
``controllers.registry`` from names in the scenario and then only calls
``Agent.step(observation, messages, t)``. Everything crossing the boundary is one of the
plain data types below (numpy arrays, NED frame, SI units).
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any, Literal, Mapping, Protocol, runtime_checkable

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


MeasurementKind = Literal["gnss", "heading", "gyro"]
_KINDS = ("gnss", "heading", "gyro")


@dataclasses.dataclass(frozen=True)
class Measurement:
    """One sensor reading, as produced by ``testbed.world.sensors`` and consumed by an
    agent's navigation filter (``controllers.navigation.EKF.step``)."""

    kind: MeasurementKind
    """"gnss" (value [x, y], m, NED), "heading" (value [psi], rad) or "gyro" (value [r], rad/s)."""
    stamp: float
    """Time of validity, s: the instant of the true state the reading describes."""
    value: np.ndarray
    """The reading, shape (2,) for gnss, (1,) for heading and gyro."""
    R: np.ndarray | None = None
    """Noise covariance the sensor reports for this reading (None: the filter's default)."""
    sensor: str = ""
    """Name of the producing sensor (for logs)."""

    def __post_init__(self) -> None:
        if self.kind not in _KINDS:
            raise ValueError(f"Measurement.kind = {self.kind!r}: must be one of {_KINDS}")
        if not math.isfinite(self.stamp):
            raise ValueError(f"Measurement.stamp = {self.stamp!r}: must be finite")
        object.__setattr__(self, "value", np.atleast_1d(np.asarray(self.value, dtype=float)))
        n = 2 if self.kind == "gnss" else 1
        if self.value.shape != (n,):
            raise ValueError(f"Measurement.value: shape {self.value.shape}, expected ({n},) for {self.kind}")


@dataclasses.dataclass(frozen=True)
class Measurements:
    """What an agent whose vessel has sensors is given at time t instead of an
    :class:`Observation`: the readings that arrived since its previous control instant,
    as (arrival time, readings of that sampling instant) batches in time order. The agent's
    navigation filter turns them into an Observation; the true state never crosses."""

    t: float
    """Time, s."""
    batches: tuple[tuple[float, tuple[Measurement, ...]], ...]
    """((arrival time s, (Measurement, ...)), ...), time-ordered."""


@dataclasses.dataclass(frozen=True)
class Estimate:
    """An agent's navigation estimate at a control instant (for logs and events)."""

    eta: np.ndarray
    """Estimated pose [x, y, psi] (NED)."""
    nu: np.ndarray
    """Estimated body velocity [u, v, r]."""
    position_sigma: float
    """sqrt(trace of the position covariance), m."""
    own_margin: float = 0.0
    """The extra distance the local planner kept from static points for this vessel's own
    position uncertainty, m (``controllers.agent``, "Uncertainty margin")."""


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
    position_sigma: float = 0.0
    """The sender's position uncertainty, sqrt(trace of its estimate's position covariance),
    m (>= 0; 0: the pose is exact, e.g. without sensors). Receivers keep a margin from it
    (``controllers.agent``, "Uncertainty margin")."""


def resample_prediction(msg: Message, t: float, n: int, ts: float, extrapolate: bool) -> np.ndarray:
    """A message's predicted positions at t + i ts, i = 0..n: (n+1, 2). Linear interpolation
    on stamp + j dt, the first point held before it; after the last point held, or
    extrapolated at the last segment's velocity when ``extrapolate`` (compiled:
    ``controllers.protocol_kernels.resample``)."""
    from controllers import protocol_kernels     # numba: imported when first needed, not with the types

    pred = np.array(msg.predicted, dtype=float).reshape(-1, 2)     # a contiguous copy
    if len(pred) == 0:
        pred = np.array(msg.pose, dtype=float)[:2].reshape(1, 2)
    return protocol_kernels.resample(pred, float(msg.stamp), float(msg.dt), float(t), int(n), float(ts),
                                     bool(extrapolate))


@dataclasses.dataclass(frozen=True)
class ThrusterStatus:
    """What a vessel's agent is told about its thrusters (a motor driver's fault flag and
    RPM feedback on a real vessel; the plant's scheduled fault, reported after the
    scenario's ``report_delay``, in the testbed). Used by ``controllers.fault_tolerance``."""

    t: float
    """Time of the report, s."""
    effectiveness: np.ndarray
    """Per thruster (4,), eq. (32) order: 1 working, 0 dead or stuck, else the thrust gain, -."""
    held: np.ndarray
    """Per thruster (4,): the force a stuck thruster holds, N; NaN where not stuck."""

    def __post_init__(self) -> None:
        e = np.asarray(self.effectiveness, dtype=float).reshape(-1)
        h = np.asarray(self.held, dtype=float).reshape(-1)
        if e.shape != (4,) or not np.isfinite(e).all() or np.any(e < 0):
            raise ValueError(f"ThrusterStatus.effectiveness = {self.effectiveness!r}: 4 finite numbers >= 0")
        if h.shape != (4,) or np.any(np.isinf(h)):
            raise ValueError(f"ThrusterStatus.held = {self.held!r}: 4 numbers, NaN where not stuck")
        object.__setattr__(self, "effectiveness", e)
        object.__setattr__(self, "held", h)

    def produced(self, u: np.ndarray) -> np.ndarray:
        """The force each thruster produces for the command u (4,) N: e o u + held."""
        return self.effectiveness * np.asarray(u, dtype=float) + np.nan_to_num(self.held, nan=0.0)

    @classmethod
    def working(cls, t: float = 0.0) -> "ThrusterStatus":
        """All four thrusters working."""
        return cls(t, np.ones(4), np.full(4, np.nan))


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
    estimate: Estimate | None = None
    """The agent's navigation estimate when it runs a filter (sensors on), else None."""


class ForcedFailure(RuntimeError):
    """Raised inside a controller's compute() while the testbed injects a solver failure
    (``inject_failure(True)``); the controller handles it like any solver failure."""


@runtime_checkable
class Controller(Protocol):
    """Low-level controller: tracks a reference trajectory eta_d(k+i), i = 0..N.

    Constructor contract (how the registry builds one, for built-in and outside
    controllers alike): ``cls(params, settings)`` where ``params`` is the vessel's design
    model (``controllers.fossen.FossenParams``: Table I values, thrust limits, geometry;
    whatever the scenario's design_model / design_params make of them) and ``settings`` is

    * an instance of ``cls.Settings`` when the class names a settings dataclass there (the
      scenario's mapping is validated into it: unknown fields are refused), else
    * the scenario's plain mapping (a dict, possibly empty).

    ``compute`` gets an :class:`Observation` (NED, SI) and the reference (N + 1, 3) rows
    [x, y, psi] at t + i * ts, and returns thrust (4,) N within the design model's limits
    (the plant clips to its own). On a non-finite observation or reference, or a failing
    solver, it returns a finite fallback (for example zero thrust or its previous
    solution) with ``Diagnostics(failed=True, fallback=...)`` rather than raising.
    ``reset()`` returns it to its freshly built state, so that a repeat is identical.

    Optional: ``thruster_status(status: ThrusterStatus)``, called by the agent when the
    vessel is told a thruster failed (or was repaired). The controller keeps returning
    thrust for the design model's map of four working thrusters (the agent re-allocates
    it onto the working ones, ``controllers.fault_tolerance``) but may plan within what
    they produce (FL-MPC and PI shrink their wrench box). ``reset()`` forgets the report.
    A controller without the method is re-allocated all the same.
    ``testbed check-controller`` checks all of this.
    """

    name: str
    """Name used for its diagnostics (e.g. "nmpc")."""
    horizon: int
    """Number of steps N of reference it wants (reference has N + 1 rows)."""
    ts: float
    """Sampling time, s."""

    def reset(self) -> None: ...

    def compute(self, obs: Observation, reference: np.ndarray) -> ControlOutput: ...


@runtime_checkable
class FaultInjectable(Protocol):
    """Optional: a controller that can be made to fail on purpose (fault scenarios,
    ``plant.solver_faults``). While ``inject_failure(True)`` holds, every solve fails (it may
    raise :class:`ForcedFailure` inside ``compute`` and handle it) and the controller's
    documented fallback is used. The testbed calls it at every control instant for the
    controllers that have it, and only for those."""

    def inject_failure(self, active: bool) -> None: ...


@runtime_checkable
class AgentProtocol(Protocol):
    """What the testbed drives per vessel. ``obs`` is an :class:`Observation` (true state,
    no sensors) or :class:`Measurements` (sensors on: the agent estimates its own state)."""

    vessel_id: str

    def step(self, obs: "Observation | Measurements", messages: list[Message], t: float) -> AgentOutput: ...


class CommChannel(Protocol):
    """How messages travel between agents. The ideal one delivers everything at once."""

    def send(self, msg: Message, t: float) -> None: ...

    def receive(self, vessel_id: str, t: float) -> list[Message]:
        """Messages available to ``vessel_id`` at time t (never its own)."""
        ...
