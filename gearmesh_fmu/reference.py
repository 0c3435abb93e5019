"""Readable reference oracle of the gear-mesh equations (SPEC 3-6, 8, 9), integrated with scipy.

This module is the independent implementation the compiled kernel (``kernel.py``) is tested
against.  It is written for reading, not for speed: one function per group of equations, named
quantities, numpy arrays over the contacts, and ``scipy.integrate.solve_ivp`` (DOP853, rtol 1e-10)
with every discontinuity of the right-hand side located as a terminal event and the integration
restarted in the new discrete mode.  It never calls ``kernel.evaluate`` or ``kernel.advance``.

What it shares with the kernel, on purpose:

* the derived parameters of ``model.build_model`` (masses, bearing stiffness/damping, the contact
  arrays ``cs``/``ci``, k_u, c_per_k, the PE table, friction parameter vector ``fp``);
* the constitutive laws: ``friction.contact_mu``, ``stiffness.table_k``, ``stiffness.fourier_k``,
  ``excitation.te_value`` and the drive/load laws of ``drives.py``.  These are scalar (numba)
  functions; the tiny compiled loops ``_map_*`` below only apply them element-wise to the contact
  arrays (calling a compiled scalar function from Python once per contact and evaluation would
  make the oracle needlessly slow);
* the assembled structure of ``topology.py`` (DOFs with their physical directions, masses,
  the bearing/shaft stiffness and damping matrices, the rigid-rotation vector, the drive/load DOFs);
* the state vector layout of ``Simulator.y`` (so that initial states and comparisons carry over):
  0 theta_ref, 1..n the DOF deviations phi_j = u_j - ratio_j theta_ref, n+1..2n the velocities,
  then the PI-drive integral, W_in, W_out, W_friction, W_damping (mesh), W_damping (structure),
  W_excitation, and the sampled speed controller's filtered speed, held torque, next sample index
  and time of sample 0.  The W_* are quadratures integrated with the state.

What it does not share: the mesh is written here from the contact geometry, not from the kernel's
group vectors.  Each contact point is placed in the fixed frame (``contact_points``), the bodies
are displaced by their translations and small rotations, the deflection is the normal approach of
the two material points, the sliding speed the difference of their velocities along the friction
direction, and the contact forces act on the bodies as forces at that point (force and moment,
mapped to the DOFs by their directions).

The sampled speed controller (drive_mode speed_pi, drive_sample_time > 0): its samples are the
instants t_s0 + k Ts; the integration stops at each, ``drives.pi_sample`` updates the discrete
state, and the held torque acts until the next one (an output row at a sample instant shows the
torque of that sample).

Scope: the sliding friction model (no constraint stick-slip; stick_model pair_crossing, which
only counts the tooth pairs' sliding-speed zero crossings, is included), the friction direction
sgn(v_s) or tanh(v_s / friction_sign_width), friction laws none / constant / xu / mixed / ehl,
stiffness models iso / potential_energy / fourier, every TE model, helical and herringbone with
4- or 6-DOF bodies (8, 12 and 24 DOF) and input/output inertias, backlash dead zone with drive and
back flanks.

Discrete mode and its events (all terminal events of solve_ivp; the run restarts after each):

* in-mesh set (SPEC 3) -- a function of theta1 only: the event is theta1 reaching the next angle
  at which some slice's transverse position s crosses 0 (entry) or g_alpha (exit), ahead of or
  behind the current angle.  Crossing it switches the set and books the switching energy
  ``W_switch += E_mesh(before) - E_mesh(after)`` at the same state (SPEC 11);
* kinks of the piecewise-linear ``profile_random`` error field (its rate de/dtheta jumps on the
  te_grid lines, and with it the damping force): located as theta1 events, no mode change;
* flank changes (SPEC 5 backlash): drive flank while delta > 0, free flight for
  -2B <= delta <= 0, back flank for delta < -2B (with 2B = 0 a contact goes straight from the drive
  to the back flank);
* friction reversal for the laws with a jump of mu at v_s = 0 (constant, mixed, ehl): the friction
  direction is held between events and flipped when v_s crosses 0.  The xu law is continuous
  through v_s = 0 (mu ~ |SR|^b3), so it uses sgn(v_s) directly.

Each event class is one scalar event function, the minimum over the contacts of the per-contact
event functions (continuous, crosses zero when the first contact does); after the event the
contacts at or past their switching point are switched by a transition table (not by the sign
of the landed state, so a landing a hair before the root cannot loop).

Public API: :func:`reference_run` (a run, outputs named as ``kernel.OUT_NAMES``) and
:class:`ReferenceOracle` (``rhs`` = the right-hand side with the mode frozen, for the
"kernel equals oracle at random states" test).  Docs: docs/reference.md.
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np
from scipy.integrate import solve_ivp

from ._jit import njit
from .drives import load_torque, pi_drive, pi_sample, ramp
from .excitation import te_value
from .friction import contact_mu, contact_mu_point, hertz_ellipse
from .stiffness import fourier_k, table_k

# extras after the DOF block of the state (same as kernel / Simulator.y)
INT, WIN, WOUT, WFR, WDM, WDB, WEX, WF, TAU, KS, TS0 = range(11)
N_EXTRA = 11

DRIVE_TORQUE, DRIVE_SPEED_PI, DRIVE_TORQUE_RAMP = 0, 1, 2
LAW_NONE, LAW_CONSTANT, LAW_XU, LAW_MIXED, LAW_EHL = 0, 1, 2, 3, 4
STIFF_ISO, STIFF_PE, STIFF_FOURIER = 0, 1, 2
TE_RANDOM = 3


# --------------------------------------------------------------------------------------------
# element-wise application of the shared scalar constitutive laws
# --------------------------------------------------------------------------------------------
@njit(cache=True)
def _map_contact_mu(law, w, R, vs, ve, fp, mu, lam):
    for i in range(w.shape[0]):
        mu[i], lam[i] = contact_mu(law, w[i], R[i], vs[i], ve[i], fp)


@njit(cache=True)
def _map_te_value(model, tau, pair, u_local, half, slc, coeffs, fpin, fgear, grid, e, de):
    for i in range(tau.shape[0]):
        e[i], de[i] = te_value(model, tau[i], pair[i], u_local[i], half[i], slc[i], coeffs, fpin, fgear,
                               grid)


@njit(cache=True)
def _map_table_k(s, s0, ds, table, k, slope):
    for i in range(s.shape[0]):
        k[i], slope[i] = table_k(s[i], s0, ds, table)


@njit(cache=True)
def _map_fourier_k(tau, km, coeffs, k, dk):
    for i in range(tau.shape[0]):
        k[i], dk[i] = fourier_k(tau[i], km, coeffs)


def _cross(a, b):
    """a x b over the last axis (3-vectors; broadcasts like np.cross, without its overhead)."""
    a, b = np.broadcast_arrays(np.asarray(a, dtype=float), np.asarray(b, dtype=float))
    out = np.empty(a.shape)
    out[..., 0] = a[..., 1] * b[..., 2] - a[..., 2] * b[..., 1]
    out[..., 1] = a[..., 2] * b[..., 0] - a[..., 0] * b[..., 2]
    out[..., 2] = a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]
    return out


# --------------------------------------------------------------------------------------------
# discrete mode
# --------------------------------------------------------------------------------------------
@dataclass
class Mode:
    """Discrete state, frozen between events.

    active: slice in mesh (SPEC 3); flank: +1 drive flank, 0 free flight, -1 back flank (SPEC 5);
    sdir: held sliding direction (+1/-1) used by the laws with a jump at v_s = 0 (SPEC 6).
    """
    active: np.ndarray
    flank: np.ndarray
    sdir: np.ndarray

    def copy(self) -> "Mode":
        return Mode(self.active.copy(), self.flank.copy(), self.sdir.copy())

    @property
    def idx(self) -> np.ndarray:
        return np.flatnonzero(self.active)


class ReferenceOracle:
    """The gear-mesh equations for one built ``Model`` (see the module docstring)."""

    def __init__(self, model):
        self.model = model
        r = model.r
        p = model.params
        st = model.structure
        # geometry (SPEC 2, 3)
        self.r_b1, self.r_b2 = r("r_b1"), r("r_b2")
        self.p_bt, self.g_alpha = r("p_bt"), r("g_alpha")
        self.T1A, self.T1T2 = r("T1A"), r("T1T2")
        self.cos_bb, self.sin_bb = r("cb"), r("sb")
        self.tau0 = r("tau0")
        self.n_pairs = int(model.ip[1])  # slots per helix
        # contacts c = (half, slot, slice): static columns
        self.w_shift = model.cs[:, 0].copy()   # w_k tan(beta_b)
        self.hand = model.cs[:, 1].copy()      # h = +-1 (SPEC 3)
        self.stagger = model.cs[:, 2].copy()   # phase shift of the helix [base pitches]
        self.axial = model.cs[:, 3].copy()     # Z of the slice relative to its bodies' centre planes
        self.half = model.ci[:, 0].copy()
        self.slot = model.ci[:, 1].copy()
        self.slice = model.ci[:, 2].copy()
        self.n_contacts = model.cs.shape[0]
        self.dl = r("dl")                      # contact-line length of a slice
        # structure (SPEC 9): DOFs, bodies, bearings and shafts
        self.n = st.n
        self.iref = st.iref
        self.mass = st.mass.copy()
        self.ratio = st.ratio.copy()
        self.K_struct, self.C_struct = st.K(), st.C()
        self.w_drive, self.w_load = st.wdrive.copy(), st.wload.copy()
        self.bodies = st.bodies
        # the two bodies of every helix half (pinion, gear)
        self.pinion_of_half = [g["P"] for g in st.groups]
        self.gear_of_half = [g["G"] for g in st.groups]
        # per body: indices and physical directions of its translations and rotations
        self._dirs = {}
        for b in self.bodies:
            tr = [(j, b.direction(k)) for k, j in b.index.items() if k not in ("thx", "thy", "theta")]
            ro = [(j, b.direction(k)) for k, j in b.index.items() if k in ("thx", "thy", "theta")]
            self._dirs[b.name] = (np.array([j for j, _ in tr], dtype=int), np.array([d for _, d in tr]).reshape(-1, 3),
                                  np.array([j for j, _ in ro], dtype=int), np.array([d for _, d in ro]).reshape(-1, 3))
        # output DOFs
        self.roles = st.roles
        # mesh (SPEC 5)
        self.stiffness_model = int(model.ip[4])
        self.k_u, self.k_scale = r("k_u"), r("k_scale")
        self.pe_s0, self.pe_ds, self.pe_table = r("pe_s0"), r("pe_ds"), model.pet
        self.k_fourier, self.k_coeffs = r("k_fourier"), model.kco
        self.c_per_k = r("c_per_k")
        self.backlash = r("B2")                # total backlash 2B
        # friction (SPEC 6)
        self.law = int(model.ip[3])
        self.fp = model.fp
        self.sign_width = float(p["friction_sign_width"])  # tanh(v_s / width) instead of sgn (> 0)
        self.direction_held = self.law in (LAW_CONSTANT, LAW_MIXED, LAW_EHL) and self.sign_width == 0.0
        # stick_model pair_crossing (the only stick-slip model of the oracle): nothing sticks; the
        # zero crossings of each tooth pair's sliding speed at its middle slice are counted as stick
        # events when |sum f| <= mu_s |sum F|
        self.pair_crossing = int(model.ip[6]) == 2
        if int(model.ip[6]) == 3:
            raise ValueError("the reference oracle has no stick_model 'elastic' (its bristle states are checked "
                             "against hand values and the constraint model: tests/test_stick_elastic.py)")
        self.mu_static = r("mu_s")
        self.reference_slice = self.slice == int(model.ip[2]) // 2
        # excitation (SPEC 8)
        self.te_model = int(model.ip[5])
        self.te_coeffs, self.f_pinion, self.f_gear = model.tec, model.fpin, model.fgear
        self.te_grid = float(model.ip[10])
        # drive and load laws
        self.drive_mode = int(model.ip[7])
        self.load_law = int(model.ip[8])
        self.dp = {k: r(k) for k in ("T_drive", "T_drive_start", "w_start", "w_end", "t0", "t1", "kp",
                                     "ki", "tau_max", "w_base", "load_tau0", "load_c1", "load_c2",
                                     "load_ramp", "ts_drive", "tf_drive")}
        self.sampled = self.drive_mode == DRIVE_SPEED_PI and self.dp["ts_drive"] > 0
        self.ext = np.zeros(2)  # input torques (drive_mode torque / FMU mode)
        self.params = p

    # ---------------------------------------------------------------- state access
    def phi(self, y):
        return y[1:1 + self.n]

    def vel(self, y):
        return y[1 + self.n:1 + 2 * self.n]

    def extra(self, y, k):
        return y[1 + 2 * self.n + k]

    def w_ref(self, y):
        return self.vel(y)[self.iref]

    # ---------------------------------------------------------------- SPEC 3: contact positions
    def mesh_phase(self, theta1):
        """tau(theta1) = r_b1 theta1 / p_bt + tau0 (+ stagger of the helix), per contact."""
        return self.r_b1 * theta1 / self.p_bt + self.tau0 + self.stagger

    def contact_positions(self, theta1):
        """Transverse position s, slot phase u_local, tooth-pair number and helix phase tau.

        Slot j of a helix holds tooth pair m P - j (m = floor((tau + j)/P)); the pair's leading
        end is at (u_local) p_bt, and slice k contacts at s = u_local p_bt - w_k tan(beta_b).
        """
        tau = self.mesh_phase(theta1)
        u = tau + self.slot
        m = np.floor(u / self.n_pairs)
        u_local = u - m * self.n_pairs
        s = u_local * self.p_bt - self.w_shift
        pair = m.astype(np.int64) * self.n_pairs - self.slot
        return s, u_local, pair, tau

    def in_mesh(self, theta1):
        s = self.contact_positions(theta1)[0]
        return (s >= 0.0) & (s <= self.g_alpha)

    def distance_to_next_switch(self, theta1, direction):
        """Arc length r_b1 dtheta1 (> 0) to the next slice entry/exit in the given direction."""
        s = self.contact_positions(theta1)[0]
        period = self.n_pairs * self.p_bt
        tol = 2e-9 * self.p_bt
        if direction > 0:
            d = np.concatenate([np.mod(-s, period), np.mod(self.g_alpha - s, period)])
        else:
            d = np.concatenate([np.mod(s, period), np.mod(s - self.g_alpha, period)])
        d = d[d > tol]
        return float(d.min()) if d.size else period

    def distance_to_next_te_kink(self, theta1, direction):
        """Arc length to the next grid line of the profile_random field (kink of e(theta1))."""
        if self.te_model != TE_RANDOM:
            return math.inf
        grid = self.te_grid
        tau = self.r_b1 * theta1 / self.p_bt + self.tau0 + np.unique(self.stagger)
        x = tau * grid
        if direction > 0:
            d = np.ceil(x) - x
        else:
            d = x - np.floor(x)
        d = d[d > 2e-9 * grid]
        dmin = float(d.min()) if d.size else 1.0
        return dmin / grid * self.p_bt

    # ---------------------------------------------------------------- contact geometry (frame)
    def contact_points(self, s, idx):
        """Contact points relative to the pinion and gear body centres, the normal n (direction of
        the force on the gear) and the pinion's friction direction e, in the fixed frame X, Y, Z
        (topology.py): T1 at (r_b1, 0), the contact at rho1 = T1A + s along +Y, the gear centre at
        (r_b1 + r_b2, T1T2); n = (0, cos beta_b, h sin beta_b); e = -X (the SPEC x axis)."""
        m = s.size
        rho1 = self.T1A + s
        Z = self.axial[idx]
        r_P = np.stack([np.full(m, self.r_b1), rho1, Z], axis=1)
        r_G = np.stack([np.full(m, -self.r_b2), rho1 - self.T1T2, Z], axis=1)
        h = self.hand[idx]
        n = np.stack([np.zeros(m), np.full(m, self.cos_bb), h * self.sin_bb], axis=1)
        e = np.tile([-1.0, 0.0, 0.0], (m, 1))
        return r_P, r_G, n, e

    def body_motion(self, y, body):
        """Translation t and small rotation theta (deviation from the rigid rotation) of a body, and
        its translational and angular velocity (with the spin), as 3-vectors in the fixed frame:
        the sums over the body's DOFs of their coordinate times their direction."""
        ti, Dt, ri, Dr = self._dirs[body.name]
        phi, v = self.phi(y), self.vel(y)
        return phi[ti] @ Dt, phi[ri] @ Dr, v[ti] @ Dt, v[ri] @ Dr

    def body_forces(self, body, force, moment):
        """Generalised forces on a body's DOFs of a force and a moment (3-vectors, fixed frame):
        their components along each DOF's direction."""
        ti, Dt, ri, Dr = self._dirs[body.name]
        Q = np.zeros(self.n)
        Q[ti] = Dt @ force
        Q[ri] = Dr @ moment
        return Q

    # ---------------------------------------------------------------- SPEC 8: excitation
    def excitation(self, tau, pair, u_local, idx, w1):
        """Error e_c and its rate de_c/dt = de/dtau r_b1 w1 / p_bt (always a function of theta1)."""
        n = idx.size
        e, de_dtau = np.zeros(n), np.zeros(n)
        _map_te_value(self.te_model, tau, pair, u_local, self.half[idx], self.slice[idx], self.te_coeffs,
                      self.f_pinion, self.f_gear, self.te_grid, e, de_dtau)
        return e, de_dtau * self.r_b1 * w1 / self.p_bt

    # ---------------------------------------------------------------- SPEC 5: stiffness
    def contact_stiffness(self, s, tau, w1):
        """Stiffness k_c of each contact in mesh (normal direction) and its rate dk_c/dt."""
        n = s.size
        if self.stiffness_model == STIFF_ISO:
            k = np.full(n, self.k_u * self.dl * self.k_scale)
            return k, np.zeros(n)
        if self.stiffness_model == STIFF_PE:
            k_per_length, slope = np.zeros(n), np.zeros(n)
            _map_table_k(s, self.pe_s0, self.pe_ds, self.pe_table, k_per_length, slope)
            scale = self.dl * self.k_scale
            return k_per_length * scale, slope * self.r_b1 * w1 * scale  # ds/dt = r_b1 w1
        # fourier: the total mesh stiffness k(tau) is shared equally by the slices in mesh
        k_total, dk_dtau = np.zeros(n), np.zeros(n)
        _map_fourier_k(tau, self.k_fourier, self.k_coeffs, k_total, dk_dtau)
        share = self.k_scale / n if n else 0.0
        return k_total * share, dk_dtau * self.r_b1 * w1 / self.p_bt * share

    # ---------------------------------------------------------------- SPEC 4, 5: contact kinematics
    def contact_kinematics(self, y, s, idx, e_err, e_rate):
        """Deflection delta_c = n . (d_P - d_G) - e_c of the two material points at the contact, its
        rate (with the motion of the contact point along the line of action, s' = r_b1 w_ref), the
        sliding speed v_s = e . (v_P - v_G) and the entrainment speed (e . (v_P + v_G)) / 2."""
        r_P, r_G, n, e = self.contact_points(s, idx)
        # the motion of each contact's two bodies (by its helix half), as arrays over the contacts
        halves = self.half[idx]
        P = np.array([self.body_motion(y, b) for b in self.pinion_of_half])[halves]  # (contacts, 4, 3)
        G = np.array([self.body_motion(y, b) for b in self.gear_of_half])[halves]
        tP, rotP, vP, omP = P[:, 0], P[:, 1], P[:, 2], P[:, 3]
        tG, rotG, vG, omG = G[:, 0], G[:, 1], G[:, 2], G[:, 3]
        dP = tP + _cross(rotP, r_P)          # displacement of the pinion's material point
        dG = tG + _cross(rotG, r_G)
        uP = vP + _cross(omP, r_P)           # its velocity
        uG = vG + _cross(omG, r_G)
        r_dot = np.array([0.0, self.r_b1 * self.w_ref(y), 0.0])  # the contact point moves along Y
        delta = np.sum(n * (dP - dG), axis=1) - e_err
        geo_rate = np.sum(n * _cross(rotP - rotG, r_dot), axis=1)
        delta_rate = np.sum(n * (uP - uG), axis=1) + geo_rate - e_rate
        v_s = np.sum(e * (uP - uG), axis=1)
        v_e = 0.5 * np.sum(e * (uP + uG), axis=1)
        return delta, delta_rate, v_s, v_e, r_P, r_G, n, e, geo_rate

    def flank_gap(self, delta, flank):
        """Spring compression g_c: delta on the drive flank, delta + 2B on the back flank, 0 free."""
        return np.where(flank > 0, delta, np.where(flank < 0, delta + self.backlash, 0.0))

    def contact_force(self, k, g, delta_rate, flank):
        """F_c = k g + c delta_dot, c = c_per_k k, never pulling (>= 0 drive, <= 0 back flank)."""
        F = k * g + self.c_per_k * k * delta_rate
        F = np.where(flank > 0, np.maximum(F, 0.0), np.where(flank < 0, np.minimum(F, 0.0), 0.0))
        return F

    def curvature(self, s):
        """rho1, rho2 and the effective normal radius R = rho1n rho2n / (rho1n + rho2n) (SPEC 4)."""
        rho1 = self.T1A + s
        rho2 = self.T1T2 - rho1
        r1n, r2n = rho1 / self.cos_bb, rho2 / self.cos_bb
        with np.errstate(divide="ignore", invalid="ignore"):
            R = np.where((r1n > 0) & (r2n > 0), r1n * r2n / (r1n + r2n), 0.0)
        return rho1, rho2, R

    # ---------------------------------------------------------------- SPEC 6: friction
    def _direction(self, v_s):
        """Friction direction of a sliding contact: sgn(v_s), or tanh(v_s / friction_sign_width)."""
        return np.tanh(v_s / self.sign_width) if self.sign_width > 0.0 else np.sign(v_s)

    def friction(self, F, R, v_s, v_e, sdir):
        """mu_c from the selected law at line load |F_c|/dl; f1_c = -dir mu |F_c| on the pinion, dir the
        held sliding direction (constant, mixed), sgn(v_s) (xu), or tanh(v_s / friction_sign_width)."""
        n = F.size
        mu, lam = np.zeros(n), np.zeros(n)
        absF = np.abs(F)
        _map_contact_mu(self.law, absF / self.dl, R, v_s, v_e, self.fp, mu, lam)
        direction = sdir if self.direction_held else self._direction(v_s)
        return mu, lam, -direction * mu * absF

    # ---------------------------------------------------------------- SPEC 9: drive and load
    def torques(self, t, y):
        """T_drive on the drive DOFs, T_load on the load DOFs (opposing), d(PI integral)/dt."""
        d = self.dp
        dint = 0.0
        w_d = float(self.w_drive @ self.vel(y))
        w_l = float(self.w_load @ self.vel(y))
        if self.drive_mode == DRIVE_TORQUE:
            T_drive = self.ext[0]
        elif self.sampled:  # the torque of the last sample, held (see sample)
            T_drive = self.extra(y, TAU)
        elif self.drive_mode == DRIVE_SPEED_PI:
            T_drive, dint = pi_drive(t, w_d, self.extra(y, INT), d["w_start"], d["w_end"], d["t0"], d["t1"],
                                     d["kp"], d["ki"], d["tau_max"], d["w_base"])
        else:
            T_drive = ramp(t, d["t0"], d["t1"], d["T_drive_start"], d["T_drive"])
        if self.load_law == 0:
            T_load = self.ext[1]
        else:
            T_load = load_torque(t, w_l, d["load_tau0"], d["load_c1"], d["load_c2"], d["load_ramp"])
        return T_drive, T_load, dint, w_d, w_l

    def next_sample(self, y) -> float:
        """Time of the sampled controller's next sample, t_s0 + k Ts (inf without one)."""
        if not self.sampled:
            return math.inf
        return self.extra(y, TS0) + self.extra(y, KS) * self.dp["ts_drive"]

    def sample(self, t, y):
        """The sample at t: the drive DOFs' speed measured, filter, integral and torque updated."""
        d = self.dp
        x = 1 + 2 * self.n
        w_d = float(self.w_drive @ self.vel(y))
        tau, wf, integ = pi_sample(t, w_d, y[x + WF], y[x + INT], y[x + KS] == 0.0, d["ts_drive"], d["tf_drive"],
                                   d["w_start"], d["w_end"], d["t0"], d["t1"], d["kp"], d["ki"], d["tau_max"],
                                   d["w_base"])
        y[x + WF], y[x + INT], y[x + TAU] = wf, integ, tau
        y[x + KS] += 1.0

    # ---------------------------------------------------------------- the contacts of a mode
    def contacts(self, y, mode: Mode):
        """Every per-contact quantity of the contacts in mesh (dict of arrays over mode.idx)."""
        idx = mode.idx
        s_all, u_all, pair_all, tau_all = self.contact_positions(y[0])
        s, u_local, pair, tau = s_all[idx], u_all[idx], pair_all[idx], tau_all[idx]
        flank, h = mode.flank[idx], self.hand[idx]
        w_ref = self.w_ref(y)
        e, e_rate = self.excitation(tau, pair, u_local, idx, w_ref)
        k, k_rate = self.contact_stiffness(s, tau, w_ref)
        delta, delta_rate, v_s, v_e, r_P, r_G, n, e_dir, geo = self.contact_kinematics(y, s, idx, e, e_rate)
        g = self.flank_gap(delta, flank)
        F = self.contact_force(k, g, delta_rate, flank)
        rho1, rho2, R = self.curvature(s)
        mu, lam, f1 = self.friction(F, R, v_s, v_e, mode.sdir[idx])
        return dict(idx=idx, s=s, tau=tau, pair=pair, h=h, flank=flank, e=e, e_rate=e_rate, k=k,
                    k_rate=k_rate, delta=delta, delta_rate=delta_rate, g=g, F=F, F_elastic=k * g,
                    rho1=rho1, rho2=rho2, v_s=v_s, v_e=v_e, R=R, mu=mu, lam=lam, f1=f1,
                    r_P=r_P, r_G=r_G, n=n, e_dir=e_dir, geo_rate=geo)

    def mesh_energy(self, y, mode: Mode) -> float:
        """Elastic energy of the mesh springs, sum 1/2 k_c g_c^2."""
        c = self.contacts(y, mode)
        return float(0.5 * np.sum(c["k"] * c["g"] ** 2))

    def mesh_forces(self, c):
        """Generalised forces of the contact forces: on the pinion body -F n + f e at r_P, on the
        gear body F n - f e at r_G (force and moment r x force, mapped to the DOFs).  Returns the
        normal and the friction parts."""
        Qn = np.zeros(self.n)
        Qf = np.zeros(self.n)
        halves = self.half[c["idx"]]
        Fn = c["F"][:, None] * c["n"]          # normal force on the gear at each contact
        Ff = c["f1"][:, None] * c["e_dir"]     # friction force on the pinion
        mP_n, mG_n = _cross(c["r_P"], -Fn), _cross(c["r_G"], Fn)
        mP_f, mG_f = _cross(c["r_P"], Ff), _cross(c["r_G"], -Ff)
        for h in np.unique(halves):
            sel = halves == h
            P, G = self.pinion_of_half[h], self.gear_of_half[h]
            Qn += self.body_forces(P, -Fn[sel].sum(0), mP_n[sel].sum(0))
            Qn += self.body_forces(G, Fn[sel].sum(0), mG_n[sel].sum(0))
            Qf += self.body_forces(P, Ff[sel].sum(0), mP_f[sel].sum(0))
            Qf += self.body_forces(G, -Ff[sel].sum(0), mG_f[sel].sum(0))
        return Qn, Qf

    # ---------------------------------------------------------------- SPEC 9: equations of motion
    def rhs(self, t, y, mode: Mode, detail: bool = False, by_parts: bool = False):
        """dy/dt with the mode frozen (and, if detail, the contacts and aggregated quantities).

        M v' = Q_mesh - K phi - C v + w_d T_drive - w_l T_load.

        ``by_parts``: integrate the excitation work in the form used by :func:`reference_run`,
        ``d/dt Q = sum F_c (e_c' - geo_c) + k_c g_c g_c'`` (continuous; W_excitation = Q - (E_mesh
        change inside the segments)), instead of ``sum F_c (e_c' - geo_c) - 1/2 k_c' g_c^2``, whose
        k_c' jumps at every node of the potential-energy table and would throttle the step size
        control (geo_c: the rate of delta_c from the contact point moving over displaced bodies).
        """
        c = self.contacts(y, mode)
        F, f1 = c["F"], c["f1"]
        Qn, Qf = self.mesh_forces(c)
        T_drive, T_load, dint, w_d, w_l = self.torques(t, y)
        phi, v = self.phi(y), self.vel(y)
        Q = Qn + Qf - self.K_struct @ phi - self.C_struct @ v + self.w_drive * T_drive - self.w_load * T_load
        n = self.n
        dy = np.zeros(1 + 2 * n + N_EXTRA)
        dy[0] = self.w_ref(y)
        dy[1:1 + n] = v - self.ratio * self.w_ref(y)
        dy[1 + n:1 + 2 * n] = Q / self.mass
        x = 1 + 2 * n
        dy[x + INT] = dint
        # quadratures of the energy balance (SPEC 11)
        dy[x + WIN] = T_drive * w_d
        dy[x + WOUT] = T_load * w_l
        dy[x + WFR] = -np.sum(f1 * c["v_s"])
        dy[x + WDM] = np.sum((F - c["F_elastic"]) * c["delta_rate"])
        dy[x + WDB] = v @ self.C_struct @ v
        # h . v - delta' of each contact: the error rate less the contact-point motion term
        hv_minus_rate = self._hv(y, c) - c["delta_rate"]
        if by_parts:
            dy[x + WEX] = np.sum(F * hv_minus_rate
                                 + c["F_elastic"] * np.where(c["flank"] != 0, c["delta_rate"], 0.0))
        else:
            dy[x + WEX] = np.sum(F * hv_minus_rate - 0.5 * c["k_rate"] * c["g"] ** 2)
        if not detail:
            return dy
        absF = np.abs(F)
        sum_absF = absF.sum()
        forces_on_gear = lambda role: float(sum((Qn + Qf)[j] for j in self.roles.get(role, [])))  # noqa: E731
        agg = dict(F_mesh=F.sum(), F_friction=f1.sum(),
                   M_friction_pinion=float(sum(Qf[j] for j in self.roles["theta_pinion"])),
                   M_friction_gear=float(sum(Qf[j] for j in self.roles["theta_gear"])),
                   mu_mean=np.abs(f1).sum() / sum_absF if sum_absF > 0 else 0.0,
                   lambda_mean=np.sum(c["lam"] * absF) / sum_absF if sum_absF > 0 else 0.0,
                   n_contacts=int(np.count_nonzero(F)), P_loss=float(np.sum(np.abs(f1 * c["v_s"]))),
                   tau_drive=T_drive, tau_load=T_load, E_mesh=float(0.5 * np.sum(c["k"] * c["g"] ** 2)),
                   F_mesh_x=forces_on_gear("x_gear"), F_mesh_y=forces_on_gear("y_gear"),
                   F_mesh_z=forces_on_gear("z_gear"))
        agg["F_axial_net"] = agg["F_mesh_z"]
        return dy, c, agg

    def _hv(self, y, c):
        """Rate of the normal approach of the material points, n . (v_P - v_G), less the error rate
        (= delta' without the contact-point motion term), per contact."""
        return c["delta_rate"] + c["e_rate"] - c["geo_rate"]

    # ---------------------------------------------------------------- event functions
    def flank_margins(self, c, flank):
        """Per-contact flank event functions, >= 0 while the flank holds (negative = changed)."""
        d = c["delta"]
        B = self.backlash
        return np.where(flank > 0, d, np.where(flank < 0, -(d + B), np.minimum(-d, d + B)))

    def flank_margin_rates(self, c, flank):
        """Time derivative of :meth:`flank_margins` (negative = moving toward the bound)."""
        d, dd = c["delta"], c["delta_rate"]
        B = self.backlash
        return np.where(flank > 0, dd, np.where(flank < 0, -dd, np.where(-d <= d + B, -dd, dd)))

    def sliding_acceleration(self, y, dy, c):
        """d v_s/dt = e . (a_P - a_G) at the contact + the rolling term s' d(g)/ds . v.

        For the sliding speed v_s = g(s) . v, the contact point moves at s' = r_b1 w_ref and
        d g/ds . v = w_pinion + w_gear (the spins' arms rho1, -rho2 change by +-ds)."""
        n = self.n
        acc = dy[1 + n:1 + 2 * n]
        out = np.zeros(c["idx"].size)
        halves = self.half[c["idx"]]
        v = self.vel(y)
        for h in np.unique(halves):
            sel = halves == h
            P, G = self.pinion_of_half[h], self.gear_of_half[h]
            aP = np.zeros(3); alP = np.zeros(3); aG = np.zeros(3); alG = np.zeros(3)
            for body, a_t, a_r in ((P, aP, alP), (G, aG, alG)):
                for kind, j in body.index.items():
                    d = body.direction(kind)
                    if kind in ("thx", "thy", "theta"):
                        a_r += acc[j] * d
                    else:
                        a_t += acc[j] * d
            uP = aP + _cross(alP, c["r_P"][sel])
            uG = aG + _cross(alG, c["r_G"][sel])
            roll = self.r_b1 * self.w_ref(y) * (v[P.index["theta"]] + v[G.index["theta"]])
            out[sel] = np.sum(c["e_dir"][sel] * (uP - uG), axis=1) + roll
        return out

    def new_flank(self, c, flank, hit):
        """Transition table of a flank event for the contacts ``hit`` (by the bound crossed, not by
        the landed sign): drive -> free (-> back if 2B = 0), back -> free (-> drive if 2B = 0),
        free -> drive or back, whichever bound is nearer."""
        d = c["delta"]
        B = self.backlash
        out = flank.copy()
        for i in np.flatnonzero(hit):
            if flank[i] > 0:
                out[i] = 0 if B > 0 else -1
            elif flank[i] < 0:
                out[i] = 0 if B > 0 else 1
            else:
                out[i] = 1 if (-d[i]) <= (d[i] + B) else -1
        return out

    def entering_flank(self, delta):
        """Flank of a slice entering mesh, from its deflection (as the kernel decides it)."""
        B = self.backlash
        return np.where(delta > 0, 1, np.where((delta < -B) | ((B == 0) & (delta < 0)), -1,
                                               np.where(B > 0, 0, 1)))


