"""The closed loop as a steppable simulation: plant at its physics step, agents at the
control period, observers watching.

    sim = Simulation.from_scenario("S3", overrides=["timing.duration=60"], seed=1)
    sim.reset()
    while not sim.done:
        sim.step()                 # one control period
        eta, nu = sim.vessel_state("leader")

One control period at t_k = k * control_period (:meth:`step` = :meth:`control` +
:meth:`advance`):

1. ``control()``: due schedule items (formation changes; fault-window markers) are taken;
   every agent gets its observation and the messages the channel has delivered by t_k. The
   observation is the true state when the vessel has no sensors, and otherwise only the
   measurements sampled since the last instant (the agent's own filter estimates the
   state, on the thrust it *commanded*): the testbed never hands an agent with sensors
   the true state or the true thrust. Agents are stepped in a fixed order but all read the
   channel before any of them sends (messages sent at t_k arrive from t_k+1 on), so the
   order does not matter. Each agent returns thrust, its message and diagnostics; the
   thrust is clipped to the plant's limits and goes to the actuators (compute-in-the-loop:
   after the measured solve time rounded up to physics steps; a solve longer than the
   period is a missed deadline and the previous thrust is held for the whole period).
2. ``advance()``: the plant advances one control period in physics steps. Before a step,
   due thruster faults are applied and the world (disturbances, sensors) updates when
   due; after it, contacts become events; states are recorded at ``timing.log_rate``.

A diverging plant ends the run with status ``plant_diverged``; a failing solver is logged
and its fallback used. The physics sub-step loop exists only here (:meth:`_physics_step`):
``testbed run``, ``rerun``, ``replay``, ``bench plant``, sweeps and the regression set all
step through this class.
"""

from __future__ import annotations

import math
import time
from pathlib import Path

import numpy as np

from controllers.protocol import FaultInjectable, Measurements, Observation, ThrusterStatus
from testbed.plant.plant import Plant, PlantDiverged, PlantOptions
from testbed.scenario.schema import Scenario, build_map
from testbed.sim.build import build_agents, vessel_params_for
from testbed.sim.events import Event, Schedule
from testbed.world.environment import build_environment


