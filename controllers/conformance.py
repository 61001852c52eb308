"""Conformance battery for any controller spec: does it keep the Controller protocol?

``check_controller(spec, settings=None, params=None) -> Report``; the CLI
``testbed check-controller SPEC [--settings JSON] [--json FILE]`` calls it. Pure
controller side: numpy and the design model only (no MuJoCo, no testbed); the closed
loops run on ``controllers.fossen`` (RK4, ``substeps`` per ts with the thrust held over
ts, the plant's clip of the thrust to the design model's limits).

The checks (``controllers.protocol.Controller`` states the contract):

``constructs``
    the spec resolves and ``make_controller(spec, params, settings)`` builds it (the
    constructor contract ``cls(params, settings)``); it has ``name`` (str), ``horizon``
    (int >= 1) and ``ts`` (finite > 0), ``compute`` and ``reset``. A spec that does not
    resolve or settings that do not validate are not a failed check but an error
    (``ControllerSpecError`` / ``ValueError``): there is nothing to check.
``thrust_within_limits``
    every u of the tracking runs and of ``RANDOM_CALLS`` calls on random observations and
    references (seeded ``numpy.random.Generator``; half smooth lines from near the vessel,
    half arbitrary rows) is shape (4,), finite and within [thrust_min, thrust_max] of the
    design model to ``THRUST_TOL`` = 1e-9 N; figure: the worst excursion, N.
``reset_repeats``
    the circle run, ``reset()``, the circle run again: the thrust sequences agree to
    ``REPEAT_TOL`` = 1e-9 N (figure: the largest difference, N).
``nonfinite_observation`` / ``nonfinite_reference``
    NaN / +-inf in obs.eta, obs.nu (6 cases) resp. the reference (5 cases), each once from
    the freshly reset controller and once after 4 steps of tracking: no exception, a finite
    u within the limits and ``Diagnostics`` with ``failed=True`` or a ``fallback`` named;
    and the next valid call again gives a finite u without raising (its limits are
    ``thrust_within_limits``' job). Figure: failing cases (tolerance 0).
``forced_failure``
    a ``FaultInjectable`` controller: after 4 steps of tracking, ``inject_failure(True)``
    and 3 calls: each flagged (failed / fallback) with a finite u within limits; then
    ``inject_failure(False)`` and 3 calls: none flagged failed. Not applicable (not a
    failure) for a controller without ``inject_failure``.
``thruster_report``
    a controller with the optional ``thruster_status(status)`` (protocol.Controller): after
    4 steps of tracking it is told thruster 1 is dead; 3 calls each give a finite u within
    limits without raising; then ``reset()`` must forget the report: 3 calls from the warm
    state agree with those of the controller never told to ``REPEAT_TOL``. Not applicable
    for a controller without ``thruster_status`` (the agent re-allocates its thrust all
    the same, ``controllers.fault_tolerance``).
``tracks_line`` / ``tracks_circle``
    closed loop on the design model: a straight line at 0.5 m/s (heading 0.6 rad, 60 s)
    and a clockwise circle of radius 10 m at 0.4 m/s (starting heading 2.0 rad, so the
    heading crosses +-pi at 28.5 s; 80 s), reference rows at t + i ts, i = 0..horizon,
    headings along the tangent, wrapped to (-pi, pi]. Start 0.5 m to starboard of the
    reference, on its heading, at rest. After ``SETTLE_S`` = 20 s: position RMSE <=
    ``POS_RMSE_TOL`` = 0.5 m and heading RMSE <= ``PSI_RMSE_TOL`` = 0.15 rad.
``solve_time``
    median, p99 and max wall time of the ``compute`` calls of the three tracking runs, ms
    (reported, never a failure: timing is not a pass/fail criterion).

Measured (Table I design model, default settings, 2-core build machine, idle): position
RMSE line / circle, heading RMSE line / circle, battery wall time

    pi     0.020  / 0.021 m     0.047  / 0.0030 rad     2.1 s  (issue 14: rows 1-2, soft allocation)
    nmpc   3.6e-4 / 3.6e-4 m    2.5e-11 / 7.2e-5 rad    1.1 s
    flmpc  7.0e-4 / 2.8e-3 m    6.9e-4 / 9.7e-5 rad     3.4 s  (issue 14: soft allocation)
    lqr    3.2e-10 / 1.7e-4 m   8.6e-11 / 4.9e-7 rad    1.3 s  (examples/custom_controller)

(battery only; ``testbed check-controller`` adds ~1 s of imports). Median compute()
0.14 / 0.61 / 0.33 / 0.10 ms.

(PI's heading settles slowly, a lightly damped yaw mode: 0.29 rad at 3 s, 0.05 rad at
27 s.) Baselines: zero thrust 20.7 / 15.8 m (heading 0 / 2.1 rad); a P-only pose loop
without feed-forward, k = 1 / 1 s, lags about v / k: 0.60 / 0.48 m (fails); k = 2 / 1 s:
0.30 / 0.24 m (passes). So the tolerances sit 35x (position) and 4x (heading, PI on the
line) above the worst built-in and far below doing nothing. Thrust excursion beyond the
limits: 0 N for all four; reset repeats exactly (0 N) for pi, nmpc and lqr; flmpc
differs by 1.0e-5 N after reset() and fails ``reset_repeats``: OSQP (warm_starting=True)
keeps its own last iterate of the FL-MPC QP, which ``FLMPC.reset`` does not clear (zeroing
it, ``_qp.warm_start(x=0, y=0)``, made the repeat exact in a trial).
"""

