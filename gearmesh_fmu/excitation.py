"""Transmission / profile error excitation (SPEC 8), always a function of the pinion angle.

The error ``e_c`` of a contact enters the deflection as ``delta_c = ... - e_c`` (positive error =
material missing, the teeth must deflect less).  Codes: 0 none, 1 sine, 2 fourier,
3 profile_random.

* ``sine``:    e = E sin(2 pi tau + gamma)            (all contacts of a helix, tau its mesh phase)
* ``fourier``: e = sum_l e_l sin(2 pi l tau + phi_l)   (l = 1..3)
* ``profile_random`` (seed 004): every pinion tooth and every gear tooth carries its own normally
  distributed profile-error field over the profile coordinate (grid ``te_grid`` points per base
  pitch, linearly interpolated) and the face coordinate (one value per slice); a contact's error is
  the sum of its pinion-tooth and gear-tooth values, so the excitation repeats with the hunting
  period 2 pi lcm(z1, z2)/z1 of theta1.  ``te_amplitude`` is the RMS of that sum; the two
  herringbone halves use the seeds ``te_seed`` and ``te_seed2``.
"""
from __future__ import annotations

import math

import numpy as np

from ._jit import njit

TE_NONE, TE_SINE, TE_FOURIER, TE_RANDOM = 0, 1, 2, 3


def te_coeffs(p) -> np.ndarray:
    if p["te_model"] == "sine":
        return np.array([p["te_amplitude"], p["te_phase"], 0.0, 0.0, 0.0, 0.0])
    return np.array([p["te_amplitude"], p["te_phase"], p["te_e2"], p["te_phi2"], p["te_e3"], p["te_phi3"]])


def random_fields(p, n_halves: int, n_pairs: int, n_slices: int):
    """Per-tooth profile-error fields: arrays (n_halves, z, n_grid + 1, n_slices) for pinion and gear."""
    z1, z2 = int(p["z_pinion"]), int(p["z_gear"])
    ng = int(p["te_grid"]) * n_pairs + 1
    rms = p["te_amplitude"] / math.sqrt(2.0)
    fp = np.zeros((n_halves, z1, ng, n_slices))
    fg = np.zeros((n_halves, z2, ng, n_slices))
    if p["te_model"] != "profile_random":  # placeholders, C-ordered like every kernel array
        return np.ascontiguousarray(fp[:, :1, :2, :]), np.ascontiguousarray(fg[:, :1, :2, :])
    for h in range(n_halves):
        rng = np.random.default_rng(int(p["te_seed"] if h == 0 else p["te_seed2"]))
        fp[h] = rng.normal(0.0, rms, (z1, ng, n_slices))
        fg[h] = rng.normal(0.0, rms, (z2, ng, n_slices))
    return fp, fg


@njit(cache=True, inline="always")
def te_value(model, tau, pair_no, u_local, half, k, coeffs, fpin, fgear, grid_per_pitch):
    """Error e and de/dtau at a contact.

    tau: mesh phase of the helix (base pitches); pair_no: absolute tooth-pair counter of the
    contact; u_local: its position since entering the mesh slot (base pitches); k: slice index.
    """
    if model == 0:
        return 0.0, 0.0
    if model == 1 or model == 2:
        e = 0.0
        de = 0.0
        for l in range(3):
            a = coeffs[2 * l]
            if a != 0.0:
                arg = 2.0 * math.pi * (l + 1) * tau + coeffs[2 * l + 1]
                e += a * math.sin(arg)
                de += a * 2.0 * math.pi * (l + 1) * math.cos(arg)
        return e, de
    # profile_random
    z1 = fpin.shape[1]
    z2 = fgear.shape[1]
    ip = pair_no % z1
    ig = pair_no % z2
    if ip < 0:
        ip += z1
    if ig < 0:
        ig += z2
    x = u_local * grid_per_pitch
    n = fpin.shape[2]
    if x < 0.0:
        x = 0.0
    i = int(x)
    if i > n - 2:
        i = n - 2
    fr = x - i
    if fr > 1.0:
        fr = 1.0
    a0 = fpin[half, ip, i, k] + fgear[half, ig, i, k]
    a1 = fpin[half, ip, i + 1, k] + fgear[half, ig, i + 1, k]
    return a0 + fr * (a1 - a0), (a1 - a0) * grid_per_pitch