# --------------------------------------------------------------------------------------------
# the hypoid mesh (gear_type 'hypoid'), written from the contact geometry
# --------------------------------------------------------------------------------------------
@njit(cache=True)
def _map_contact_mu_point(law, F, frac, xi, ca, cb, Re, Rs, vs, ve, fp, mu, lam):
    for i in range(F.shape[0]):
        mu[i], lam[i] = contact_mu_point(law, F[i], frac[i], xi[i], ca[i], cb[i], Re[i], Rs[i], vs[i], ve[i], fp)


class HypoidOracle(ReferenceOracle):
    """The hypoid mesh from its contact geometry (hypoid.py's module docstring; docs/hypoid.md).

    Per tooth pair (slot) at roll position sigma (= s): the table rows i, i+1 around sigma give the
    contact point C, normal n, major-axis direction d, radii Rx, Ry; the Hertz ellipse at the nominal
    load (friction.hertz_ellipse) is cut into n_slices equal cells along d, each carrying its
    Hertzian share of the pair's stiffness and sitting at its load centroid r = C + xi a d.  At each
    of the two rows, from the displaced bodies: the normal approach n . (u_P - u_G) of the material
    points (translations and tilts at r; the spins at C -- the ellipse moves with the contact), the
    sliding speed along the local sliding direction and the entrainment speed along the local
    entrainment direction (both the tangential parts of the rigid-rotation velocities at r), and the
    generalised forces of a force at r (spin moments about C).  Between the rows every quantity is
    interpolated linearly in sigma, as the kernel interpolates its vectors; the rate of the
    deflection then gains sigma' d(delta)/d(sigma)."""

    def __init__(self, model):
        super().__init__(model)
        hm = model.hypoid
        tb = hm.table
        self.C, self.nrm, self.dmaj = tb.C, tb.n, tb.d
        self.k_pair, self.Rx_t, self.Ry_t = tb.k, tb.Rx, tb.Ry
        self.n_rows = tb.rows
        self.dsig = self.p_bt / (2.0 * math.pi / model.geo.z1) * (tb.roll[1] - tb.roll[0])  # r_ref d(roll)
        self.O_P, self.O_G = np.array(model.geo.O_P), np.array(model.geo.O_G)
        self.P_body, self.G_body = self.pinion_of_half[0], self.gear_of_half[0]
        self.e1 = self.P_body.direction("theta")
        self.e2 = self.G_body.direction("theta")
        self.spin_ratio = model.geo.z1 / model.geo.z2
        # cells: equal lengths over the major axis [-1, 1]; line load ~ (1 - xi^2)
        N = int(model.ip[2])
        edges = np.linspace(-1.0, 1.0, N + 1)
        share = lambda x: 0.75 * (x - x ** 3 / 3.0)  # noqa: E731
        moment = lambda x: 0.75 * (x ** 2 / 2.0 - x ** 4 / 4.0)  # noqa: E731
        self.cell_share = share(edges[1:]) - share(edges[:-1])
        self.cell_xi = (moment(edges[1:]) - moment(edges[:-1])) / self.cell_share
        eps_c = tb.roll[-1] * model.geo.z1 / (2.0 * math.pi)
        F_nom = max(abs(self.params["T_drive"]), 1.0) / self.r_b1 / max(eps_c, 1.0)
        cab = np.array([hertz_ellipse(self.Rx_t[i], self.Ry_t[i], self.fp[1]) for i in range(self.n_rows)])
        self.ca, self.cb = cab[:, 0], cab[:, 1]
        self.a_nom = self.ca * F_nom ** (1.0 / 3.0)

    # ---------------------------------------------------------------- cell geometry at a table row
    def cell_point(self, i, k):
        return self.C[i] + self.cell_xi[k] * self.a_nom[i] * self.dmaj[i]

    def rigid_directions(self, i, r):
        """Sliding / entrainment unit directions (tangential) at r under rigid rotation and the
        relative radii along / across the entrainment."""
        n = self.nrm[i]
        V1 = np.cross(self.e1, r - self.O_P)
        V2 = self.spin_ratio * np.cross(self.e2, r - self.O_G)
        slide = V1 - V2
        roll = 0.5 * (V1 + V2)
        slide = slide - (slide @ n) * n
        roll = roll - (roll @ n) * n
        e_s = slide / np.linalg.norm(slide)
        e_e = roll / np.linalg.norm(roll)
        sin2 = float(e_e @ self.dmaj[i]) ** 2
        Re = 1.0 / ((1.0 - sin2) / self.Rx_t[i] + sin2 / self.Ry_t[i])
        Rs = 1.0 / (sin2 / self.Rx_t[i] + (1.0 - sin2) / self.Ry_t[i])
        return e_s, e_e, Re, Rs

    def _split_motion(self, y, body):
        """(translation, tilt rotation, spin rotation, velocity, tilt rate, spin rate) of a body."""
        phi, v = self.phi(y), self.vel(y)
        out = [np.zeros(3) for _ in range(6)]
        for kind, j in body.index.items():
            d = body.direction(kind)
            slot = 2 if kind == "theta" else (1 if kind in ("thx", "thy") else 0)
            out[slot] += phi[j] * d
            out[3 + slot] += v[j] * d
        return out

    def _force_on(self, body, force, r, C, O):
        """Generalised forces on a body's DOFs of a force at r (tilt moments about O at r, the spin
        moment with the contact point's arm C - O)."""
        Q = np.zeros(self.n)
        for kind, j in body.index.items():
            d = body.direction(kind)
            if kind == "theta":
                Q[j] = d @ np.cross(C - O, force)
            elif kind in ("thx", "thy"):
                Q[j] = d @ np.cross(r - O, force)
            else:
                Q[j] = d @ force
        return Q

    def _force_all_at(self, body, force, r, O):
        """Generalised forces of a force at r, every moment with the arm r - O (friction)."""
        return self._force_on(body, force, r, r, O)

    # ---------------------------------------------------------------- the contacts of a mode
    def contacts(self, y, mode):
        idx = mode.idx
        s_all, u_all, pair_all, tau_all = self.contact_positions(y[0])
        s, u_local, pair, tau = s_all[idx], u_all[idx], pair_all[idx], tau_all[idx]
        flank = mode.flank[idx]
        w_ref = self.w_ref(y)
        sdot = self.r_b1 * w_ref
        e, e_rate = self.excitation(tau, pair, u_local, idx, w_ref)
        m = idx.size
        tP, thP, spP, vP, omtP, omsP = self._split_motion(y, self.P_body)
        tG, thG, spG, vG, omtG, omsG = self._split_motion(y, self.G_body)
        omP, omG = omtP + omsP, omtG + omsG
        keys = ("d0", "dv", "vs", "ve", "ca", "cb", "Re", "Rs")
        node = {kk: np.zeros((m, 2)) for kk in keys}
        frac = np.zeros(m); xi = np.zeros(m); i0 = np.zeros(m, dtype=np.int64); fr = np.zeros(m)
        geom = []
        for c, cidx in enumerate(idx):
            k = int(self.slice[cidx])
            x = min(max(s[c] / self.dsig, 0.0), self.n_rows - 1.0)
            i = min(int(x), self.n_rows - 2)
            i0[c], fr[c] = i, x - i
            frac[c], xi[c] = self.cell_share[k], self.cell_xi[k]
            g = []
            for q, ii in enumerate((i, i + 1)):
                n = self.nrm[ii]
                r = self.cell_point(ii, k)
                Cc = self.C[ii]
                rP, rG, cP, cG = r - self.O_P, r - self.O_G, Cc - self.O_P, Cc - self.O_G
                # normal approach of the material points (spins at the contact point)
                dP = tP + np.cross(thP, rP) + np.cross(spP, cP)
                dG = tG + np.cross(thG, rG) + np.cross(spG, cG)
                uP = vP + np.cross(omtP, rP) + np.cross(omsP, cP)
                uG = vG + np.cross(omtG, rG) + np.cross(omsG, cG)
                node["d0"][c, q] = n @ (dP - dG)
                node["dv"][c, q] = n @ (uP - uG)
                # surface velocities at r (every rotation at r)
                VP = vP + np.cross(omP, rP)
                VG = vG + np.cross(omG, rG)
                e_s, e_e, Re, Rs = self.rigid_directions(ii, r)
                node["vs"][c, q] = e_s @ (VP - VG)
                node["ve"][c, q] = 0.5 * e_e @ (VP + VG)
                node["ca"][c, q], node["cb"][c, q] = self.ca[ii], self.cb[ii]
                node["Re"][c, q], node["Rs"][c, q] = Re, Rs
                g.append((n, r, Cc, e_s))
            geom.append(g)
        lin = {kk: (1.0 - fr) * node[kk][:, 0] + fr * node[kk][:, 1] for kk in keys}
        geo_rate = sdot * (node["d0"][:, 1] - node["d0"][:, 0]) / self.dsig
        delta = lin["d0"] - e
        delta_rate = lin["dv"] + geo_rate - e_rate
        # stiffness: the tooth pair's table value times the cell's Hertzian share
        k_pair, slope = np.zeros(m), np.zeros(m)
        _map_table_k(s, self.pe_s0, self.pe_ds, self.pe_table, k_pair, slope)
        k = k_pair * frac * self.k_scale
        k_rate = slope * sdot * frac * self.k_scale
        gap = self.flank_gap(delta, flank)
        F = self.contact_force(k, gap, delta_rate, flank)
        mu, lam = np.zeros(m), np.zeros(m)
        _map_contact_mu_point(self.law, np.abs(F), frac, xi, lin["ca"], lin["cb"], lin["Re"], lin["Rs"], lin["vs"],
                              lin["ve"], self.fp, mu, lam)
        direction = mode.sdir[idx] if self.direction_held else self._direction(lin["vs"])
        f1 = -direction * mu * np.abs(F)
        return dict(idx=idx, s=s, tau=tau, pair=pair, flank=flank, e=e, e_rate=e_rate, k=k, k_rate=k_rate,
                    delta=delta, delta_rate=delta_rate, g=gap, F=F, F_elastic=k * gap, v_s=lin["vs"], v_e=lin["ve"],
                    mu=mu, lam=lam, f1=f1, geo_rate=geo_rate, frac_row=fr, geom=geom)

    def mesh_forces(self, c):
        """Normal force F n at the cell point on the gear (-F n on the pinion), friction f1 e_s on the
        pinion (-f1 e_s on the gear), each at the two table rows and interpolated."""
        Qn = np.zeros(self.n)
        Qf = np.zeros(self.n)
        for j, g in enumerate(c["geom"]):
            f = c["frac_row"][j]
            for q, (n, r, Cc, e_s) in enumerate(g):
                wgt = (1.0 - f) if q == 0 else f
                Fn = c["F"][j] * n
                Ff = c["f1"][j] * e_s
                Qn += wgt * (self._force_on(self.P_body, -Fn, r, Cc, self.O_P)
                             + self._force_on(self.G_body, Fn, r, Cc, self.O_G))
                Qf += wgt * (self._force_all_at(self.P_body, Ff, r, self.O_P)
                             + self._force_all_at(self.G_body, -Ff, r, self.O_G))
        return Qn, Qf

    def _geo_rate(self, y, c):
        return c["geo_rate"]

    def sliding_acceleration(self, y, dy, c):
        """d v_s/dt of each contact: the interpolated e_s . (a_P - a_G) at the cell point plus the
        rate sigma' d(v_s)/d(sigma) from the table interpolation (zero for a constant geometry)."""
        n = self.n
        ydot_v = dy[1 + n:1 + 2 * n]
        yy = y.copy()
        yy[1 + n:1 + 2 * n] = ydot_v  # velocities replaced by accelerations: e_s . (a_P - a_G)
        a_t = self._split_motion(yy, self.P_body), self._split_motion(yy, self.G_body)
        # the rigid-rotation part of the acceleration enters through the spin accelerations
        vP, omP = a_t[0][3], a_t[0][4] + a_t[0][5]
        vG, omG = a_t[1][3], a_t[1][4] + a_t[1][5]
        out = np.zeros(c["idx"].size)
        sdot = self.r_b1 * self.w_ref(y)
        for j, g in enumerate(c["geom"]):
            f = c["frac_row"][j]
            vals = []
            for (n_, r, Cc, e_s) in g:
                vals.append(e_s @ ((vP + np.cross(omP, r - self.O_P)) - (vG + np.cross(omG, r - self.O_G))))
            acc = (1.0 - f) * vals[0] + f * vals[1]
            # sigma' d(v_s)/d(sigma): v_s at the two rows with the current velocities
            Vp, Vg = self._split_motion(y, self.P_body), self._split_motion(y, self.G_body)
            vv = []
            for (n_, r, Cc, e_s) in g:
                vv.append(e_s @ ((Vp[3] + np.cross(Vp[4] + Vp[5], r - self.O_P))
                                 - (Vg[3] + np.cross(Vg[4] + Vg[5], r - self.O_G))))
            out[j] = acc + sdot * (vv[1] - vv[0]) / self.dsig
        return out


