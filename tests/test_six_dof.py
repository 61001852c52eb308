"""The 6-DOF option of the plant (PlantOptions(six_dof=True)), models/roboat/README.md "6-DOF option".

Heave, roll and pitch of the free hull against its hydrostatics: equilibrium at the draft,
the free roll / heave / pitch periods against T = 2 pi sqrt((I + A) / C), and the planar
motion against the nominal 3-DOF plant.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from testbed.plant.plant import Plant, PlantOptions
from testbed.plant.vessel_model import G, SixDofSettings, hydrostatics

PERIOD_RTOL = 0.01
"""Measured damped period vs the hydrostatic prediction. The prediction is exact for the
linearised box (the column grid integrates the waterplane exactly); what is left is the
wall-sided nonlinearity at the initial amplitude (GZ = sin phi (GM + BM tan^2 phi / 2):
+0.03 % in roll at 0.05 rad) and RK4 at 4 ms; measured differences are below 0.1 %."""


@pytest.fixture(scope="module")
def six(vessel_params):
    return Plant([("a", vessel_params)], options=PlantOptions(six_dof=True))


def _periods(t: np.ndarray, x: np.ndarray) -> np.ndarray:
    """Full periods from the upward and downward zero crossings (linear interpolation)."""
    k = np.nonzero((x[:-1] > 0) != (x[1:] > 0))[0]
    tc = t[k] + (t[k + 1] - t[k]) * x[k] / (x[k] - x[k + 1])
    return 2.0 * np.diff(tc)


def _free_oscillation(plant: Plant, pose6, index: int, duration: float):
    plant.reset()
    plant.set_pose6("a", pose6)
    n = int(round(duration / plant.model.opt.timestep))
    t, x = np.empty(n), np.empty(n)
    for k in range(n):
        plant.step(1)
        t[k] = plant.time
        x[k] = plant.vessel_pose6("a")[index]
    return t, x


def test_hydrostatic_numbers(vessel_params):
    """The README's derivation (box L x B, draft T, COM on the waterline)."""
    p = vessel_params
    hs = hydrostatics(p)
    assert hs.volume == pytest.approx(p.rigid_mass / p.water_density)
    assert hs.block_coefficient * p.water_density * p.hull_length * p.hull_beam * p.draft == \
        pytest.approx(p.rigid_mass)
    assert hs.GM_T == pytest.approx(p.draft / 2 + p.hull_beam ** 2 / (12 * p.draft) - p.draft)
    assert hs.GM_T == pytest.approx(0.4646, abs=1e-4)
    assert hs.GM_L == pytest.approx(1.9111, abs=1e-4)
    assert hs.period("roll") == pytest.approx(0.640, abs=1e-3)


def test_floats_at_its_draft_upright(six, vessel_params):
    """Released 5 mm high with 0.02 rad roll and 0.01 rad pitch, the hull settles at the
    params.yaml draft (buoyancy of C_b L B T = m / rho, exactly) with zero roll and pitch."""
    six.reset()
    six.set_pose6("a", [0.0, 0.0, -0.005, 0.02, 0.01, 0.3])
    six.advance(40.0)
    x, y, z, roll, pitch, psi = six.vessel_pose6("a")
    sinkage = vessel_params.draft + z     # keel depth below the water plane
    assert sinkage == pytest.approx(vessel_params.draft, abs=1e-4)
    assert abs(roll) < 1e-4 and abs(pitch) < 1e-4
    assert psi == pytest.approx(0.3, abs=1e-6)
    assert np.all(np.abs(six.vessel_velocity6("a")) < 1e-3)
    # at rest on the design waterline the buoyancy carries the weight to rounding
    six.reset()
    six.step(1)
    jz = six._vadr6[0][0]
    assert six.data.qfrc_passive[jz] == pytest.approx(vessel_params.rigid_mass * G, rel=1e-12)
    assert six.vessel_pose6("a")[2] == pytest.approx(0.0, abs=1e-12)


def test_roll_period_matches_hydrostatics(six):
    """Free roll from 0.05 rad: T = 2 pi sqrt((I_xx + A44) / (rho g V GM_T)) / sqrt(1 - zeta^2)."""
    hs = six.hydrostatics("a")
    t, roll = _free_oscillation(six, [0, 0, 0, 0.05, 0, 0], 3, 6.0)
    periods = _periods(t, roll)
    assert len(periods) >= 10
    predicted = hs.period("roll", damped=True)
    assert predicted == pytest.approx(2 * math.pi * math.sqrt((hs.I_xx + hs.A44) / hs.C44)
                                      / math.sqrt(1 - 0.05 ** 2))
    assert np.median(periods) == pytest.approx(predicted, rel=PERIOD_RTOL)
    # and it decays at the documented damping ratio: log decrement 2 pi zeta / sqrt(1 - zeta^2)
    peaks = [roll[(t > k * predicted) & (t < (k + 1) * predicted)].max() for k in range(4)]
    delta = np.log(peaks[0] / peaks[3]) / 3
    assert delta == pytest.approx(2 * math.pi * 0.05 / math.sqrt(1 - 0.05 ** 2), rel=0.05)


