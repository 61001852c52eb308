"""Open-loop replay of a thrust sequence on the plant (``testbed replay``).

Input CSV: header ``t,u1,u2,u3,u4`` (s; N per thruster). Each row holds from its t to
the next row's t, the last row to the end. The plant lands exactly on every change of
thrust (a shorter physics step when a change falls inside one), so the result does not
depend on how the change times align with the physics step.

Output CSV: header ``t,x,y,psi,u,v,r`` (NED, psi unwrapped), one row per output interval
from t = 0; with ``--with-thrust`` also ``u1..u4`` (the thrust acting from the row's t to the
next row's: the input of ``testbed identify``). An output name ending in ``.mcap`` writes
an MCAP run log instead (``/roboat/state``, ``/roboat/thrust`` as ``testbed run`` logs them).
"""

from __future__ import annotations

import math
import os
import tempfile
from pathlib import Path

import numpy as np

from testbed.errors import TestbedError
from testbed.logs.csv_io import check_increasing, parse_numbers, read_rows, write_csv_atomic

THRUST_COLUMNS = ("t", "u1", "u2", "u3", "u4")
STATE_COLUMNS = ("t", "x", "y", "psi", "u", "v", "r")
PLANTS = ("nominal", "field")
MAX_ROWS = 10_000_000
"""More output rows than this (e.g. --duration 1e9) is a flag mistake, not a replay."""


class InputError(TestbedError):
    """Bad user input; the message names the file, row and column."""


def read_thrust_csv(path: str | Path) -> tuple[np.ndarray, np.ndarray]:
    """(times (K,), thrust (K, 4)) from a thrust CSV, strictly validated."""
    path = Path(path)
    header, rows = read_rows(path, ",".join(THRUST_COLUMNS), InputError)
    missing = [c for c in THRUST_COLUMNS if c not in header]
    if missing:
        raise InputError(f"{path}: row 1 (header): missing column(s) {','.join(missing)}; "
                         f"expected {','.join(THRUST_COLUMNS)}")
    extra = [c for c in header if c not in THRUST_COLUMNS]
    if extra:
        raise InputError(f"{path}: row 1 (header): unknown column(s) {','.join(extra)}; "
                         f"expected {','.join(THRUST_COLUMNS)}")
    if not rows:
        raise InputError(f"{path}: no data rows after the header")
    data = parse_numbers(path, header, rows, THRUST_COLUMNS, InputError)
    check_increasing(path, data[:, 0], InputError)
    if data[0, 0] > 0:
        raise InputError(f"{path}: row 2, column t: first time {data[0, 0]} must be <= 0 "
                         "(the thrust at t = 0 must be given)")
    return data[:, 0], data[:, 1:]


FIELD_EFFECTS = ("current", "wind", "thrusters")
"""Components of the field preset that act on an open-water replay (testbed/world/environment.py
FIELD_PRESET; the preset's sensors do not change the true state a replay writes)."""


def replay_scenario(duration: float, plant: str = "nominal", initial=(0.0, 0.0, 0.0, 0.0, 0.0, 0.0),
                    timestep: float | None = None, seed: int = 0, effects=None, vessel: str = "roboat"):
    """The open-water scenario of a replay: one vessel, the nominal plant or the field
    preset's ``effects`` (default all of FIELD_EFFECTS), no sensors or comm (they do not
    change the true state a replay writes). A real, validated Scenario."""
    from pydantic import ValidationError

    from testbed.scenario.schema import Scenario, describe_validation_error
    from testbed.world.environment import FIELD_PRESET

    if plant == "field":
        effects = FIELD_EFFECTS if effects is None else tuple(effects)
        bad = [e for e in effects if e not in FIELD_EFFECTS]
        if bad:
            raise InputError(f"--field-effects: unknown effect(s) {','.join(bad)}; allowed {','.join(FIELD_EFFECTS)}")
        plant_spec = {k: (FIELD_PRESET[k] if k in effects else False) for k in FIELD_EFFECTS}
    elif effects is not None:
        raise InputError("--field-effects needs --plant field")
    else:
        plant_spec = {}
    dt = 0.004 if timestep is None else float(timestep)
    x, y, psi, u, v, r = (float(q) for q in initial)
    spec = {
        "name": "replay", "description": "open-loop replay of a thrust log",
        "map": {"name": "open_water"},
        "route": {"waypoints": [[x, y], [x + 1.0, y]], "speed": 0.1},   # unused: no agent steps
        "vessels": [{"name": vessel, "role": "leader", "controller": {"name": "pi"}, "local_planner": False,
                     "initial": {"x": x, "y": y, "psi": psi, "u": u, "v": v, "r": r}}],
        "timing": {"physics_dt": dt, "control_period": dt, "duration": duration},
        "plant": plant_spec, "seed": int(seed),
        "outputs": {"mcap": False, "plots": False},
    }
    try:
        return Scenario.model_validate(spec)
    except ValidationError as exc:       # a flag out of range (--physics-dt, --seed, --initial, ...)
        raise InputError(f"replay: {describe_validation_error(exc)}") from None


