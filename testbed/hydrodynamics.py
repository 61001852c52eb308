"""Hydrodynamics of the planar Roboat plant, applied inside MuJoCo's own step.

What MuJoCo holds (see models/roboat/README.md, "Added mass inside the mass matrix"):

* rigid mass and inertia of the hull body;
* isotropic added mass ``m11 - m_rb`` as armature on both horizontal slide joints and
  ``m33 - I_rb`` on the yaw hinge;
* the sway excess ``m22 - m11`` as the armature of a fixed tendon over the two slide
  joints whose coefficients point along the hull's sway axis.

So MuJoCo's mass matrix is ``T M T^T`` (Table I's M seen in world coordinates) and a
contact sees m22 in sway and m11 in surge. Added mass in the mass matrix is implicit in
the acceleration, so it is exact and unconditionally stable, unlike schemes that apply
it as a force from the previous acceleration.

What this module adds, every time MuJoCo evaluates forces (every RK4 stage):

* a passive generalized force ``f_p = M_mj qdd_F - F`` where ``M_mj`` is the mass matrix
  MuJoCo holds at this stage, ``F`` the generalized thrust and applied force, and
  ``qdd_F`` the world-frame acceleration of the Fossen model, eq. (1)-(7), for the same
  state and forces. MuJoCo then computes ``qdd = M_mj^-1 (F + f_p) = qdd_F`` in free
  water, exactly, whatever the tendon's aim; contacts add ``M_mj^-1 J^T lambda``.
* with a water current V_c (NED, uniform or sampled at the hull), the Fossen model is
  written in the relative velocity nu_r = nu - R' V_c: M nu_r_dot + C(nu_r) nu_r + D nu_r =
  tau (exact for an irrotational constant current, Fossen 2021 sec. 10.3, because the
  rigid-body terms cancel and a22 - a11 = m22 - m11), nu_dot = nu_r_dot + nu_c_dot;
* the tendon is re-aimed along the current sway axis (it takes effect from the next
  mass-matrix evaluation; the free-water result above does not depend on it).

The callback is a numba ``cfunc``: MuJoCo calls it without the Python GIL. It reads the
per-plant context from ``mjData.userdata`` (written by :func:`write_context`), so any
number of plants and copies of mjData work in one process. Field offsets inside the
mjData/mjModel structs are found once per process by scanning for known array addresses.
"""

from __future__ import annotations

import ctypes
import dataclasses
import math
import threading

import mujoco
import numpy as np

MAGIC = 20210621.0
"""userdata[0] of a data that carries a hydrodynamic context (ECC 2021 paper date)."""
HEADER = 4
"""userdata[0] magic, [1] number of vessels, [2] stride, [3] reserved."""

# Per-vessel context block layout (offsets inside the block).
Q_ADR = 0          # 3 qpos addresses X, Y, theta
V_ADR = 3          # 3 dof addresses
M_IDX = 6          # 6 indices into mjData.M (CSR values): (0,0) (1,0) (1,1) (2,0) (2,1) (2,2); -1 absent
WRAP = 12          # wrap_prm index of the X-slide coefficient, and of the Y-slide coefficient
PAR = 14           # m11 m22 m33 Xu Yv Nr
QUAD = 20          # quadratic damping on (0/1), Xuu, Kcf = 0.5 rho Cd T, half length
WMAP = 24          # 3x4 body-NED wrench per unit actuator force (row-major)
ACT_ID = 36        # 4 actuator ids
ACT_SRC = 40       # 4: -1 -> force = ctrl, k >= 0 -> force = act[k]
F_LO = 44          # 4 lower force limits
F_HI = 48          # 4 upper force limits
CURRENT = 52       # NED current velocity (Vx, Vy), m/s; 0 in the nominal plant
THR = 56           # 4 x THR_N thruster-dynamics parameters (see testbed/thrusters.py)
THR_N = 6          # time constant s, rate limit N/s, deadband N, reverse gain -, gain -, mode
STRIDE = THR + 4 * THR_N

# thruster modes (THR slot 5)
MODE_OK, MODE_DEAD, MODE_STUCK = 0.0, 1.0, 2.0

N_GAUSS = 8
_GX, _GW = np.polynomial.legendre.leggauss(N_GAUSS)


def userdata_size(n_vessels: int) -> int:
    return HEADER + STRIDE * n_vessels


# --------------------------------------------------------------------------------------
# struct offsets (one scan per process)

_OFFSETS: dict[str, int] | None = None
_LOCK = threading.Lock()

