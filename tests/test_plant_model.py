"""Compiled-model properties: thrust map, frames, mass matrix, contacts, warnings, names."""

import mujoco
import numpy as np
import pytest

from testbed.plant import frames
from testbed.plant.canal_map import load_map, map_from_dict
from testbed.plant.plant import Plant, PlantOptions
from testbed.resources import map_path


def test_thrust_map_is_eq32(vessel_params, design_params):
    pl = Plant([("a", vessel_params)])
    for psi in (0.0, 1.1, -2.7):
        pl.reset({"a": ((0.0, 0.0, psi), (0.0, 0.0, 0.0))})
        np.testing.assert_allclose(pl.thrust_wrench_map("a"), design_params.B, atol=1e-12, rtol=0)


def test_mass_matrix_is_table_one_in_world_coordinates(vessel_params):
    pl = Plant([("a", vessel_params)])
    M = np.diag([vessel_params.m11, vessel_params.m22, vessel_params.m33])
    for psi in (0.0, 0.6, 2.0):
        pl.reset({"a": ((0, 0, psi), (0, 0, 0))})
        mujoco.mj_forward(pl.model, pl.data)   # re-aims the tendon ...
        mujoco.mj_forward(pl.model, pl.data)   # ... and uses it
        full = np.zeros((pl.model.nv, pl.model.nv))
        mujoco.mj_fullM(pl.model, pl.data, full)
        th = -psi
        T = np.array([[np.cos(th), np.sin(th), 0], [-np.sin(th), np.cos(th), 0], [0, 0, 1]]).T
        S = np.diag([1, -1, -1])
        np.testing.assert_allclose(full, T @ S @ M @ S @ T.T, atol=1e-12)


def test_frames_surge_moves_north_and_yaw_moment_increases_psi(vessel_params):
    pl = Plant([("a", vessel_params)])
    pl.set_thrust("a", [5, 5, 0, 0])
    pl.advance(2.0)
    eta, nu = pl.vessel_state("a")
    assert eta[0] > 0.1 and abs(eta[1]) < 1e-9 and abs(eta[2]) < 1e-9 and nu[0] > 0
    pl.reset()
    pl.set_thrust("a", [0, 0, 2, -2])   # tau = [0, 0, b/2*2 + b/2*2] > 0
    pl.advance(2.0)
    eta, nu = pl.vessel_state("a")
    assert eta[2] > 0.05 and nu[2] > 0 and np.hypot(eta[0], eta[1]) < 1e-9
    pl.reset()
    pl.set_thrust("a", [0, 0, 3, 3])    # sway thrust to starboard moves east at psi = 0
    pl.advance(2.0)
    eta, _ = pl.vessel_state("a")
    assert eta[1] > 0.05
    # and the MuJoCo world is NWU: north = +X, east = -Y
    q = pl.data.qpos[:3]
    assert q[1] == pytest.approx(-eta[1])


def test_frames_roundtrip():
    rng = np.random.default_rng(3)
    q = rng.normal(size=(50, 3))
    nu = rng.normal(size=(50, 3))
    np.testing.assert_allclose(frames.world_to_ned_pose(frames.ned_to_world_pose(q)), q)
    rates = frames.body_ned_to_world_rates(frames.ned_to_world_pose(q), nu)
    np.testing.assert_allclose(frames.world_rates_to_body_ned(frames.ned_to_world_pose(q), rates), nu,
                               atol=1e-12)


@pytest.mark.parametrize("speed", [0.5, 0.3])
def test_contact_impulse_beam_on_vs_bow_on(vessel_params, speed):
    """Beam-on the wall sees m22, bow-on m11: impulse ratio m22/m11 within 10 %."""
    cmap = map_from_dict({"name": "w", "walls": [{"name": "north", "points": [[5, -20], [5, 20]]}],
                          "wall_thickness": 0.5})
    impulse = {}
    for case, psi, nu, half in (("bow", 0.0, (speed, 0, 0), vessel_params.hull_length / 2),
                                ("beam", -np.pi / 2, (0, speed, 0), vessel_params.hull_beam / 2)):
        pl = Plant([("boat", vessel_params)], cmap)
        pl.reset({"boat": ((4.75 - half - 0.03, 0.0, psi), nu)})
        pl.advance(3.0)
        ev = pl.contacts.events
        assert len(ev) == 1 and ev[0].kind == "wall" and ev[0].body_b == "north"
        assert ev[0].max_penetration < 0.02     # nearly non-penetrating
        impulse[case] = ev[0].impulse
        eta, _ = pl.vessel_state("boat")
        assert eta[0] < 4.75 - half + 0.02      # did not pass through
    ratio = impulse["beam"] / impulse["bow"]
    assert ratio == pytest.approx(vessel_params.m22 / vessel_params.m11, rel=0.10)


