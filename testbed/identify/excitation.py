"""Excitation signals for identification runs (``testbed excite``): one thrust per thruster.

Output: the thrust CSV ``t,u1,u2,u3,u4`` that ``testbed replay --thrust`` takes (each row
holds until the next). Every signal is seeded (one ``numpy.random.default_rng(seed)``) and
stays within the thruster limits read from the vessel's ``params.yaml``.

Design in wrench space
----------------------
Four independent base signals (distinct frequencies, or distinct PRBS shifts) drive the
surge force, the sway force, the yaw moment and the null space of the thrust map B of
eq. (32) (u1 = -u2 = b, u3 = -u4 = -a: thrust that makes no wrench), with relative
amplitudes ``WRENCH_RATIOS`` (surge 1, sway 0.5, yaw 0.1 N m per N, null 0.3), and are
mapped to the four thrusters by the inverse of [B; null row]. So every thruster carries a
mix of all four signals (each thruster's command is a multisine or a multi-level PRBS
within the limits), surge, sway and yaw are excited independently, and a gain per
thruster stays identifiable (four independent signals for four thrusters). Why not four
independent per-thruster signals: u1 - u2 drives yaw with an arm of a/2 = 0.45 m on a yaw
inertia of 1.27 kg m^2, and Table I's hull is directionally unstable (Munk moment
(m22 - m11) u v), so equal per-thruster amplitudes spin the hull at ~1.8 rad/s RMS; the
ratios above keep it at ~0.5 rad/s. The whole signal is scaled so that the largest
thruster peak is ``amplitude`` times the thrust limit (default 0.3 for the multisine:
6 N of 20 N; 0.2 for the PRBS, whose crest factor is 1).

Kinds
-----
``multisine`` (default): each base signal is a sum of sines on harmonics of 1 / duration
with random phases (uniform, from the seed). The lines are log-spaced between ``f_min``
and ``f_max`` (equal power per decade) and dealt round-robin to the four base signals,
so no two share a frequency: they are orthogonal over the record. Default band
0.01-0.5 Hz: the vessel's time constants m/X are m11/Xu = 2.2 s, m22/Yv = 3.3 s,
m33/Nr = 1.7 s (corner frequencies 0.05-0.1 Hz), so the band reaches a decade below them
(damping dominates: Xu, Yv, Nr) and five times above them (inertia dominates: m11, m22,
m33) while staying below the thrusters' 0.15 s lag (1 Hz).

``prbs``: each base signal is a maximum-length binary sequence (Fibonacci LFSR of 10 bits
or more, taps of a primitive polynomial) of +-1, one bit per ``clock`` seconds (default
1 s: flat spectrum to ~0.45 Hz, lowest frequency 1 / (period x clock)); the four base
signals are the same m-sequence at four seeded, distinct circular shifts, nearly
uncorrelated (cross-correlation -1/N).

Measured on Table I (seed 0, 300 s, defaults): multisine RMS u, v, r = 0.33 m/s,
0.18 m/s, 0.47 rad/s (peaks 0.95 m/s, 0.58 m/s, 1.6 rad/s); see docs/identification.md
for PRBS.

``steps``: what field logs mostly are: each thruster holds a level drawn uniformly from
+-1 (seeded, independent per thruster) for ``clock`` seconds, then jumps to the next (no
wrench-space design: independent thruster commands, as a joystick or a simple controller
gives them); scaled so the largest |level| is ``amplitude`` times the thrust limit (default
0.5: 10 N). With 2 s steps this spins the Table I hull at up to ~12 rad/s (10 N) or ~25 rad/s
(20 N): docs/identification.md measures the estimators on such logs.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from testbed.errors import TestbedError

KINDS = ("multisine", "prbs", "steps")
MAX_ROWS = 10_000_000
"""More rows than this (e.g. --duration 1e9) is a flag mistake, not an excitation."""
DEFAULT_AMPLITUDE = {"multisine": 0.3, "prbs": 0.2, "steps": 0.5}
"""Largest thruster peak as a fraction of the thrust limit (PRBS has crest factor 1, a
multisine ~3, so the PRBS default is lower for a similar speed range)."""
WRENCH_RATIOS = (1.0, 0.5, 0.1, 0.3)
"""Relative peak of the base signals: surge force, sway force (N), yaw moment (N m), null
space (N); see the module docstring."""

# primitive polynomials (Fibonacci LFSR taps, 1-based bit positions) for m-sequences
_PRBS_TAPS = {10: (10, 7), 11: (11, 9), 12: (12, 11, 10, 4), 13: (13, 12, 11, 8), 14: (14, 13, 12, 2),
              15: (15, 14), 16: (16, 15, 13, 4), 17: (17, 14), 18: (18, 11)}


class ExcitationError(TestbedError):
    """Bad excitation settings; the message names the option."""


def _harmonics(duration: float, dt: float, f_min: float, f_max: float, n_lines: int) -> np.ndarray:
    """Distinct, roughly log-spaced harmonic numbers k (f = k / duration) in [f_min, f_max]."""
    f0 = 1.0 / duration
    k_lo = max(1, int(math.ceil(f_min / f0 - 1e-9)))
    k_hi = int(math.floor(min(f_max, 0.5 / dt) / f0 + 1e-9))
    if k_hi - k_lo + 1 <= n_lines:
        return np.arange(k_lo, k_hi + 1)
    ks, last = [], k_lo - 1
    for g in np.geomspace(k_lo, k_hi, n_lines):
        k = max(int(round(g)), last + 1)    # bump collisions at the low end upwards
        ks.append(k)
        last = k
    ks = np.array(ks)
    if ks[-1] > k_hi:
        ks = np.unique(np.round(np.linspace(k_lo, k_hi, n_lines)).astype(int))
    return ks


def multisine_base(duration: float, dt: float, rng: np.random.Generator, f_min: float = 0.01,
                   f_max: float = 0.5, lines_per_signal: int = 24, n_signals: int = 4) -> np.ndarray:
    """(K, n_signals) unit-peak multisines at t = 0, dt, ...; no frequency shared."""
    t = np.arange(int(round(duration / dt))) * dt
    ks = _harmonics(duration, dt, f_min, f_max, lines_per_signal * n_signals)
    if len(ks) < n_signals:
        raise ExcitationError(f"--band {f_min},{f_max} Hz holds {len(ks)} harmonic(s) of 1/duration; "
                              f"need at least {n_signals}")
    out = np.zeros((len(t), n_signals))
    for j in range(n_signals):
        kj = ks[j::n_signals]
        ph = rng.uniform(0, 2 * np.pi, size=len(kj))
        sig = np.sin(2 * np.pi * np.outer(t, kj / duration) + ph).sum(axis=1)
        out[:, j] = sig / np.abs(sig).max()
    return out


def _msequence(order: int) -> np.ndarray:
    taps = _PRBS_TAPS[order]
    n = 2 ** order - 1
    reg = [1] * order
    seq = np.empty(n, dtype=np.int8)
    for i in range(n):
        seq[i] = reg[-1]
        fb = 0
        for tp in taps:
            fb ^= reg[tp - 1]
        reg = [fb] + reg[:-1]
    return seq


def prbs_base(duration: float, dt: float, rng: np.random.Generator, clock: float = 1.0,
              n_signals: int = 4) -> np.ndarray:
    """(K, n_signals) +-1 m-sequences, one bit per ``clock`` s, at distinct seeded shifts."""
    if not (math.isfinite(clock) and clock >= dt - 1e-12):
        raise ExcitationError(f"--clock {clock}: must be >= --dt {dt} s")
    n_bits = int(math.ceil(duration / clock)) + 1
    order = next((o for o in sorted(_PRBS_TAPS) if 2 ** o - 1 >= n_bits), max(_PRBS_TAPS))
    seq = _msequence(order).astype(float) * 2 - 1
    shifts = rng.choice(len(seq), size=n_signals, replace=False)
    t = np.arange(int(round(duration / dt))) * dt
    idx = np.floor(t / clock + 1e-9).astype(int)
    return np.stack([seq[(idx + sh) % len(seq)] for sh in shifts], axis=1)


def allocation(a: float, b: float) -> np.ndarray:
    """(4, 4) map [tau_u, tau_v, tau_r, null] -> thrust u1..u4: inverse of [B; null row]."""
    B = np.array([[1.0, 1.0, 0.0, 0.0], [0.0, 0.0, 1.0, 1.0], [a / 2, -a / 2, b / 2, -b / 2]])
    null = np.array([b, -b, -a, a]) / max(a, b)   # B @ null = 0; largest entry 1
    return np.linalg.inv(np.vstack([B, null]))


def excitation(kind: str = "multisine", duration: float = 300.0, seed: int = 0, dt: float = 0.1,
               amplitude: float | None = None, model: str = "roboat", f_min: float = 0.01,
               f_max: float = 0.5, clock: float = 1.0,
               ratios: tuple[float, float, float, float] = WRENCH_RATIOS) -> tuple[np.ndarray, np.ndarray]:
    """(times (K,), thrust (K, 4)): the excitation, seeded, within the thrust limits."""
    from testbed.plant.vessel_model import VesselParams

    if kind not in KINDS:
        raise ExcitationError(f"--kind {kind!r}: allowed values {', '.join(KINDS)}")
    if not (math.isfinite(duration) and duration > 0):
        raise ExcitationError(f"--duration {duration}: must be a finite number > 0 s")
    if not (math.isfinite(dt) and 0 < dt <= duration / 10):
        raise ExcitationError(f"--dt {dt}: must be a finite number in (0, duration/10] s")
    if duration / dt > MAX_ROWS:
        raise ExcitationError(f"--duration {duration} / --dt {dt}: {duration / dt:.3g} rows; at most {MAX_ROWS}")
    amp = DEFAULT_AMPLITUDE[kind] if amplitude is None else amplitude
    if not (math.isfinite(amp) and 0 < amp <= 1):
        raise ExcitationError(f"--amplitude {amp}: must be in (0, 1] (fraction of the thrust limit)")
    vp = VesselParams.load(model)
    lo, hi = vp.thrust_min, vp.thrust_max
    limit = min(-lo, hi)
    if not limit > 0:
        raise ExcitationError(f"{model} params.yaml: thrust limits [{lo}, {hi}] N do not contain zero: "
                              "no symmetric excitation")
    rng = np.random.default_rng(seed)
    if kind == "multisine":
        if not (0 < f_min < f_max and math.isfinite(f_max)):
            raise ExcitationError(f"--band {f_min},{f_max}: need 0 < f_min < f_max (Hz)")
        if f_min < 1.0 / duration - 1e-12:
            raise ExcitationError(f"--band: f_min {f_min} Hz is below 1/duration = {1 / duration:.4g} Hz")
        base = multisine_base(duration, dt, rng, f_min, f_max)
    elif kind == "steps":
        if not (math.isfinite(clock) and clock >= dt - 1e-12):
            raise ExcitationError(f"--clock {clock}: must be >= --dt {dt} s")
        t = np.arange(int(round(duration / dt))) * dt
        levels = rng.uniform(-1.0, 1.0, size=(int(math.ceil(duration / clock)) + 1, 4))
        u = levels[np.floor(t / clock + 1e-9).astype(int)]
        u *= amp * limit / np.abs(u).max()
        return t, np.clip(u, lo, hi)
    else:
        base = prbs_base(duration, dt, rng, clock)
    u = (base * np.asarray(ratios, dtype=float)) @ allocation(vp.a, vp.b).T
    u *= amp * limit / np.abs(u).max()
    u = np.clip(u, lo, hi)   # a no-op by construction; guards rounding
    return np.arange(len(u)) * dt, u


def write_thrust_csv(times: np.ndarray, thrust: np.ndarray, path: str | Path) -> None:
    """Atomic write of a ``t,u1,u2,u3,u4`` CSV (temporary file renamed into place)."""
    from testbed.logs.csv_io import write_csv_atomic

    write_csv_atomic(path, ("t", "u1", "u2", "u3", "u4"),
                     ([f"{t:.6f}"] + [repr(float(v)) for v in u] for t, u in zip(times, thrust)))