_PROBE_XML = """
<mujoco model="offset_probe">
  <size nuserdata="1"/>
  <worldbody>
    <body name="b">
      <joint name="x" type="slide" axis="1 0 0"/>
      <joint name="y" type="slide" axis="0 1 0"/>
      <geom name="g" type="sphere" size="0.1" mass="1"/>
      <site name="s"/>
    </body>
  </worldbody>
  <tendon><fixed name="t"><joint joint="x" coef="1"/><joint joint="y" coef="1"/></fixed></tendon>
  <actuator><general name="a" site="s" gear="1 0 0 0 0 0" dyntype="filter" dynprm="0.1"/></actuator>
</mujoco>
"""


def _scan(addr: int, targets: dict[str, int], limit: int = 1 << 22) -> dict[str, int]:
    found: dict[str, int] = {}
    off, step = 0, 4096
    while len(found) < len(targets) and off < limit:
        words = np.frombuffer(ctypes.string_at(addr + off, step), dtype=np.uint64)
        for name, val in targets.items():
            if name not in found:
                hit = np.nonzero(words == np.uint64(val))[0]
                if hit.size:
                    found[name] = off + 8 * int(hit[0])
        off += step
    missing = set(targets) - set(found)
    if missing:
        raise RuntimeError(f"could not locate mjData/mjModel fields {sorted(missing)} "
                           f"in MuJoCo {mujoco.__version__}")
    return found


def struct_offsets() -> dict[str, int]:
    """Byte offsets of the pointer fields the callback reads, in this MuJoCo build."""
    global _OFFSETS
    with _LOCK:
        if _OFFSETS is None:
            m = mujoco.MjModel.from_xml_string(_PROBE_XML)
            d = mujoco.MjData(m)
            dfields = ("qpos", "qvel", "act", "ctrl", "qfrc_applied", "userdata", "M",
                       "qfrc_passive")
            od = _scan(d._address, {f: getattr(d, f).ctypes.data for f in dfields})
            om = _scan(m._address, {"wrap_prm": m.wrap_prm.ctypes.data})
            _OFFSETS = {**{f"d_{k}": v for k, v in od.items()}, "m_wrap_prm": om["wrap_prm"]}
        return _OFFSETS


# --------------------------------------------------------------------------------------
# the callback

_CALLBACK = None