def test_hull_hull_contact_is_reported(vessel_params):
    pl = Plant([("a", vessel_params), ("b", vessel_params)])
    pl.reset({"a": ((0, 0, 0), (0.5, 0, 0)), "b": ((1.2, 0, np.pi), (0.5, 0, 0))})
    pl.advance(2.0)
    kinds = [e.kind for e in pl.contacts.events]
    assert "vessel" in kinds
    ev = [e for e in pl.contacts.events if e.kind == "vessel"][0]
    assert {ev.body_a, ev.body_b} == {"a", "b"} and ev.impulse > 0


@pytest.mark.parametrize("map_name", ["marineterrein", "canal_bridge", None])
def test_scenes_compile_and_step_without_warnings(vessel_params, map_name):
    cmap = load_map(map_path(map_name)) if map_name else None
    pl = Plant([(f"v{i}", vessel_params) for i in range(3)], cmap)
    rng = np.random.default_rng(5)
    start = {"v0": ((20, 30, 0.3), (0, 0, 0)), "v1": ((25, 40, 0), (0, 0, 0)),
             "v2": ((30, 50, -0.5), (0, 0, 0))}
    if map_name == "canal_bridge":
        start = {"v0": ((20, 0, 0), (0, 0, 0)), "v1": ((25, 3, 0), (0, 0, 0)), "v2": ((30, -3, 0), (0, 0, 0))}
    pl.reset(start)
    for _ in range(20):
        for n in pl.vessel_names:
            pl.set_thrust(n, rng.uniform(-20, 20, size=4))
        pl.advance(0.5)
    assert pl.time == pytest.approx(10.0)
    for w in range(len(pl.data.warning)):
        assert pl.data.warning[w].number == 0, mujoco.mjtWarning(w).name
    m = pl.model
    for objtype, count in ((mujoco.mjtObj.mjOBJ_BODY, m.nbody), (mujoco.mjtObj.mjOBJ_JOINT, m.njnt),
                           (mujoco.mjtObj.mjOBJ_GEOM, m.ngeom), (mujoco.mjtObj.mjOBJ_SITE, m.nsite),
                           (mujoco.mjtObj.mjOBJ_ACTUATOR, m.nu), (mujoco.mjtObj.mjOBJ_TENDON, m.ntendon),
                           (mujoco.mjtObj.mjOBJ_LIGHT, m.nlight), (mujoco.mjtObj.mjOBJ_MESH, m.nmesh)):
        for i in range(count):
            if objtype == mujoco.mjtObj.mjOBJ_BODY and i == 0:
                continue  # the world body
            assert mujoco.mj_id2name(m, objtype, i), f"unnamed {objtype.name} {i}"


def test_standalone_model_files_compile(root):
    for xml in sorted((root / "models").glob("*/*.xml")):
        m = mujoco.MjModel.from_xml_path(str(xml))
        d = mujoco.MjData(m)
        rng = np.random.default_rng(0)
        for _ in range(500):
            d.ctrl[:] = rng.uniform(-20, 20, size=m.nu)
            mujoco.mj_step(m, d)
        assert all(d.warning[w].number == 0 for w in range(len(d.warning))), xml


def test_model_file_numbers_equal_params_yaml(root, vessel_params):
    """The standalone roboat.xml carries the same numbers the builder writes from params.yaml."""
    from testbed.plant.vessel_model import build_vessel

    m_file = mujoco.MjModel.from_xml_path(str(root / "models/roboat/roboat.xml"))
    built = build_vessel("x", vessel_params)
    m_built = mujoco.MjModel.from_xml_string(built.to_xml_string())
    for attr in ("body_mass", "body_inertia", "dof_armature", "tendon_armature", "site_pos",
                 "geom_size", "geom_pos", "actuator_ctrlrange", "actuator_gear"):
        np.testing.assert_allclose(getattr(m_file, attr), getattr(m_built, attr), atol=1e-9, err_msg=attr)