class Simulation:
    """One scenario's closed loop (module docstring). Build with :meth:`from_scenario` or
    from a validated :class:`Scenario`; nothing is built until :meth:`reset`.

    ``controllers``: vessel -> a ready Controller object that replaces the scenario's
    controller of that vessel (FormationEnv's learner); ``agents``: vessel -> a ready agent
    (anything with ``step(obs, messages, t) -> AgentOutput``) that replaces the whole agent.
    """

    def __init__(self, scenario: Scenario, scenario_yaml: str = "", *, observers=(),
                 controllers: dict | None = None, agents: dict | None = None, agent_threads: int = 1) -> None:
        if not (isinstance(agent_threads, int) and not isinstance(agent_threads, bool) and 1 <= agent_threads <= 64):
            raise ValueError(f"agent_threads = {agent_threads!r}: must be an integer in [1, 64]")
        if agent_threads > 1 and scenario.plant.compute_in_the_loop:
            raise ValueError("agent_threads > 1 with plant.compute_in_the_loop: the thrust delay is each agent's "
                             "measured solve time, which other agents' threads would lengthen; use agent_threads = 1")
        self.agent_threads = agent_threads
        """Threads that step the agents of one control instant concurrently (1: in turn). The
        agents of an instant are independent (each sees the messages sent before it), so the
        run is the same; solvers that release the GIL (HiGHS, OSQP, MuJoCo is not involved)
        overlap. Solve times then include waits for the other agents' Python."""
        self._pool = None
        self.scenario = scenario
        self.scenario_yaml = scenario_yaml
        self.observers = list(observers)
        self._controller_overrides = dict(controllers or {})
        self._agent_overrides = dict(agents or {})
        self.plant: Plant | None = None
        self.events: list[Event] = []
        self.status = "not_started"
        tm = scenario.timing
        self.control_period = tm.control_period
        self.physics_dt = tm.physics_dt
        self.n_sub = int(round(tm.control_period / tm.physics_dt))
        self.n_control = int(math.floor(tm.duration / tm.control_period + 1e-9))
        self.log_every = max(1, int(round(1.0 / (tm.log_rate * tm.physics_dt))))
        self.names = [v.name for v in scenario.vessels]

    # ---------------------------------------------------------------- construction
    @classmethod
    def from_scenario(cls, name_or_path: str, overrides=(), seed: int | None = None, **kw) -> "Simulation":
        """From a registry name or a YAML path, with ``--set``-style overrides."""
        from testbed.scenario.schema import load

        ov = list(overrides or [])
        if seed is not None:
            ov.append(f"seed={int(seed)}")
        sc, text = load(str(name_or_path), ov)
        return cls(sc, text, **kw)

    def add_observer(self, observer) -> None:
        """Attach before :meth:`reset` to see the whole run (``on_start``, the t = 0 record)."""
        self.observers.append(observer)

    def reset(self, seed: int | None = None) -> None:
        """Build plant, world and agents afresh: the run's one ``numpy.random.Generator`` is
        seeded with ``seed`` (default: the scenario's), so a repeat is identical."""
        if seed is not None and seed != self.scenario.seed:
            import yaml

            self.scenario = self.scenario.model_copy(update={"seed": int(seed)})
            if self.scenario_yaml:
                data = yaml.safe_load(self.scenario_yaml) or {}
                data["seed"] = int(seed)
                self.scenario_yaml = yaml.safe_dump(data, sort_keys=False)
        sc = self.scenario
        self.rng = np.random.default_rng(sc.seed)   # the run's one generator; every noise source gets a child
        self.canal_map = build_map(sc)
        self.plant_params, self.design_params = vessel_params_for(sc)
        self.world, thrusters, quad, nav = build_environment(sc, self.canal_map, self.rng)
        self.plant = Plant([(n, self.plant_params[n]) for n in self.names], self.canal_map,
                           PlantOptions(timestep=sc.timing.physics_dt, quadratic_damping=quad,
                                        thrusters=thrusters))
        self.plant.reset({v.name: ((v.initial.x, v.initial.y, v.initial.psi), (v.initial.u, v.initial.v, v.initial.r))
                          for v in sc.vessels})
        agents = build_agents(sc, self.design_params, self.canal_map, nav, self._controller_overrides)
        agents.update(self._agent_overrides)
        for n, a in self._agent_overrides.items():
            if hasattr(a, "reset"):
                a.reset()
        self.agents = agents
        self.channel = self.world.channel
        self.events = []
        self.status = "ok"
        self.k = 0
        self._n_steps = 0
        self._states_at = -1
        self._pending: dict[str, tuple[int, np.ndarray]] = {}
        self._controlled = False
        self.last_outputs: dict = {}
        self._thruster_health: dict[str, tuple[np.ndarray, np.ndarray]] = {}
        self.schedule = self._build_schedule()
        self._next_physics = self.schedule.next_time("physics")
        self.wall_start = time.perf_counter()
        for ob in self.observers:
            ob.on_start(self)
        self.world.start(self.plant)
        for t0, t1 in self.world.gnss_dropouts:
            self.emit(0.0, "info", "gnss_dropout_scheduled", f"GNSS dropout {t0:.1f}-{t1:.1f} s (all vessels)")
        self._record(0.0)

    def _build_schedule(self) -> Schedule:
        s = Schedule()
        half = self.control_period / 2
        for v in self.scenario.vessels:
            if v.formation:
                for c in v.formation.changes:
                    s.add(c.t, "formation_change", "control", (v.name, c))
        for f in self.world.faults:
            s.add(f[0], "thruster_fault", "physics", f)
        for f in self.world.fault_reports:
            s.add(f[0], "thruster_report", "control", f)
        for t0, t1, vf in self.world.solver_faults:
            s.add(t0, "solver_fault_start", "control", (vf, t1), lead=half)
            s.add(t1, "solver_fault_end", "control", (vf,), lead=half)
        for t0, t1 in self.world.gnss_dropouts:
            s.add(t0, "gnss_dropout_start", "control", None, lead=half)
            s.add(t1, "gnss_dropout_end", "control", None, lead=half)
        return s

    # ---------------------------------------------------------------- state
    @property
    def time(self) -> float:
        """Simulated time, s."""
        return self.plant.time if self.plant is not None else 0.0

    @property
    def done(self) -> bool:
        """True after the scenario's duration, a diverged plant or an interruption."""
        return self.plant is not None and (self.status != "ok" or self.k >= self.n_control)

    def vessel_state(self, name: str) -> tuple[np.ndarray, np.ndarray]:
        """True (eta, nu) of a vessel, NED (for the testbed's observers, not for agents)."""
        return self.plant.vessel_state(name)

    def states(self) -> dict[str, tuple[np.ndarray, np.ndarray]]:
        """True (eta, nu) of every vessel (read once per record for all observers)."""
        if self._states_at != self._n_steps:
            self._states = self.plant.states()
            self._states_at = self._n_steps
        return self._states

    def emit(self, t: float, level: str, name: str, message: str) -> None:
        """Record an event and hand it to the observers."""
        ev = Event(float(t), level, name, message)
        self.events.append(ev)
        for ob in self.observers:
            ob.on_event(self, ev)

    def observation(self, name: str, t: float):
        """What the agent of ``name`` is given at t: the measurements sampled since the last
        control instant when it has sensors (:class:`Measurements`), else the true state."""
        if self.world.has_sensors(name):
            return Measurements(t, tuple(self.world.take_readings(name)))
        eta, nu = self.plant.vessel_state(name)
        return Observation(t, eta, nu)

    # ---------------------------------------------------------------- the loop
    def step(self) -> None:
        """One control period: :meth:`control` then :meth:`advance`."""
        if self.plant is None:
            self.reset()
        if self.done:
            raise RuntimeError("Simulation.step: the run is over (done); call reset()")
        self.control()
        self.advance()

    def control(self) -> dict:
        """The agents' turn at the current control instant (module docstring, 1.); returns
        {vessel: AgentOutput}. The thrust goes to the plant in :meth:`advance`;
        :meth:`set_command` may replace a vessel's thrust before that."""
        if self.plant is None:
            self.reset()
        if self._controlled:
            raise RuntimeError("Simulation.control: already called at this instant; call advance()")
        t = self.plant.time
        sc = self.scenario
        late = [item for item in self.schedule.due(t, "control") if not self._control_item(t, item)]
        inbox = {n: self.channel.receive(n, t) for n in self.names}
        for ob in self.observers:
            ob.on_messages(self, t, inbox)
        outputs = {}
        self._commands: dict[str, tuple[np.ndarray, float]] = {}
        results = self._step_agents(t, inbox)
        for n in self.names:
            out, solve, exc = results[n]
            if exc is not None:          # an agent's bug ends the run, logged, not a crash
                self.status = "agent_error"
                self.emit(t, "error", "agent_error", f"{n}: {type(exc).__name__}: {exc}"[:300])
                self._controlled = True
                self._commands = {}
                self.last_outputs = outputs
                return outputs
            if out.message is not None:
                self.channel.send(out.message, t)
            pp = self.plant_params[n]
            u = np.clip(np.nan_to_num(np.asarray(out.u, dtype=float)), pp.thrust_min, pp.thrust_max)
            for comp, dg in out.diagnostics.items():
                if dg.fallback:
                    self.emit(t, "warning", "fallback", f"{n}/{comp}: {dg.fallback} ({dg.status})")
            outputs[n] = out
            self._commands[n] = (u, solve)
        for item in late:
            self._marker_event(t, item, outputs)
        self.last_outputs = outputs
        self._controlled = True
        return outputs

    def _step_agents(self, t: float, inbox: dict) -> dict:
        """Every agent's step at instant t: vessel -> (AgentOutput or None, solve wall time s,
        the exception it raised or None). Observations are taken in vessel order first (each
        vessel's sensors draw from their own stream); the steps run in turn, or with
        ``agent_threads`` > 1 concurrently from the second instant on (the first, in turn,
        builds every solver and compiled kernel in the main thread)."""
        obs = {}
        for n in self.names:
            obs[n] = self.observation(n, t)
            ctrl = getattr(self.agents[n], "controller", None)
            if isinstance(ctrl, FaultInjectable):
                ctrl.inject_failure(self.world.solver_fault_active(n, t))

        def one(n):
            c0 = time.perf_counter()
            try:
                out, exc = self.agents[n].step(obs[n], inbox[n], t), None
            except Exception as e:       # noqa: BLE001 - reported by the caller
                out, exc = None, e
            return out, time.perf_counter() - c0, exc

        if self.agent_threads <= 1 or self.k == 0 or len(self.names) < 2:
            return {n: one(n) for n in self.names}
        if self._pool is None:
            from concurrent.futures import ThreadPoolExecutor

            self._pool = ThreadPoolExecutor(self.agent_threads, thread_name_prefix="agent")
        futures = {n: self._pool.submit(one, n) for n in self.names}
        return {n: f.result() for n, f in futures.items()}

    def close(self) -> None:
        """Release the agent threads (``agent_threads`` > 1); the simulation can step again
        afterwards (a new pool is made on demand)."""
        if self._pool is not None:
            self._pool.shutdown(wait=True, cancel_futures=True)
            self._pool = None

    def set_command(self, name: str, u) -> None:
        """Replace vessel ``name``'s thrust of this control instant (after :meth:`control`),
        clipped to the thrust limits: how an outside policy drives one vessel."""
        if not self._controlled:
            raise RuntimeError("Simulation.set_command: call control() first")
        pp = self.plant_params[name]
        u = np.clip(np.nan_to_num(np.asarray(u, dtype=float).reshape(4)), pp.thrust_min, pp.thrust_max)
        self._commands[name] = (u, self._commands[name][1])
        tell = getattr(self.agents[name], "commanded", None)
        if tell is not None:            # the agent's navigation filter assumes this thrust
            tell(u)

    def advance(self) -> None:
        """Hand this instant's thrust to the plant and advance one control period (module
        docstring, 2.)."""
        if not self._controlled:
            self.control()
        if self.status != "ok":          # the agents' turn ended the run (agent_error)
            self._controlled = False
            return
        t = self.plant.time
        for n in self.names:
            u, solve = self._commands[n]
            for ob in self.observers:
                ob.on_vessel_control(self, t, n, self.last_outputs[n], u, solve)
            if self.scenario.plant.compute_in_the_loop:
                steps = int(math.ceil(solve / self.physics_dt))
                if steps >= self.n_sub:
                    self.emit(t, "warning", "deadline_missed", f"{n}: solve {solve * 1e3:.1f} ms > period")
                else:
                    self._pending[n] = (steps, u)
            else:
                self.plant.set_thrust(n, u)
        self._controlled = False
        try:
            j = 0
            while j < self.n_sub:
                limit = self.n_sub - j
                if self._pending:
                    for n, (steps, u) in list(self._pending.items()):
                        if steps <= j:
                            self.plant.set_thrust(n, u)
                            self._pending.pop(n)
                    if self._pending:       # the next delayed thrust starts a new block
                        limit = min(limit, min(st for st, _ in self._pending.values()) - j)
                j += self._physics_block(limit)
        except PlantDiverged as exc:
            self.status = "plant_diverged"
            self.emit(self.plant.time, "error", "plant_diverged", str(exc))
        self.k += 1
        for ob in self.observers:
            ob.on_period_end(self, self.plant.time)

    def advance_open_loop(self, duration: float) -> None:
        """Advance the physics by ``duration`` s with the thrust as it is (no agents): whole
        physics steps, then one shorter step if needed (open-loop replay)."""
        dt = self.plant.model.opt.timestep
        n = int(math.floor(duration / dt + 1e-9))
        done = 0
        while done < n:
            done += self._physics_block(n - done)
        rest = duration - n * dt
        if rest > 1e-12 * max(1.0, duration):
            self.plant.model.opt.timestep = rest
            try:
                self._physics_step()
            finally:
                self.plant.model.opt.timestep = dt

    def set_thrust(self, name: str, u) -> None:
        """Set a vessel's thrust command directly (open-loop use; N per thruster)."""
        self.plant.set_thrust(name, u)

    def _steps_before(self, t_due: float, t: float, dt: float) -> int:
        """How many physics steps from time t may run before the step at which ``t >= t_due -
        1e-9`` could first hold: the check is made before the block's first step, and the
        steps after it start at t + i dt with i <= floor((t_due - t) / dt - 0.5), half a
        step (2 ms against rounding of 1e-12 s) short of t_due, so the check would be false
        before each of them."""
        if t_due == math.inf:
            return 1 << 30
        return 1 + max(0, int(math.floor((t_due - t) / dt - 0.5)))

    def _physics_block(self, limit: int) -> int:
        """Physics steps up to ``limit`` in one block (issue 15 item 5), returning how many ran
        (>= 1): the Python work of a sub-step (the schedule's thruster faults, the world's
        disturbance and sensor updates, contact events, the state record at the log rate)
        is done exactly at the step it is due, as :meth:`_physics_step` did it step by step,
        and the steps between run in one call of ``Plant.step``, which stops after a step in
        which a contact event starts, so the event is emitted at that step's time. Thrust
        changes (compute-in-the-loop delays) are block ends too (:meth:`advance`)."""
        plant = self.plant
        t = plant.time
        dt = plant.model.opt.timestep
        n = min(limit, self.log_every - self._n_steps % self.log_every)
        if n > 1:
            n = min(n, self._steps_before(self._next_physics, t, dt),
                    self._steps_before(self.world.next_due, t, dt))
        return self._physics_step(n)

    def _physics_step(self, n: int = 1) -> int:
        """The physics sub-step(s): schedule and world when due (before the first step), the
        MuJoCo steps, contact events, the state record at the log rate (after the last).
        Returns the steps taken: fewer than n when a contact event started (it is emitted
        at the time of the step it started in)."""
        plant = self.plant
        t = plant.time
        if t >= self._next_physics - 1e-9:
            for item in self.schedule.due(t, "physics"):
                _, v, k, kind, gain = item.data
                plant.set_thruster_fault(v, k, kind, gain)
                self.emit(t, "warning", "thruster_fault",
                          f"{v}: thruster {k} {kind}" + (f" (gain {gain})" if kind == "gain" else ""))
            self._next_physics = self.schedule.next_time("physics")
        if t >= self.world.next_due - 1e-9:
            self.world.physics_step(plant)
        done = plant.step(n, stop_on_contact=True)
        if plant.contacts.new_events:
            for ev in plant.contacts.new_events:
                self.emit(plant.time, "error" if ev.kind == "vessel" else "warning", f"contact_{ev.kind}",
                          f"{ev.body_a} touched {ev.body_b}")
            plant.contacts.clear_new()
        self._n_steps += done
        if self._n_steps % self.log_every == 0:
            self._record(plant.time)
        return done

    def _record(self, t: float) -> None:
        for ob in self.observers:
            ob.on_record(self, t)

    # ---------------------------------------------------------------- schedule items
    def _control_item(self, t: float, item) -> bool:
        """Handle a due control-instant item; False for those handled after the agents."""
        if item.kind == "formation_change":
            vname, ch = item.data
            self.agents[vname].set_formation(headway=ch.headway, offset=ch.offset)
            self.emit(t, "info", "formation_change", f"{vname}: headway {ch.headway} offset {ch.offset}")
            return True
        elif item.kind == "thruster_report":
            self._report_thruster(t, *item.data[1:])
            return True
        elif item.kind == "solver_fault_start":
            vf, t1 = item.data
            self.emit(t, "warning", "solver_fault_start", f"{vf}: controller failure forced until {t1:.1f} s")
            return True
        elif item.kind == "solver_fault_end":
            self.emit(t, "info", "solver_fault_end", f"{item.data[0]}: forced controller failure over")
            return True
        # GNSS dropout edges: the agents' filter uncertainty is reported after they have
        # stepped (the filters are theirs: the sigma comes from their outputs)
        return False

    def _report_thruster(self, t: float, v: str, k: int, kind: str, gain: float) -> None:
        """Tell vessel v's agent about its thruster k (its motor driver's report): the
        effectiveness and held force of all four, as the plant has them now."""
        eff, held = self._thruster_health.setdefault(v, (np.ones(4), np.full(4, np.nan)))
        eff[k - 1] = {"dead": 0.0, "stuck": 0.0, "gain": gain, "ok": 1.0}[kind]
        held[k - 1] = float(self.plant.thrust_actual(v)[k - 1]) if kind == "stuck" else np.nan
        tell = getattr(self.agents[v], "thruster_status", None)
        if tell is None:
            self.emit(t, "info", "thruster_report", f"{v}: thruster {k} {kind} reported; the agent takes no reports")
            return
        tell(ThrusterStatus(t, eff.copy(), held.copy()))
        self.emit(t, "info", "thruster_report", f"{v}: thruster {k} {kind} reported to its agent")

    def _marker_event(self, t: float, item, outputs: dict) -> None:
        sig = {n: out.estimate.position_sigma for n, out in outputs.items()
               if getattr(out, "estimate", None) is not None}
        self.emit(t, "warning" if item.kind.endswith("start") else "info", item.kind,
                  "EKF position sigma " + ", ".join(f"{n} {v:.3f} m" for n, v in sig.items()))

    # ---------------------------------------------------------------- whole runs
    def run(self, stop=None) -> str:
        """Step until done (or until ``stop()`` returns True: status ``interrupted``);
        returns the status. Observers are told ``on_finish``."""
        if self.plant is None:
            self.reset()
        while not self.done:
            if stop is not None and stop():
                self.status = "interrupted"
                self.emit(self.plant.time, "warning", "interrupted", "run interrupted by a signal")
                break
            self.step()
        self.finish()
        return self.status

    def finish(self) -> None:
        for ob in self.observers:
            ob.on_finish(self, self.status)