def _build_callback():
    import numba
    from numba import types
    from numba.core import cgutils  # noqa: F401  (llvm helpers)
    from numba.extending import intrinsic

    off = struct_offsets()
    D_QPOS, D_QVEL, D_ACT, D_CTRL = off["d_qpos"], off["d_qvel"], off["d_act"], off["d_ctrl"]
    D_QFRC_APPLIED, D_USERDATA = off["d_qfrc_applied"], off["d_userdata"]
    D_M, D_QFRC_PASSIVE, M_WRAP = off["d_M"], off["d_qfrc_passive"], off["m_wrap_prm"]
    gx = tuple(float(v) for v in _GX)
    gw = tuple(float(v) for v in _GW)
    f64p = types.CPointer(types.float64)

    @intrinsic
    def _addr(typingctx, p):
        sig = types.int64(types.voidptr)

        def codegen(context, builder, signature, args):
            return builder.ptrtoint(args[0], context.get_value_type(types.int64))
        return sig, codegen

    @intrinsic
    def _load_ptr(typingctx, a):
        # *(double**)(a): read a pointer field of a struct at address a
        sig = f64p(types.int64)

        def codegen(context, builder, signature, args):
            pty = context.get_value_type(f64p)
            slot = builder.inttoptr(args[0], pty.as_pointer())
            return builder.load(slot)
        return sig, codegen

    @intrinsic
    def _is_null(typingctx, p):
        sig = types.boolean(f64p)

        def codegen(context, builder, signature, args):
            return builder.icmp_unsigned("==", builder.ptrtoint(args[0], context.get_value_type(types.int64)),
                                         context.get_constant(types.int64, 0))
        return sig, codegen

    GX = np.array(gx)
    GW = np.array(gw)
    carray = numba.carray

    @numba.njit(inline="always")
    def _thrust_of_act(a, ud, o):
        """Force of a thruster with dynamics from its state a (the filtered command, N)."""
        mode = ud[o + 5]
        if mode == MODE_DEAD:
            return 0.0
        if a < 0.0:
            a = a * ud[o + 3]
        return a * ud[o + 4]

    @numba.njit
    def _find(udp, act_id):
        """(block offset, thruster index) of an actuator id, or (-1, -1)."""
        head = carray(udp, HEADER)
        if head[0] != MAGIC or head[2] != STRIDE:
            return -1, -1
        nves = int(head[1])
        ud = carray(udp, HEADER + STRIDE * nves)
        for j in range(nves):
            b = HEADER + STRIDE * j
            for k in range(4):
                if int(ud[b + ACT_ID + k]) == act_id:
                    return b, k
        return -1, -1

    @numba.cfunc(types.float64(types.voidptr, types.voidptr, types.int32), nopython=True,
                 error_model="numpy")
    def act_dyn(mptr, dptr, act_id):
        """d(act)/dt: first-order lag to the (clamped, dead-banded) command, rate-limited."""
        da = _addr(dptr)
        udp = _load_ptr(da + D_USERDATA)
        if _is_null(udp):
            return 0.0
        b, k = _find(udp, act_id)
        if b < 0:
            return 0.0
        head = carray(udp, HEADER)
        ud = carray(udp, HEADER + STRIDE * int(head[1]))
        o = b + THR + THR_N * k
        if ud[o + 5] == MODE_STUCK:
            return 0.0
        ctrl = _load_ptr(da + D_CTRL)
        act = _load_ptr(da + D_ACT)
        cmd = ctrl[act_id]
        lo = ud[b + F_LO + k]; hi = ud[b + F_HI + k]
        if cmd < lo:
            cmd = lo
        elif cmd > hi:
            cmd = hi
        if abs(cmd) < ud[o + 2]:
            cmd = 0.0
        a = act[int(ud[b + ACT_SRC + k])]
        rate = (cmd - a) / ud[o + 0]
        lim = ud[o + 1]
        if rate > lim:
            rate = lim
        elif rate < -lim:
            rate = -lim
        return rate

    @numba.cfunc(types.float64(types.voidptr, types.voidptr, types.int32), nopython=True,
                 error_model="numpy")
    def act_bias(mptr, dptr, act_id):
        """Actuator force of a thruster with dynamics (gain 0, bias = force)."""
        da = _addr(dptr)
        udp = _load_ptr(da + D_USERDATA)
        if _is_null(udp):
            return 0.0
        b, k = _find(udp, act_id)
        if b < 0:
            return 0.0
        head = carray(udp, HEADER)
        ud = carray(udp, HEADER + STRIDE * int(head[1]))
        act = _load_ptr(da + D_ACT)
        return _thrust_of_act(act[int(ud[b + ACT_SRC + k])], ud, b + THR + THR_N * k)

    @numba.cfunc(types.void(types.voidptr, types.voidptr), nopython=True, error_model="numpy")
    def passive(mptr, dptr):
        da = _addr(dptr)
        ma = _addr(mptr)
        udp = _load_ptr(da + D_USERDATA)
        if _is_null(udp):
            return
        head = carray(udp, HEADER)
        if head[0] != MAGIC or head[2] != STRIDE:
            return
        nves = int(head[1])
        ud = carray(udp, HEADER + STRIDE * nves)
        qpos = _load_ptr(da + D_QPOS)
        qvel = _load_ptr(da + D_QVEL)
        ctrl = _load_ptr(da + D_CTRL)
        act = _load_ptr(da + D_ACT)
        qfa = _load_ptr(da + D_QFRC_APPLIED)
        qfp = _load_ptr(da + D_QFRC_PASSIVE)
        Mv = _load_ptr(da + D_M)
        wrap = _load_ptr(ma + M_WRAP)
        for j in range(nves):
            b = HEADER + STRIDE * j
            iqx = int(ud[b + Q_ADR]); iqt = int(ud[b + Q_ADR + 2])
            ivx = int(ud[b + V_ADR]); ivy = int(ud[b + V_ADR + 1]); ivt = int(ud[b + V_ADR + 2])
            th = qpos[iqt]
            c = math.cos(th); s = math.sin(th)
            xd = qvel[ivx]; yd = qvel[ivy]; td = qvel[ivt]
            # body velocities, NED (FRD body): u forward, v starboard, r clockwise
            u = c * xd + s * yd
            v = -(-s * xd + c * yd)
            r = -td
            # thrust: actuator forces as MuJoCo will apply them (clamped), mapped to a body wrench
            tx = 0.0; ty = 0.0; tn = 0.0
            for k in range(4):
                src = int(ud[b + ACT_SRC + k])
                lo = ud[b + F_LO + k]; hi = ud[b + F_HI + k]
                if src < 0:
                    f = ctrl[int(ud[b + ACT_ID + k])]
                else:
                    f = _thrust_of_act(act[src], ud, b + THR + THR_N * k)
                if f < lo:
                    f = lo
                elif f > hi:
                    f = hi
                tx += ud[b + WMAP + k] * f
                ty += ud[b + WMAP + 4 + k] * f
                tn += ud[b + WMAP + 8 + k] * f
            # applied generalized force (disturbances), world -> body NED
            fx = qfa[ivx]; fy = qfa[ivy]; ft = qfa[ivt]
            ax_b = c * fx + s * fy
            ay_b = -(-s * fx + c * fy)
            an_b = -ft
            m11 = ud[b + PAR]; m22 = ud[b + PAR + 1]; m33 = ud[b + PAR + 2]
            Xu = ud[b + PAR + 3]; Yv = ud[b + PAR + 4]; Nr = ud[b + PAR + 5]
            # velocity relative to the water (uniform current, NED)
            cxn = ud[b + CURRENT]; cyn = ud[b + CURRENT + 1]
            # NED heading psi = -th: current in body NED = R(psi)^T [cxn, cyn]
            ur = u - (c * cxn - s * cyn)
            vr = v - (s * cxn + c * cyn)
            # Fossen eq. (1): M nu_dot = tau - C(nu_r) nu_r - D nu_r (- quadratic drag)
            hx = tx + ax_b + m22 * vr * r - Xu * ur
            hy = ty + ay_b - m11 * ur * r - Yv * vr
            hn = tn + an_b - (m22 - m11) * ur * vr - Nr * r
            if ud[b + QUAD] > 0.0:
                hx -= ud[b + QUAD + 1] * abs(ur) * ur
                kcf = ud[b + QUAD + 2]; L2 = ud[b + QUAD + 3]
                sy = 0.0; sn = 0.0
                for g in range(GX.shape[0]):
                    xg = GX[g] * L2
                    vl = vr + xg * r
                    fl = GW[g] * L2 * kcf * abs(vl) * vl
                    sy += fl
                    sn += xg * fl
                hy -= sy
                hn -= sn
            # nu_r_dot; the current's own body-frame rate adds S(r)-rotation of nu_c
            # (irrotational uniform current: nu_c_dot = [r v_c, -r u_c, 0], Fossen 2021 sec. 10.3)
            ucb = u - ur; vcb = v - vr
            du = hx / m11 + r * vcb; dv = hy / m22 - r * ucb; dr = hn / m33
            # world-frame acceleration of the Fossen model (FLU body: v_flu = -v, r_flu = -r)
            vf = -v; dvf = -dv
            qa0 = c * du - s * dvf - td * (s * u + c * vf)
            qa1 = s * du + c * dvf + td * (c * u - s * vf)
            qa2 = -dr
            # the generalized force that produces it with MuJoCo's mass matrix
            i00 = int(ud[b + M_IDX]); i10 = int(ud[b + M_IDX + 1]); i11 = int(ud[b + M_IDX + 2])
            i20 = int(ud[b + M_IDX + 3]); i21 = int(ud[b + M_IDX + 4]); i22 = int(ud[b + M_IDX + 5])
            M00 = Mv[i00]; M11 = Mv[i11]; M22 = Mv[i22]
            M10 = Mv[i10] if i10 >= 0 else 0.0
            M20 = Mv[i20] if i20 >= 0 else 0.0
            M21 = Mv[i21] if i21 >= 0 else 0.0
            g0 = M00 * qa0 + M10 * qa1 + M20 * qa2
            g1 = M10 * qa0 + M11 * qa1 + M21 * qa2
            g2 = M20 * qa0 + M21 * qa1 + M22 * qa2
            # minus what MuJoCo applies itself: thrust (world) and qfrc_applied
            tyf = -ty; tnf = -tn
            F0 = c * tx - s * tyf
            F1 = s * tx + c * tyf
            F2 = tnf
            qfp[ivx] += g0 - F0 - fx
            qfp[ivy] += g1 - F1 - fy
            qfp[ivt] += g2 - F2 - ft
            # re-aim the sway tendon along the hull's sway axis (world Y of the body)
            iw = int(ud[b + WRAP]); jw = int(ud[b + WRAP + 1])
            wrap[iw] = -s
            wrap[jw] = c

    return passive, act_dyn, act_bias