def oracle_for(model) -> ReferenceOracle:
    """The reference oracle of a built Model (the hypoid's for gear_type 'hypoid')."""
    if model.params.get("gear_type") == "hypoid":
        return HypoidOracle(model)
    return ReferenceOracle(model)


def _settle(oracle: ReferenceOracle, t, y, mode: Mode, rounds: int = 4) -> int:
    """Switch (in place) every contact at its flank bound or its friction reversal, within
    SIMULTANEOUS_DELTA / SIMULTANEOUS_VS -- or within SIMULTANEOUS_T of it at its current rate --,
    that is moving toward it.  Returns the number switched."""
    n = 0
    for _ in range(rounds):
        dy, c, _ = oracle.rhs(t, y, mode, detail=True)
        idx = c["idx"]
        m = oracle.flank_margins(c, c["flank"])
        m_rate = oracle.flank_margin_rates(c, c["flank"])
        hit = (m <= np.maximum(SIMULTANEOUS_DELTA, -SIMULTANEOUS_T * m_rate)) & (m_rate < 0.0)
        if hit.any():
            mode.flank[idx] = oracle.new_flank(c, c["flank"], hit)
        hit_rev = np.zeros(idx.size, bool)
        if oracle.direction_held and oracle.law != LAW_NONE:
            g = c["v_s"] * mode.sdir[idx]
            g_rate = oracle.sliding_acceleration(y, dy, c) * mode.sdir[idx]
            hit_rev = (g <= np.maximum(SIMULTANEOUS_VS, -SIMULTANEOUS_T * g_rate)) & (g_rate < 0.0)
            mode.sdir[idx[hit_rev]] *= -1.0
        k = int(hit.sum() + hit_rev.sum())
        if k == 0:
            break
        n += k
    return n


