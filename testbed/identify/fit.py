"""System identification of the 3-DOF design model from a log (``testbed identify``).

What it estimates
-----------------
theta = (m11, m22, m33, Xu, Yv, Nr) of eq. (1)-(7) (``controllers/fossen.py``), and with
``options``: ``quadratic`` adds Xuu, Yvv, Nrr (damping Xuu |u| u, Yvv |v| v, Nrr |r| r);
``thrust-gain`` adds a gain k1..k4 per thruster (tau = B diag(k) u, B of eq. (32) from
``FossenParams.B``). Motion cannot tell a stronger hull from weaker thrusters (scaling every
mass, damping and gain by c leaves the equations unchanged), so the gains are estimated
relative to their mean: k1 + k2 + k3 + k4 = 4 (a constraint of the problem).

Input (:func:`load_log`)
------------------------
A CSV with header ``t,x,y,psi,u1,u2,u3,u4`` (+ optional ``u,v,r``; NED, s, m, rad, N): the
thrust of a row acts from its t to the next row's t (the hold of ``testbed replay``'s
thrust input). Or an MCAP from ``testbed run`` / ``testbed replay --out X.mcap``:
``/<vessel>/state`` and ``/<vessel>/thrust``, where the thrust logged at t_i is the command
that acted over (t_{i-1}, t_i] (the runner logs after the physics step), so it is shifted
one row to the CSV convention. Sampling must be uniform (to 1 %). Velocities in the log
are not used by the estimators (a real boat's velocities are filter outputs); they serve
only to check the differentiator and as the initial state of the held-back simulation.

Differentiator (:func:`differentiate`)
--------------------------------------
Savitzky-Golay (scipy.signal.savgol_filter), order 4, on x, y and the unwrapped psi: first
and second derivatives in NED, rotated to the body: u = c xd + s yd, v = -s xd + c yd,
r = psid, udot = c xdd + s ydd + r v, vdot = -s xdd + c ydd - r u, rdot = psidd.
Window: ``--window`` s, or chosen from the log (:func:`choose_diff`): the shortest of
``AUTO_WINDOWS`` (0.7 ... 4.1 s) whose second-derivative noise variance sigma^2 sum h_j^2
(sigma per channel from the residual of a 0.7 s smoothing, corrected for the filter's
centre weight) is at most 5 % of the variance of the smoothed second derivative. On a
noise-free 10 Hz log that is 0.7 s (7 samples): a local quartic is exact for the smooth
response and short against the time constants (1.7-3.3 s), smoothing bias <= 0.06 %. With
RTK-GNSS + compass noise it is 2.5 s: noise in the regressors (errors in variables)
attenuates the LS estimates by about that ratio, and the longer window adds smoothing
bias, so the LS is biased by several % on noisy logs (measured: docs/identification.md);
the output-error refinement has no such bias. Half a window at each end is dropped.

Equation-error least squares (:func:`fit_ls`)
--------------------------------------------
Per sample, the three rows of eq. (1) (signs as in ``controllers.fossen.nu_dot``):

    m11 udot - m22 v r + Xu u (+ Xuu |u| u)          = tau_u
    m22 vdot + m11 u r + Yv v (+ Yvv |v| v)          = tau_v
    m33 rdot + (m22 - m11) u v + Nr r (+ Nrr |r| r)  = tau_r

are linear in theta: A theta = b. The thrust of sample i is not the held value but its
average under the differentiator's own kernel (:func:`thrust_kernel`), so a stepping
thrust and a smoothed acceleration stay consistent (0.15 % -> 0.02 % on the masses).
Rows are weighted per equation by 1 / (residual std of a first fit); columns are scaled
to unit norm; the problem is convex and solved with cvxpy (CLARABEL):
``Minimize(sum_squares(A_s theta_s - b))`` subject to the bounds of :meth:`Model.bounds`,
relative to the vessel's params.yaml: masses and linear damping in [1e-3, 100] x nominal
(positive, and far from any real value of the hull at both ends), quadratic damping in
[0, 100] x nominal (Xuu from params.yaml; Yvv, Nrr have no value there and use
Xuu Yv/Xu, Xuu Nr/Xu as their scale), gains in [0.2, 5] with k1 + k2 + k3 + k4 = 4. A
bound that is active (or, for output error, violated) is reported.

Interval of the LS estimate: moving-block bootstrap (Kuensch 1989) over samples (a
sample's three rows stay together) in blocks of ``block`` samples: twice the lag at which
the mean residual autocorrelation first falls below 0.05, at least two differentiator
windows and 10 samples (residuals of a smoothed-derivative regression are correlated over
about a window, and longer where the model misses something); percentile interval of
``bootstrap`` resamples (default 200) around the full-data estimate, each resample the
same constrained problem (via its normal equations, cvxpy parameters). It measures the
noise-driven spread of the LS estimate, not its errors-in-variables bias: on noisy logs it
does not cover the truth (measured), which is why the output error exists.

Output-error refinement (:func:`fit_output_error`)
-------------------------------------------------
Multiple shooting: the fit data are cut into segments of ``segment`` s (default 10 s; the
Table I hull is directionally unstable above 0.2 m/s, so one long free simulation cannot
be fitted); each segment is simulated (RK4, two substeps per sample interval, thrust held
as logged; numba) from its own initial state, estimated together with theta. Residuals:
x, y, psi simulated minus logged, divided by the per-channel noise std (first from the
smoothing residual, then re-estimated from the output-error residuals, and refitted once;
floor 1e-4 m / rad). ``scipy.optimize.least_squares`` (trf, exact trust region on a
central-difference Jacobian) starts from the LS estimate; masses and linear damping are
log-parametrised (positive by construction), the option parameters linear. Interval: the
sandwich covariance H^-1 Omega H^-1 (H = J'J) with Omega the Newey-West (Bartlett)
long-run covariance of the per-sample scores, bandwidth = the lag at which the residual
autocorrelation falls below 0.05 (1 sample for white sensor noise, where it equals the
Gauss-Newton s^2 (J'J)^-1), theta block; 95 % = estimate +- 1.96 sd. This is the interval
of the output-error point estimate. Measured coverage over 20 noise seeds:
docs/identification.md.
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path
from typing import Sequence

import numpy as np

from controllers.fossen import FossenParams
from testbed.errors import TestbedError
from testbed.logs.csv_io import check_increasing, parse_numbers, read_rows

BASE = ("m11", "m22", "m33", "Xu", "Yv", "Nr")
QUAD = ("Xuu", "Yvv", "Nrr")
GAINS = ("k1", "k2", "k3", "k4")
OPTIONS = ("quadratic", "thrust-gain")
UNITS = {"m11": "kg", "m22": "kg", "m33": "kg m^2", "Xu": "N s/m", "Yv": "N s/m", "Nr": "N m s/rad",
         "Xuu": "N s^2/m^2", "Yvv": "N s^2/m^2", "Nrr": "N m s^2/rad^2",
         "k1": "-", "k2": "-", "k3": "-", "k4": "-"}
CSV_REQUIRED = ("t", "x", "y", "psi", "u1", "u2", "u3", "u4")
CSV_OPTIONAL = ("u", "v", "r")


class IdentifyError(TestbedError):
    """Bad input to the identification: the message names the file, field and what is missing."""


# ----------------------------------------------------------------------------- the log
@dataclasses.dataclass
class IdLog:
    """A log ready for identification: uniform samples, thrust held over [t_i, t_{i+1})."""

    t: np.ndarray                 # (N,) s
    eta: np.ndarray               # (N, 3) x, y (m, NED), psi (rad, unwrapped)
    thrust: np.ndarray            # (N, 4) N, acting from t_i to t_{i+1}
    nu: np.ndarray | None         # (N, 3) logged u, v, r, or None
    source: str
    vessel: str | None = None
    note: str = ""

    @property
    def dt(self) -> float:
        return float((self.t[-1] - self.t[0]) / (len(self.t) - 1))

    def slice(self, i0: int, i1: int) -> "IdLog":
        return IdLog(self.t[i0:i1], self.eta[i0:i1], self.thrust[i0:i1],
                     None if self.nu is None else self.nu[i0:i1], self.source, self.vessel, self.note)


def n_params(options: Sequence[str] = ()) -> int:
    return len(param_names(options))


def param_names(options: Sequence[str] = ()) -> list[str]:
    names = list(BASE)
    if "quadratic" in options:
        names += QUAD
    if "thrust-gain" in options:
        names += GAINS
    return names


def parse_options(text: str | None) -> tuple[str, ...]:
    if not text:
        return ()
    opts = tuple(o.strip() for o in text.split(",") if o.strip())
    bad = [o for o in opts if o not in OPTIONS]
    if bad:
        raise IdentifyError(f"--options {text!r}: unknown option(s) {','.join(bad)}; allowed: {','.join(OPTIONS)}")
    return tuple(o for o in OPTIONS if o in opts)


def _check_finite(path, name: str, a: np.ndarray, t: np.ndarray) -> None:
    bad = ~np.isfinite(a)
    if bad.any():
        i = int(np.argmax(bad))
        raise IdentifyError(f"{path}: {name} at t = {t[i]:.6g} s (sample {i + 1}) is not a finite number")


def _check_time(path, t: np.ndarray, where: str = "column t") -> None:
    d = np.diff(t)
    if (d <= 0).any():
        i = int(np.argmax(d <= 0))
        raise IdentifyError(f"{path}: {where}: time is not increasing at sample {i + 2} "
                            f"(t = {t[i + 1]!r} after {t[i]!r})")


def read_csv_log(path: str | Path) -> IdLog:
    path = Path(path)
    header, rows = read_rows(path, ",".join(CSV_REQUIRED), IdentifyError)
    missing = [c for c in CSV_REQUIRED if c not in header]
    if missing:
        what = "thrust" if all(c.startswith("u") and c[1:].isdigit() for c in missing) else "required"
        raise IdentifyError(f"{path}: row 1 (header): missing {what} column(s) {','.join(missing)}; "
                            f"expected {','.join(CSV_REQUIRED)} (+ optional {','.join(CSV_OPTIONAL)})")
    unknown = [c for c in header if c not in CSV_REQUIRED + CSV_OPTIONAL]
    if unknown:
        raise IdentifyError(f"{path}: row 1 (header): unknown column(s) {','.join(unknown)}; allowed "
                            f"{','.join(CSV_REQUIRED + CSV_OPTIONAL)}")
    if len(set(header)) != len(header):
        raise IdentifyError(f"{path}: row 1 (header): a column appears twice")
    has_nu = [c for c in CSV_OPTIONAL if c in header]
    if has_nu and len(has_nu) != 3:
        raise IdentifyError(f"{path}: row 1 (header): velocities need all of u,v,r (found {','.join(has_nu)})")
    cols = CSV_REQUIRED + (CSV_OPTIONAL if has_nu else ())
    data = parse_numbers(path, header, rows, cols, IdentifyError)
    check_increasing(path, data[:, 0], IdentifyError)
    t = data[:, 0]
    eta = data[:, 1:4].copy()
    if len(eta):
        eta[:, 2] = np.unwrap(eta[:, 2])
    return IdLog(t, eta, data[:, 4:8], data[:, 8:11] if has_nu else None, str(path))


def read_mcap_log(path: str | Path, vessel: str | None = None) -> IdLog:
    from testbed.logs.log_reader import read_run

    path = Path(path)
    rec = read_run(path)                 # LogError (a TestbedError) for a file that is not a log
    vessels = rec.vessels
    if not vessels:
        raise IdentifyError(f"{path}: no /<vessel>/state topic (testbed.VesselState) in the log")
    if vessel is None:
        vessel = vessels[0]
        note = (f"vessel '{vessel}' (the only one)" if len(vessels) == 1 else
                f"vessel '{vessel}' (the first of {', '.join(vessels)}; choose with --vessel)")
    elif vessel not in vessels:
        raise IdentifyError(f"{path}: --vessel {vessel!r}: no such vessel in the log; vessels: {', '.join(vessels)}")
    else:
        note = f"vessel '{vessel}'"
    st = rec.states[vessel]
    if vessel not in rec.thrust or len(rec.thrust[vessel]["t"]) == 0:
        raise IdentifyError(f"{path}: no thrust for vessel '{vessel}': topic /{vessel}/thrust (testbed.Thrust) "
                            "is missing or empty; identification needs the thrust")
    th = rec.thrust[vessel]
    if th["u"].shape[1] != 4:
        raise IdentifyError(f"{path}: /{vessel}/thrust has {th['u'].shape[1]} thrusters; the model has 4 (u1..u4)")
    t = st["t"]
    _check_time(path, t, f"/{vessel}/state t")
    _check_time(path, th["t"], f"/{vessel}/thrust t")
    # match thrust samples to state samples by time (the runner logs both at the same t)
    j = np.searchsorted(th["t"], t - 1e-9)
    ok = (j < len(th["t"])) & (np.abs(th["t"][np.minimum(j, len(th["t"]) - 1)] - t) < 1e-6)
    if not ok.all():
        k = int(np.argmin(ok))
        raise IdentifyError(f"{path}: /{vessel}/thrust has no sample at the state time t = {t[k]:.6g} s "
                            "(state and thrust must be logged together)")
    u = th["u"][j]
    eta = np.stack([st["x"], st["y"], st["psi"]], axis=1)
    nu = np.stack([st["u"], st["v"], st["r"]], axis=1)
    _check_finite(path, f"/{vessel}/state x,y,psi", eta, t)
    _check_finite(path, f"/{vessel}/thrust u1..u4", u, t)
    nu_ok = np.isfinite(nu).all()
    eta = eta.copy()
    eta[:, 2] = np.unwrap(eta[:, 2])
    # logged at t_i: the command over (t_{i-1}, t_i]  ->  hold over [t_i, t_{i+1}) = row i+1
    hold = np.vstack([u[1:], u[-1:]])
    return IdLog(t[:-1], eta[:-1], hold[:-1], nu[:-1] if nu_ok else None, str(path), vessel, note)


def load_log(path: str | Path, vessel: str | None = None, options: Sequence[str] = ()) -> IdLog:
    """Read and validate a log (CSV or MCAP); raise IdentifyError naming what is wrong."""
    path = Path(path)
    if not path.is_file():
        raise IdentifyError(f"{path}: {'is a folder, not a file' if path.is_dir() else 'no such file'}; expected "
                            "an MCAP run log or a CSV t,x,y,psi,u1,u2,u3,u4")
    try:
        with path.open("rb") as fh:
            head = fh.read(8)
    except OSError as exc:
        raise IdentifyError(f"{path}: cannot read: {exc.strerror or exc}") from None
    from testbed.logs.log_reader import MAGIC

    if head == MAGIC:
        log = read_mcap_log(path, vessel)
    else:
        if path.suffix.lower() == ".mcap":
            raise IdentifyError(f"{path}: not an MCAP file (bad magic)")
        if vessel is not None:
            raise IdentifyError(f"{path}: --vessel applies to MCAP logs; a CSV holds one vessel")
        log = read_csv_log(path)
    n = len(log.t)
    names = param_names(options)
    if n < len(names):
        raise IdentifyError(f"{path}: {n} sample(s), fewer than the {len(names)} parameters to estimate "
                            f"({', '.join(names)})")
    dts = np.diff(log.t)
    if dts.max() - dts.min() > 0.01 * dts.mean():
        k = int(np.argmax(np.abs(dts - np.median(dts))))
        raise IdentifyError(f"{path}: column t: sampling is not uniform (interval {dts[k]:.6g} s at "
                            f"t = {log.t[k]:.6g} s, median {np.median(dts):.6g} s); resample to a "
                            "uniform grid")
    return log


def min_samples_for(options: Sequence[str], window_samples: int) -> int:
    """Fewest samples a log needs: the fit part (70 %) must hold a differentiator window
    more than one per parameter after dropping half a window at each end."""
    p = n_params(options)
    return int(math.ceil((p + 2 * window_samples) / 0.7)) + 2


# ----------------------------------------------------------------------------- differentiator
@dataclasses.dataclass(frozen=True)
class DiffSettings:
    window: float = 0.7
    """Savitzky-Golay window, s (rounded to an odd number of samples >= order + 2)."""
    order: int = 4
    """Savitzky-Golay polynomial order."""

    def samples(self, dt: float) -> int:
        w = int(round(self.window / dt))
        w += 1 - w % 2
        return max(w, self.order + 2 + (self.order + 1) % 2)


def differentiate(eta: np.ndarray, dt: float, settings: DiffSettings = DiffSettings()):
    """(nu (N,3), nu_dot (N,3), eta_smooth (N,3)) from NED positions and unwrapped heading."""
    from scipy.signal import savgol_filter

    w = settings.samples(dt)
    o = settings.order
    sm = savgol_filter(eta, w, o, deriv=0, axis=0, mode="interp")
    d1 = savgol_filter(eta, w, o, deriv=1, delta=dt, axis=0, mode="interp")
    d2 = savgol_filter(eta, w, o, deriv=2, delta=dt, axis=0, mode="interp")
    c, s = np.cos(sm[:, 2]), np.sin(sm[:, 2])
    u = c * d1[:, 0] + s * d1[:, 1]
    v = -s * d1[:, 0] + c * d1[:, 1]
    r = d1[:, 2]
    ud = c * d2[:, 0] + s * d2[:, 1] + r * v
    vd = -s * d2[:, 0] + c * d2[:, 1] - r * u
    rd = d2[:, 2]
    return np.stack([u, v, r], 1), np.stack([ud, vd, rd], 1), sm


AUTO_WINDOWS = (0.7, 1.1, 1.5, 2.1, 2.5, 3.1, 4.1)
"""Candidate Savitzky-Golay windows (s, order 4) of the automatic choice, shortest first;
a log sampled faster than 10 Hz is tried first with the fewest samples the filter allows (7:
0.35 s at 20 Hz), which matters when the hull turns fast (a step log at 20 Hz: LS errors
5.7 % with 0.7 s, 1.1 % with 0.35 s)."""
AUTO_NOISE_RATIO = 0.05
"""The automatic window is the shortest whose second-derivative noise variance
(sigma^2 sum h_j^2) is at most this fraction of the smoothed second derivative's variance,
for x, y and psi (the errors-in-variables attenuation of the LS is about this ratio)."""


def choose_diff(eta: np.ndarray, dt: float, order: int = 4) -> tuple[DiffSettings, dict]:
    """Automatic differentiator window from the log's own noise level (see AUTO_NOISE_RATIO)."""
    from scipy.signal import savgol_coeffs, savgol_filter

    shortest = round(DiffSettings(0.0, order).samples(dt) * dt, 9)     # the fewest samples the filter allows
    first = min(shortest, AUTO_WINDOWS[0]) if shortest < AUTO_WINDOWS[0] - 1e-9 else AUTO_WINDOWS[0]
    sigma = noise_std(eta, dt, DiffSettings(first, order))
    tried = {}
    for win in ([first] if first < AUTO_WINDOWS[0] else []) + list(AUTO_WINDOWS):
        d = DiffSettings(win, order)
        w = d.samples(dt)
        if 3 * w > len(eta):
            break
        h2 = savgol_coeffs(w, order, deriv=2, delta=dt, use="dot")
        d2 = savgol_filter(eta, w, order, deriv=2, delta=dt, axis=0, mode="interp")
        ratio = float(np.max(sigma ** 2 * (h2 ** 2).sum() / np.maximum(d2.var(axis=0), 1e-300)))
        tried[f"{win:g}"] = ratio
        if ratio <= AUTO_NOISE_RATIO:
            return d, {"noise_std": sigma.tolist(), "noise_ratio": tried, "chosen_s": win}
    win = float(list(tried)[-1]) if tried else AUTO_WINDOWS[0]
    return DiffSettings(win, order), {"noise_std": sigma.tolist(), "noise_ratio": tried, "chosen_s": win,
                                      "note": "no window met the noise ratio; the longest was used"}


