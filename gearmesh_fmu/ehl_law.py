"""The friction law ``ehl`` (friction_model 4) and the prescribed per-contact mu (internal law 5):
the data the kernel reads, packed into the friction parameter vector ``fp``.

``ehl``: mu(w, u_e, R, SR) from the steady line-contact solver (``ehl.py``), tabulated over the
ranges *this gear pair and operating point* need and interpolated per contact in the kernel
(``ehl.ehl_table_mu_flat``, the same arithmetic as ``ehl.ehl_table_mu``).  Ranges (docs/ehl.md,
"The friction law ehl"):

* R: the reduced normal radius over the whole path of contact, from the geometry (exact), widened
  by 2 % either side;
* u_e: (omega1/2)(rho1 + rho2 r_b1/r_b2) over the path, for pinion speeds from 0.75 w_lo to
  1.25 w_hi (w_lo, w_hi the smallest and largest of ``w_pinion_start``, the speed-PI set-points
  and the case's ``w_pinion_max``; a run that starts from or ramps from rest goes down to
  ``ve_floor``); or ``ehl_table_ue_min`` / ``ehl_table_ue_max`` if > 0;
* w: ``ehl_table_w_max`` if > 0, else 4 F_nom / L_min (F_nom = T_nom/(r_b1 cos beta_b) the
  nominal normal force, L_min the shortest total contact-line length), down to w_max / 1000 (a
  resonance unloads the contacts: at the mesh-mode resonance of helical_hshl, 500 rad/s, w drops to
  150 N/m);
* SR: 0 .. 2 (21 nodes, dense near 0);
* ``ehl_table_per_decade`` nodes per decade in w, u_e and R (default 4, at least 4 nodes).

Outside the ranges the edge value is used.  Tables are cached on disk (``ehl.get_table``) and in
this process.

``prescribed`` (law 5, set by the coupled iteration of ``tribo.py``): mu_c(t) per contact on a
time grid, interpolated linearly in time (``friction.prescribed_slot``) and exact at the grid times
-- the recorded output times of the previous iteration -- so reusing what an iteration recorded
reproduces it.
"""
from __future__ import annotations

import math

import numpy as np

from . import ehl
from .friction import FP_PRE, FP_TAB, N_FP
from .parameters import ParameterError

W_FACTOR = 4.0  # automatic w_max = W_FACTOR * F_nom / L_min
W_DECADES = 3.0  # w_min = w_max / 10**W_DECADES
SPEED_LO, SPEED_HI = 0.75, 1.25  # margins on the case's speed range
R_MARGIN = 0.02
T_FALLBACK = 1000.0  # N.m, when no torque can be derived from the parameters

_MEMO: dict = {}


def speed_range(p) -> tuple[float, float]:
    """(lowest, highest) pinion speed [rad/s] the case can run at (before the margins); lowest 0
    for a start from rest or a ramp from rest."""
    sp = [abs(p["w_pinion_start"])]
    from_rest = p["w_pinion_start"] == 0.0
    if p["drive_mode"] == "speed_pi":
        sp += [abs(p["w_start"]), abs(p["w_end"])]
        from_rest = from_rest or min(abs(p["w_start"]), abs(p["w_end"])) == 0.0
    hi = max(sp + [abs(p["w_pinion_max"])])
    lo = 0.0 if from_rest else min(v for v in sp if v > 0)
    return lo, hi


def nominal_torque(p, geo) -> float:
    """Nominal pinion torque [N.m] for the automatic load range: the drive torque (torque modes),
    or the load law at the highest speed referred to the pinion; T_FALLBACK if both are 0."""
    T = 0.0
    if p["drive_mode"] in ("torque", "torque_ramp"):
        T = max(abs(p["T_drive"]), abs(p["T_drive_start"]) if p["drive_mode"] == "torque_ramp" else 0.0)
    w2 = speed_range(p)[1] * geo.z1 / geo.z2
    T_load = abs(p["load_tau0"] + p["load_c1"] * w2 + p["load_c2"] * w2 * w2) * geo.z1 / geo.z2
    T = max(T, T_load)
    return T if T > 0.0 else T_FALLBACK


def _radii(geo, n=401):
    s = np.linspace(0.0, geo.g_alpha, n)
    rho1 = geo.T1A + s
    rho2 = geo.T1T2 - rho1
    cb = math.cos(geo.beta_b)
    r1n, r2n = rho1 / cb, rho2 / cb
    R = r1n * r2n / (r1n + r2n)
    return rho1, rho2, R


def _nodes(lo, hi, per_decade):
    return max(4, int(math.ceil(math.log10(hi / lo) * per_decade - 1e-9)) + 1)


