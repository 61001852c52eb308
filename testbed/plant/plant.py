"""The MuJoCo plant: N Roboat hulls in a canal scene, stepped with exact Fossen hydrodynamics.

Everything crossing this class's boundary is NED (eta = [x, y, psi], nu = [u, v, r]) and SI;
MuJoCo's z-up world stays inside (testbed/plant/frames.py converts). Getters, never raw qpos.
"""

from __future__ import annotations

import dataclasses
import math

import mujoco
import numpy as np

from testbed.plant import frames, hydrodynamics
from testbed.plant.canal_map import CanalMap, empty_map
from testbed.plant.contacts import ContactMonitor
from testbed.plant.scene import SceneOptions, build_scene, compile_scene
from testbed.plant.thrusters import ThrusterSettings, ideal_context
from testbed.plant.vessel_model import SixDofSettings, VesselParams, hydrostatics, wrench_map_from_moments


@dataclasses.dataclass(frozen=True)
class PlantOptions:
    """Fidelity options of the plant. All off = the nominal plant (Table I exactly)."""

    timestep: float = 0.004
    """Physics step, s (> 0). RK4 at 4 ms keeps the plant within ~1e-5 m of the exact
    Fossen solution over 60 s of aggressive random thrust (README "Accuracy")."""
    quadratic_damping: bool = False
    """Add quadratic surge drag and strip-theory cross-flow drag (off in the nominal plant)."""
    hydrodynamics: bool = True
    """False steps the bare MJCF (rigid body + armature only), for benchmarks and tests."""
    thrusters: ThrusterSettings | None = None
    """Thruster dynamics (lag, rate limit, deadband, asymmetry); None = ideal thrusters."""
    six_dof: bool = False
    """Free hull: heave, roll and pitch as well, with buoyancy and hydrostatic restoring from
    the submerged volume (models/roboat/README.md "6-DOF option"). Off in the nominal plant."""
    six_dof_settings: SixDofSettings = SixDofSettings()
    """Columns, heave/roll/pitch damping and added mass of the 6-DOF option."""

    def __post_init__(self) -> None:
        if not (isinstance(self.timestep, (int, float)) and self.timestep > 0):
            raise ValueError(f"PlantOptions.timestep = {self.timestep!r}: must be > 0 s")


_BADQPOS = int(mujoco.mjtWarning.mjWARN_BADQPOS)
_BADQVEL = int(mujoco.mjtWarning.mjWARN_BADQVEL)
_BADQACC = int(mujoco.mjtWarning.mjWARN_BADQACC)
_DIVERGENCE_WARNINGS = (_BADQPOS, _BADQVEL, _BADQACC)


class PlantDiverged(RuntimeError):
    """The plant state became non-finite or MuJoCo reported an instability."""