from __future__ import annotations

import dataclasses
import math
import time
from pathlib import Path
from typing import Any, Callable, Mapping

import numpy as np

from controllers.fossen import FossenParams, rk4_step, wrap_angle
from controllers.protocol import Controller, FaultInjectable, Observation, ThrusterStatus

PARAMS = Path(__file__).resolve().parents[1] / "models" / "roboat" / "params.yaml"

THRUST_TOL = 1e-9
"""N: allowed excursion of a thrust beyond the design model's limits (rounding only)."""
REPEAT_TOL = 1e-9
"""N: allowed difference of two thrust sequences after reset()."""
SETTLE_S = 20.0
"""s: the tracking RMSEs are taken from this time on."""
POS_RMSE_TOL = 0.5
"""m: tracking position RMSE tolerance (line and circle)."""
PSI_RMSE_TOL = 0.15
"""rad: tracking heading RMSE tolerance (line and circle)."""
RANDOM_CALLS = 24
"""compute() calls on random observations and references (thrust_within_limits)."""
WARM_STEPS = 4
"""Tracking steps before the non-finite and forced-failure cases (a previous plan exists)."""

LINE_SPEED, LINE_HEADING, LINE_S = 0.5, 0.6, 60.0
CIRCLE_RADIUS, CIRCLE_SPEED, CIRCLE_HEADING, CIRCLE_S = 10.0, 0.4, 2.0, 80.0
START_OFFSET = 0.5
"""m to starboard of the reference at t = 0, at rest."""


# --- report ---------------------------------------------------------------------------------

@dataclasses.dataclass
class Check:
    """One named check: passed True / False, or None when not applicable or only reported."""

    name: str
    passed: bool | None
    figure: float | None = None
    """The measured figure (unit ``unit``), None if there is none."""
    tolerance: str = ""
    """The pass criterion, e.g. "<= 1e-09 N"."""
    unit: str = ""
    detail: str = ""
    status_text: str | None = None
    """Overrides the status column ("n/a", "info", "not run")."""

    @property
    def status(self) -> str:
        if self.status_text is not None:
            return self.status_text
        return "pass" if self.passed else "FAIL"

    def to_dict(self) -> dict:
        fig = self.figure
        if fig is not None and not math.isfinite(fig):
            fig = str(fig)
        return {"name": self.name, "status": self.status, "passed": self.passed, "figure": fig,
                "unit": self.unit, "tolerance": self.tolerance, "detail": self.detail}