def callback():
    """The compiled passive callback (compiled once per process, about a second)."""
    global _CALLBACK
    with _LOCK:
        need = _CALLBACK is None
    if need:
        cb = _build_callback()
        with _LOCK:
            if _CALLBACK is None:
                _CALLBACK = cb
    return _CALLBACK


def install() -> None:
    """Install the hydrodynamics callback as MuJoCo's (process-global) passive callback.

    Datas without a hydrodynamic context in userdata are left untouched by it, so bare
    models can be stepped in the same process.
    """
    passive, dyn, bias = callback()
    if mujoco.get_mjcb_passive() is not passive.ctypes:
        mujoco.set_mjcb_passive(passive.ctypes)
    if mujoco.get_mjcb_act_dyn() is not dyn.ctypes:
        mujoco.set_mjcb_act_dyn(dyn.ctypes)
    if mujoco.get_mjcb_act_bias() is not bias.ctypes:
        mujoco.set_mjcb_act_bias(bias.ctypes)


@dataclasses.dataclass(frozen=True)
class VesselHydro:
    """Hydrodynamic context of one vessel in a compiled model."""

    qpos_adr: tuple[int, int, int]
    dof_adr: tuple[int, int, int]
    m_idx: tuple[int, int, int, int, int, int]
    wrap_adr: tuple[int, int]
    params: tuple[float, float, float, float, float, float]   # m11 m22 m33 Xu Yv Nr
    quadratic: bool
    Xuu: float          # N s^2/m^2
    Kcf: float          # N s^2/m^3: 0.5 rho Cd T per unit length
    half_length: float  # m
    wrench_map: np.ndarray   # (3, 4) body NED wrench per unit actuator force
    actuator_ids: tuple[int, int, int, int]
    act_src: tuple[int, int, int, int]
    force_lo: tuple[float, float, float, float]
    force_hi: tuple[float, float, float, float]
    current_ned: tuple[float, float] = (0.0, 0.0)
    thrusters: tuple = ()
    """Per thruster (time constant s, rate limit N/s, deadband N, reverse gain, gain, mode)."""