def replay(times: np.ndarray, thrust: np.ndarray, duration: float, dt_out: float = 0.1,
           plant: str = "nominal", initial=(0.0, 0.0, 0.0, 0.0, 0.0, 0.0),
           timestep: float | None = None, seed: int = 0, effects=None, return_thrust: bool = False):
    """Rows [t, x, y, psi, u, v, r] at every output interval from 0 to duration.

    ``effects``: with ``plant="field"``, the field-preset components to switch on (default
    all; see FIELD_EFFECTS). ``return_thrust``: also return (rows, thrust) with thrust[k] the
    command in effect from output time t_k on (after a change at t_k). The plant is stepped
    by the closed loop's own physics (``Simulation.advance_open_loop``), no agent acts."""
    from testbed.sim.simulation import Simulation

    if plant not in PLANTS:
        raise InputError(f"--plant {plant!r}: allowed values {', '.join(PLANTS)}")
    if not (duration > 0 and math.isfinite(duration)):
        raise InputError(f"--duration {duration}: must be a finite number > 0 s")
    if not (dt_out > 0 and math.isfinite(dt_out)):
        raise InputError(f"--dt {dt_out}: must be a finite number > 0 s")
    if duration / dt_out > MAX_ROWS:
        raise InputError(f"--duration {duration} / --dt {dt_out}: {duration / dt_out:.3g} output rows; at most "
                         f"{MAX_ROWS}")
    initial = np.asarray(initial, dtype=float)
    if initial.shape != (6,) or not np.all(np.isfinite(initial)):
        raise InputError(f"--initial: expected 6 finite numbers x,y,psi,u,v,r, got {initial}")
    sim = Simulation(replay_scenario(duration, plant, initial, timestep, seed, effects))
    sim.reset()
    n_out = int(math.floor(duration / dt_out + 1e-9)) + 1
    t_out = np.arange(n_out) * dt_out
    changes = times[times > 0]
    events = sorted(set(np.round(np.concatenate([t_out, changes[changes < duration]]), 12)))
    out = np.empty((n_out, 7))
    u_out = np.empty((n_out, thrust.shape[1]))
    k_out = 0
    seg = np.searchsorted(times, 0.0, side="right") - 1
    for t_ev in events:
        if t_ev > sim.time:
            sim.advance_open_loop(t_ev - sim.time)
        while seg + 1 < len(times) and times[seg + 1] <= t_ev + 1e-12:
            seg += 1
        sim.set_thrust("roboat", thrust[seg])
        if k_out < n_out and abs(t_ev - t_out[k_out]) < 1e-9:
            eta, nu = sim.vessel_state("roboat")
            out[k_out] = (t_out[k_out], *eta, *nu)
            u_out[k_out] = thrust[seg]
            k_out += 1
    return (out, u_out) if return_thrust else out


def write_state_csv(rows: np.ndarray, path: str | Path, thrust: np.ndarray | None = None) -> None:
    """Write atomically (``write_csv_atomic``).

    ``thrust`` (K, 4): also write columns u1..u4, the thrust acting from each row's t to the
    next (the input format of ``testbed identify``)."""
    header = STATE_COLUMNS + (() if thrust is None else ("u1", "u2", "u3", "u4"))
    write_csv_atomic(path, header, (
        [f"{r[0]:.6f}"] + [repr(float(v)) for v in r[1:]]
        + ([] if thrust is None else [repr(float(v)) for v in thrust[k]])
        for k, r in enumerate(rows)))


def write_state_mcap(rows: np.ndarray, thrust: np.ndarray, path: str | Path, metadata: dict | None = None,
                     vessel: str = "roboat") -> None:
    """A replay as an MCAP run log (``/<vessel>/state``, ``/<vessel>/thrust``), written to a
    temporary name and renamed into place. Thrust convention as the runner's log: the
    value at t_k is the command that acted over (t_{k-1}, t_k] (zero at t = 0)."""
    from testbed.logs.run_log import RunLog

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".mcap", dir=path.parent)
    os.close(fd)
    try:
        meta = {"source": "testbed replay", **{k: str(v) for k, v in (metadata or {}).items()}}
        with RunLog(tmp, metadata=meta) as log:
            for k, r in enumerate(rows):
                u = np.zeros(thrust.shape[1]) if k == 0 else thrust[k - 1]
                log.log_step(float(r[0]), {vessel: {"eta": r[1:4], "nu": r[4:7], "u": u}})
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