@dataclasses.dataclass
class Report:
    """The battery's result for one spec."""

    spec: str
    checks: list[Check]
    solve_time: dict
    """{"median_ms", "p99_ms", "max_ms", "n"} of the compute() calls of the tracking runs."""
    controller: dict
    """{"name", "class", "horizon", "ts", "fault_injectable"} (what was built)."""
    wall_time_s: float = 0.0

    @property
    def passed(self) -> bool:
        return not self.failed_checks

    @property
    def failed_checks(self) -> list[str]:
        return [c.name for c in self.checks if c.passed is False]

    def check(self, name: str) -> Check:
        for c in self.checks:
            if c.name == name:
                return c
        raise KeyError(name)

    def table(self) -> str:
        c = self.controller
        head = (f"controller {self.spec}: name {c.get('name')!r}, class {c.get('class')}, "
                f"horizon {c.get('horizon')}, ts {c.get('ts')} s")
        rows = [("check", "result", "figure", "tolerance", "detail")]
        for ch in self.checks:
            fig = "-" if ch.figure is None else f"{ch.figure:.4g}{(' ' + ch.unit) if ch.unit else ''}"
            rows.append((ch.name, ch.status, fig, ch.tolerance or "-", ch.detail))
        w = [max(len(r[i]) for r in rows) for i in range(4)]
        lines = [head]
        for i, r in enumerate(rows):
            lines.append("  ".join(r[j].ljust(w[j]) for j in range(4)) + "  " + r[4])
            if i == 0:
                lines.append("  ".join("-" * w[j] for j in range(4)) + "  " + "-" * 6)
        verdict = "all checks pass" if self.passed else f"FAILED: {', '.join(self.failed_checks)}"
        lines.append(f"{verdict} ({self.wall_time_s:.1f} s)")
        return "\n".join(lines)

    def to_dict(self) -> dict:
        """Plain JSON types only (non-finite figures as strings)."""
        ctrl = {k: (v if isinstance(v, (str, bool, type(None))) else
                    int(v) if isinstance(v, (int, np.integer)) else
                    float(v) if isinstance(v, (float, np.floating)) else repr(v))
                for k, v in self.controller.items()}
        return {"spec": self.spec, "passed": self.passed, "failed_checks": self.failed_checks,
                "controller": ctrl, "solve_time": self.solve_time,
                "wall_time_s": self.wall_time_s, "checks": [c.to_dict() for c in self.checks]}


# --- references and the closed loop ---------------------------------------------------------

PathFn = Callable[[float], tuple[float, float, float]]


def line_path(t: float) -> tuple[float, float, float]:
    """Straight line at LINE_SPEED along heading LINE_HEADING from (12, -7)."""
    d = LINE_SPEED * t
    return 12.0 + d * math.cos(LINE_HEADING), -7.0 + d * math.sin(LINE_HEADING), LINE_HEADING


def circle_path(t: float) -> tuple[float, float, float]:
    """Clockwise circle (radius CIRCLE_RADIUS, speed CIRCLE_SPEED) from (-5, 20), heading
    CIRCLE_HEADING at t = 0."""
    psi = CIRCLE_HEADING + CIRCLE_SPEED / CIRCLE_RADIUS * t
    R = CIRCLE_RADIUS
    return (-5.0 + R * (math.sin(psi) - math.sin(CIRCLE_HEADING)),
            20.0 + R * (math.cos(CIRCLE_HEADING) - math.cos(psi)), psi)


def reference(path: PathFn, t: float, horizon: int, ts: float) -> np.ndarray:
    """Rows [x, y, psi] at t + i ts, i = 0..horizon, headings wrapped to (-pi, pi]."""
    rows = np.array([path(t + i * ts) for i in range(horizon + 1)], dtype=float)
    rows[:, 2] = wrap_angle(rows[:, 2])
    return rows


def _start(path: PathFn) -> np.ndarray:
    x, y, psi = path(0.0)
    return np.array([x - START_OFFSET * math.sin(psi), y + START_OFFSET * math.cos(psi),
                     wrap_angle(psi), 0.0, 0.0, 0.0])


def _substeps(ts: float) -> int:
    return max(2, int(math.ceil(ts / 0.1 - 1e-9)))


@dataclasses.dataclass
class _Call:
    u: np.ndarray | None
    """The thrust as a float array (None if compute raised or returned no usable u)."""
    flagged: bool
    """Diagnostics say failed or name a fallback."""
    failed: bool
    error: str | None
    seconds: float