def noise_std(eta: np.ndarray, dt: float, settings: DiffSettings = DiffSettings()) -> np.ndarray:
    """Per-channel white-noise std of x, y, psi from the smoothing residual, corrected for the
    filter's own centre weight (var(res) = sigma^2 (1 - h0))."""
    from scipy.signal import savgol_coeffs

    w = settings.samples(dt)
    _, _, sm = differentiate(eta, dt, settings)
    h0 = savgol_coeffs(w, settings.order)[w // 2]
    res = (eta - sm)[w:-w]
    return res.std(axis=0) / math.sqrt(max(1 - h0, 1e-6))


# ----------------------------------------------------------------------------- the model
@dataclasses.dataclass(frozen=True)
class Model:
    """Names of the estimated parameters and the fixed geometry (B of eq. (32))."""

    names: tuple[str, ...]
    B: np.ndarray
    nominal: dict

    @classmethod
    def make(cls, options: Sequence[str] = (), model: str = "roboat") -> "Model":
        from testbed.plant.vessel_model import VesselParams

        vp = VesselParams.load(model)
        fp = FossenParams.from_mapping(vp.design_mapping())
        nom = {k: getattr(vp, k) for k in BASE}
        nom["Xuu"] = vp.Xuu
        # quadratic sway/yaw drag have no params.yaml value; scale from Xuu by the linear ratios
        nom["Yvv"] = vp.Xuu * vp.Yv / vp.Xu
        nom["Nrr"] = vp.Xuu * vp.Nr / vp.Xu
        for g in GAINS:
            nom[g] = 1.0
        return cls(tuple(param_names(options)), fp.B, nom)

    @property
    def gains(self) -> bool:
        return "k1" in self.names

    @property
    def quadratic(self) -> bool:
        return "Xuu" in self.names

    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        lo, hi = [], []
        for n in self.names:
            v = self.nominal[n]
            if n in BASE:
                lo.append(1e-3 * v)
                hi.append(100 * v)
            elif n in QUAD:
                lo.append(0.0)
                hi.append(100 * v)
            else:
                lo.append(0.2)
                hi.append(5.0)
        return np.array(lo), np.array(hi)

    def full(self, theta: np.ndarray) -> dict:
        d = dict(zip(self.names, map(float, theta)))
        for q in QUAD:
            d.setdefault(q, 0.0)
        for g in GAINS:
            d.setdefault(g, 1.0)
        return d

    # --- regression -------------------------------------------------------------------
    def regression(self, nu: np.ndarray, nud: np.ndarray, u_thr: np.ndarray):
        """(A (N, 3, P), b (N, 3)): A theta = b is eq. (1) at each sample."""
        u, v, r = nu.T
        ud, vd, rd = nud.T
        N = len(u)
        cols = {n: np.zeros((N, 3)) for n in self.names}
        cols["m11"][:, 0] = ud
        cols["m11"][:, 1] = u * r
        cols["m11"][:, 2] = -u * v
        cols["m22"][:, 0] = -v * r
        cols["m22"][:, 1] = vd
        cols["m22"][:, 2] = u * v
        cols["m33"][:, 2] = rd
        cols["Xu"][:, 0] = u
        cols["Yv"][:, 1] = v
        cols["Nr"][:, 2] = r
        if self.quadratic:
            cols["Xuu"][:, 0] = np.abs(u) * u
            cols["Yvv"][:, 1] = np.abs(v) * v
            cols["Nrr"][:, 2] = np.abs(r) * r
        if self.gains:
            # B diag(k) u moves to the left: columns -B[:, j] u_j, right side 0; the scale is
            # fixed by the constraint k1 + k2 + k3 + k4 = 4 (fit_ls)
            for j, g in enumerate(GAINS):
                cols[g][:] = -(u_thr[:, j:j + 1] * self.B[:, j][None, :])
            b = np.zeros((N, 3))
        else:
            b = u_thr @ self.B.T
        A = np.stack([cols[n] for n in self.names], axis=2)
        return A, b

    # --- simulation --------------------------------------------------------------------
    def simulate(self, x0: np.ndarray, u_thr: np.ndarray, dt: float, p: dict, substeps: int = 2) -> np.ndarray:
        """States at every sample: x0 (S, 6) or (6,), u_thr (S, K, 4) or (K, 4) held per
        interval -> (S, K + 1, 6) or (K + 1, 6). RK4 with ``substeps`` per interval (numba)."""
        single = np.ndim(x0) == 1
        x0 = np.atleast_2d(np.asarray(x0, dtype=float))
        u_thr = np.asarray(u_thr, dtype=float)
        if single:
            u_thr = u_thr[None]
        pv = np.array([p["m11"], p["m22"], p["m33"], p["Xu"], p["Yv"], p["Nr"], p["Xuu"], p["Yvv"], p["Nrr"],
                       p["k1"], p["k2"], p["k3"], p["k4"]], dtype=float)
        out = _simulate_batch(np.ascontiguousarray(x0), np.ascontiguousarray(u_thr), float(dt), int(substeps),
                              pv, np.ascontiguousarray(self.B, dtype=float))
        return out[0] if single else out


def _numba_njit(**kw):
    try:
        import numba

        return numba.njit(**kw)
    except ImportError:  # pragma: no cover - numba is a dependency; plain Python still works
        return lambda f: f


@_numba_njit(cache=True, fastmath=False)
def _simulate_batch(x0, U, dt, sub, pv, B):  # pragma: no cover - compiled
    S, K = U.shape[0], U.shape[1]
    out = np.empty((S, K + 1, 6))
    m11, m22, m33, Xu, Yv, Nr, Xuu, Yvv, Nrr = pv[0], pv[1], pv[2], pv[3], pv[4], pv[5], pv[6], pv[7], pv[8]
    h = dt / sub
    x = np.empty(6)
    xt = np.empty(6)
    k = np.empty((4, 6))
    for s in range(S):
        for i in range(6):
            x[i] = x0[s, i]
            out[s, 0, i] = x[i]
        for j in range(K):
            t0 = t1 = t2 = 0.0
            for q in range(4):
                f = U[s, j, q] * pv[9 + q]
                t0 += B[0, q] * f
                t1 += B[1, q] * f
                t2 += B[2, q] * f
            for _ in range(sub):
                for st in range(4):
                    if st == 0:
                        for i in range(6):
                            xt[i] = x[i]
                    else:
                        a = h if st == 3 else 0.5 * h
                        for i in range(6):
                            xt[i] = x[i] + a * k[st - 1, i]
                    c, sn = np.cos(xt[2]), np.sin(xt[2])
                    u, v, r = xt[3], xt[4], xt[5]
                    k[st, 0] = c * u - sn * v
                    k[st, 1] = sn * u + c * v
                    k[st, 2] = r
                    k[st, 3] = (t0 + m22 * v * r - Xu * u - Xuu * abs(u) * u) / m11
                    k[st, 4] = (t1 - m11 * u * r - Yv * v - Yvv * abs(v) * v) / m22
                    k[st, 5] = (t2 - (m22 - m11) * u * v - Nr * r - Nrr * abs(r) * r) / m33
                for i in range(6):
                    x[i] += h / 6.0 * (k[0, i] + 2 * k[1, i] + 2 * k[2, i] + k[3, i])
            for i in range(6):
                out[s, j + 1, i] = x[i]
    return out


# ----------------------------------------------------------------------------- estimates
@dataclasses.dataclass
class Estimate:
    """A point estimate with the 95 % interval of that estimate."""

    method: str                   # "ls" or "output-error"
    names: tuple[str, ...]
    theta: np.ndarray
    lo: np.ndarray
    hi: np.ndarray
    interval: str                 # how the interval was made
    sd: np.ndarray | None = None
    active_bounds: list = dataclasses.field(default_factory=list)
    info: dict = dataclasses.field(default_factory=dict)

    def as_dict(self) -> dict:
        return {n: float(v) for n, v in zip(self.names, self.theta)}

    def table(self) -> dict:
        return {n: {"estimate": float(self.theta[i]), "ci95": [float(self.lo[i]), float(self.hi[i])],
                    **({"sd": float(self.sd[i])} if self.sd is not None else {}),
                    "unit": UNITS[n]} for i, n in enumerate(self.names)}


def _acf_cut(res: np.ndarray, threshold: float = 0.05, max_lag: int | None = None) -> int:
    """First lag at which the mean (over columns) autocorrelation of res (n, c) drops below
    threshold."""
    n = len(res)
    max_lag = max_lag or n // 4
    r = res - res.mean(axis=0)
    var = (r * r).sum(axis=0)
    var[var == 0] = 1.0
    for lag in range(1, max_lag):
        rho = ((r[:-lag] * r[lag:]).sum(axis=0) / var).mean()
        if rho < threshold:
            return lag
    return max_lag


@dataclasses.dataclass
class LSProblem:
    A: np.ndarray       # (n, 3, P) regressors at the fit samples
    b: np.ndarray       # (n, 3)
    t: np.ndarray       # (n,) times
    window: int         # differentiator window, samples
    nu: np.ndarray      # (N, 3) differentiated velocities over the whole fit log
    nud: np.ndarray


def thrust_kernel(w: int, order: int, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """Weights c_k (k = -(w//2) .. w//2 - 1) such that sum_k c_k u_{i+k} is the thrust the
    Savitzky-Golay second derivative at sample i actually sees.

    The SG second-derivative filter h (exact on polynomials of its order) satisfies
    sum_j h_j x(t_i + j dt) = int K(s) xdd(t_i + s) ds with the Peano kernel
    K(s) = sum over j with s between 0 and j dt of h_j |j dt - s| (integral 1). The thrust
    is held over each interval, so its kernel average is sum_k c_k u_{i+k} with c_k the
    integral of K over [k dt, (k + 1) dt] (exact by the trapezoid rule: K is linear there).
    Using it instead of the point value removes the mismatch between a smoothed
    acceleration and an unsmoothed, stepping thrust (0.15 % -> 0.02 % on the masses)."""
    from scipy.signal import savgol_coeffs

    h = savgol_coeffs(w, order, deriv=2, delta=dt, use="dot")
    js = np.arange(-(w // 2), w // 2 + 1)

    def K(s: float) -> float:
        tot = 0.0
        for j, hj in zip(js, h):
            if j > 0 and 0 < s + 1e-12 and s <= j * dt + 1e-12:
                tot += hj * (j * dt - s)
            elif j < 0 and j * dt - 1e-12 <= s < -1e-12:
                tot += hj * (s - j * dt)
        return tot

    ks = np.arange(-(w // 2), w // 2)
    c = np.array([0.5 * dt * (K(k * dt) + K((k + 1) * dt)) for k in ks])
    return ks, c


def ls_problem(log: IdLog, model: Model, diff: DiffSettings = DiffSettings()) -> LSProblem:
    dt = log.dt
    nu, nud, _ = differentiate(log.eta, dt, diff)
    w = diff.samples(dt)
    N = len(log.t)
    i0, i1 = w // 2 + 1, N - w // 2 - 1
    ks, c = thrust_kernel(w, diff.order, dt)
    u_eff = np.zeros((i1 - i0, log.thrust.shape[1]))
    for k, ck in zip(ks, c):
        u_eff += ck * log.thrust[i0 + k:i1 + k]
    A, b = model.regression(nu[i0:i1], nud[i0:i1], u_eff)
    return LSProblem(A, b, log.t[i0:i1], w, nu, nud)


class _QP:
    """The bounded LS of a resample from its normal equations (P = A'A, q = A'b): with the
    Cholesky factor P = R'R and d = R^-T q, |A th - b|^2 = |R th - d|^2 + const, so each
    resample is ``Minimize(sum_squares(R th - d))`` with the same bounds (and the gain
    constraint); R and d are cvxpy parameters, so resamples re-solve quickly."""

    def __init__(self, model: Model, scale: np.ndarray):
        import cvxpy as cp

        P = len(model.names)
        lo, hi = model.bounds()
        self.scale = scale
        self.th = cp.Variable(P)
        self.L = cp.Parameter((P, P))
        self.d = cp.Parameter(P)
        cons = [self.th >= lo * scale, self.th <= hi * scale]
        if model.gains:
            gi = [model.names.index(g) for g in GAINS]
            cons.append(sum(self.th[i] / scale[i] for i in gi) == 4.0)
        self.prob = cp.Problem(cp.Minimize(cp.sum_squares(self.L @ self.th - self.d)), cons)

    def solve(self, PtP: np.ndarray, q: np.ndarray) -> np.ndarray:
        import cvxpy as cp

        n = len(q)
        jitter = 1e-12 * np.trace(PtP) / n
        R = np.linalg.cholesky(PtP + jitter * np.eye(n)).T
        self.L.value = R
        self.d.value = np.linalg.solve(R.T, q)
        self.prob.solve(solver=cp.CLARABEL)
        if self.th.value is None or self.prob.status not in ("optimal", "optimal_inaccurate"):
            raise RuntimeError(f"least squares: solver status {self.prob.status}")
        return np.asarray(self.th.value) / self.scale


def _solve_ls_direct(A2: np.ndarray, b2: np.ndarray, model: Model, scale: np.ndarray) -> np.ndarray:
    """The documented convex problem, stated directly: Minimize(sum_squares(A_s th_s - b))."""
    import cvxpy as cp

    lo, hi = model.bounds()
    As = A2 / scale
    th = cp.Variable(As.shape[1])
    cons = [th >= lo * scale, th <= hi * scale]
    if model.gains:
        gi = [model.names.index(g) for g in GAINS]
        cons.append(sum(th[i] / scale[i] for i in gi) == 4.0)
    prob = cp.Problem(cp.Minimize(cp.sum_squares(As @ th - b2)), cons)
    prob.solve(solver=cp.CLARABEL)
    if th.value is None or prob.status not in ("optimal", "optimal_inaccurate"):
        raise RuntimeError(f"least squares: solver status {prob.status}")
    return np.asarray(th.value) / scale


def _active(theta: np.ndarray, model: Model) -> list[str]:
    lo, hi = model.bounds()
    out = []
    for i, n in enumerate(model.names):
        tol = 1e-6 * max(abs(hi[i]), 1e-9)
        if theta[i] < lo[i] - tol:
            out.append(f"{n} = {theta[i]:.4g} below its bound {lo[i]:.4g}")
        elif theta[i] <= lo[i] + tol and lo[i] > 0:
            out.append(f"{n} at its lower bound {lo[i]:.4g}")
        elif theta[i] > hi[i] + tol:
            out.append(f"{n} = {theta[i]:.4g} above its bound {hi[i]:.4g}")
        elif theta[i] >= hi[i] - tol:
            out.append(f"{n} at its upper bound {hi[i]:.4g}")
    return out


def fit_ls(prob: LSProblem, model: Model, bootstrap: int = 200, seed: int = 0,
           block: int | None = None) -> Estimate:
    """Equation-error estimate (weighted, bounded LS in cvxpy) and its block-bootstrap interval."""
    n, _, P = prob.A.shape
    A, b = prob.A, prob.b
    # 1) unweighted (rows scaled by the std of each equation's right side / regressors)
    w0 = 1.0 / np.maximum(np.sqrt((b ** 2).mean(axis=0)) + np.sqrt((A ** 2).sum(axis=2).mean(axis=0)), 1e-12)
    A2, b2 = (A * w0[None, :, None]).reshape(-1, P), (b * w0[None, :]).reshape(-1)
    scale = np.linalg.norm(A2, axis=0)
    scale[scale == 0] = 1.0
    th = _solve_ls_direct(A2, b2, model, scale)
    # 2) weights 1 / residual std per equation, refit
    res = b - np.einsum("nep,p->ne", A, th)
    sig = np.maximum(res.std(axis=0), 1e-12 * (np.abs(b).max() + 1.0))
    w = 1.0 / sig
    Aw, bw = A * w[None, :, None], b * w[None, :]
    A2, b2 = Aw.reshape(-1, P), bw.reshape(-1)
    scale = np.linalg.norm(A2, axis=0)
    scale[scale == 0] = 1.0
    th = _solve_ls_direct(A2, b2, model, scale)
    res = bw - np.einsum("nep,p->ne", Aw, th)
    # 3) moving-block bootstrap
    cut = _acf_cut(res)
    if block is None:
        block = int(min(max(2 * cut, 2 * prob.window, 10), max(n // 5, 1)))
    info = {"residual_std": dict(zip(("surge", "sway", "yaw"), map(float, sig))),
            "samples": int(n), "acf_cut_samples": int(cut), "block_samples": int(block),
            "bootstrap": int(bootstrap), "window_samples": int(prob.window)}
    if bootstrap > 0:
        As = Aw / scale[None, None, :]
        Pi = np.einsum("nep,neq->npq", As, As)
        qi = np.einsum("nep,ne->np", As, bw)
        cP = np.concatenate([np.zeros((1, P, P)), np.cumsum(Pi, axis=0)])
        cq = np.concatenate([np.zeros((1, P)), np.cumsum(qi, axis=0)])
        qp = _QP(model, scale)
        rng = np.random.default_rng(seed)
        n_blocks = int(math.ceil(n / block))
        draws = np.empty((bootstrap, P))
        for k in range(bootstrap):
            starts = rng.integers(0, n - block + 1, size=n_blocks)
            PtP = (cP[starts + block] - cP[starts]).sum(axis=0)
            q = (cq[starts + block] - cq[starts]).sum(axis=0)
            draws[k] = qp.solve(PtP, q)
        lo, hi = np.percentile(draws, [2.5, 97.5], axis=0)
        sd = draws.std(axis=0, ddof=1)
        interval = (f"moving-block bootstrap, {bootstrap} resamples, blocks of {block} samples "
                    f"({block * (prob.t[1] - prob.t[0]):.1f} s), percentile 2.5-97.5 %")
    else:
        lo = hi = th.copy()
        sd = None
        interval = "none (--bootstrap 0)"
    return Estimate("ls", model.names, th, np.minimum(lo, th), np.maximum(hi, th), interval, sd,
                    _active(th, model), info)


# ----------------------------------------------------------------------------- output error
@dataclasses.dataclass
class _Segments:
    y: np.ndarray        # (S, n, 3) logged x, y, psi
    u: np.ndarray        # (S, n - 1, 4) thrust held over each interval
    t: np.ndarray        # (S, n)
    x0: np.ndarray       # (S, 6) initial guesses


def _segments(log: IdLog, segment: float, nu_guess: np.ndarray, eta_guess: np.ndarray) -> _Segments:
    n = max(int(round(segment / log.dt)), 5)
    S = len(log.t) // n
    if S < 1:
        raise IdentifyError(f"{log.source}: fit data ({len(log.t)} samples) shorter than one output-error "
                            f"segment of {segment} s")
    idx = np.arange(S * n).reshape(S, n)
    x0 = np.concatenate([eta_guess[idx[:, 0]], nu_guess[idx[:, 0]]], axis=1)
    return _Segments(log.eta[idx], log.thrust[idx[:, :-1]], log.t[idx], x0)


class _OEProblem:
    """Free vector z = [theta part, initial states of every segment]. Masses and linear
    damping are log-parametrised (theta = ref exp(z): positive by construction, no bounds
    needed, which keeps trust-region steps unconstrained and fast); quadratic damping and
    gains are linear (theta = ref z); the last gain is k4 = 4 - k1 - k2 - k3."""

    def __init__(self, model: Model, seg: _Segments, dt: float, theta_ref: np.ndarray,
                 sigma: np.ndarray, substeps: int = 2):
        self.model, self.seg, self.dt, self.sub = model, seg, dt, substeps
        self.ref = np.asarray(theta_ref, dtype=float)
        self.sigma = np.asarray(sigma, dtype=float)
        P = len(model.names)
        self.free = [i for i, n in enumerate(model.names) if n != "k4"]
        self.log = np.array([model.names[i] in BASE for i in self.free])
        self.P, self.Pf = P, len(self.free)
        self.S = seg.y.shape[0]

    def theta(self, z: np.ndarray) -> np.ndarray:
        th = np.empty(self.P)
        zf = z[:self.Pf]
        rf = self.ref[self.free]
        th[self.free] = np.where(self.log, rf * np.exp(np.where(self.log, zf, 0.0)), rf * zf)
        if self.model.gains:
            gi = [self.model.names.index(g) for g in GAINS]
            th[gi[-1]] = 4.0 - th[gi[:-1]].sum()
        return th

    def T(self, z: np.ndarray) -> np.ndarray:
        """d theta / d z_free (P, Pf) at z."""
        th = self.theta(z)
        T = np.zeros((self.P, self.Pf))
        for c, i in enumerate(self.free):
            T[i, c] = th[i] if self.log[c] else self.ref[i]
        if self.model.gains:
            gi = [self.model.names.index(g) for g in GAINS]
            for g in gi[:-1]:
                T[gi[-1], self.free.index(g)] = -self.ref[g]
        return T

    def pack(self, theta: np.ndarray, x0: np.ndarray) -> np.ndarray:
        rf = self.ref[self.free]
        tf = np.asarray(theta, dtype=float)[self.free]
        zf = np.where(self.log, np.log(np.maximum(np.where(self.log, tf / rf, 1.0), 1e-300)), tf / rf)
        return np.concatenate([zf, np.asarray(x0, dtype=float).reshape(-1)])

    def simulate(self, z: np.ndarray) -> np.ndarray:
        p = self.model.full(self.theta(z))
        x0 = z[self.Pf:].reshape(self.S, 6)
        return self.model.simulate(x0, self.seg.u, self.dt, p, self.sub)

    def residual(self, z: np.ndarray) -> np.ndarray:
        X = self.simulate(z)
        r = (X[..., :3] - self.seg.y) / self.sigma
        r = np.nan_to_num(r, nan=1e6, posinf=1e6, neginf=-1e6)
        return r.reshape(-1)

    def _state_blocks(self, z: np.ndarray):
        """Central differences of the residuals of each segment by its own initial state k
        (all segments perturbed at once: they are independent): [(cols, (S, n*3))] per k."""
        S, n = self.seg.y.shape[:2]
        out = []
        for k in range(6):
            cols = self.Pf + 6 * np.arange(S) + k
            h = 1e-6 * np.maximum(np.abs(z[cols]), 1e-2)
            zp, zm = z.copy(), z.copy()
            zp[cols] += h
            zm[cols] -= h
            out.append((cols, (self.residual(zp) - self.residual(zm)).reshape(S, n * 3) / (2 * h[:, None])))
        return out

    def _theta_columns(self, z: np.ndarray) -> np.ndarray:
        cols = []
        for c in range(self.Pf):
            h = 1e-6 * max(abs(z[c]), 1e-3)
            zp, zm = z.copy(), z.copy()
            zp[c] += h
            zm[c] -= h
            cols.append((self.residual(zp) - self.residual(zm)) / (2 * h))
        return np.stack(cols, axis=1)

    def jacobian(self, z: np.ndarray) -> np.ndarray:
        """Central differences, grouping the initial states of all segments (independent)."""
        S, n = self.seg.y.shape[:2]
        m = S * n * 3
        J = np.zeros((m, len(z)))
        J[:, :self.Pf] = self._theta_columns(z)
        for cols, d in self._state_blocks(z):
            for s in range(S):
                J[s * n * 3:(s + 1) * n * 3, cols[s]] = d[s]
        return J

    def jacobian_sparse(self, z: np.ndarray):
        """The same Jacobian as a sparse matrix (theta columns dense, a block per segment)."""
        from scipy.sparse import csr_matrix

        S, n = self.seg.y.shape[:2]
        m = S * n * 3
        th = self._theta_columns(z)
        rows = [np.repeat(np.arange(m), self.Pf)]
        cols = [np.tile(np.arange(self.Pf), m)]
        vals = [th.reshape(-1)]
        seg_rows = np.arange(m).reshape(S, n * 3)
        for c, d in self._state_blocks(z):
            rows.append(seg_rows.reshape(-1))
            cols.append(np.repeat(c, n * 3))
            vals.append(d.reshape(-1))
        return csr_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))), shape=(m, len(z)))

    def fit_rms(self, z: np.ndarray) -> np.ndarray:
        """RMS of simulated minus logged x, y, psi (m, m, rad) over every segment."""
        X = self.simulate(z)
        e = np.nan_to_num(X[..., :3] - self.seg.y, nan=1e6, posinf=1e6, neginf=-1e6)
        return np.sqrt((e ** 2).reshape(-1, 3).mean(axis=0))


def _hac_meat(scores: np.ndarray, L: int) -> np.ndarray:
    """Newey-West (Bartlett) long-run covariance of per-sample scores (T, q)."""
    meat = scores.T @ scores
    for lag in range(1, L + 1):
        w = 1.0 - lag / (L + 1.0)
        g = scores[lag:].T @ scores[:-lag]
        meat += w * (g + g.T)
    return meat


def _sd(cov_f: np.ndarray, T: np.ndarray) -> np.ndarray:
    return np.sqrt(np.maximum(np.diag(T @ cov_f @ T.T), 0.0))


def _variants(proj: np.ndarray, S: int, n: int, T: np.ndarray) -> dict:
    """Other interval recipes for the same estimate (the study compares their coverage):
    Newey-West at fixed bandwidths and the segment-clustered sandwich. ``proj``: per-sample
    scores projected on the free theta, (S n, Pf)."""
    out = {f"hac{L}": _sd(_hac_meat(proj, L), T).tolist() for L in (1, 5, 10, 20, 50, n)}
    G = proj.reshape(S, n, -1).sum(axis=1)
    out["cluster"] = _sd(G.T @ G * S / max(S - 1, 1), T).tolist()
    return out


OE_PRESEGMENT = 2.0
"""The output error first fits segments of this length (s) from the LS start, then the
requested ``segment`` from there. On logs where the hull turns fast (steps of thrust spin
the Table I hull at 10 rad/s and more) 10 s segments are so sensitive to the parameters that
the fit from a start a few % off ends in a local minimum (measured: 4.9 % off); 2 s segments
keep the problem nearly linear and reach the optimum, which the 10 s fit then refines."""
OE_ROTATION_PER_SUBSTEP = 0.1
"""RK4 substeps per sample interval of the output-error simulation: enough that the largest
yaw rate in the log turns the hull by at most this much (rad) per substep, and at least 2."""
OE_SPARSE_ABOVE = 200
"""Free variables above which the trust-region steps use LSMR on the sparse Jacobian (one
dense block of parameters, a small block per segment) instead of a dense SVD."""


def oe_substeps(r_max: float, dt: float) -> int:
    """RK4 substeps per sample for a log whose largest yaw rate is ``r_max`` (see
    OE_ROTATION_PER_SUBSTEP)."""
    if not math.isfinite(r_max):
        return 2
    return max(2, int(math.ceil(abs(r_max) * dt / OE_ROTATION_PER_SUBSTEP - 1e-9)))


def _oe_solve(prob: "_OEProblem", z0: np.ndarray):
    from scipy.optimize import least_squares

    tol = dict(xtol=1e-10, ftol=1e-10, gtol=1e-10, max_nfev=300)
    if len(z0) > OE_SPARSE_ABOVE:
        return least_squares(prob.residual, z0, jac=prob.jacobian_sparse, method="trf", tr_solver="lsmr",
                             x_scale="jac", **tol)
    return least_squares(prob.residual, z0, jac=prob.jacobian, method="trf", tr_solver="exact", **tol)


def fit_output_error(log: IdLog, model: Model, theta0: np.ndarray, diff: DiffSettings = DiffSettings(),
                     segment: float = 10.0, substeps: int | None = None, hac: bool = True,
                     sigma_floor: tuple[float, float, float] = (1e-4, 1e-4, 1e-4),
                     presegment: float | None = OE_PRESEGMENT) -> Estimate:
    """Output-error (multiple-shooting) estimate from theta0 and its covariance interval.

    With ``presegment`` shorter than ``segment``, a first fit on segments of ``presegment`` s
    gives the start (parameters and the initial states of the long segments); the long fit
    is kept unless it fits the log clearly worse than the short one (then the short one is
    the estimate, and ``info['stages']`` says so). ``substeps`` None: :func:`oe_substeps`."""
    dt = log.dt
    nu_g, _, sm = differentiate(log.eta, dt, diff)
    if substeps is None:
        substeps = oe_substeps(float(np.max(np.abs(nu_g[:, 2]))), dt)
    seg = _segments(log, segment, nu_g, sm)
    floor = np.asarray(sigma_floor)
    sigma0 = np.maximum(noise_std(log.eta, dt, DiffSettings(AUTO_WINDOWS[0], 4)), floor)
    sigma = sigma0
    theta0 = np.asarray(theta0, dtype=float)
    # reference values: the start (LS) estimate, kept away from zero for the linear ones
    ref = np.where(np.isin(np.array(model.names), BASE), theta0,
                   np.maximum(np.abs(theta0), np.array([model.nominal[n] for n in model.names]) * 0.1))
    x0 = seg.x0
    theta = theta0.copy()
    stages = []
    pre = None
    n_long = seg.y.shape[1]
    if presegment is not None and presegment < segment:
        k = max(1, int(round(segment / presegment)))
        n_short = max(n_long // k, 5)
        if n_short < n_long:
            seg1 = _segments(log, n_short * dt, nu_g, sm)
            prob1 = _OEProblem(model, seg1, dt, ref, sigma, substeps)
            res1 = _oe_solve(prob1, prob1.pack(theta, seg1.x0))
            states = prob1.simulate(res1.x).reshape(-1, 6)
            starts = np.arange(seg.y.shape[0]) * n_long
            if starts[-1] < len(states) and np.all(np.isfinite(states[starts])):
                theta, x0 = prob1.theta(res1.x), states[starts]
            rms1 = prob1.fit_rms(res1.x)
            pre = (seg1, prob1.theta(res1.x), res1.x[prob1.Pf:].reshape(prob1.S, 6), rms1)
            stages.append({"segment_s": float(n_short * dt), "segments": int(prob1.S), "nfev": int(res1.nfev),
                           "status": int(res1.status), "fit_rms": rms1.tolist(),
                           "solver": "lsmr" if len(res1.x) > OE_SPARSE_ABOVE else "exact"})
    history = []
    for it in range(2):
        prob = _OEProblem(model, seg, dt, ref, sigma, substeps)
        z0 = prob.pack(theta, x0)
        res = _oe_solve(prob, z0)
        theta, x0 = prob.theta(res.x), res.x[prob.Pf:].reshape(prob.S, 6)
        r = res.fun.reshape(prob.S, -1, 3) * sigma
        history.append({"iteration": it, "cost": float(res.cost), "nfev": int(res.nfev), "status": int(res.status),
                        "sigma": sigma.tolist()})
        n_obs = r.size
        dof_frac = max(1.0 - res.x.size / n_obs, 0.1)
        sigma = np.maximum(np.sqrt((r ** 2).reshape(-1, 3).mean(axis=0) / dof_frac), floor)
    rms = _OEProblem(model, seg, dt, ref, sigma, substeps).fit_rms(res.x)
    stages.append({"segment_s": float(n_long * dt), "segments": int(seg.y.shape[0]),
                   "nfev": int(sum(h["nfev"] for h in history)), "fit_rms": rms.tolist(), "kept": True})
    if pre is not None and np.any(rms > 3.0 * np.maximum(pre[3], sigma0)):
        # the long segments did not fit from the short fit's start: the short fit is the estimate
        seg, theta, x0 = pre[0], pre[1], pre[2]
        stages[-1]["kept"] = False
        stages[0]["kept"] = True
        sigma = np.maximum(pre[3], floor)
    # covariance at the solution, with the final weights
    prob = _OEProblem(model, seg, dt, ref, sigma, substeps)
    z = prob.pack(theta, x0)
    J = prob.jacobian(z)
    rv = prob.residual(z)
    m, q = J.shape
    s2 = float(rv @ rv) / max(m - q, 1)
    H = J.T @ J
    Hinv = np.linalg.pinv(H)
    S, n = seg.y.shape[:2]
    r3 = rv.reshape(S * n, 3)
    lag = _acf_cut(r3, 0.05, max_lag=n)
    T = prob.T(z)
    Pf = prob.Pf
    # sandwich H^-1 Omega H^-1, theta block: project each sample's score g_t = J_t' r_t on
    # the rows of H^-1 that belong to theta, then take the long-run covariance of that
    scores = (J * rv[:, None]).reshape(S * n, 3, q).sum(axis=1)
    proj = scores @ Hinv[:, :Pf]
    sd_gn = _sd(s2 * Hinv[:Pf, :Pf], T)
    if hac:
        sd = _sd(_hac_meat(proj, lag), T)
        interval = (f"output-error covariance, Newey-West (Bartlett, bandwidth {lag} samples) "
                    "sandwich, estimate +- 1.96 sd")
    else:
        sd = sd_gn
        interval = "output-error Gauss-Newton covariance s^2 (J'J)^-1, estimate +- 1.96 sd"
    info = {"segments": int(S), "segment_samples": int(n), "segment_s": float(n * dt),
            "noise_std": {"x": float(sigma[0]), "y": float(sigma[1]), "psi": float(sigma[2])},
            "residual_rms": {"x": float(np.sqrt((r3[:, 0] ** 2).mean()) * sigma[0]),
                             "y": float(np.sqrt((r3[:, 1] ** 2).mean()) * sigma[1]),
                             "psi": float(np.sqrt((r3[:, 2] ** 2).mean()) * sigma[2])},
            "s2": s2, "hac_bandwidth": int(lag), "iterations": history, "stages": stages,
            "substeps": int(substeps),
            "gauss_newton_sd": sd_gn.tolist(),
            "sd_alternatives": _variants(proj, S, n, T),
            "initial_states": x0.tolist(), "segment_t0": seg.t[:, 0].tolist()}
    return Estimate("output-error", model.names, theta, theta - 1.96 * sd, theta + 1.96 * sd, interval, sd,
                    _active(theta, model), info)


# ----------------------------------------------------------------------------- held-back fit
def _fit_percent(y: np.ndarray, yhat: np.ndarray) -> float:
    den = np.linalg.norm(y - y.mean())
    return float(100.0 * (1.0 - np.linalg.norm(y - yhat) / den)) if den > 0 else float("nan")


def _metrics(y: np.ndarray, yhat: np.ndarray, nu: np.ndarray | None, nuhat: np.ndarray) -> dict:
    e = yhat[:, :3] - y
    out = {"rmse_position_m": float(np.sqrt((e[:, 0] ** 2 + e[:, 1] ** 2).mean())),
           "rmse_x_m": float(np.sqrt((e[:, 0] ** 2).mean())), "rmse_y_m": float(np.sqrt((e[:, 1] ** 2).mean())),
           "rmse_psi_rad": float(np.sqrt((np.angle(np.exp(1j * e[:, 2])) ** 2).mean())),
           "fit_percent": {c: _fit_percent(y[:, i], yhat[:, i]) for i, c in enumerate(("x", "y", "psi"))}}
    if nu is not None:
        out["fit_percent"].update({c: _fit_percent(nu[:, i], nuhat[:, i]) for i, c in enumerate(("u", "v", "r"))})
    return out


def validate(log: IdLog, split: int, model: Model, theta: np.ndarray, diff: DiffSettings = DiffSettings(),
             segment: float = 10.0) -> dict:
    """Simulate the fitted model on log[split:] from the logged initial state (logged
    velocities if present, else the differentiator's) - one free run over the whole held-back
    part, and runs re-initialised every ``segment`` s - and compare with the log."""
    dt = log.dt
    nu_d, _, sm = differentiate(log.eta, dt, diff)
    nu0 = log.nu if log.nu is not None else nu_d
    p = model.full(theta)
    sub = oe_substeps(float(np.max(np.abs(nu0[:, 2]))), dt)
    val = log.slice(split, len(log.t))
    K = len(val.t)
    x0 = np.concatenate([log.eta[split], nu0[split]])
    free = model.simulate(x0, val.thrust[:-1], dt, p, sub)
    n = max(int(round(segment / dt)), 2)
    starts = list(range(0, K - 1, n))
    reinit = np.empty((K, 6))
    for a in starts:
        b = min(a + n, K - 1)
        xa = np.concatenate([log.eta[split + a], nu0[split + a]])
        reinit[a:b + 1] = model.simulate(xa, val.thrust[a:b], dt, p, sub)
    return {"t": val.t, "logged": val.eta, "logged_nu": val.nu, "free": free, "reinit": reinit,
            "free_run": _metrics(val.eta, free, val.nu, free[:, 3:]),
            "reinitialised": {**_metrics(val.eta, reinit, val.nu, reinit[:, 3:]), "every_s": float(n * dt)},
            "initial_state_from": "logged velocities" if log.nu is not None else "differentiator",
            "t0": float(val.t[0]), "duration_s": float(val.t[-1] - val.t[0])}


# ----------------------------------------------------------------------------- the pipeline
@dataclasses.dataclass
class IdResult:
    log: IdLog
    model: Model
    options: tuple[str, ...]
    split: int
    diff: DiffSettings
    ls: Estimate
    oe: Estimate | None
    validation: dict
    differentiator_check: dict | None
    settings: dict

    @property
    def final(self) -> Estimate:
        return self.oe if self.oe is not None else self.ls

    def params(self) -> dict:
        """params.json content: the final estimate, SI, keys as FossenParams / options."""
        return self.final.as_dict()


def identify(log: IdLog, options: Sequence[str] = (), output_error: bool = True, bootstrap: int = 200,
             seed: int = 0, diff: DiffSettings | None = None, segment: float = 10.0,
             fit_fraction: float = 0.7, model_name: str = "roboat") -> IdResult:
    """Fit on the first ``fit_fraction`` of the log, validate on the rest. ``diff`` None:
    the window is chosen from the log's noise (:func:`choose_diff`). ``output_error``
    (default): the LS estimate refined by output error (:func:`fit_output_error`), which is
    the final estimate; False: the LS alone (docs/identification.md compares the two)."""
    options = tuple(o for o in OPTIONS if o in options)
    model = Model.make(options, model_name)
    if not (0.1 <= fit_fraction <= 0.95):
        raise IdentifyError(f"fit fraction {fit_fraction}: must be in [0.1, 0.95]")
    if len(log.t) < n_params(options):
        raise IdentifyError(f"{log.source}: {len(log.t)} samples, fewer than the {n_params(options)} "
                            "parameters to estimate")
    auto = None
    if diff is None:
        need = min_samples_for(options, DiffSettings(AUTO_WINDOWS[0]).samples(log.dt))
        if len(log.t) < need:
            raise IdentifyError(f"{log.source}: {len(log.t)} samples, fewer than the {need} needed for "
                                f"{len(model.names)} parameters with the shortest differentiator window and "
                                f"{100 * (1 - fit_fraction):.0f} % held back")
        diff, auto = choose_diff(log.eta[:int(round(fit_fraction * len(log.t)))], log.dt)
    w = diff.samples(log.dt)
    need = min_samples_for(options, w)
    if len(log.t) < need:
        raise IdentifyError(f"{log.source}: {len(log.t)} samples, fewer than the {need} needed for "
                            f"{len(model.names)} parameters with a {w}-sample differentiator window and "
                            f"{100 * (1 - fit_fraction):.0f} % held back")
    if not np.any(np.abs(log.thrust) > 0):
        raise IdentifyError(f"{log.source}: thrust u1..u4 is zero throughout: nothing excites the hull")
    split = int(round(fit_fraction * len(log.t)))
    fit = log.slice(0, split)
    prob = ls_problem(fit, model, diff)
    ls = fit_ls(prob, model, bootstrap=bootstrap, seed=seed)
    oe = None
    if output_error:
        if split * log.dt < segment:
            raise IdentifyError(f"{log.source}: fit part {split * log.dt:.1f} s is shorter than one "
                                f"output-error segment ({segment} s)")
        oe = fit_output_error(fit, model, ls.theta, diff, segment)
    final = oe if oe is not None else ls
    val = validate(log, split, model, final.theta, diff, segment)
    check = None
    if log.nu is not None:
        nu_d, _, _ = differentiate(fit.eta, fit.dt, diff)
        sl = slice(w, len(fit.t) - w)
        e = nu_d[sl] - fit.nu[sl]
        check = {"rms_error": dict(zip(("u", "v", "r"), map(float, np.sqrt((e ** 2).mean(axis=0))))),
                 "rms_logged": dict(zip(("u", "v", "r"), map(float, np.sqrt((fit.nu[sl] ** 2).mean(axis=0)))))}
    warning = None
    if not output_error and auto is not None and diff.window > AUTO_WINDOWS[0]:
        warning = (f"the log is noisy (position/heading noise std {', '.join(f'{x:.3g}' for x in auto['noise_std'])}): "
                   "the LS estimate is biased by errors in variables and its bootstrap interval does not cover "
                   "that bias; use the output error (the default: drop --least-squares)")
    settings = {"warning": warning,
                "options": list(options), "output_error": bool(output_error), "bootstrap": int(bootstrap),
                "seed": int(seed), "window_s": diff.window, "window_auto": auto, "window_samples": int(w), "order": diff.order,
                "segment_s": float(segment), "fit_fraction": float(fit_fraction), "model": model_name,
                "bounds": {n: [float(a), float(b)] for n, a, b in zip(model.names, *model.bounds())}}
    return IdResult(log, model, options, split, diff, ls, oe, val, check, settings)