# --------------------------------------------------------------------------------------------
# the run
# --------------------------------------------------------------------------------------------
# contacts this close to their switching point (and moving toward it) switch together with the
# located one: well below what the integration tolerance resolves
SIMULTANEOUS_DELTA = 1e-18  # m
SIMULTANEOUS_VS = 1e-12  # m/s
# solve_ivp locates an event time to an absolute 4 eps (~1e-15 s): a contact whose switching point
# is that close in time crosses together with the located one (mirrored herringbone slices)
SIMULTANEOUS_T = 1e-14  # s

def default_atol(oracle: "ReferenceOracle") -> np.ndarray:
    """Absolute tolerances per state component: angle 1e-12 rad, deviations 1e-17 m / 1e-16 rad,
    velocities 1e-13 m/s / 1e-10 rad/s (spins) / 1e-12 rad/s (tilts), extras 1e-12."""
    names = oracle.model.dof_names
    phi = [1e-16 if nm.startswith(("theta", "thx", "thy")) else 1e-17 for nm in names]
    vel = [1e-10 if nm.startswith("theta") else (1e-12 if nm.startswith(("thx", "thy")) else 1e-13)
           for nm in names]
    return np.array([1e-12] + phi + vel + [1e-12] * N_EXTRA)


def _initial(sim_or_params):
    from .simulation import Simulator
    if isinstance(sim_or_params, Simulator):
        return sim_or_params
    from .parameters import resolve
    p = resolve(overrides=sim_or_params) if sim_or_params is not None else resolve()
    sim = Simulator(p)
    sim.initialize(p["T_drive"] if p["drive_mode"] == "torque" else 0.0, 0.0)
    return sim