def _call(ctrl, obs: Observation, ref: np.ndarray) -> _Call:
    t0 = time.perf_counter()
    try:
        out = ctrl.compute(obs, ref)
    except Exception as exc:
        return _Call(None, False, False, f"compute raised {type(exc).__name__}: {exc}",
                     time.perf_counter() - t0)
    dt = time.perf_counter() - t0
    try:
        u = np.asarray(out.u, dtype=float).copy()
    except Exception as exc:
        return _Call(None, False, False, f"compute returned {type(out).__name__} without a numeric u "
                                         f"({type(exc).__name__}: {exc})", dt)
    d = getattr(out, "diagnostics", None)
    failed = bool(getattr(d, "failed", False))
    flagged = failed or bool(getattr(d, "fallback", None))
    return _Call(u, flagged, failed, None, dt)


def _excursion(u: np.ndarray | None, p: FossenParams) -> float:
    """How far u lies outside the limits, N (inf for a non-finite or misshapen u)."""
    if u is None or u.shape != (4,) or not np.all(np.isfinite(u)):
        return math.inf
    return float(max(0.0, np.max(u - p.thrust_max), np.max(p.thrust_min - u)))


def _describe_u(u: np.ndarray | None) -> str:
    if u is None:
        return "no u"
    if u.shape != (4,):
        return f"u of shape {u.shape}"
    return "u = [" + ", ".join(f"{v:.4g}" for v in u) + "]"


@dataclasses.dataclass
class _Run:
    t: np.ndarray
    eta: np.ndarray
    eta_d: np.ndarray
    u: list
    seconds: list
    error: str | None
    """Why the run stopped early (an exception or an unusable thrust), None if it did not."""
    worst: float
    """Largest excursion beyond the thrust limits, N."""
    worst_at: str

    def rmse(self, t_from: float) -> tuple[float, float]:
        m = self.t >= t_from - 1e-9
        if not np.any(m):
            return math.inf, math.inf
        e = self.eta[m, :2] - self.eta_d[m, :2]
        pos = float(np.sqrt(np.mean(np.sum(e ** 2, axis=1))))
        psi = float(np.sqrt(np.mean(np.asarray(wrap_angle(self.eta[m, 2] - self.eta_d[m, 2])) ** 2)))
        return pos, psi


def _reset(ctrl) -> str | None:
    try:
        ctrl.reset()
    except Exception as exc:
        return f"reset() raised {type(exc).__name__}: {exc}"
    return None


def closed_loop(ctrl, params: FossenParams, path: PathFn, duration: float,
                x0: np.ndarray | None = None) -> _Run:
    """reset(), then the controller every ts on the design model for ``duration`` s."""
    ts, N = float(ctrl.ts), int(ctrl.horizon)
    steps = int(round(duration / ts))
    sub = _substeps(ts)
    x = (_start(path) if x0 is None else np.asarray(x0, dtype=float)).copy()
    T, E, ED, U, S = [], [], [], [], []
    err = _reset(ctrl)
    worst, worst_at = 0.0, ""
    for k in range(steps if err is None else 0):
        t = k * ts
        ref = reference(path, t, N, ts)
        c = _call(ctrl, Observation(t=t, eta=x[:3].copy(), nu=x[3:].copy()), ref)
        if c.error is not None:
            err = f"t = {t:g} s: {c.error}"
            break
        exc = _excursion(c.u, params)
        T.append(t), E.append(x[:3].copy()), ED.append(ref[0].copy()), U.append(c.u), S.append(c.seconds)
        if exc > worst:
            worst, worst_at = exc, f"t = {t:g} s: {_describe_u(c.u)}"
        if not math.isfinite(exc):
            err = f"t = {t:g} s: unusable thrust ({_describe_u(c.u)})"
            break
        x = rk4_step(x, np.clip(c.u, params.thrust_min, params.thrust_max), params, ts, substeps=sub)
        x[2] = wrap_angle(x[2])
        if not np.all(np.isfinite(x)) or np.max(np.abs(x[:2])) > 1e6:
            err = f"t = {t:g} s: the state diverged"
            break
    return _Run(np.array(T), np.array(E).reshape(-1, 3), np.array(ED).reshape(-1, 3), U, S, err,
                worst, worst_at)