def csr_index(m: mujoco.MjModel, row: int, col: int) -> int:
    """Index of M(row, col) (row >= col) in mjData.M, or -1 when structurally zero."""
    adr, nnz = int(m.M_rowadr[row]), int(m.M_rownnz[row])
    cols = m.M_colind[adr:adr + nnz]
    hit = np.nonzero(cols == col)[0]
    return adr + int(hit[0]) if hit.size else -1


def write_context(d: mujoco.MjData, vessels: list[VesselHydro]) -> None:
    """Write the hydrodynamic context of all vessels into d.userdata."""
    need = userdata_size(len(vessels))
    if d.userdata.size < need:
        raise ValueError(f"model has nuserdata={d.userdata.size}, needs {need} for "
                         f"{len(vessels)} vessel(s)")
    ud = d.userdata
    ud[:] = 0.0
    ud[0], ud[1], ud[2] = MAGIC, len(vessels), STRIDE
    for j, vh in enumerate(vessels):
        b = HEADER + STRIDE * j
        ud[b + Q_ADR:b + Q_ADR + 3] = vh.qpos_adr
        ud[b + V_ADR:b + V_ADR + 3] = vh.dof_adr
        ud[b + M_IDX:b + M_IDX + 6] = vh.m_idx
        ud[b + WRAP:b + WRAP + 2] = vh.wrap_adr
        ud[b + PAR:b + PAR + 6] = vh.params
        ud[b + QUAD:b + QUAD + 4] = (1.0 if vh.quadratic else 0.0, vh.Xuu, vh.Kcf, vh.half_length)
        ud[b + WMAP:b + WMAP + 12] = np.asarray(vh.wrench_map, dtype=float).reshape(12)
        ud[b + ACT_ID:b + ACT_ID + 4] = vh.actuator_ids
        ud[b + ACT_SRC:b + ACT_SRC + 4] = vh.act_src
        ud[b + F_LO:b + F_LO + 4] = vh.force_lo
        ud[b + F_HI:b + F_HI + 4] = vh.force_hi
        ud[b + CURRENT:b + CURRENT + 2] = vh.current_ned
        for k, prm in enumerate(vh.thrusters or ((1.0, 1e9, 0.0, 1.0, 1.0, MODE_OK),) * 4):
            ud[b + THR + THR_N * k:b + THR + THR_N * (k + 1)] = prm


def set_thruster(d: mujoco.MjData, vessel_index: int, thruster: int, *, gain: float | None = None,
                 mode: float | None = None) -> None:
    """Change one thruster's gain or mode (MODE_OK / MODE_DEAD / MODE_STUCK) mid-run (faults)."""
    o = HEADER + STRIDE * vessel_index + THR + THR_N * thruster
    if gain is not None:
        d.userdata[o + 4] = gain
    if mode is not None:
        d.userdata[o + 5] = mode


def set_current(d: mujoco.MjData, vessel_index: int, current_ned) -> None:
    """Set the uniform water velocity (NED, m/s) the hydrodynamics of one vessel see."""
    b = HEADER + STRIDE * vessel_index
    d.userdata[b + CURRENT:b + CURRENT + 2] = current_ned