def table_ranges(p, geo) -> dict:
    """The ``ehl.build_table`` spec (ranges and node counts) for this parameter set and geometry."""
    rho1, rho2, R = _radii(geo)
    if np.any(R <= 0):
        raise ParameterError("friction_model 'ehl': the path of contact reaches a base circle (R = 0)")
    R_lo, R_hi = float(R.min()) * (1 - R_MARGIN), float(R.max()) * (1 + R_MARGIN)
    lo, hi = speed_range(p)
    g = 0.5 * (rho1 + rho2 * geo.r_b1 / geo.r_b2)  # u_e per unit pinion speed [m]
    ue_lo = max(p["ve_floor"], SPEED_LO * lo * float(g.min()))
    ue_hi = max(SPEED_HI * hi * float(g.max()), 2.0 * ue_lo)
    if p["ehl_table_ue_min"] > 0:
        ue_lo = max(p["ehl_table_ue_min"], p["ve_floor"])
    if p["ehl_table_ue_max"] > 0:
        ue_hi = p["ehl_table_ue_max"]
    if not ue_hi > ue_lo:
        raise ParameterError(f"parameter 'ehl_table_ue_max' = {p['ehl_table_ue_max']!r} is invalid: expected "
                             f"more than the table's lowest entrainment speed {ue_lo:.4g} m/s")
    if p["ehl_table_w_max"] > 0:
        w_hi = p["ehl_table_w_max"]
    else:
        F_nom = nominal_torque(p, geo) / (geo.r_b1 * math.cos(geo.beta_b))
        L_min = _l_min(geo)
        w_hi = W_FACTOR * F_nom / L_min
    w_lo = w_hi / 10 ** W_DECADES
    k = float(p["ehl_table_per_decade"])
    return dict(w_range=(float(w_lo), float(w_hi)), ue_range=(float(ue_lo), float(ue_hi)),
                R_range=(float(R_lo), float(R_hi)), n_w=_nodes(w_lo, w_hi, k), n_ue=_nodes(ue_lo, ue_hi, k),
                n_R=_nodes(R_lo, R_hi, k))


def _l_min(geo, n=2000) -> float:
    """Shortest total contact-line length of one helix over a mesh cycle [m]."""
    tau = (np.arange(n) + 0.5) / n
    L = np.array([geo.contact_line_length(x) for x in tau])
    return float(L.min())


def case_table(p, geo, progress=None, cache: bool = True) -> "ehl.EhlTable":
    """The mu table of this parameter set (EHL inputs ``ehl.ehl_params(p)``, ranges
    :func:`table_ranges`): from this process's memo, the disk cache or built (and cached)."""
    ep = ehl.ehl_params(p)
    spec = table_ranges(p, geo)
    key = ehl.table_key(ep, **spec)
    T = _MEMO.get(key)
    if T is None:
        T = ehl.get_table(ep, cache=cache, progress=progress, **spec)
        if len(_MEMO) > 8:
            _MEMO.clear()
        _MEMO[key] = T
    return T


def base(fp) -> np.ndarray:
    """The N_FP scalars of ``fp`` (without appended blocks)."""
    out = np.array(fp[:N_FP], dtype=float)
    out[FP_TAB] = 0.0
    out[FP_PRE] = 0.0
    return out


def attach_table(fp, T) -> np.ndarray:
    """``fp`` with the packed mu table of ``T`` appended (and a prescribed block kept, after it)."""
    tab = ehl.pack_table(T)
    pre = prescribed_block(fp)
    out = np.concatenate([base(fp), tab])
    out[FP_TAB] = N_FP
    if pre is not None:
        out = _append_pre(out, pre)
    return out


def table_block(fp):
    """The packed table of ``fp`` (a copy) or None."""
    off = int(fp[FP_TAB])
    if off <= 0:
        return None
    nrow = int(fp[off + ehl.AX_NS]) + 1
    size = ehl.N_AX + int(fp[off + ehl.AX_NW]) * int(fp[off + ehl.AX_NU]) * int(fp[off + ehl.AX_NR]) * nrow
    return np.array(fp[off:off + size])


def prescribed_block(fp):
    off = int(fp[FP_PRE])
    if off <= 0:
        return None
    n, nc = int(fp[off]), int(fp[off + 1])
    return np.array(fp[off:off + 2 + n + n * nc])


def _append_pre(fp, block):
    out = np.concatenate([fp, block])
    out[FP_PRE] = fp.size
    return out


def attach_prescribed(fp, t, mu) -> np.ndarray:
    """``fp`` with the prescribed mu block: times ``t`` (n, strictly increasing) and values ``mu``
    (n x contacts, >= 0, finite); a table block is kept."""
    t = np.asarray(t, dtype=float)
    mu = np.asarray(mu, dtype=float)
    if t.ndim != 1 or t.size < 2 or np.any(np.diff(t) <= 0) or not np.all(np.isfinite(t)):
        raise ParameterError("prescribed mu: the times must be at least 2 strictly increasing finite values")
    if mu.shape[0] != t.size or mu.ndim != 2:
        raise ParameterError(f"prescribed mu: values of shape {mu.shape} do not match {t.size} times x contacts")
    if not np.all(np.isfinite(mu)) or np.any(mu < 0):
        raise ParameterError("prescribed mu: the values must be finite and >= 0")
    tab = table_block(fp)
    out = base(fp)
    if tab is not None:
        out = np.concatenate([out, tab])
        out[FP_TAB] = N_FP
    block = np.concatenate([[float(t.size), float(mu.shape[1])], t, mu.ravel()])
    return _append_pre(out, block)


def set_prescribed_values(fp, mu) -> None:
    """Overwrite the values of the prescribed block in place (same shape)."""
    off = int(fp[FP_PRE])
    n, nc = int(fp[off]), int(fp[off + 1])
    mu = np.asarray(mu, dtype=float)
    if mu.shape != (n, nc):
        raise ParameterError(f"prescribed mu: values of shape {mu.shape}, expected {(n, nc)}")
    if not np.all(np.isfinite(mu)) or np.any(mu < 0):
        raise ParameterError("prescribed mu: the values must be finite and >= 0")
    fp[off + 2 + n:off + 2 + n + n * nc] = mu.ravel()