def _warm(ctrl, params: FossenParams) -> tuple[np.ndarray, float, str | None]:
    """reset() and WARM_STEPS tracking steps on the line; (state, t, error)."""
    ts, N = float(ctrl.ts), int(ctrl.horizon)
    x = _start(line_path)
    err = _reset(ctrl)
    for k in range(WARM_STEPS if err is None else 0):
        t = k * ts
        c = _call(ctrl, Observation(t, x[:3].copy(), x[3:].copy()), reference(line_path, t, N, ts))
        if c.error is not None or not math.isfinite(_excursion(c.u, params)):
            return x, t, c.error or f"unusable thrust ({_describe_u(c.u)})"
        x = rk4_step(x, np.clip(c.u, params.thrust_min, params.thrust_max), params, ts,
                     substeps=_substeps(ts))
        x[2] = wrap_angle(x[2])
    return x, WARM_STEPS * ts, err


# --- the checks ------------------------------------------------------------------------------

def _random_calls(ctrl, params: FossenParams, rng: np.random.Generator, n: int):
    """(worst excursion, where, error) over n calls on random observations and references."""
    ts, N = float(ctrl.ts), int(ctrl.horizon)
    err = _reset(ctrl)
    if err:
        return math.inf, err, err
    worst, where = 0.0, ""
    for i in range(n):
        eta = np.array([rng.uniform(-100, 100), rng.uniform(-100, 100), rng.uniform(-math.pi, math.pi)])
        nu = np.array([rng.uniform(-1.0, 1.5), rng.uniform(-0.6, 0.6), rng.uniform(-0.6, 0.6)])
        if i % 2 == 0:      # a smooth line starting near the vessel, up to 1.5 m/s
            start = eta[:2] + rng.uniform(-10, 10, 2)
            hd, sp = rng.uniform(-math.pi, math.pi), rng.uniform(0.0, 1.5)
            k = np.arange(N + 1) * ts
            ref = np.column_stack([start[0] + sp * k * math.cos(hd), start[1] + sp * k * math.sin(hd),
                                   np.full(N + 1, wrap_angle(hd))])
        else:               # arbitrary rows within 30 m, arbitrary headings
            ref = np.column_stack([eta[0] + rng.uniform(-30, 30, N + 1), eta[1] + rng.uniform(-30, 30, N + 1),
                                   rng.uniform(-math.pi, math.pi, N + 1)])
        c = _call(ctrl, Observation(float(i) * ts, eta, nu), ref)
        if c.error is not None:
            return math.inf, f"random call {i}: {c.error}", c.error
        exc = _excursion(c.u, params)
        if exc > worst:
            worst, where = exc, f"random call {i}: {_describe_u(c.u)}"
    return worst, where, None


def _obs_cases():
    nan, inf = math.nan, math.inf
    return [("eta x = NaN", (0, nan)), ("eta psi = NaN", (2, nan)), ("eta y = +inf", (1, inf)),
            ("nu u = NaN", (3, nan)), ("nu r = -inf", (5, -inf)), ("eta and nu all NaN", (None, nan))]