def reference_run(sim_or_params, t_end: float, dt_output: float, rtol: float = 1e-10, atol=None,
                  method: str = "DOP853", max_segments: int = 1_000_000, trace: bool = False) -> dict:
    """Integrate the reference equations from a Simulator's current state to t_end.

    ``sim_or_params``: an initialized ``Simulator`` (y0 from ``sim.y``, modes from ``sim.mi`` /
    ``sim.mf``, input torques from ``sim.ext``; the simulator itself is not advanced) or a parameter
    dict (then started as ``simulation.simulate`` does).  Returns a dict of arrays named as
    ``kernel.OUT_NAMES`` (stick-slip outputs are 0), sampled at t0 + i dt_output, plus
    ``"_stats"`` (events, segments, wall time).
    """
    wall0 = time.perf_counter()
    sim = _initial(sim_or_params)
    from . import kernel as K
    oracle = oracle_for(sim.model)
    oracle.ext[:] = sim.ext
    y = sim.y.copy()
    t = float(sim.t)
    mode = Mode(active=sim.mi[:, 0] != 0, flank=sim.mi[:, 1].astype(np.int64).copy(),
                sdir=np.where(sim.mf[:, 0] < 0, -1.0, 1.0))
    atol = default_atol(oracle) if atol is None else atol
    n = oracle.n
    x = 1 + 2 * n
    n_rows = int(math.floor((t_end - t) / dt_output + 1e-9)) + 1
    t_out = np.minimum(t + dt_output * np.arange(n_rows), t_end)
    rows = {name: np.zeros(n_rows) for name in sim.model.out_names}
    dof_names = sim.model.dof_names
    first = {role: idx[0] for role, idx in oracle.roles.items() if idx}
    stats = dict(segments=0, kinematic=0, te_kinks=0, flank=0, reversal=0, nfev=0, W_switch=0.0,
                 pair_crossings=0, stick_events=0)
    W_switch = 0.0
    i_out = 0

    def record(i, ti, yi):
        dy, c, agg = oracle.rhs(ti, yi, mode, detail=True)
        r = rows
        r["t"][i] = ti
        phi, v = oracle.phi(yi), oracle.vel(yi)
        u = oracle.ratio * yi[0] + phi  # absolute positions
        jp, jg = first["theta_pinion"], first["theta_gear"]
        r["phi_pinion"][i], r["phi_gear"][i] = u[jp], u[jg]
        r["w_pinion"][i], r["w_gear"][i] = v[jp], v[jg]
        for nm in ("x_pinion", "y_pinion", "z_pinion", "x_gear", "y_gear", "z_gear"):
            r[nm][i] = phi[first[nm]] if nm in first else 0.0
        r["dte"][i] = oracle.r_b1 * phi[jp] - oracle.r_b2 * phi[jg]  # r_b1 theta1 - r_b2 theta2
        for nm in ("F_mesh", "F_friction", "M_friction_pinion", "M_friction_gear", "mu_mean", "lambda_mean",
                   "n_contacts", "P_loss", "tau_drive", "tau_load", "F_axial_net", "F_mesh_x", "F_mesh_y",
                   "F_mesh_z"):
            r[nm][i] = agg[nm]
        r["W_in"][i], r["W_out"][i], r["W_friction"][i] = yi[x + WIN], yi[x + WOUT], yi[x + WFR]
        r["W_damping"][i] = yi[x + WDM] + yi[x + WDB]
        # by parts: W_ex = int(F (e' - geo) + k g g') - (E_mesh(t) - E_mesh(t0) + W_switch)
        r["W_excitation"][i] = yi[x + WEX] - (agg["E_mesh"] - E_mesh0 + W_switch)
        r["W_switch"][i] = W_switch
        r["stick_events"][i] = stats["stick_events"]
        r["E_kinetic"][i] = 0.5 * np.sum(oracle.mass * v ** 2)
        r["E_elastic"][i] = 0.5 * phi @ oracle.K_struct @ phi + agg["E_mesh"]
        for j, nm in enumerate(dof_names):
            r["q_" + nm][i] = u[j]
            r["v_" + nm][i] = v[j]

    E_mesh0 = oracle.mesh_energy(y, mode)
    if t_out[0] <= t + 1e-15:
        record(0, t, y)
        i_out = 1

    for _ in range(max_segments):
        if t >= t_end - 1e-15 * max(1.0, abs(t_end)):
            break
        stats["segments"] += 1
        seg_mode = mode
        th_start = y[0]
        ahead = oracle.distance_to_next_switch(th_start, +1)
        behind = oracle.distance_to_next_switch(th_start, -1)
        kink_ahead = oracle.distance_to_next_te_kink(th_start, +1)
        kink_behind = oracle.distance_to_next_te_kink(th_start, -1)
        idx = seg_mode.idx
        rb1 = oracle.r_b1
        # settle the mode: contacts at (within SIMULTANEOUS_* of) their switching point and moving
        # toward it switch now -- the root contact of the last event and any contact crossing with
        # it (mirrored herringbone slices cross together)
        if idx.size:
            stats["settled"] = stats.get("settled", 0) + _settle(oracle, t, y, seg_mode)
        # contacts switched at the previous event start a hair on the far side of their new bound
        # (roots are located to ~1e-16 s): shift each event function to start at >= tol, so that
        # the minimum over the contacts neither fires at once nor hides another crossing
        c0 = oracle.contacts(y, seg_mode)
        flank_offset = np.minimum(oracle.flank_margins(c0, c0["flank"]), 0.0) - SIMULTANEOUS_DELTA
        reversal_offset = np.minimum(c0["v_s"] * seg_mode.sdir[idx], 0.0) - SIMULTANEOUS_VS

        def fun(tt, yy):
            return oracle.rhs(tt, yy, seg_mode, by_parts=True)

        def ev_switch_ahead(tt, yy):
            return rb1 * (yy[0] - th_start) - ahead

        def ev_switch_behind(tt, yy):
            return rb1 * (yy[0] - th_start) + behind

        def ev_kink(tt, yy):
            arc = rb1 * (yy[0] - th_start)
            return min(kink_ahead - arc, kink_behind + arc)

        def ev_flank(tt, yy):
            if idx.size == 0:
                return 1.0
            c = oracle.contacts(yy, seg_mode)
            return float(np.min(oracle.flank_margins(c, c["flank"]) - flank_offset))

        def ev_reversal(tt, yy):
            if idx.size == 0:
                return 1.0
            c = oracle.contacts(yy, seg_mode)
            return float(np.min(c["v_s"] * seg_mode.sdir[idx] - reversal_offset))

        watched = oracle.reference_slice[idx]  # pair_crossing with a continuous law: reference slices

        def ev_pair_crossing(tt, yy):
            if not watched.any():
                return 1.0
            c = oracle.contacts(yy, seg_mode)
            return float(np.min((c["v_s"] * seg_mode.sdir[idx] - reversal_offset)[watched]))

        ev_switch_ahead.direction = 1.0
        ev_switch_behind.direction = -1.0
        ev_kink.direction = -1.0
        ev_flank.direction = -1.0
        ev_reversal.direction = -1.0
        events = [ev_switch_ahead, ev_switch_behind, ev_flank]
        if math.isfinite(kink_ahead):
            events.append(ev_kink)
        if oracle.direction_held and oracle.law != LAW_NONE:
            events.append(ev_reversal)
        elif oracle.pair_crossing:
            ev_pair_crossing.direction = -1.0
            events.append(ev_pair_crossing)
        for ev in events:
            ev.terminal = True

        # the segment ends at the controller's next sample at the latest (rows at that instant are
        # written by the next segment, after the sample)
        t_samp = oracle.next_sample(y)
        tol_s = 1e-15 * max(1.0, abs(t_end))
        at_sample = t_samp <= t_end + tol_s  # (a sample at t_end too: its row shows that sample)
        t_stop = min(t_end, t_samp)
        t_eval = t_out[i_out:]
        n_keep = t_eval.size
        if at_sample:  # rows before the sample, then the sample instant itself (not a row)
            t_eval = t_eval[t_eval < t_stop - tol_s]
            n_keep = t_eval.size
            t_eval = np.append(t_eval, t_stop)
        sol = solve_ivp(fun, (t, t_stop), y, method=method, rtol=rtol, atol=atol, events=events,
                        t_eval=t_eval if t_eval.size else None, dense_output=False)
        if sol.status < 0:
            raise RuntimeError(f"reference integration failed at t = {t}: {sol.message}")
        stats["nfev"] += sol.nfev
        # outputs of this segment (its mode)
        n_new = min(len(sol.t), n_keep) if t_eval.size else 0  # (empty when no output time was reached)
        for j in range(n_new):
            record(i_out + j, sol.t[j], sol.y[:, j])
        i_out += n_new
        if sol.status == 0:  # reached t_end or the next sample
            if not at_sample:
                t = t_end
                break
            y = sol.y[:, -1].copy()
            t = t_stop
            oracle.sample(t, y)
            stats["samples"] = stats.get("samples", 0) + 1
            if t_stop >= t_end - tol_s:  # the last sample at t_end: its rows, then done
                while i_out < t_out.size:
                    record(i_out, t_out[i_out], y)
                    i_out += 1
                t = t_end
                break
            continue
        # which event fired (the earliest)
        fired = [(te[0], k) for k, te in enumerate(sol.t_events) if te.size]
        t_e, k_ev = min(fired)
        y_e = sol.y_events[k_ev][0].copy()
        name = events[k_ev].__name__
        new = mode.copy()
        if name in ("ev_switch_ahead", "ev_switch_behind"):
            stats["kinematic"] += 1
            e_before = oracle.mesh_energy(y_e, mode)
            sense = 1.0 if name == "ev_switch_ahead" else -1.0
            theta_probe = y_e[0] + sense * 1e-9 * oracle.p_bt / rb1
            act = oracle.in_mesh(theta_probe)
            entering = act & ~mode.active
            new.active = act
            new.flank[~act] = 0
            if entering.any():
                probe = mode.copy()
                probe.active = act.copy()
                probe.flank[entering] = 1
                cp = oracle.contacts(y_e, probe)
                ent = entering[cp["idx"]]
                new.flank[cp["idx"][ent]] = oracle.entering_flank(cp["delta"][ent])
                new.sdir[cp["idx"][ent]] = np.where(cp["v_s"][ent] >= 0, 1.0, -1.0)
            W_switch += e_before - oracle.mesh_energy(y_e, new)
        elif name == "ev_kink":
            stats["te_kinks"] += 1
        elif name == "ev_flank":
            stats["flank"] += 1
            c = oracle.contacts(y_e, mode)
            m = oracle.flank_margins(c, c["flank"])
            if not _settle(oracle, t_e, y_e, new):  # the root contact at least switches
                hit = np.zeros(m.size, bool)
                hit[int(np.argmin(m - flank_offset))] = True
                new.flank[c["idx"]] = oracle.new_flank(c, c["flank"], hit)
        else:
            stats["reversal"] += 1
            c = oracle.contacts(y_e, mode)
            g = c["v_s"] * mode.sdir[c["idx"]] - reversal_offset
            if name == "ev_pair_crossing":
                g = np.where(oracle.reference_slice[c["idx"]], g, np.inf)
                new.sdir[c["idx"][int(np.argmin(g))]] *= -1.0
            elif not _settle(oracle, t_e, y_e, new):
                new.sdir[c["idx"][int(np.argmin(g))]] *= -1.0
            if oracle.pair_crossing:
                # the reference slices that crossed (the root, and a mirrored one crossing with it)
                crossed = oracle.reference_slice[c["idx"]] & (new.sdir[c["idx"]] != mode.sdir[c["idx"]]) \
                    & (c["F"] != 0.0)
                if crossed.any():
                    _, _, agg = oracle.rhs(t_e, y_e, mode, detail=True)
                    stats["pair_crossings"] += int(crossed.sum())
                    if abs(agg["F_friction"]) <= oracle.mu_static * abs(agg["F_mesh"]):
                        stats["stick_events"] += int(crossed.sum())
        if trace:
            changed = np.flatnonzero((new.flank != mode.flank) | (new.sdir != mode.sdir)
                                     | (new.active != mode.active))
            stats.setdefault("trace", []).append((t_e, name, changed.tolist()))
        mode = new
        y = y_e
        t = t_e
    else:
        raise RuntimeError(f"reference_run: more than {max_segments} segments by t = {t!r} "
                           f"(last events: {stats.get('trace', [])[-6:]})")
    for nm in rows:
        rows[nm] = rows[nm][:i_out]
    stats["W_switch"] = W_switch
    stats["wall_time"] = time.perf_counter() - wall0
    rows["_stats"] = stats
    rows["_final_state"] = y
    rows["_final_mode"] = mode
    return rows