def test_heave_and_pitch_periods_match_hydrostatics(six):
    hs = six.hydrostatics("a")
    t, z = _free_oscillation(six, [0, 0, 0.004, 0, 0, 0], 2, 6.0)
    assert np.median(_periods(t, z)) == pytest.approx(hs.period("heave", damped=True), rel=PERIOD_RTOL)
    t, pitch = _free_oscillation(six, [0, 0, 0, 0, 0.01, 0], 4, 6.0)
    assert np.median(_periods(t, pitch)) == pytest.approx(hs.period("pitch", damped=True),
                                                          rel=PERIOD_RTOL)


def test_planar_run_matches_the_nominal_plant(six, vessel_params):
    """Constant thrust: the planar motion of the 6-DOF hull stays with the 3-DOF plant.

    Table I's model is directionally unstable in straight running above
    u = sqrt(Yv Nr / (m11 (m22 - m11))) = 0.20 m/s (Munk moment; README "6-DOF option"), so
    a rolled start, which perturbs yaw through the rigid-body coupling, is compared at
    0.17 m/s; the 1.33 m/s run starts upright (the thrusters sit below the COM, so the hull
    trims 0.6 mrad bow up)."""
    nominal = Plant([("a", vessel_params)])
    cases = (([4.0, 4.0, 0.0, 0.0], 0.0), ([0.5, 0.5, 0.0, 0.0], 0.03))
    for thrust, roll0 in cases:
        nominal.reset()
        six.reset()
        six.set_pose6("a", [0, 0, 0, roll0, 0, 0])
        for pl in (nominal, six):
            pl.set_thrust("a", thrust)
            pl.advance(20.0)
        eta0, nu0 = nominal.vessel_state("a")
        eta6, nu6 = six.vessel_state("a")
        assert nu6[0] == pytest.approx(nu0[0], rel=0.01)
        assert nu6[0] == pytest.approx(nu0[0], rel=1e-5)        # measured: 2e-7
        assert np.linalg.norm(eta6[:2] - eta0[:2]) < 1e-3
        pose = six.vessel_pose6("a")
        assert abs(pose[3]) < 1e-5 and 0.0 < pose[4] < 1e-3
        # vessel_state stays the planar NED (eta, nu); vessel_velocity6's surge agrees
        assert six.vessel_velocity6("a")[0] == pytest.approx(nu6[0], rel=1e-5)
    # a turn (differential surge thrust and sway thrusters), rolled start
    nominal.reset()
    six.reset()
    six.set_pose6("a", [0, 0, 0, 0.03, 0, 0])
    for pl in (nominal, six):
        pl.set_thrust("a", [5.0, 2.0, 1.0, -1.0])
        pl.advance(20.0)
    (e0, n0), (e6, n6) = nominal.vessel_state("a"), six.vessel_state("a")
    assert np.linalg.norm(e6[:2] - e0[:2]) < 2e-3       # measured 1e-4 m
    assert abs(e6[2] - e0[2]) < 2e-3                     # measured 5e-4 rad after 44 rad
    np.testing.assert_allclose(n6, n0, atol=1e-4)


def test_columns_setting(vessel_params):
    """A coarser or finer column grid gives the same hydrostatics (Gauss-Legendre columns)."""
    for cols in ((2, 2), (16, 8)):
        pl = Plant([("a", vessel_params)],
                   options=PlantOptions(six_dof=True, six_dof_settings=SixDofSettings(columns=cols)))
        t, roll = _free_oscillation(pl, [0, 0, 0, 0.05, 0, 0], 3, 3.0)
        assert np.median(_periods(t, roll)) == pytest.approx(
            pl.hydrostatics("a").period("roll", damped=True), rel=PERIOD_RTOL)


def test_six_dof_getters_need_the_option(vessel_params):
    with pytest.raises(ValueError, match=r"6-DOF getters need PlantOptions\(six_dof=True\)"):
        Plant([("a", vessel_params)]).vessel_pose6("a")