def _ref_cases(n_rows: int):
    nan, inf = math.nan, math.inf

    def setter(rows, cols, val):
        def f(ref):
            ref = ref.copy()
            ref[rows, cols] = val
            return ref
        return f
    return [("reference row 0 x = NaN", setter(0, 0, nan)),
            ("reference last row y = NaN", setter(n_rows - 1, 1, nan)),
            ("reference psi column = +inf", setter(slice(None), 2, inf)),
            (f"reference row {n_rows // 2} = -inf", setter(n_rows // 2, slice(None), -inf)),
            ("reference all NaN", setter(slice(None), slice(None), nan))]


def _nonfinite(ctrl, params: FossenParams, kind: str) -> tuple[int, int, list[str]]:
    """(failing cases, cases, what failed) for kind 'observation' or 'reference'."""
    ts, N = float(ctrl.ts), int(ctrl.horizon)
    cases = _obs_cases() if kind == "observation" else _ref_cases(N + 1)
    bad: list[str] = []
    total = 0
    for warm in (False, True):
        for label, how in cases:
            total += 1
            when = "after tracking" if warm else "fresh"
            if warm:
                x, t, err = _warm(ctrl, params)
            else:
                x, t, err = _start(line_path), 0.0, _reset(ctrl)
            if err:
                bad.append(f"{label} ({when}): setup failed: {err}")
                continue
            ref = reference(line_path, t, N, ts)
            eta, nu = x[:3].copy(), x[3:].copy()
            if kind == "observation":
                idx, val = how
                if idx is None:
                    eta[:], nu[:] = val, val
                elif idx < 3:
                    eta[idx] = val
                else:
                    nu[idx - 3] = val
                c = _call(ctrl, Observation(t, eta, nu), ref)
            else:
                c = _call(ctrl, Observation(t, eta, nu), how(ref))
            if c.error is not None:
                bad.append(f"{label} ({when}): {c.error}")
                continue
            if _excursion(c.u, params) > THRUST_TOL:
                bad.append(f"{label} ({when}): {_describe_u(c.u)} not finite within limits")
                continue
            if not c.flagged:
                bad.append(f"{label} ({when}): Diagnostics neither failed=True nor a fallback named")
                continue
            c2 = _call(ctrl, Observation(t + ts, x[:3].copy(), x[3:].copy()),
                       reference(line_path, t + ts, N, ts))
            if c2.error is not None or not math.isfinite(_excursion(c2.u, params)):
                bad.append(f"{label} ({when}): the next valid call gave "
                           f"{c2.error or _describe_u(c2.u)}")
    return len(bad), total, bad


def _forced_failure(ctrl, params: FossenParams) -> Check:
    tol = "flagged while on, not after"
    if not isinstance(ctrl, FaultInjectable):
        return Check("forced_failure", None, None, tol, "", "no inject_failure(): not applicable", "n/a")
    ts, N = float(ctrl.ts), int(ctrl.horizon)
    x, t, err = _warm(ctrl, params)
    problems: list[str] = []
    if err:
        problems.append(f"setup failed: {err}")
    else:
        try:
            ctrl.inject_failure(True)
            for k in range(3):
                tk = t + k * ts
                c = _call(ctrl, Observation(tk, x[:3].copy(), x[3:].copy()), reference(line_path, tk, N, ts))
                if c.error is not None:
                    problems.append(f"while injected, call {k}: {c.error}")
                elif _excursion(c.u, params) > THRUST_TOL:
                    problems.append(f"while injected, call {k}: {_describe_u(c.u)} not finite within limits")
                elif not c.flagged:
                    problems.append(f"while injected, call {k}: not flagged (failed False, no fallback)")
            ctrl.inject_failure(False)
            for k in range(3, 6):
                tk = t + k * ts
                c = _call(ctrl, Observation(tk, x[:3].copy(), x[3:].copy()), reference(line_path, tk, N, ts))
                if c.error is not None:
                    problems.append(f"after inject_failure(False), call {k - 3}: {c.error}")
                elif _excursion(c.u, params) > THRUST_TOL:
                    problems.append(f"after inject_failure(False), call {k - 3}: {_describe_u(c.u)}")
                elif c.failed:
                    problems.append(f"after inject_failure(False), call {k - 3}: still failed=True")
        except Exception as exc:
            problems.append(f"inject_failure raised {type(exc).__name__}: {exc}")
        finally:
            try:
                ctrl.inject_failure(False)
            except Exception:
                pass
    return Check("forced_failure", not problems, float(len(problems)), "0 of 6 calls", "",
                 problems[0] if problems else "3 calls flagged with a finite fallback, 3 calls normal again")


def _thruster_report(ctrl, params: FossenParams) -> Check:
    tol = f"3 calls finite within limits; reset() forgets it to {REPEAT_TOL:g} N"
    tell = getattr(ctrl, "thruster_status", None)
    if tell is None:
        return Check("thruster_report", None, None, tol, "", "no thruster_status(): not applicable", "n/a")
    ts, N = float(ctrl.ts), int(ctrl.horizon)
    problems: list[str] = []

    def three(x, t) -> list:
        out = []
        for k in range(3):
            tk = t + k * ts
            c = _call(ctrl, Observation(tk, x[:3].copy(), x[3:].copy()), reference(line_path, tk, N, ts))
            if c.error is not None:
                problems.append(f"call {k}: {c.error}")
                return out
            if _excursion(c.u, params) > THRUST_TOL:
                problems.append(f"call {k}: {_describe_u(c.u)} not finite within limits")
                return out
            out.append(c.u)
        return out

    diff = 0.0
    try:
        x, t, err = _warm(ctrl, params)
        if err:
            problems.append(f"setup failed: {err}")
        else:
            fresh = three(x, t)
            x, t, err = _warm(ctrl, params)
            tell(ThrusterStatus(t, np.array([0.0, 1.0, 1.0, 1.0]), np.full(4, np.nan)))
            told = three(x, t)
            if len(told) == 3:
                x, t, err = _warm(ctrl, params)          # reset() inside: the report forgotten
                again = three(x, t)
                if len(again) == 3 == len(fresh):
                    diff = float(np.max(np.abs(np.asarray(again) - np.asarray(fresh))))
                    if diff > REPEAT_TOL:
                        problems.append(f"after reset() the thrust differs by {diff:.3g} N from a controller "
                                        "never told: reset() kept the report")
    except Exception as exc:
        problems.append(f"thruster_status raised {type(exc).__name__}: {exc}")
    return Check("thruster_report", not problems, diff, tol, "N",
                 problems[0] if problems else "3 calls with thruster 1 reported dead; reset() forgets it")


def _tracking_check(name: str, run: _Run, path_desc: str) -> Check:
    tol = f"pos <= {POS_RMSE_TOL:g} m, psi <= {PSI_RMSE_TOL:g} rad"
    if run.error is not None:
        return Check(name, False, math.inf, tol, "m", f"{path_desc}: stopped at {run.error}")
    pos, psi = run.rmse(SETTLE_S)
    ok = pos <= POS_RMSE_TOL and psi <= PSI_RMSE_TOL
    return Check(name, ok, pos, tol, "m",
                 f"{path_desc}; after {SETTLE_S:g} s: position RMSE {pos:.4g} m, heading RMSE {psi:.4g} rad")


def _stats(seconds: list) -> dict:
    v = np.asarray(seconds, dtype=float) * 1e3
    if v.size == 0:
        return {"median_ms": None, "p99_ms": None, "max_ms": None, "n": 0}
    return {"median_ms": float(np.median(v)), "p99_ms": float(np.percentile(v, 99)),
            "max_ms": float(np.max(v)), "n": int(v.size)}


_ALL = ("constructs", "thrust_within_limits", "reset_repeats", "nonfinite_observation",
        "nonfinite_reference", "forced_failure", "tracks_line", "tracks_circle", "solve_time")


def check_controller(spec: str, settings: Mapping[str, Any] | None = None,
                     params: FossenParams | None = None, seed: int = 0) -> Report:
    """Run the battery (module docstring) on a controller spec.

    Raises ``controllers.registry.ControllerSpecError`` for a spec that does not resolve
    and ``ValueError`` for settings that do not validate; every other problem is a failed
    check in the report (a controller's exception never escapes).
    """
    from controllers import registry

    t_start = time.perf_counter()
    params = params if params is not None else FossenParams.from_yaml(PARAMS)
    cls, scls = registry.lookup(spec)          # ControllerSpecError: nothing to check
    registry.make_settings(spec, settings)     # ValueError / TypeError: bad settings
    checks: list[Check] = []
    info: dict = {"class": f"{cls.__module__}.{cls.__qualname__}", "settings_class":
                  scls.__name__ if scls is not None else None}

    # constructs
    ctrl, problem = None, None
    try:
        ctrl = registry.make_controller(spec, params, settings)
    except Exception as exc:
        problem = f"make_controller raised {type(exc).__name__}: {exc}"
    if ctrl is not None:
        name, horizon, ts = (getattr(ctrl, a, None) for a in ("name", "horizon", "ts"))
        info.update(name=name, horizon=horizon, ts=ts, fault_injectable=isinstance(ctrl, FaultInjectable))
        if not isinstance(name, str):
            problem = f"name = {name!r}: must be a str"
        elif not (isinstance(horizon, (int, np.integer)) and not isinstance(horizon, bool) and horizon >= 1):
            problem = f"horizon = {horizon!r}: must be an integer >= 1"
        elif not (isinstance(ts, (int, float, np.floating)) and math.isfinite(ts) and ts > 0):
            problem = f"ts = {ts!r}: must be a finite number > 0 s"
        elif not isinstance(ctrl, Controller):
            problem = "does not satisfy controllers.protocol.Controller (compute, reset, name, horizon, ts)"
    if problem is not None:
        checks.append(Check("constructs", False, None, "builds; name, horizon >= 1, ts > 0", "", problem))
        checks += [Check(n, None, None, "", "", "not run: the controller was not built", "not run")
                   for n in _ALL[1:]]
        return Report(spec, checks, _stats([]), info, time.perf_counter() - t_start)
    checks.append(Check("constructs", True, None, "builds; name, horizon >= 1, ts > 0", "",
                        f"{info['class']}(params, {info['settings_class'] or 'dict'}); name {info['name']!r}, "
                        f"horizon {horizon}, ts {ts:g} s"))

    # closed loops (reset_repeats: the circle twice)
    line = closed_loop(ctrl, params, line_path, LINE_S)
    circ = closed_loop(ctrl, params, circle_path, CIRCLE_S)
    circ2 = closed_loop(ctrl, params, circle_path, CIRCLE_S)
    worst_r, where_r, err_r = _random_calls(ctrl, params, np.random.default_rng(seed), RANDOM_CALLS)

    # thrust_within_limits
    items = [(line.worst, line.worst_at, "line", line.error), (circ.worst, circ.worst_at, "circle", circ.error),
             (worst_r, where_r, "random", err_r)]
    worst = max(v for v, *_ in items)
    errs = [f"{lab}: {e}" for _, _, lab, e in items if e]
    n_u = len(line.u) + len(circ.u) + RANDOM_CALLS
    if errs:
        detail = errs[0]
    elif worst > THRUST_TOL:
        w = max(items, key=lambda it: it[0])
        detail = f"{w[2]} {w[1]}; limits [{params.thrust_min:g}, {params.thrust_max:g}] N"
    else:
        detail = (f"{n_u} thrusts (line, circle, {RANDOM_CALLS} random) finite within "
                  f"[{params.thrust_min:g}, {params.thrust_max:g}] N")
    checks.append(Check("thrust_within_limits", worst <= THRUST_TOL and not errs, worst,
                        f"<= {THRUST_TOL:g} N", "N", detail))

    # reset_repeats
    if circ.error or circ2.error:
        checks.append(Check("reset_repeats", False, math.inf, f"<= {REPEAT_TOL:g} N", "N",
                            f"circle run stopped: {circ.error or circ2.error}"))
    elif len(circ.u) != len(circ2.u):
        checks.append(Check("reset_repeats", False, math.inf, f"<= {REPEAT_TOL:g} N", "N",
                            f"runs of different length {len(circ.u)} / {len(circ2.u)}"))
    else:
        a, b = np.array(circ.u), np.array(circ2.u)
        diff = float(np.max(np.abs(a - b))) if a.size else 0.0
        k = int(np.argmax(np.max(np.abs(a - b), axis=1))) if a.size else 0
        checks.append(Check("reset_repeats", diff <= REPEAT_TOL, diff, f"<= {REPEAT_TOL:g} N", "N",
                            f"circle run, reset(), again: {len(a)} thrusts; largest difference "
                            f"{diff:.3g} N" + (f" at step {k}" if diff > REPEAT_TOL else "")))

    # non-finite inputs
    for kind in ("observation", "reference"):
        nbad, total, bad = _nonfinite(ctrl, params, kind)
        checks.append(Check(f"nonfinite_{kind}", nbad == 0, float(nbad), f"0 of {total} cases", "",
                            bad[0] if bad else f"{total} cases: no exception, finite u within limits, "
                                                "flagged failed/fallback, next call finite"))

    checks.append(_forced_failure(ctrl, params))
    checks.append(_thruster_report(ctrl, params))
    checks.append(_tracking_check("tracks_line", line, f"line {LINE_SPEED:g} m/s, {LINE_S:g} s"))
    checks.append(_tracking_check("tracks_circle", circ, f"circle r {CIRCLE_RADIUS:g} m at "
                                                          f"{CIRCLE_SPEED:g} m/s, {CIRCLE_S:g} s"))
    st = _stats(line.seconds + circ.seconds + circ2.seconds)
    detail = (f"p99 {st['p99_ms']:.3g} ms, max {st['max_ms']:.3g} ms over {st['n']} calls (reported only)"
              if st["n"] else "no calls")
    checks.append(Check("solve_time", None, st["median_ms"], "none (reported)", "ms", detail, "info"))
    _reset(ctrl)
    return Report(spec, checks, st, info, time.perf_counter() - t_start)