def test_plant_and_design_model_share_parameters(vessel_params, design_params):
    for k in ("m11", "m22", "m33", "Xu", "Yv", "Nr", "a", "b", "thrust_min", "thrust_max"):
        assert getattr(vessel_params, k) == getattr(design_params, k)


def test_quadratic_damping_option_known_terminal_speeds(vessel_params):
    """Straight surge: Xu u + Xuu u^2 = 2F; pure sway: Yv v + Kcf L v^2 = 2F (strip theory)."""
    p = vessel_params
    for thrust, axis, lin, quad in (([6, 6, 0, 0], 0, p.Xu, p.Xuu),
                                    ([0, 0, 3, 3], 1, p.Yv, p.crossflow_k * p.hull_length)):
        pl = Plant([("a", p)], options=PlantOptions(quadratic_damping=True))
        pl.set_thrust("a", thrust)
        pl.advance(40.0)
        _, nu = pl.vessel_state("a")
        F = sum(thrust)
        expected = (-lin + np.sqrt(lin ** 2 + 4 * quad * F)) / (2 * quad)
        assert nu[axis] == pytest.approx(expected, rel=1e-4)
        nominal = Plant([("a", p)])
        nominal.set_thrust("a", thrust)
        nominal.advance(40.0)
        assert nominal.vessel_state("a")[1][axis] == pytest.approx(F / lin, rel=1e-4)


def test_diverging_state_is_reported(vessel_params):
    from testbed.plant.plant import PlantDiverged

    pl = Plant([("a", vessel_params)])
    pl.data.qvel[0] = np.nan
    with pytest.raises(PlantDiverged, match="the plant diverged"):
        pl.step()


def test_vessel_state_fast_path_equals_frames(vessel_params):
    pl = Plant([("a", vessel_params)])
    rng = np.random.default_rng(9)
    for _ in range(20):
        eta, nu = rng.normal(size=3) * 5, rng.normal(size=3)
        pl.set_state("a", eta, nu)
        q = pl.data.qpos[:3].copy()
        qd = pl.data.qvel[:3].copy()
        e2, n2 = pl.vessel_state("a")
        np.testing.assert_allclose(e2, frames.world_to_ned_pose(q), atol=1e-12)
        np.testing.assert_allclose(n2, frames.world_rates_to_body_ned(q, qd), atol=1e-12)
        np.testing.assert_allclose(e2, eta, atol=1e-12)
        np.testing.assert_allclose(n2, nu, atol=1e-12)


def test_vectorised_clearance_equals_the_pointwise_one():
    """KPIs use CanalMap.clearances (one call per record); it must give the pointwise figures
    (to 1e-12 m; the arithmetic per segment is the same)."""
    import numpy as np

    from testbed.scenario.schema import build_map, load

    for name in ("S1", "E2"):
        sc, _ = load(name)
        cmap = build_map(sc)
        rng = np.random.default_rng(7)
        P = np.c_[rng.uniform(-20, 120, 500), rng.uniform(-20, 120, 500)]
        inside = [ob.center if ob.polygon is None else ob.polygon.mean(axis=0) for ob in cmap.obstacles]
        P = np.vstack([P] + [np.asarray(c, dtype=float)[None] for c in inside])
        pointwise = np.array([cmap.clearance(p) for p in P])
        np.testing.assert_allclose(cmap.clearances(P), pointwise, rtol=0, atol=1e-12)
        if inside:                                   # the sign inside an obstacle is kept
            assert (pointwise[-len(inside):] < 0).all()


def test_thrusts_of_all_vessels_are_the_per_vessel_ones(vessel_params):
    pl = Plant([(f"v{i}", vessel_params) for i in range(3)])
    for i in range(3):
        pl.set_thrust(f"v{i}", [1.0 + i, -2.0, 0.5 * i, 3.0])
    pl.step(5)
    names = ["v2", "v0", "v1"]
    u, produced = pl.thrusts(names)
    assert u.shape == produced.shape == (3, 4)
    for k, n in enumerate(names):
        np.testing.assert_array_equal(u[k], pl.thrust(n))
        np.testing.assert_array_equal(produced[k], pl.thrust_actual(n))