class Plant:
    """N vessels in a scene. Vessel order is the order given; names prefix MJCF elements."""

    def __init__(self, vessels: list[tuple[str, VesselParams]], canal_map: CanalMap | None = None,
                 options: PlantOptions = PlantOptions()):
        self.options = options
        self.canal_map = canal_map if canal_map is not None else empty_map()
        self.vessel_names = [n for n, _ in vessels]
        self.params = {n: p for n, p in vessels}
        self.mjcf_root = build_scene(self.canal_map, vessels, SceneOptions(timestep=options.timestep),
                                     thruster_dynamics=options.thrusters is not None,
                                     six_dof=options.six_dof_settings if options.six_dof else None)
        self.model, self.xml = compile_scene(self.mjcf_root)
        self.data = mujoco.MjData(self.model)
        self._index = {n: i for i, n in enumerate(self.vessel_names)}
        m = self.model
        self._qadr, self._vadr, self._act = [], [], []
        for n in self.vessel_names:
            jids = [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, f"{n}/{j}")
                    for j in ("surge_x", "sway_y", "yaw")]
            self._qadr.append(np.array([m.jnt_qposadr[j] for j in jids]))
            self._vadr.append(np.array([m.jnt_dofadr[j] for j in jids]))
            self._act.append(np.array([mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_ACTUATOR, f"{n}/u{k}")
                                       for k in (1, 2, 3, 4)]))
        self._act_rows: dict[tuple, np.ndarray] = {}     # vessels -> their actuators, (n, 4) (thrusts)
        # 6-DOF option: (Z, pitch, roll) qpos and dof addresses per vessel
        self._qadr6, self._vadr6 = [], []
        if options.six_dof:
            for n in self.vessel_names:
                jids = [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, f"{n}/{j}")
                        for j in ("heave_z", "pitch", "roll")]
                self._qadr6.append(tuple(int(m.jnt_qposadr[j]) for j in jids))
                self._vadr6.append(tuple(int(m.jnt_dofadr[j]) for j in jids))
        self._qadr_t = [tuple(int(k) for k in a) for a in self._qadr]
        self._vadr_t = [tuple(int(k) for k in a) for a in self._vadr]
        self._hydro = self._hydro_context() if options.hydrodynamics else []
        self.reset()
        self.contacts = ContactMonitor(self.model, self.vessel_names)

    # --- set-up ------------------------------------------------------------------------
    def _hydro_context(self) -> list[hydrodynamics.VesselHydro]:
        m = self.model
        d0 = mujoco.MjData(m)
        mujoco.mj_forward(m, d0)
        out = []
        for i, n in enumerate(self.vessel_names):
            p = self.params[n]
            v = self._vadr[i]
            m_idx = (hydrodynamics.csr_index(m, v[0], v[0]), hydrodynamics.csr_index(m, v[1], v[0]),
                     hydrodynamics.csr_index(m, v[1], v[1]), hydrodynamics.csr_index(m, v[2], v[0]),
                     hydrodynamics.csr_index(m, v[2], v[1]), hydrodynamics.csr_index(m, v[2], v[2]))
            if min(m_idx[0], m_idx[2], m_idx[5]) < 0:
                raise RuntimeError(f"{n}: diagonal of the mass matrix not found in its CSR layout")
            tid = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_TENDON, f"{n}/sway_added_mass")
            adr = int(m.tendon_adr[tid])
            jx = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, f"{n}/surge_x")
            jy = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, f"{n}/sway_y")
            wrap = {int(m.wrap_objid[adr + k]): adr + k for k in range(int(m.tendon_num[tid]))}
            lo, hi, src = [], [], []
            for a in self._act[i]:
                lo_a, hi_a = -math.inf, math.inf
                if m.actuator_ctrllimited[a]:
                    lo_a, hi_a = m.actuator_ctrlrange[a]
                if m.actuator_forcelimited[a]:
                    lo_a = max(lo_a, m.actuator_forcerange[a][0])
                    hi_a = min(hi_a, m.actuator_forcerange[a][1])
                lo.append(lo_a)
                hi.append(hi_a)
                src.append(int(m.actuator_actadr[a]) if m.actuator_dyntype[a] != 0 else -1)
            out.append(hydrodynamics.VesselHydro(
                qpos_adr=tuple(int(k) for k in self._qadr[i]), dof_adr=tuple(int(k) for k in v),
                m_idx=m_idx, wrap_adr=(wrap[jx], wrap[jy]),
                params=(p.m11, p.m22, p.m33, p.Xu, p.Yv, p.Nr),
                quadratic=self.options.quadratic_damping, Xuu=p.Xuu, Kcf=p.crossflow_k,
                half_length=p.hull_length / 2,
                wrench_map=self._wrench_map(d0, i),
                actuator_ids=tuple(int(a) for a in self._act[i]), act_src=tuple(src),
                force_lo=tuple(lo), force_hi=tuple(hi),
                thrusters=(self.options.thrusters.context() if self.options.thrusters is not None
                           else ideal_context()),
                six_dof=self._six_dof_context(i) if self.options.six_dof else None))
        return out

    def _six_dof_context(self, i: int) -> hydrodynamics.SixDofHydro:
        p = self.params[self.vessel_names[i]]
        st = self.options.six_dof_settings
        hs = hydrostatics(p, st)
        xn, xw = hydrodynamics.gauss_columns(p.hull_length, st.columns[0])
        yn, yw = hydrodynamics.gauss_columns(p.hull_beam, st.columns[1])
        from testbed.plant.vessel_model import G
        return hydrodynamics.SixDofHydro(
            qpos_adr=self._qadr6[i], dof_adr=self._vadr6[i],
            rho_g_cb=p.water_density * G * hs.block_coefficient, keel_depth=p.draft,
            hull_height=p.hull_height, damping=(hs.B33, hs.B55, hs.B44),
            x_nodes=tuple(xn), x_weights=tuple(xw), y_nodes=tuple(yn), y_weights=tuple(yw))

    def hydrostatics(self, name: str):
        """The 6-DOF option's hydrostatic numbers of a vessel (testbed.plant.vessel_model.Hydrostatics)."""
        return hydrostatics(self.params[name], self.options.six_dof_settings)

    def _wrench_map(self, d: mujoco.MjData, i: int) -> np.ndarray:
        """(3, 4) body-NED wrench per unit actuator force, read from the compiled model."""
        m = self.model
        rows = np.zeros((4, 3))
        moment = np.zeros((m.nu, m.nv))
        mujoco.mju_sparse2dense(moment, d.actuator_moment, d.moment_rownnz, d.moment_rowadr,
                                d.moment_colind)
        q = d.qpos[self._qadr[i][2]]
        # moments at the current heading -> body frame (rotate world force back by -theta)
        c, s = math.cos(q), math.sin(q)
        for k, a in enumerate(self._act[i]):
            fx, fy, tz = moment[a, self._vadr[i]]
            rows[k] = (c * fx + s * fy, -s * fx + c * fy, tz)
        return wrench_map_from_moments(rows)

    # --- state -------------------------------------------------------------------------
    def reset(self, states: dict[str, tuple] | None = None) -> None:
        """Reset time to 0, all vessels at rest at the origin unless ``states`` gives
        {name: (eta, nu)} in NED."""
        mujoco.mj_resetData(self.model, self.data)
        if self.options.hydrodynamics:
            hydrodynamics.install()
            hydrodynamics.write_context(self.data, self._hydro)
        for name, (eta, nu) in (states or {}).items():
            self.set_state(name, eta, nu)
        mujoco.mj_forward(self.model, self.data)
        if hasattr(self, "contacts"):
            self.contacts.reset()

    def set_state(self, name: str, eta, nu=(0.0, 0.0, 0.0)) -> None:
        i = self._index[name]
        q = frames.ned_to_world_pose(np.asarray(eta, dtype=float))
        self.data.qpos[self._qadr[i]] = q
        self.data.qvel[self._vadr[i]] = frames.body_ned_to_world_rates(q, np.asarray(nu, dtype=float))

    def vessel_state(self, name: str) -> tuple[np.ndarray, np.ndarray]:
        """(eta, nu) of a vessel in NED; psi unwrapped (continuous over the run)."""
        i = self._index[name]
        qa, va = self._qadr_t[i], self._vadr_t[i]
        qpos, qvel = self.data.qpos, self.data.qvel
        X, Y, th = qpos[qa[0]], qpos[qa[1]], qpos[qa[2]]
        xd, yd, td = qvel[va[0]], qvel[va[1]], qvel[va[2]]
        c, s = math.cos(th), math.sin(th)
        # the conversion of testbed/plant/frames.py (world_to_ned_pose, world_rates_to_body_ned),
        # written out for speed; tests/test_plant_model.py checks they agree
        return (np.array([X, -Y, -th]),
                np.array([c * xd + s * yd, s * xd - c * yd, -td]))

    # --- 6-DOF option -------------------------------------------------------------------
    # NED / FRD from MuJoCo's NWU / FLU (the sign map of testbed/plant/frames.py extended to 3-D:
    # F = diag(1, -1, -1) on both sides, F Rz(th) Ry(be) Rx(al) F = Rz(-th) Ry(-be) Rx(al)),
    # so psi = -yaw hinge, pitch = -pitch hinge, roll = roll hinge, z_down = -Z.
    def _six(self, name: str) -> int:
        if not self.options.six_dof:
            raise ValueError("6-DOF getters need PlantOptions(six_dof=True)")
        return self._index[name]

    def vessel_pose6(self, name: str) -> np.ndarray:
        """[x, y, z, roll, pitch, psi]: NED position (z down, 0 = the body origin on the
        water plane, i.e. the hull floating at its params.yaml draft) and ZYX Euler angles
        (psi about z down, then pitch about the new y starboard, bow up positive, then roll
        about x forward, starboard down positive)."""
        i = self._six(name)
        q = self.data.qpos
        qa, q6 = self._qadr_t[i], self._qadr6[i]
        return np.array([q[qa[0]], -q[qa[1]], -q[q6[0]], q[q6[2]], -q[q6[1]], -q[qa[2]]])

    def vessel_velocity6(self, name: str) -> np.ndarray:
        """[u, v, w, p, q, r]: body FRD linear (m/s) and angular (rad/s) velocity."""
        i = self._six(name)
        qp, qv = self.data.qpos, self.data.qvel
        qa, q6, va, v6 = self._qadr_t[i], self._qadr6[i], self._vadr_t[i], self._vadr6[i]
        th, be, al = qp[qa[2]], qp[q6[1]], qp[q6[2]]
        ct, st, cb, sb, ca, sa = (math.cos(th), math.sin(th), math.cos(be), math.sin(be),
                                  math.cos(al), math.sin(al))
        R = np.array([[ct * cb, ct * sb * sa - st * ca, ct * sb * ca + st * sa],
                      [st * cb, st * sb * sa + ct * ca, st * sb * ca - ct * sa],
                      [-sb, cb * sa, cb * ca]])
        v_flu = R.T @ np.array([qv[va[0]], qv[va[1]], qv[v6[0]]])
        thd, bed, ald = qv[va[2]], qv[v6[1]], qv[v6[2]]
        # body rates of the chain yaw (world z), pitch (y'), roll (x'')
        w_flu = np.array([ald - sb * thd, ca * bed + sa * cb * thd, -sa * bed + ca * cb * thd])
        return np.array([v_flu[0], -v_flu[1], -v_flu[2], w_flu[0], -w_flu[1], -w_flu[2]])

    def set_pose6(self, name: str, pose6, velocity6=None) -> None:
        """Set [x, y, z, roll, pitch, psi] (NED, as vessel_pose6) and optionally the world
        rates [xdot, ydot, zdot, roll rate, pitch rate, psi rate] (NED Euler rates)."""
        i = self._six(name)
        x, y, z, roll, pitch, psi = (float(v) for v in pose6)
        qa, q6, va, v6 = self._qadr_t[i], self._qadr6[i], self._vadr_t[i], self._vadr6[i]
        d = self.data
        d.qpos[[qa[0], qa[1], q6[0], qa[2], q6[1], q6[2]]] = (x, -y, -z, -psi, -pitch, roll)
        rates = np.zeros(6) if velocity6 is None else np.asarray(velocity6, dtype=float)
        d.qvel[[va[0], va[1], v6[0], va[2], v6[1], v6[2]]] = (rates[0], -rates[1], -rates[2],
                                                             -rates[5], -rates[4], rates[3])
        mujoco.mj_forward(self.model, d)

    def states(self) -> dict[str, tuple[np.ndarray, np.ndarray]]:
        return {n: self.vessel_state(n) for n in self.vessel_names}

    def set_thrust(self, name: str, u) -> None:
        """Commanded force per thruster, N (clamped to the thruster limits by MuJoCo)."""
        self.data.ctrl[self._act[self._index[name]]] = u

    def thrust(self, name: str) -> np.ndarray:
        return self.data.ctrl[self._act[self._index[name]]].copy()

    def set_disturbance(self, name: str, tau_body_ned) -> None:
        """Environmental wrench [X, Y, N] (body NED, N and N m) on a vessel, held until changed.

        Applied through qfrc_applied in world coordinates at the current heading; the
        hydrodynamics treat it like thrust (it sees the added mass)."""
        i = self._index[name]
        th = float(self.data.qpos[self._qadr[i][2]])
        c, s = math.cos(th), math.sin(th)
        X, Y_flu, N_flu = frames.body_ned_to_flu(np.asarray(tau_body_ned, dtype=float))
        self.data.qfrc_applied[self._vadr[i]] = (c * X - s * Y_flu, s * X + c * Y_flu, N_flu)

    def set_current(self, name: str, velocity_ned) -> None:
        """Water velocity [Vx, Vy] (NED, m/s) at the vessel; forces act on nu - R' V_c."""
        hydrodynamics.set_current(self.data, self._index[name], velocity_ned)

    def set_thruster_fault(self, name: str, thruster: int, kind: str, gain: float = 1.0) -> None:
        """Fault of thruster 1..4: "dead", "stuck" (holds its present thrust), "gain" (reduced gain)
        or "ok". Needs thruster dynamics (PlantOptions.thrusters)."""
        if self.options.thrusters is None:
            raise ValueError("thruster faults need thruster dynamics (PlantOptions.thrusters)")
        if thruster not in (1, 2, 3, 4):
            raise ValueError(f"thruster = {thruster}: allowed 1, 2, 3, 4")
        i = self._index[name]
        modes = {"ok": hydrodynamics.MODE_OK, "dead": hydrodynamics.MODE_DEAD,
                 "stuck": hydrodynamics.MODE_STUCK, "gain": hydrodynamics.MODE_OK}
        if kind not in modes:
            raise ValueError(f"fault kind {kind!r}: allowed {sorted(modes)}")
        hydrodynamics.set_thruster(self.data, i, thruster - 1, mode=modes[kind],
                                   gain=gain if kind == "gain" else None)

    def thrust_actual(self, name: str) -> np.ndarray:
        """Force each thruster produces now, N (after dynamics, asymmetry and faults)."""
        return self.data.actuator_force[self._act[self._index[name]]].copy()

    def thrusts(self, names) -> tuple[np.ndarray, np.ndarray]:
        """:meth:`thrust` and :meth:`thrust_actual` of the vessels ``names`` at once: the
        commanded and the produced force per thruster, (n, 4) N each (copies)."""
        names = tuple(names)
        rows = self._act_rows.get(names)
        if rows is None:
            rows = self._act_rows[names] = np.array([self._act[self._index[n]] for n in names]).reshape(len(names), 4)
        return self.data.ctrl[rows], self.data.actuator_force[rows]

    def thrust_wrench_map(self, name: str) -> np.ndarray:
        """Eq. (32) as the compiled model realises it: (3, 4) body NED wrench per N."""
        return self._wrench_map(self.data, self._index[name])

    @property
    def time(self) -> float:
        return float(self.data.time)

    # --- stepping ----------------------------------------------------------------------
    def step(self, n: int = 1, *, stop_on_contact: bool = False) -> int:
        """Advance n physics steps; returns the steps taken. Raises PlantDiverged when the
        state became non-finite, after the step in which it happened.

        MuJoCo checks qpos/qvel/qacc itself every step and resets the data with a warning
        on a bad value; we turn those warnings into PlantDiverged. Contacts are read every
        step in which there are any. ``stop_on_contact``: return after the step in which a
        contact event started (``contacts.new_events``), so the caller sees it at its step."""
        m, d = self.model, self.data
        mon = self.contacts
        dt = m.opt.timestep
        step = mujoco.mj_step
        w = d.warning
        wq, wv, wa = w[_BADQPOS], w[_BADQVEL], w[_BADQACC]
        bad0 = wq.number + wv.number + wa.number
        for k in range(n):
            step(m, d)
            if d.ncon or mon.active:
                mon.update(d, dt)
                if stop_on_contact and mon.new_events:
                    n = k + 1
                    break
            if wq.number + wv.number + wa.number != bad0:
                n = k + 1
                break
        if wq.number or wv.number or wa.number:
            which = [mujoco.mjtWarning(k).name for k in _DIVERGENCE_WARNINGS if w[k].number]
            raise PlantDiverged(f"MuJoCo warning {', '.join(which)} at t = {d.time:.3f} s "
                                "(MuJoCo reset the state): the plant diverged")
        return n

    def advance(self, duration: float) -> None:
        """Advance by ``duration`` s exactly: whole steps, then one shorter step if needed.
        Physics only: a run's world (disturbances, sensors, faults) is stepped with the plant
        by ``testbed.sim.simulation.Simulation``, the one loop that does both."""
        m = self.model
        dt = m.opt.timestep
        n = int(math.floor(duration / dt + 1e-9))
        if n > 0:
            self.step(n)
        rest = duration - n * dt
        if rest > 1e-12 * max(1.0, duration):
            m.opt.timestep = rest
            try:
                self.step(1)
            finally:
                m.opt.timestep = dt
