"""The high-fidelity plant's environment for one run: disturbances, thruster faults,
sensors with navigation filters, and the communication channel.

Built from a scenario's ``plant`` section (:func:`build_environment`); the simulation
(testbed/sim/simulation.py) calls :meth:`Environment.physics_step` before a physics step
when :attr:`Environment.next_due` has come, and takes each vessel's sensor readings at
control instants (:meth:`take_readings`). The world only samples the sensors: the
navigation filter belongs to the agent (controllers/navigation.py), which gets the
readings and never the true state or the true thrust. Every component is off unless the
scenario (or the ``field`` preset) turns it on, and with everything off the run is the
nominal plant bit for bit (no random draws, no applied force, the ideal channel, true
states).

All noise sources get their own child of the run's one ``numpy.random.Generator``
(``Generator.spawn``), in a fixed order, so a scenario and a seed give one result.

Update periods (documented per component in testbed/disturbances): wrenches and currents
are re-evaluated every ``disturbance_period`` (default 0.1 s; 0.05 s with waves) and held in between; in
world coordinates, so a hull turning within a period keeps the force direction of the
period's start. Sensors are sampled every ``sensor_period`` (0.1 s: GNSS, compass and,
in the field preset, the gyro at 10 Hz; the agent's EKF processes each sample at its time).
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import numpy as np

from controllers.comm import IdealChannel
from testbed.world.disturbances import (BankEffect, BankSettings, CanalCurrentProfile, CanalCurrentSettings,
                                  UniformCurrent, WakeEvent, Waves, WaveSettings, Wind, WindSettings)
from testbed.world.sensors import CompassSettings, GNSSSettings, GyroSettings, SensorSuite


def _make(cls, settings: dict | None, where: str, **extra):
    try:
        names = {f.name for f in dataclasses.fields(cls)}
        unknown = sorted(set(settings or {}) - names)
        if unknown:
            raise ValueError(f"unknown field(s) {unknown}; allowed: {sorted(names)}")
        kw = {k: (tuple(v) if isinstance(v, list) else v) for k, v in (settings or {}).items()}
        kw.update(extra)
        return cls(**kw)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{where}: {exc}") from None


@dataclasses.dataclass
class Environment:
    names: list[str]
    current: Any = None
    wind: Any = None
    waves: Any = None
    bank: Any = None
    faults: list = dataclasses.field(default_factory=list)      # [(t, vessel, thruster, kind, gain)], scheduled by the simulation
    fault_reports: list = dataclasses.field(default_factory=list)  # [(t, vessel, thruster, kind, gain)]: when the agent is told
    sensors: dict = dataclasses.field(default_factory=dict)     # vessel -> SensorSuite
    channel: Any = None
    disturbance_period: float = 0.1
    sensor_period: float = 0.1
    solver_faults: list = dataclasses.field(default_factory=list)  # [(t0, t1, vessel)]
    gnss_dropouts: list = dataclasses.field(default_factory=list)  # [(t0, t1)] for the log
    _next_dist: float = 0.0
    _next_sens: float = 0.0
    _readings: dict = dataclasses.field(default_factory=dict)   # vessel -> readings not yet taken

    @property
    def any_disturbance(self) -> bool:
        return any(x is not None for x in (self.current, self.wind, self.waves, self.bank))

    def start(self, plant) -> None:
        self._readings = {n: [] for n in self.sensors}
        self.physics_step(plant, force=True)

    def has_sensors(self, name: str) -> bool:
        return name in self.sensors

    def take_readings(self, name: str) -> list:
        """The vessel's sensor readings sampled since the last call: [(sample time s,
        (Measurement, ...)), ...], time-ordered."""
        out = self._readings.get(name, [])
        self._readings[name] = []
        return out

    @property
    def next_due(self) -> float:
        """Simulated time of the next thing to do; the simulation skips physics_step before it."""
        due = math.inf
        if self.any_disturbance:
            due = min(due, self._next_dist)
        if self.sensors:
            due = min(due, self._next_sens)
        return due

    def physics_step(self, plant, force: bool = False) -> None:
        """Called before a physics step when ``next_due`` has come (and once at the start)."""
        t = plant.time
        if self.any_disturbance and (force or t >= self._next_dist - 1e-9):
            self._next_dist = t + self.disturbance_period
            for n in self.names:
                eta, nu = plant.vessel_state(n)
                vc = np.zeros(2)
                if self.current is not None:
                    vc = np.asarray(self.current.velocity(eta[:2], t), dtype=float)
                    plant.set_current(n, vc)
                tau = np.zeros(3)
                if self.wind is not None:
                    tau += self.wind.wrench(eta, nu, t)
                if self.waves is not None:
                    tau += self.waves.wrench(eta, nu, t)
                if self.bank is not None:
                    c, s = math.cos(eta[2]), math.sin(eta[2])
                    nu_r = nu - np.array([c * vc[0] + s * vc[1], -s * vc[0] + c * vc[1], 0.0])
                    tau += self.bank.wrench(eta, nu_r, t)
                plant.set_disturbance(n, tau)
        if self.sensors and (force or t >= self._next_sens - 1e-9):
            self._next_sens = t + self.sensor_period
            for n, suite in self.sensors.items():
                eta, nu = plant.vessel_state(n)
                batch = tuple(suite.sample(t, eta, nu))
                if batch:
                    self._readings[n].append((t, batch))

    def solver_fault_active(self, name: str, t: float) -> bool:
        return any(v == name and t0 - 1e-9 <= t < t1 - 1e-9 for t0, t1, v in self.solver_faults)


FIELD_INTEGRITY: dict[str, Any] = {
    # The agents' integrity filter on the field plant (controllers.navigation.Navigator,
    # README "Navigation integrity"): a second EKF whose stated covariance holds there, so
    # that the local planner's uncertainty margin is honest. Its thruster lag is the
    # thrusters' data sheet (testbed.plant.thrusters.ThrusterSettings defaults: T200-class
    # spin-up 0.15 s, slew 100 N/s); the reverse-thrust loss and the deadband stay
    # unmodelled. Its acceleration noise densities (m/s^2/sqrt(Hz), m/s^2/sqrt(Hz),
    # rad/s^2/sqrt(Hz)) cover what is left (wind gusts, those thrust errors), set by the
    # position NEES (2 when consistent) in the 10 s dropout of fault_gnss_dropout, seeds 0-6:
    # 1.2 (0.1: 4.7); held-out seeds 7-12: 1.3; with GNSS 1.0 (conservative). The control
    # filter (plant.sensors.ekf, the EKFSettings defaults: no lag, 0.03) gave 110-370 in the
    # dropout and 54 with GNSS.
    "accel_noise": [0.2, 0.2, 0.33],
    "thrust_time_constant": 0.15,
    "thrust_rate_limit": 100.0,
}

FIELD_PRESET: dict[str, Any] = {
    # The E tests' conditions (field experiments on the Marineterrein, ECC 2021): a moderate
    # breeze with Harris gusts, a weak flushing current, RTK-GNSS + compass + gyro through
    # an EKF, thrusters with lag. No waves by default (sheltered basin).
    "current": {"kind": "uniform", "speed": 0.05, "direction": 0.5},   # m/s, rad (toward)
    "wind": {"mean_speed": 4.0},                                      # m/s, SW, gusts on
    "thrusters": {},                                                   # ThrusterSettings defaults
    "sensors": {"gnss": "rtk", "gyro": {"rate_hz": 10.0}, "integrity": FIELD_INTEGRITY},
}


def resolve_plant_spec(spec) -> dict[str, Any]:
    """The effective component settings: the preset's, overridden by explicit fields.
    ``False`` switches a preset component off."""
    eff: dict[str, Any] = dict(FIELD_PRESET) if spec.fidelity == "field" else {}
    for key in ("current", "wind", "waves", "bank", "thrusters", "sensors", "comm"):
        val = getattr(spec, key)
        if val is False:
            eff.pop(key, None)
        elif val is not None:
            base = eff.get(key) if isinstance(eff.get(key), dict) else {}
            val = val if isinstance(val, dict) else {}
            # sub-mappings (sensors.ekf, sensors.gyro, ...) merge too: a field given keeps the rest
            eff[key] = {**base, **{k: ({**base[k], **v} if isinstance(v, dict) and isinstance(base.get(k), dict)
                                       else v) for k, v in val.items()}}
    return eff


def build_environment(sc, cmap, rng: np.random.Generator) -> tuple[Environment, Any, Any, dict]:
    """(environment, ThrusterSettings or None, quadratic damping flag, navigation) for a
    scenario; navigation maps each vessel with sensors to {"settings": its agent's control
    EKF settings, "integrity": its integrity EKF's settings or None} (plain mappings of
    ``controllers.navigation.EKFSettings`` fields)."""
    from controllers.registry import make_navigation_settings
    from testbed.world.comm_faults import ChannelSettings, FaultyChannel, LinkSettings
    from testbed.plant.thrusters import ThrusterSettings

    spec = sc.plant
    eff = resolve_plant_spec(spec)
    names = [v.name for v in sc.vessels]
    env = Environment(names=names, disturbance_period=spec.disturbance_period)
    nav: dict[str, dict] = {}
    streams = iter(rng.spawn(8))
    r_current, r_wind, r_waves, r_sensors, r_comm = (next(streams) for _ in range(5))
    if "current" in eff:
        c = dict(eff["current"])
        kind = c.pop("kind", "uniform")
        if kind == "uniform":
            env.current = _make(UniformCurrent, c, "plant.current")
        elif kind == "canal":
            env.current = CanalCurrentProfile(_make(CanalCurrentSettings, c, "plant.current"), r_current)
        else:
            raise ValueError(f"plant.current.kind = {kind!r}: allowed uniform, canal")
    if "wind" in eff:
        env.wind = Wind(_make(WindSettings, eff["wind"], "plant.wind"), r_wind)
    if "waves" in eff:
        w = dict(eff["waves"])
        wakes = tuple(_make(WakeEvent, x, f"plant.waves.wakes.{i}") for i, x in enumerate(w.pop("wakes", [])))
        env.waves = Waves(_make(WaveSettings, w, "plant.waves", wakes=wakes), r_waves)
        env.disturbance_period = min(env.disturbance_period, 0.05)   # ~1 Hz waves
    if "bank" in eff:
        env.bank = BankEffect.from_map(_make(BankSettings, eff["bank"], "plant.bank"), cmap)
    thr = _make(ThrusterSettings, eff["thrusters"], "plant.thrusters") if "thrusters" in eff else None
    for i, f in enumerate(spec.thruster_faults):
        if thr is None:
            raise ValueError(f"plant.thruster_faults.{i}: thruster faults need plant.thrusters "
                             "(thruster dynamics) or fidelity: field")
        if f.vessel not in names:
            raise ValueError(f"plant.thruster_faults.{i}.vessel: unknown vessel '{f.vessel}'; allowed {names}")
        env.faults.append((f.t, f.vessel, f.thruster, f.kind, f.gain))
        if f.report_delay is not None:
            env.fault_reports.append((f.t + f.report_delay, f.vessel, f.thruster, f.kind, f.gain))
    env.faults.sort(key=lambda x: x[0])
    if "sensors" in eff:
        s = dict(eff["sensors"])
        gnss = s.pop("gnss", "rtk")
        dropouts = [tuple(w) for w in s.pop("gnss_dropouts", [])]
        ekf = s.pop("ekf", {})
        integrity = s.pop("integrity", False)
        compass = s.pop("compass", {})
        gyro = s.pop("gyro", {})
        if s:
            raise ValueError(f"plant.sensors: unknown field(s) {sorted(s)}; allowed gnss, gnss_dropouts, "
                             "compass, gyro, ekf, integrity")
        if isinstance(gnss, str):
            if gnss not in ("rtk", "standard"):
                raise ValueError(f"plant.sensors.gnss = {gnss!r}: allowed rtk, standard or a mapping")
            g_set = (GNSSSettings.rtk if gnss == "rtk" else GNSSSettings.standard)(dropouts=tuple(dropouts))
            ekf_default = {} if gnss == "rtk" else {"gnss_bias_rw": 0.122, "gnss_bias_tau": 300.0}
        else:
            g_set = _make(GNSSSettings, {**gnss, "dropouts": dropouts}, "plant.sensors.gnss")
            ekf_default = {}
        env.gnss_dropouts = dropouts
        c_set = _make(CompassSettings, compass, "plant.sensors.compass")
        y_set = _make(GyroSettings, gyro, "plant.sensors.gyro")

        def filter_settings(field: str, given: dict) -> dict:
            """The EKF settings of plant.sensors.<field>, validated here, built by each agent."""
            out = {**ekf_default, **given}
            try:
                make_navigation_settings(out)
            except (TypeError, ValueError) as exc:
                raise ValueError(f"plant.sensors.{field}: {exc}") from None
            return out

        e_set = filter_settings("ekf", ekf)
        if integrity is True:                   # the field preset's, on any plant with sensors
            integrity = FIELD_INTEGRITY
        if integrity is not False and integrity is not None and not isinstance(integrity, dict):
            raise ValueError(f"plant.sensors.integrity = {integrity!r}: allowed a mapping of EKF "
                             "settings, true (the field preset's) or false")
        i_set = filter_settings("integrity", integrity) if isinstance(integrity, dict) else None
        for n, r in zip(names, r_sensors.spawn(len(names))):
            env.sensors[n] = SensorSuite.from_settings(r, gnss=g_set, compass=c_set, gyro=y_set)
            nav[n] = {"settings": dict(e_set), "integrity": None if i_set is None else dict(i_set)}
    if "comm" in eff:
        c = dict(eff["comm"])
        outages = c.pop("sender_outages", {})
        link = _make(LinkSettings, c, "plant.comm")
        env.channel = FaultyChannel(names, ChannelSettings(default=link, sender_outages={
            k: tuple(tuple(w) for w in v) for k, v in outages.items()}), r_comm)
    else:
        env.channel = IdealChannel()
    env.solver_faults = [(f.t0, f.t1, f.vessel) for f in spec.solver_faults]
    quad = spec.quadratic_damping
    return env, thr, quad, nav
