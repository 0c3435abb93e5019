"""The compiled time loop (numba), one kernel for every gear-pair topology: equations of motion
over assembled generalised coordinates, contacts, mesh stiffness and damping, friction, stick-slip,
excitation and the event-resolving RK4 integrator.

Only ints, floats and arrays enter here; ``model.py`` packs them (from ``topology.py``): the model
arrays of MODEL_ARRAYS and the work arrays of WORK_ARRAYS are explicit arguments of every function.  The readable oracle of
the same equations is ``reference.py``; both call the same constitutive functions of
``friction.py``, ``stiffness.py``, ``excitation.py`` and ``drives.py``.

State vector y (n generalised coordinates, SI):
  0 theta_ref (the reference pinion angle, absolute; it drives the mesh phase),
  1 .. n       phi_j = u_j - ratio_j theta_ref (deviation from the rigid rotation of the train),
  n+1 .. 2n    v_j (absolute velocities), then
  2n+1 PI-drive speed-error integral, W_in, W_out, W_friction, W_damping_mesh, W_damping_structure,
  W_excitation (quadratures of the energy balance), then the sampled speed controller's discrete
  state (drives.pi_sample): filtered speed, held torque, index of the next sample, time of sample 0
  (constant between samples: their derivatives are 0, so RK4 carries them bit for bit).

Equations (docs/physics.md):  M v' = -K phi - C v + w_d T_drive - w_l T_load
                                      - sum_c h_c F_c + sum_c g_c f_c  (+ stick forces),
with diagonal M, structural K, C (bearings, shafts) as sparse entries, and per contact c of mesh
group g (one helix half between two bodies, or one tooth pair of a hypoid)

  delta_c = h_c . phi - e_c,   h_c = H0 + a_c H1 + b_c H2        (normal deflection)
  v_s,c   = nu_c g_c . v,      g_c = G0 + a_c G1 + b_c G2 + b_c^2 G3   (sliding speed)
  u1 + u2 = E_c . v,           E_c = E0 + a_c E1 + b_c E2          (twice the entrainment speed)

a_c the position along the path (parallel axes: a = s; hypoid cells: 0), b_c the axial or
ellipse coordinate.  The group vectors are projected once per evaluation, so a contact costs a
handful of flops.  Groups with a table (hypoid tooth-contact analysis) interpolate their vectors at
the group coordinate sigma (the tooth pair's position) every evaluation; their rate term
sigma' dH0/dsigma . phi enters delta' (as a' H1 . phi does for parallel axes).  Hypoid groups (one
ellipse cell of one tooth pair, hypoid.py) also carry a row of scalars in gtab (row GT_SC: the Hertz
coefficients ca, cb and the radii Re, Rs along / across the entrainment), interpolated likewise, for
friction.contact_mu_point; the cell's share of the ellipse load and its position on the major axis
are the contact columns CS_FRAC and CS_XI.

Contact c = (half, slot j, slice k).  Slot j holds one tooth pair at a time: with the helix's
mesh phase tau_h = r_b1 theta_ref / p_bt + tau0 + stagger_h and u = tau_h + j, the pair number is
m P - j (m = floor(u/P)), its phase since entering the slot u_mod = u - m P and its position
s = u_mod p_bt - w_k tan(beta_b); it is in mesh for 0 <= s <= g_alpha.

Integrator: classical RK4 with the discrete mode frozen within a step.  Slice entry and exit
depend on theta_ref only: the step is shortened to land on them (quadratic prediction).  State
events -- flank contact/separation (backlash), the zero of the sliding speed (friction reversal,
stick onset) and stick release -- are located inside the step by regula falsi to ``t_tol``.
"""
from __future__ import annotations

import math

import numpy as np

from ._jit import njit
from .drives import (DRIVE_FLANGE, EXT_FLANGE_IN, EXT_FLANGE_OUT, flange_shaft, load_torque, pi_drive, pi_sample,
                     ramp)
from .excitation import te_value
from .friction import (FAST, FP_B, FP_E_2PI, FP_LG_NU0, FP_MU_CAP, FP_SIGN_EPS, FP_VE_FLOOR, FP_XU_CONST,
                       LAW_PRESCRIBED, contact_mu, contact_mu_point, friction_direction, prescribed_slot,
                       xu_mu_beta, xu_mu_scalar)
from .stiffness import fourier_k, table_k

# ---- state layout: y = [theta_ref, phi (n), v (n), extras]
X_INT, X_WIN, X_WOUT, X_WFR, X_WDM, X_WDB, X_WEX = range(7)
# the sampled speed controller (drive_mode speed_pi with drive_sample_time > 0): filtered speed,
# held torque, index k of the next sample, time of sample 0 (samples at t_s0 + k Ts)
X_WF, X_TAU, X_KS, X_TS0 = 7, 8, 9, 10
N_EXTRA = 11


def n_state(n_dof: int) -> int:
    return 1 + 2 * n_dof + N_EXTRA


# ---- integer parameters ip[]
(IP_NHALF, IP_P, IP_N, IP_LAW, IP_STIFF, IP_TE, IP_STICK, IP_DRIVE, IP_LOAD, IP_FREEZE, IP_TEGRID,
 IP_NDOF, IP_IREF, IP_MESH, IP_SLICE_EV, IP_MU_STEP) = range(16)
N_IP = 16
# IP_MU_STEP: 1 = the friction law is evaluated once per step (mu_update = "step"): the RK4 stages
# inside a step take each contact's mu from its last three step-start values, moved along the law's
# load and sliding-speed slopes (_mu_from_nodes)
# IP_SLICE_EV: 0 steps land on slice entries/exits; 1 they step over them and the impulse of the
# entering/leaving slice over the part of the step it was missed or wrongly applied is added
# (advance, slice_impulse_correction)
IP_ODOF = N_IP  # then the output roles: ip[IP_ODOF + 2 row + q] (rows OD_*, up to 2 DOFs, -1 = none)
MESH_PARALLEL, MESH_HYPOID = 0, 1

# ---- real parameters rp[]
RP_NAMES = (
    "r_b1", "r_b2", "p_bt", "g_alpha", "T1A", "T1T2", "cb", "sb", "tau0",
    "k_u", "dl", "c_per_k", "B2", "k_fourier", "mu_s", "kappa",
    "T_drive", "T_drive_start", "w_start", "w_end", "t0", "t1", "kp", "ki", "tau_max", "w_base",
    "load_tau0", "load_c1", "load_c2", "load_ramp", "k_scale", "pe_s0", "pe_ds", "t_tol", "v_tol",
    "dte_r1", "dte_r2", "stag0", "stag1", "ts_drive", "tf_drive",
    # runaway limits (limits.set_runaway_limits; 0 = off): |mesh deflection| of a contact in mesh,
    # work per nominal step (the per-DOF speed and displacement limits are rows of dofv)
    "d_lim", "work_lim",
    # step bound of the load law (limits.load_step_constant; 0 = off): h <= load_hk / |c1 + 2 c2 |w||
    "load_hk",
    # stick_model elastic: Stribeck speed of the slip law (mu_s -> the sliding law; 0 = none)
    "stribeck_v",
)
(RP_R_B1, RP_R_B2, RP_P_BT, RP_G_ALPHA, RP_T1A, RP_T1T2, RP_CB, RP_SB, RP_TAU0,
 RP_K_U, RP_DL, RP_C_PER_K, RP_B2, RP_K_FOURIER, RP_MU_S, RP_KAPPA,
 RP_T_DRIVE, RP_T_DRIVE_START, RP_W_START, RP_W_END, RP_T0, RP_T1, RP_KP, RP_KI, RP_TAU_MAX, RP_W_BASE,
 RP_LOAD_TAU0, RP_LOAD_C1, RP_LOAD_C2, RP_LOAD_RAMP, RP_K_SCALE, RP_PE_S0, RP_PE_DS, RP_T_TOL, RP_V_TOL,
 RP_DTE_R1, RP_DTE_R2, RP_STAG0, RP_STAG1, RP_TS, RP_TF, RP_D_LIM, RP_WORK_LIM, RP_LOAD_HK, RP_STRIBECK_V) = range(45)
N_RP = len(RP_NAMES)
assert N_RP == RP_STRIBECK_V + 1

# ---- per-contact static columns (cs[], ci[]) and mode columns
CS_WSHIFT, CS_H, CS_STAG, CS_B, CS_NU, CS_WK, CS_XI, CS_KT, CS_FRAC = range(9)
# CS_KT: the tangential (bristle) stiffness of the contact, stick_model elastic (model.bristle_stiffness)
N_CS = 9
# hypoid cells: CS_XI = the cell's load centroid on the ellipse's major axis (in semi-axes), CS_FRAC
# = its share of the ellipse's load (the radii of curvature are per group, row GT_SC of gtab)
CI_HALF, CI_SLOT, CI_SLICE, CI_GROUP = range(4)
N_CI = 4
MI_ACTIVE, MI_FLANK, MI_STUCK = 0, 1, 2
(MF_SDIR, MF_T0, MF_MH0, MF_MH1, MF_MH2, MF_MW0, MF_MW1, MF_MW2, MF_MV0, MF_MV1, MF_MV2, MF_MP0, MF_MP1,
 MF_MP2, MF_MCF, MF_MCV, MF_MHN, MF_NEW) = range(18)
N_MF = 18
# MF_NEW: 1 for a contact that entered the mesh at the last kinematic mode switch (in a row's
# scratch copy of the mode: first for those leaving the mesh at the row, _row_in_true_mode); MUX_NEW
# mu_update = "step" (push_mu_history): MF_MH0..2 the contact's mu at the last three step starts
# (st ST_TH0..2), MF_MW0..2 its |F| there, MF_MV0..2 its |v_s|; the law's slopes at the newest node,
# d mu / d|F| (MF_MCF) and d mu / d|v_s| (MF_MCV); MF_MP0..2 = mu - MCF |F| - MCV |v_s| at the three
# nodes (the part of mu not following the fast load and sliding speed); MF_MHN how many nodes are
# from the contact's current stay in mesh

# ---- group vectors (rows of gtab / gcur; see topology.py) and group info
NVEC = 10
GV_H0, GV_H1, GV_H2, GV_G0, GV_G1, GV_G2, GV_G3, GV_E0, GV_E1, GV_E2 = range(NVEC)
GV_DH0, GV_DG0 = 10, 11  # slopes over sigma (tabulated groups)
GV_SC = 12  # per-group scalars (hypoid: Hertz ca, cb, radii Re, Rs in columns 0-3), from gtab row GT_SC
GT_SC = NVEC
N_GV = 13
GI_OFF, GI_NT, GI_SLOT, GI_HALF, GI_C0, GI_C1 = range(6)  # table offset and length, slot, half,
N_GI = 6  # and the group's contacts c0 <= c < c1 (contacts are stored group by group)
GS_S0, GS_DS = 0, 1
(GW_P0, GW_P1, GW_P2, GW_V0, GW_V1, GW_V2, GW_U0, GW_U1, GW_U2, GW_U3, GW_W0, GW_W1, GW_W2,
 GW_GEO, GW_SIG, GW_F0, GW_F1, GW_F2, GW_f0, GW_f1, GW_f2, GW_f3) = range(22)
N_GW = 22

# ---- output roles (rows of ip[IP_ODOF:]; up to 2 DOF indices each, -1 = none)
(OD_TH_P, OD_TH_G, OD_X_P, OD_Y_P, OD_Z_P, OD_X_G, OD_Y_G, OD_Z_G) = range(8)
N_OD = 8

# ---- per-contact work columns
(CW_F, CW_F1, CW_MU, CW_VS, CW_DEL, CW_DDEL, CW_K, CW_A, CW_B, CW_LAM, CW_S, CW_FE,
 CW_G, CW_PAIR, CW_G0, CW_G1, CW_G2, CW_EB, CW_BETA, CW_BETAV) = range(20)
N_CW = 20
# CW_EB: the bristle's elastic energy k_t z^2 / 2 (stick_model elastic, in its elastic mode);
# CW_BETA, CW_BETAV: d ln mu / d ln |F|, d ln mu / d ln |v_s| of the law here (xu; else 0)

# ---- aggregated quantities aux[]
(AX_S, AX_SF, AX_M1, AX_M2, AX_FMX, AX_PF, AX_PDM, AX_PEX, AX_MUM, AX_LAMM, AX_NC, AX_NST,
 AX_TD, AX_TL, AX_EMESH, AX_PLOSS, AX_FMY, AX_FMZ, AX_ESTR, AX_WD, AX_WL,
 AX_MUX, AX_TH0, AX_TH1, AX_TH2, AX_STAGE) = range(26)
N_AX = 26
# AX_MUX: how the next evaluations take mu -- MUX_LAW the law (default), MUX_NODES from the nodes
# (the RK4 stages with mu_update = "step", see IP_MU_STEP), MUX_NEW only for the contacts flagged
# in MF_NEW (the rest of that evaluation is not used); AX_TH0..2: a copy of st's ST_TH0..2;
# AX_STAGE != 0: an RK4 stage inside a step (_rk4) -- only the derivative is used, so evaluate
# writes of cw just what it reads back itself (F, F1, v_s, a, b: the stick solve), and no event
# values; every other cw column keeps the step start's evaluation
MUX_LAW, MUX_NODES, MUX_NEW = 0.0, 1.0, 2.0

# ---- statistics st[]
(ST_EVENTS, ST_STICKTIME, ST_STICKENDS, ST_WSWITCH, ST_NSTEPS, ST_NSTATE, ST_NKIN, ST_NRETRY,
 ST_ALPHA, ST_EV_FLANK, ST_EV_REV, ST_EV_REL, ST_NLOG, ST_TH0, ST_TH1, ST_TH2) = range(16)
N_ST = 16
# ST_TH0..2: mu_update = "step": the times of the last three step starts whose mu is kept (MF_MH*)
# st[N_ST:] is an optional ring log of stick transitions, rows of N_LOGCOL values:
# t, contact, kind (1 onset, 2 release, 3 onset refused at once, 4 left the mesh/unloaded while
# stuck), |f| / (mu_s |F|) at that moment, s (position on the path of contact)
N_LOGCOL = 5
LOG_ONSET, LOG_RELEASE, LOG_REFUSED, LOG_LEFT = 1, 2, 3, 4

# ---- output columns (then 2 per DOF: position u_j and velocity v_j, named by the model)
OUT_NAMES = (
    "t", "phi_pinion", "phi_gear", "w_pinion", "w_gear", "x_pinion", "y_pinion", "z_pinion",
    "x_gear", "y_gear", "z_gear", "dte", "F_mesh", "F_friction", "M_friction_pinion",
    "M_friction_gear", "mu_mean", "lambda_mean", "n_contacts", "n_stuck", "stick_events",
    "P_loss", "tau_drive", "tau_load", "W_in", "W_out", "W_friction", "W_damping", "W_switch",
    "W_excitation", "E_kinetic", "E_elastic", "F_axial_net", "F_mesh_x", "F_mesh_y", "F_mesh_z",
)
N_OUT = len(OUT_NAMES)

BIG = 1e300


#: the model arrays every kernel function takes, in this order (``Model.M`` holds them as a tuple for
#: Python callers: ``evaluate(t, y, dy, *model.M, mi, mf, ext, *work_arrays(...))``); they are passed as
#: explicit arguments, never as a tuple, because numba reference-counts every array it takes out of a
#: tuple (measured: +0.5 us per evaluation).  Keep every hot call at <= 30 array arguments: above
#: 30 numba's reference-count pruning stops removing the incref/decref pairs around the call
#: (measured: +0.35 us per call) -- hence the packing: the output roles live in the tail of ip
#: (IP_ODOF), the half staggers in rp (RP_STAG0), the stiffness model's table in ktab (the
#: potential-energy table or the Fourier coefficients), the stick solve's right-hand side in the
#: last row of Aw, the generalised-force accumulators in the last 3 rows of gs (QV rows)
MODEL_ARRAYS = ("ip, rp, cs, ci, fp, ktab, tec, fpin, fgear, evph, dofv, sij, skc, gtab, ginfo, gsig").split(", ")
WORK_ARRAYS = ("cw, aux, Aw, idx, gcur, gw, gs").split(", ")
RK_K1, RK_OUT = 0, 1  # rows of the RK4 stage array (_rk4)
QV_TOT, QV_MESH, QV_FRIC = range(3)  # rows nc + QV_* of gs: generalised forces (total, mesh normal, friction)
# rows of dofv: 1/mass, rigid-rotation ratio, drive and load weights, and the runaway limits of
# each DOF (0 = none): |velocity| (spins: the tip-speed limit) and |deviation phi| (translations, tilts)
DV_MINV, DV_RATIO, DV_WDR, DV_WLD, DV_VLIM, DV_QLIM = range(6)
N_DV = 6


@njit(cache=True)
def work_arrays(ip, cs, gtab, ginfo):
    """Work arrays for evaluate, in the order of WORK_ARRAYS: per-contact work (cw), aggregates
    (aux), the stick solve (Aw with its right-hand side in the last row, idx, gs), the group
    vectors and projections (gcur, gw); the last 3 rows of gs hold the generalised forces
    (total, mesh normal, mesh friction: rows nc + QV_*)."""
    nc = cs.shape[0]
    n = ip[IP_NDOF]
    G = ginfo.shape[0]
    gcur = np.zeros((G, N_GV, n))
    for g in range(G):  # constant groups: their vectors once; tabulated ones per evaluation
        off = ginfo[g, GI_OFF]
        for r in range(NVEC):
            for j in range(n):
                gcur[g, r, j] = gtab[off, r, j]
        if gtab.shape[1] > GT_SC:
            for j in range(n):
                gcur[g, GV_SC, j] = gtab[off, GT_SC, j]
    # Aw: the stick matrix, then its factor and three work vectors side by side (stick_solve); the
    # right-hand side and then the solution in the last row.  Not zeroed (60 KB for 60 contacts:
    # 0.8 us, twice per advance call): evaluate writes A and b of the stuck set and stick_solve
    # writes each work column before it reads it
    return (np.zeros((nc, N_CW)), np.zeros(N_AX), np.empty((nc + 1, 2 * nc + 3)), np.zeros(nc, dtype=np.int64),
            gcur, np.zeros((G, N_GW)), np.zeros((nc + 3, n)))


@njit(cache=True, inline="always")
def _floor_div(u, P):
    m = math.floor(u / P)
    return m, u - m * P


@njit(cache=True, inline="always")
def contact_s(theta1, rp, ip, cs, ci, c):
    """Position s of contact c on the path, its slot phase u_mod, pair number and helix phase."""
    P = ip[IP_P]
    tau = rp[RP_R_B1] * theta1 / rp[RP_P_BT] + rp[RP_TAU0] + cs[c, CS_STAG]
    u = tau + ci[c, CI_SLOT]
    m, umod = _floor_div(u, P)
    s = umod * rp[RP_P_BT] - cs[c, CS_WSHIFT]
    return s, umod, int(m) * P - ci[c, CI_SLOT], tau


@njit(cache=True, fastmath=FAST, _nrt=False)
def _refresh_group(g, y, ip, rp, gtab, ginfo, gsig, gcur, gw):
    """Interpolate a tabulated group's vectors (and their sigma-slopes) at its coordinate sigma,
    the tooth pair's position in its slot (every cell of the group shares it)."""
    n = ip[IP_NDOF]
    nt = ginfo[g, GI_NT]
    Pslots = ip[IP_P]
    tau = rp[RP_R_B1] * y[0] / rp[RP_P_BT] + rp[RP_TAU0] + rp[RP_STAG0 + ginfo[g, GI_HALF]]
    u = tau + ginfo[g, GI_SLOT]
    sig = (u - math.floor(u / Pslots) * Pslots) * rp[RP_P_BT]
    gw[g, GW_SIG] = sig
    x = (sig - gsig[g, GS_S0]) / gsig[g, GS_DS]
    if x < 0.0:
        x = 0.0
    if x > nt - 1:
        x = nt - 1.0
    i = int(x)
    if i > nt - 2:
        i = nt - 2
    fr = x - i
    off = ginfo[g, GI_OFF] + i
    inv_ds = 1.0 / gsig[g, GS_DS]
    for r in range(NVEC):
        for j in range(n):
            a0 = gtab[off, r, j]
            a1 = gtab[off + 1, r, j]
            gcur[g, r, j] = a0 + fr * (a1 - a0)
    for j in range(n):
        gcur[g, GV_DH0, j] = (gtab[off + 1, GV_H0, j] - gtab[off, GV_H0, j]) * inv_ds
        gcur[g, GV_DG0, j] = (gtab[off + 1, GV_G0, j] - gtab[off, GV_G0, j]) * inv_ds
    if gtab.shape[1] > GT_SC:
        for j in range(4):
            a0 = gtab[off, GT_SC, j]
            gcur[g, GV_SC, j] = a0 + fr * (gtab[off + 1, GT_SC, j] - a0)


@njit(cache=True, fastmath=FAST, _nrt=False)
def group_projections(y, ip, rp, gtab, ginfo, gsig, gcur, gw):
    """Project every group vector on phi and v (gw); tabulated groups are interpolated first.

    """
    n = ip[IP_NDOF]
    ov = 1 + n
    sdot = rp[RP_R_B1] * y[ov + ip[IP_IREF]]
    par = ip[IP_MESH] == MESH_PARALLEL
    for g in range(ginfo.shape[0]):
        if ginfo[g, GI_NT] > 1:
            _refresh_group(g, y, ip, rp, gtab, ginfo, gsig, gcur, gw)
        _project(g, y, gcur, gw, n, sdot, par)


@njit(cache=True, fastmath=FAST, _nrt=False)
def _project(g, y, gcur, gw, n, sdot, par):
    """The projections of group g's vectors on phi and v, and its force sums reset."""
    ov = 1 + n
    p0 = 0.0; p1 = 0.0; p2 = 0.0; v0 = 0.0; v1 = 0.0; v2 = 0.0
    u0 = 0.0; u1 = 0.0; u2 = 0.0; u3 = 0.0; w0 = 0.0; w1 = 0.0; w2 = 0.0; pd = 0.0
    for j in range(n):
        ph = y[1 + j]
        vv = y[ov + j]
        a = gcur[g, GV_H0, j]; p0 += a * ph; v0 += a * vv
        a = gcur[g, GV_H1, j]; p1 += a * ph; v1 += a * vv
        a = gcur[g, GV_H2, j]; p2 += a * ph; v2 += a * vv
        u0 += gcur[g, GV_G0, j] * vv
        u1 += gcur[g, GV_G1, j] * vv
        u2 += gcur[g, GV_G2, j] * vv
        u3 += gcur[g, GV_G3, j] * vv
        w0 += gcur[g, GV_E0, j] * vv
        w1 += gcur[g, GV_E1, j] * vv
        w2 += gcur[g, GV_E2, j] * vv
        pd += gcur[g, GV_DH0, j] * ph
    gw[g, GW_P0] = p0; gw[g, GW_P1] = p1; gw[g, GW_P2] = p2
    gw[g, GW_V0] = v0; gw[g, GW_V1] = v1; gw[g, GW_V2] = v2
    gw[g, GW_U0] = u0; gw[g, GW_U1] = u1; gw[g, GW_U2] = u2; gw[g, GW_U3] = u3
    gw[g, GW_W0] = w0; gw[g, GW_W1] = w1; gw[g, GW_W2] = w2
    # the contact point moving over displaced bodies: a' H1 . phi (parallel, a = s) and
    # sigma' dH0/dsigma . phi (tabulated groups)
    gw[g, GW_GEO] = sdot * ((p1 if par else 0.0) + pd)
    for col in range(GW_F0, N_GW):
        gw[g, col] = 0.0


#: mu_update = "step": the largest change of |F| or |v_s| from the newest node (relative to it) for
#: which mu is moved to first order; beyond it the law is evaluated
MU_STEP_REL = 0.2


@njit(cache=True, fastmath=FAST, inline="always")
def _mu_from_nodes(c, mf, l0, l1, l2, aF, avs):
    """mu_update = "step": contact c's mu at a stage: the quadratic (Lagrange weights l0..l2) through
    its three nodes of the part of mu that does not follow the fast load and sliding speed, plus the
    law's slopes at the newest node times the stage's |F| and |v_s| -- i.e. mu_x + dmu/d|F| (|F| - F_x)
    + dmu/d|v_s| (|v_s| - v_x) with the x the nodes' quadratics.  The load and the sliding speed follow
    the fast mesh vibration, the law's other arguments (radius, entrainment speed) are slow.  -1
    where |F| or |v_s| is off its newest node value by more than MU_STEP_REL of it (the caller then
    evaluates the law)."""
    F0 = mf[c, MF_MW0]
    v0 = mf[c, MF_MV0]
    if abs(aF - F0) > MU_STEP_REL * F0 or abs(avs - v0) > MU_STEP_REL * v0:
        return -1.0
    mu = l0 * mf[c, MF_MP0] + l1 * mf[c, MF_MP1] + l2 * mf[c, MF_MP2] + mf[c, MF_MCF] * aF + mf[c, MF_MCV] * avs
    return mu if mu > 0.0 else 0.0


@njit(cache=True, fastmath=FAST, _nrt=False)
def evaluate(t, y, dy, ip, rp, cs, ci, fp, ktab, tec, fpin, fgear, evph, dofv, sij, skc, gtab, ginfo, gsig, mi, mf, ext,
             cw, aux, Aw, idx, gcur, gw, gs):
    """Right-hand side dy = f(t, y) with the discrete mode (mi, mf) frozen; fills cw, aux (in W)."""
    nc = cs.shape[0]
    nq = nc  # rows nq + QV_* of gs: the generalised forces
    n = ip[IP_NDOF]
    ov = 1 + n
    ox = 1 + 2 * n
    th1 = y[0]
    wref = y[ov + ip[IP_IREF]]
    rb1 = rp[RP_R_B1]; pbt = rp[RP_P_BT]
    par = ip[IP_MESH] == MESH_PARALLEL

    # structure: -K phi - C v (springs act on the deviation coordinates; ratio is in their null space)
    for j in range(n):
        gs[nq + QV_TOT, j] = 0.0; gs[nq + QV_MESH, j] = 0.0; gs[nq + QV_FRIC, j] = 0.0
    Pdb = 0.0
    for e in range(sij.shape[0]):
        i = sij[e, 0]; j = sij[e, 1]
        cv = skc[e, 1]
        gs[nq + QV_TOT, i] -= skc[e, 0] * y[1 + j] + cv * y[ov + j]
        Pdb += y[ov + i] * cv * y[ov + j]

    # drive and load torques (sign convention: T_load opposes the gear's forward rotation); the
    # drive acts on the DOFs weighted by wdr, its speed is wdr . v (likewise the load)
    wd = 0.0
    wl = 0.0
    for j in range(n):
        wd += dofv[DV_WDR, j] * y[ov + j]
        wl += dofv[DV_WLD, j] * y[ov + j]
    dint = 0.0
    mode = ip[IP_DRIVE]
    if mode == 0:
        Td = ext[0]
    elif mode == 1:
        if rp[RP_TS] > 0.0:  # sampled controller: the torque of the last sample (drive_sample)
            Td = y[ox + X_TAU]
        else:
            Td, dint = pi_drive(t, wd, y[ox + X_INT], rp[RP_W_START], rp[RP_W_END], rp[RP_T0], rp[RP_T1],
                                rp[RP_KP], rp[RP_KI], rp[RP_TAU_MAX], rp[RP_W_BASE])
    else:
        Td = ramp(t, rp[RP_T0], rp[RP_T1], rp[RP_T_DRIVE_START], rp[RP_T_DRIVE])
    if ip[IP_LOAD] == 0:
        Tl = ext[1]
    else:
        Tl = load_torque(t, wl, rp[RP_LOAD_TAU0], rp[RP_LOAD_C1], rp[RP_LOAD_C2], rp[RP_LOAD_RAMP])
    P_in = Td * wd
    P_out = Tl * wl
    if mode == DRIVE_FLANGE:  # compliant flanges (drives.flange_shaft; gearmesh_fmu.compliant):
        # W_in/W_out become the works at the outer flanges, the PI integral the shafts' damping
        # loss; the shafts act on the drive and load DOFs (angles u = ratio theta_ref + phi)
        ud = 0.0
        ul = 0.0
        for j in range(n):
            ud += dofv[DV_WDR, j] * (dofv[DV_RATIO, j] * th1 + y[1 + j])
            ul += dofv[DV_WLD, j] * (dofv[DV_RATIO, j] * th1 + y[1 + j])
        Td, P_in, dint = flange_shaft(t, ext, EXT_FLANGE_IN, ud, wd)
        tq, P_o, P_d = flange_shaft(t, ext, EXT_FLANGE_OUT, ul, wl)
        Tl = -tq
        P_out = -P_o
        dint += P_d

    group_projections(y, ip, rp, gtab, ginfo, gsig, gcur, gw)

    law = ip[IP_LAW]
    stiff = ip[IP_STIFF]
    B2 = rp[RP_B2]
    dl = rp[RP_DL]
    cpk = rp[RP_C_PER_K]
    ksc = rp[RP_K_SCALE]

    # fourier model: total stiffness shared over the active contacts by their weights
    sum_wk = 0.0
    if stiff == 2:
        for c in range(nc):
            if mi[c, MI_ACTIVE] != 0:
                sum_wk += cs[c, CS_WK]
    # (only what the right-hand side needs is summed here; the output-only sums -- mean mu,
    # lambda, loss power, contacts in mesh, mesh energy -- come from cw in output_aggregates)
    SF = 0.0
    Pdm = 0.0; Pex = 0.0
    nst = 0  # stuck contacts: idx[0:nst]
    npend = 0  # slip contacts whose reversal needs the stick-plausibility check: idx[nc-1-j]
    Pf = 0.0
    freeze = ip[IP_FREEZE]
    watch = freeze != 0 or ip[IP_STICK] != 0
    # stick_model pair_crossing (IP_STICK 2): no constraint; the reversals of each tooth pair's
    # reference slice (the middle one) are located and counted (apply_state_events)
    pcross = ip[IP_STICK] == 2
    # stick_model elastic (IP_STICK 3): a contact in its stuck mode carries a tangential spring
    # (bristle) of deflection z = y[oz + c], z' = v_s, friction f = -(k_t z + c_t v_s), c_t = c_per_k
    # k_t; slip contacts slide in their stored direction with the sliding law raised towards mu_s
    # below the Stribeck speed v_st: mu + (mu_s - mu) exp(-(v_s / v_st)^2)
    elastic = ip[IP_STICK] == 3
    oz = ox + N_EXTRA
    nel = 0
    if elastic:
        for c in range(nc):
            dy[oz + c] = 0.0
    vst = rp[RP_STRIBECK_V]
    nref = ip[IP_N] // 2
    vtol = rp[RP_V_TOL]
    # per-evaluation constants (scalars, so that the per-contact code below touches no extra arrays)
    tau_base = rb1 * th1 / pbt + rp[RP_TAU0]
    Pslots = ip[IP_P]
    te = ip[IP_TE]
    tegrid = float(ip[IP_TEGRID])
    T1A = rp[RP_T1A]; T1T2 = rp[RP_T1T2]; cb = rp[RP_CB]
    xv0 = fp[FP_VE_FLOOR]; xe = fp[FP_E_2PI]; xl = fp[FP_LG_NU0]; xc = fp[FP_XU_CONST]
    xb2 = fp[FP_B + 1]; xb3 = fp[FP_B + 2]; xb4 = fp[FP_B + 3]; xb5 = fp[FP_B + 4]; xb6 = fp[FP_B + 5]
    xb8 = fp[FP_B + 7]; xcap = fp[FP_MU_CAP]
    seps = fp[FP_SIGN_EPS]
    # prescribed mu per contact (law 5, the coupled tribo-dynamic iteration): the row of t in the
    # time table, once per evaluation; pfr = 0 exactly at a node time
    pv0 = 0; pnc = 0; pfr = 0.0
    # mu_update = "step": inside a step, mu from the quadratic through the contact's last three
    # step-start values (Lagrange weights l0..l2 at t); a contact with fewer evaluates its law
    # (the node times are distinct whenever a contact has three nodes: push_mu_history)
    stage = aux[AX_STAGE] != 0.0  # an RK4 stage: cw as AX_STAGE says
    mux = aux[AX_MUX] == MUX_NODES and law != LAW_PRESCRIBED
    only_new = aux[AX_MUX] == MUX_NEW
    l0 = 0.0; l1 = 0.0; l2 = 0.0
    T0 = aux[AX_TH0]; T1 = aux[AX_TH1]; T2 = aux[AX_TH2]
    mux = mux and T0 > T1 > T2
    if mux:
        l0 = (t - T1) * (t - T2) / ((T0 - T1) * (T0 - T2))
        l1 = (t - T0) * (t - T2) / ((T1 - T0) * (T1 - T2))
        l2 = (t - T0) * (t - T1) / ((T2 - T0) * (T2 - T1))
    if law == LAW_PRESCRIBED:
        pv0, pnc, pfr = prescribed_slot(t, fp)
    # sine/fourier TE is the same for every contact of a helix: evaluate it once per half
    e_h0 = 0.0; de_h0 = 0.0; e_h1 = 0.0; de_h1 = 0.0
    if te == 1 or te == 2:
        e_h0, de_h0 = te_value(te, tau_base + rp[RP_STAG0], 0, 0.0, 0, 0, tec, fpin, fgear, tegrid)
        if ip[IP_NHALF] > 1:
            e_h1, de_h1 = te_value(te, tau_base + rp[RP_STAG0 + 1], 0, 0.0, 1, 0, tec, fpin, fgear, tegrid)
    pstag = BIG  # (slot, stagger) of the last contact whose tooth-pair phase was computed
    pslot = -1
    tau = 0.0; umod = 0.0; pair = 0
    for g in range(ginfo.shape[0]):
        # the group's projections as scalars for its contacts, and its force sums
        gP0 = gw[g, GW_P0]; gP1 = gw[g, GW_P1]; gP2 = gw[g, GW_P2]
        gV0 = gw[g, GW_V0]; gV1 = gw[g, GW_V1]; gV2 = gw[g, GW_V2]
        gU0 = gw[g, GW_U0]; gU1 = gw[g, GW_U1]; gU2 = gw[g, GW_U2]; gU3 = gw[g, GW_U3]
        gW0 = gw[g, GW_W0]; gW1 = gw[g, GW_W1]; gW2 = gw[g, GW_W2]
        geo = gw[g, GW_GEO]
        sF0 = 0.0; sF1 = 0.0; sF2 = 0.0; sf0 = 0.0; sf1 = 0.0; sf2 = 0.0; sf3 = 0.0
        for c in range(ginfo[g, GI_C0], ginfo[g, GI_C1]):
            if mi[c, MI_ACTIVE] == 0:
                # out of mesh: its row zeroed and its events off (G = BIG) once; an evaluation in
                # mesh always sets G0 to a finite value, so G0 != BIG marks a row to clear
                if cw[c, CW_G0] != BIG:
                    for col in range(N_CW):
                        cw[c, col] = 0.0
                    cw[c, CW_G0] = BIG; cw[c, CW_G1] = BIG; cw[c, CW_G2] = BIG
                continue
            if only_new and mf[c, MF_NEW] == 0.0:
                continue
            # contact position (same arithmetic as contact_s); the tooth pair's phase is shared by
            # the slices of one slot and half (stored one after the other): computed once for them
            stg = cs[c, CS_STAG]
            slot = ci[c, CI_SLOT]
            if stg != pstag or slot != pslot:
                pstag = stg
                pslot = slot
                tau = tau_base + stg
                u = tau + slot
                mflo = math.floor(u / Pslots)
                umod = u - mflo * Pslots
                pair = int(mflo) * Pslots - slot
            s = umod * pbt - cs[c, CS_WSHIFT]
            b = cs[c, CS_B]
            a = s if par else 0.0
            if te == 3:
                e, de = te_value(te, tau, pair, umod, ci[c, CI_HALF], ci[c, CI_SLICE], tec, fpin, fgear, tegrid)
            elif ci[c, CI_HALF] == 0:
                e = e_h0; de = de_h0
            else:
                e = e_h1; de = de_h1
            ed = de * rb1 * wref / pbt
            dlt = gP0 + a * gP1 + b * gP2 - e
            ddlt = gV0 + a * gV1 + b * gV2 + geo - ed
            # stiffness of this contact and its rate (for the excitation-work bookkeeping)
            wk = cs[c, CS_WK]
            if stiff == 0:
                k = rp[RP_K_U] * wk * ksc
                kd = 0.0
            elif stiff == 1:
                kk, slope = table_k(s, rp[RP_PE_S0], rp[RP_PE_DS], ktab)
                k = kk * wk * ksc
                kd = slope * rb1 * wref * wk * ksc
            else:
                kt, dkt = fourier_k(tau, rp[RP_K_FOURIER], ktab)
                share = ksc * wk / sum_wk
                k = kt * share
                kd = dkt * rb1 * wref / pbt * share
            cdmp = cpk * k
            fl = mi[c, MI_FLANK]
            if fl > 0:
                gg = dlt
                F = k * gg + cdmp * ddlt
                if F < 0.0:
                    F = 0.0
            elif fl < 0:
                gg = dlt + B2
                F = k * gg + cdmp * ddlt
                if F > 0.0:
                    F = 0.0
            else:
                gg = 0.0
                F = 0.0
            Fe = k * gg
            Pdm += (F - Fe) * ddlt
            # power taken out by the excitation: F (h . v - delta') - k' g^2 / 2
            Pex += F * (ed - geo) - 0.5 * kd * gg * gg
            # kinematics: sliding and entrainment speeds at the contact
            nu = cs[c, CS_NU]
            vs = nu * (gU0 + a * gU1 + b * (gU2 + b * gU3))
            ve = 0.5 * (gW0 + a * gW1 + b * gW2)
            aF = abs(F)
            beta = 0.0; betav = 0.0
            mu = -1.0
            if mux and mf[c, MF_MHN] >= 3.0:
                mu = _mu_from_nodes(c, mf, l0, l1, l2, aF, abs(vs))
            if mu >= 0.0:  # (mu_update = "step": from the nodes)
                lam = cw[c, CW_LAM]
            elif law == LAW_PRESCRIBED:
                mu = fp[pv0 + c]
                if pfr != 0.0:
                    mu += pfr * (fp[pv0 + pnc + c] - mu)
                lam = 0.0
            elif not par:
                mu, lam = contact_mu_point(law, aF, cs[c, CS_FRAC], cs[c, CS_XI], gcur[g, GV_SC, 0], gcur[g, GV_SC, 1],
                                           gcur[g, GV_SC, 2], gcur[g, GV_SC, 3], vs, ve, fp)
            else:
                # relative radius of curvature at the contact (parallel axes: on the line of action)
                rho1 = T1A + s
                rho2 = T1T2 - rho1
                r1n = rho1 / cb
                r2n = rho2 / cb
                R = r1n * r2n / (r1n + r2n) if (r1n > 0.0 and r2n > 0.0) else 0.0
                if law == 2:  # xu: scalar call on the hot path (same function as contact_mu uses)
                    mu, beta = xu_mu_beta(aF / dl, R, vs, ve, xv0, xe, xl, xc, xb2, xb3, xb4, xb5, xb6, xb8, xcap)
                    betav = xb3 - xb2 + 2.0 * beta if beta != 0.0 else 0.0
                    lam = 0.0
                else:
                    mu, lam = contact_mu(law, aF / dl, R, vs, ve, fp)
            # Event functions of this contact in its current mode (G < 0 = event).  G0: flank change
            # (backlash contact / separation); G1: reversal of the sliding speed against the stored
            # direction (slip contacts; with a continuous law such as xu only armed when a stick onset
            # is plausible, checked after the accelerations are known); G2: stick release
            # mu_s |F| - |f| (stuck contacts, after the stick solve).  Not at an RK4 stage.
            if not stage:
                if fl > 0:
                    cw[c, CW_G0] = dlt
                elif fl < 0:
                    cw[c, CW_G0] = -(dlt + B2)
                else:
                    cw[c, CW_G0] = min(-dlt, dlt + B2)
                cw[c, CW_G1] = BIG
                cw[c, CW_G2] = BIG
            if elastic and mi[c, MI_STUCK] != 0:
                # the bristle: its spring energy is in E_elastic (CW_EB), only its damping dissipates
                kt = cs[c, CS_KT]
                z = y[oz + c]
                f1 = -(kt * z + cpk * kt * vs)
                Pf += cpk * kt * vs * vs
                dy[oz + c] = vs
                cw[c, CW_EB] = 0.5 * kt * z * z
                cw[c, CW_G2] = rp[RP_MU_S] * aF - abs(f1) if aF > 0.0 else -1.0
                nel += 1
            elif mi[c, MI_STUCK] != 0:
                idx[nst] = c
                nst += 1
                f1 = 0.0  # solved below
            else:
                if freeze != 0 or elastic:
                    d = mf[c, MF_SDIR]
                else:
                    d = friction_direction(vs, seps)  # sgn(vs), or tanh(vs/eps) (friction_sign_width)
                if elastic and vst > 0.0:
                    mu += (rp[RP_MU_S] - mu) * math.exp(-(vs / vst) * (vs / vst))
                f1 = -d * mu * aF
                pw = f1 * vs
                Pf -= pw
                if elastic:
                    cw[c, CW_EB] = 0.0
                if watch and not stage:
                    gv = vs * mf[c, MF_SDIR] + vtol
                    if pcross and freeze == 0 and ci[c, CI_SLICE] != nref:
                        gv = BIG
                    cw[c, CW_G1] = gv
                    if gv < 0.0 and freeze == 0 and not pcross and not elastic:
                        idx[nc - 1 - npend] = c
                        npend += 1
            cw[c, CW_F] = F; cw[c, CW_F1] = f1; cw[c, CW_VS] = vs; cw[c, CW_A] = a; cw[c, CW_B] = b
            if not stage:
                cw[c, CW_MU] = mu; cw[c, CW_DEL] = dlt; cw[c, CW_DDEL] = ddlt; cw[c, CW_K] = k
                cw[c, CW_LAM] = lam; cw[c, CW_S] = s; cw[c, CW_FE] = Fe; cw[c, CW_PAIR] = pair
                cw[c, CW_BETA] = beta; cw[c, CW_BETAV] = betav
            # group sums: normal force moments over (1, a, b), friction over (1, a, b, b^2)
            sF0 += F
            sF1 += a * F
            sF2 += b * F
            fn = nu * f1
            sf0 += fn
            sf1 += a * fn
            sf2 += b * fn
            sf3 += b * b * fn
            SF += f1
        gw[g, GW_F0] = sF0; gw[g, GW_F1] = sF1; gw[g, GW_F2] = sF2
        gw[g, GW_f0] = sf0; gw[g, GW_f1] = sf1; gw[g, GW_f2] = sf2; gw[g, GW_f3] = sf3

    # generalised mesh forces: -h F (normal), g f (friction)
    for g in range(ginfo.shape[0]):
        F0 = gw[g, GW_F0]; F1 = gw[g, GW_F1]; F2 = gw[g, GW_F2]
        f0 = gw[g, GW_f0]; f1 = gw[g, GW_f1]; f2 = gw[g, GW_f2]; f3 = gw[g, GW_f3]
        for j in range(n):
            gs[nq + QV_MESH, j] -= gcur[g, GV_H0, j] * F0 + gcur[g, GV_H1, j] * F1 + gcur[g, GV_H2, j] * F2
            gs[nq + QV_FRIC, j] += (gcur[g, GV_G0, j] * f0 + gcur[g, GV_G1, j] * f1 + gcur[g, GV_G2, j] * f2
                      + gcur[g, GV_G3, j] * f3)
    for j in range(n):
        gs[nq + QV_TOT, j] += dofv[DV_WDR, j] * Td - dofv[DV_WLD, j] * Tl + gs[nq + QV_MESH, j] + gs[nq + QV_FRIC, j]
        dy[ov + j] = gs[nq + QV_TOT, j] * dofv[DV_MINV, j]

    if nst > 0:
        # stick forces of the stuck set: A f = -kappa v_s - (g_c . v' + s' U1) (SPEC 7),
        # A_ab = g_a . M^-1 g_b (the inverse tangential effective mass)
        sdot = rb1 * wref
        for a_ in range(nst):
            ca = idx[a_]
            gg_ = ci[ca, CI_GROUP]
            aa = cw[ca, CW_A]; bb = cw[ca, CW_B]; nu = cs[ca, CS_NU]
            acc = 0.0
            for j in range(n):
                gj = nu * (gcur[gg_, GV_G0, j] + aa * gcur[gg_, GV_G1, j]
                           + bb * (gcur[gg_, GV_G2, j] + bb * gcur[gg_, GV_G3, j]))
                gs[a_, j] = gj
                acc += gj * dy[ov + j]
            roll = sdot * nu * gw[gg_, GW_U1] if par else 0.0
            Aw[nc, a_] = -rp[RP_KAPPA] * cw[ca, CW_VS] - (acc + roll)
        for a_ in range(nst):
            for b_ in range(nst):
                s_ = 0.0
                for j in range(n):
                    s_ += gs[a_, j] * gs[b_, j] * dofv[DV_MINV, j]
                Aw[a_, b_] = s_
        stick_solve(Aw, nst)
        for a_ in range(nst):
            ca = idx[a_]
            f = Aw[nc, a_]
            cw[ca, CW_F1] = f
            SF += f
            for j in range(n):
                gs[nq + QV_FRIC, j] += gs[a_, j] * f
                dy[ov + j] += gs[a_, j] * f * dofv[DV_MINV, j]
            pw = f * cw[ca, CW_VS]
            Pf -= pw
            cw[ca, CW_G2] = rp[RP_MU_S] * abs(cw[ca, CW_F]) - abs(f)

    dy[0] = wref
    for j in range(n):
        dy[1 + j] = y[ov + j] - dofv[DV_RATIO, j] * wref
    dy[ox + X_INT] = dint
    dy[ox + X_WIN] = P_in
    dy[ox + X_WOUT] = P_out
    dy[ox + X_WFR] = Pf
    dy[ox + X_WDM] = Pdm
    dy[ox + X_WDB] = Pdb
    dy[ox + X_WEX] = Pex
    dy[ox + X_WF] = 0.0; dy[ox + X_TAU] = 0.0; dy[ox + X_KS] = 0.0; dy[ox + X_TS0] = 0.0

    # continuous friction law: a reversal matters only if the contact could stick -- the
    # single-contact stick force needed at this state must be below 1.5 mu_s |F|
    for jj in range(npend):
        c = idx[nc - 1 - jj]
        gg_ = ci[c, CI_GROUP]
        aa = cw[c, CW_A]; bb = cw[c, CW_B]; nu = cs[c, CS_NU]
        dvs = 0.0
        A = 0.0
        for j in range(n):
            gj = nu * (gcur[gg_, GV_G0, j] + aa * gcur[gg_, GV_G1, j]
                       + bb * (gcur[gg_, GV_G2, j] + bb * gcur[gg_, GV_G3, j]))
            dvs += gj * dy[ov + j]
            A += gj * gj * dofv[DV_MINV, j]
        if par:
            dvs += rb1 * wref * nu * gw[gg_, GW_U1]
        if abs(dvs / A) > 1.5 * rp[RP_MU_S] * abs(cw[c, CW_F]):
            cw[c, CW_G1] = BIG

    aux[AX_SF] = SF
    aux[AX_PF] = Pf; aux[AX_PDM] = Pdm; aux[AX_PEX] = Pex
    aux[AX_NST] = nst + nel; aux[AX_TD] = Td; aux[AX_TL] = Tl; aux[AX_WD] = wd; aux[AX_WL] = wl


@njit(cache=True)
def drive_sample(t, y, ip, rp, dofv):
    """One sample of the digital speed controller at t (drives.pi_sample) on the state y: the
    drive DOF's speed wdr . v measured, filter, integral and held torque updated, the sample index
    advanced.  Returns the time of the next sample."""
    n = ip[IP_NDOF]
    ov = 1 + n
    ox = 1 + 2 * n
    wd = 0.0
    for j in range(n):
        wd += dofv[DV_WDR, j] * y[ov + j]
    tau, wf, integ = pi_sample(t, wd, y[ox + X_WF], y[ox + X_INT], y[ox + X_KS] == 0.0, rp[RP_TS], rp[RP_TF],
                               rp[RP_W_START], rp[RP_W_END], rp[RP_T0], rp[RP_T1], rp[RP_KP], rp[RP_KI],
                               rp[RP_TAU_MAX], rp[RP_W_BASE])
    y[ox + X_WF] = wf
    y[ox + X_INT] = integ
    y[ox + X_TAU] = tau
    y[ox + X_KS] += 1.0
    return y[ox + X_TS0] + y[ox + X_KS] * rp[RP_TS]


@njit(cache=True, _nrt=False)
def mesh_energy(cw):
    """Elastic energy of the mesh springs, sum 1/2 k g^2 = sum 1/2 F_e^2 / k (inactive contacts
    have k = 0), and of the bristles of stick_model elastic (1/2 k_t z^2, CW_EB)."""
    E = 0.0
    for c in range(cw.shape[0]):
        k = cw[c, CW_K]
        if k > 0.0:
            E += 0.5 * cw[c, CW_FE] * cw[c, CW_FE] / k + cw[c, CW_EB]
    return E


@njit(cache=True, _nrt=False)
def output_aggregates(y, ip, rp, cs, ci, fp, ktab, tec, fpin, fgear, evph, dofv, sij, skc, gtab, ginfo, gsig, cw, aux, Aw, idx, gcur, gw, gs):
    """Quantities only the outputs need, from the last evaluation in W: friction moments on the
    pinion and gear spins, the mesh force on the gear (x, y, z) and the structure's elastic energy
    (aux[AX_M1, AX_M2, AX_FMX, AX_FMY, AX_FMZ, AX_ESTR])."""
    nq = cs.shape[0]
    M1 = 0.0; M2 = 0.0; fmx = 0.0; fmy = 0.0; fmz = 0.0
    for q in range(2):
        j = ip[IP_ODOF + 2 * OD_TH_P + q]
        if j >= 0:
            M1 += gs[nq + QV_FRIC, j]
        j = ip[IP_ODOF + 2 * OD_TH_G + q]
        if j >= 0:
            M2 += gs[nq + QV_FRIC, j]
        j = ip[IP_ODOF + 2 * OD_X_G + q]
        if j >= 0:
            fmx += gs[nq + QV_MESH, j] + gs[nq + QV_FRIC, j]
        j = ip[IP_ODOF + 2 * OD_Y_G + q]
        if j >= 0:
            fmy += gs[nq + QV_MESH, j] + gs[nq + QV_FRIC, j]
        j = ip[IP_ODOF + 2 * OD_Z_G + q]
        if j >= 0:
            fmz += gs[nq + QV_MESH, j] + gs[nq + QV_FRIC, j]
    Estr = 0.0
    for e in range(sij.shape[0]):
        Estr += 0.5 * y[1 + sij[e, 0]] * skc[e, 0] * y[1 + sij[e, 1]]
    # from the contacts' last evaluation (inactive contacts hold zeros)
    S = 0.0; sum_absf = 0.0; sum_absF = 0.0; sum_lamF = 0.0; Ploss = 0.0
    ncont = 0
    for c in range(cw.shape[0]):
        F = cw[c, CW_F]
        f = cw[c, CW_F1]
        aF = abs(F)
        S += F
        sum_absF += aF
        sum_absf += abs(f)
        sum_lamF += cw[c, CW_LAM] * aF
        Ploss += abs(f * cw[c, CW_VS])
        if F != 0.0:
            ncont += 1
    aux[AX_S] = S
    aux[AX_MUM] = sum_absf / sum_absF if sum_absF > 0.0 else 0.0
    aux[AX_LAMM] = sum_lamF / sum_absF if sum_absF > 0.0 else 0.0
    aux[AX_NC] = ncont
    aux[AX_PLOSS] = Ploss
    aux[AX_EMESH] = mesh_energy(cw)
    aux[AX_M1] = M1; aux[AX_M2] = M2; aux[AX_FMX] = fmx; aux[AX_FMY] = fmy; aux[AX_FMZ] = fmz
    aux[AX_ESTR] = Estr


#: pivots of the stick matrix below this fraction of its largest diagonal count as zero (dependent
#: stuck contacts); round-off leaves ~1e-16, near-coincident but distinct contacts ~(spacing/arm)^2
STICK_RCOND = 1e-10


@njit(cache=True, _nrt=False)
def stick_solve(Aw, n):
    """Stick forces of n stuck contacts: the minimum-norm least-squares solution f = A^+ b of
    A f = b, A = Aw[:n, :n] (symmetric positive semi-definite), b and then f the last row of Aw
    (Aw[nc, :n]); returns the rank.

    A = G M^-1 G^T (rows of G: the stuck contacts' friction vectors g_c) has rank <= the number of
    independent g_c: the g_c of one mesh group lie in the span of its few group vectors, so more
    stuck contacts than that (e.g. every contact of a start from rest), or the mirrored twins of a
    herringbone, make A singular and Gaussian elimination gave inf/NaN forces.  The bodies feel
    only G^T f, which is determined; the split among dependent contacts is not (rigid contacts):
    the minimum-norm split is taken.  Method: Cholesky with diagonal pivoting (left-looking),
    A ~ L L^T, stopping at pivots below STICK_RCOND of the largest diagonal (rank r); full rank:
    two triangular solves; else f = L (L^T L)^-2 L^T b.  Work space: Aw[:, nc:2nc] holds L,
    Aw[:, 2nc] the remaining diagonal (-1 once pivoted), Aw[:, 2nc+1] a vector, Aw[:, 2nc+2] the
    pivot order; A itself is overwritten only in the rank-deficient case (by L^T L).
    """
    if n <= 0:
        return 0
    nc = Aw.shape[0] - 1
    L0 = nc
    D = 2 * nc
    V = 2 * nc + 1
    PV = 2 * nc + 2
    dmax = 0.0
    for i in range(n):
        Aw[i, D] = Aw[i, i]
        if Aw[i, i] > dmax:
            dmax = Aw[i, i]
    if not dmax > 0.0:
        for i in range(n):
            Aw[nc, i] = 0.0
        return 0
    tol = STICK_RCOND * dmax
    r = 0
    while r < n:
        p = -1
        best = tol
        for i in range(n):
            if Aw[i, D] > best:
                best = Aw[i, D]
                p = i
        if p < 0:
            break
        sp = math.sqrt(Aw[p, D])
        Aw[r, PV] = p
        for i in range(n):
            if Aw[i, D] < 0.0:  # pivoted before: L is zero there from this column on
                Aw[i, L0 + r] = 0.0
                continue
            acc = Aw[i, p]
            for k in range(r):
                acc -= Aw[i, L0 + k] * Aw[p, L0 + k]
            Aw[i, L0 + r] = acc / sp
        Aw[p, L0 + r] = sp
        Aw[p, D] = -1.0
        for i in range(n):
            if Aw[i, D] >= 0.0:
                d = Aw[i, D] - Aw[i, L0 + r] * Aw[i, L0 + r]
                Aw[i, D] = d if d > 0.0 else 0.0
        r += 1
    if r == n:
        # L is lower triangular in pivot order: L z = b forward, then L^T f = z backward
        for k in range(r):
            pk = int(Aw[k, PV])
            acc = Aw[nc, pk]
            for j in range(k):
                acc -= Aw[pk, L0 + j] * Aw[j, V]
            Aw[k, V] = acc / Aw[pk, L0 + k]
        for k in range(r - 1, -1, -1):
            pk = int(Aw[k, PV])
            acc = Aw[k, V]
            for j in range(k + 1, r):
                pj = int(Aw[j, PV])
                acc -= Aw[pj, L0 + k] * Aw[nc, pj]
            Aw[nc, pk] = acc / Aw[pk, L0 + k]
        return r
    # rank-deficient: M = L^T L (r x r, positive definite) into Aw[:r, :r], Cholesky M = R R^T
    for j in range(r):
        for k in range(j + 1):
            acc = 0.0
            for i in range(n):
                acc += Aw[i, L0 + j] * Aw[i, L0 + k]
            Aw[j, k] = acc
    for j in range(r):
        acc = Aw[j, j]
        for k in range(j):
            acc -= Aw[j, k] * Aw[j, k]
        rjj = math.sqrt(acc) if acc > 0.0 else 1e-300
        Aw[j, j] = rjj
        for i in range(j + 1, r):
            acc = Aw[i, j]
            for k in range(j):
                acc -= Aw[i, k] * Aw[j, k]
            Aw[i, j] = acc / rjj
    # c = L^T b, then M^-1 twice, then f = L w
    for k in range(r):
        acc = 0.0
        for i in range(n):
            acc += Aw[i, L0 + k] * Aw[nc, i]
        Aw[k, V] = acc
    for rep in range(2):
        for i in range(r):  # R y = c
            acc = Aw[i, V]
            for k in range(i):
                acc -= Aw[i, k] * Aw[k, V]
            Aw[i, V] = acc / Aw[i, i]
        for i in range(r - 1, -1, -1):  # R^T x = y
            acc = Aw[i, V]
            for k in range(i + 1, r):
                acc -= Aw[k, i] * Aw[k, V]
            Aw[i, V] = acc / Aw[i, i]
    for i in range(n):
        acc = 0.0
        for k in range(r):
            acc += Aw[i, L0 + k] * Aw[k, V]
        Aw[nc, i] = acc
    return r


@njit(cache=True, _nrt=False)
def time_to_kinematic_event(y, alpha, hmax, ip, rp, evph):
    """Time until the next slice entry/exit (a function of theta_ref only), or BIG if beyond hmax.

    theta_ref(t + dt) is predicted as theta_ref + w dt + alpha dt^2 / 2; events closer than 1e-7
    base pitch count as passed (the landing error of the prediction is far below that).
    """
    w = y[1 + ip[IP_NDOF] + ip[IP_IREF]]
    rb1 = rp[RP_R_B1]; pbt = rp[RP_P_BT]
    dtau_max = rb1 * (w * hmax + 0.5 * alpha * hmax * hmax) / pbt
    if dtau_max == 0.0:
        return BIG
    tol = 1e-7
    best = BIG
    for hf in range(evph.shape[0]):
        tau = rb1 * y[0] / pbt + rp[RP_TAU0] + rp[RP_STAG0 + hf]
        f = tau - math.floor(tau)
        dmin = BIG
        for e in evph[hf]:
            if dtau_max > 0.0:
                d = e - f
            else:
                d = f - e
            d = d - math.floor(d)
            if d > tol and d < dmin:
                dmin = d
        if dmin < abs(dtau_max):
            dth = dmin * pbt / rb1 * (1.0 if dtau_max > 0.0 else -1.0)
            disc = w * w + 2.0 * alpha * dth
            if disc < 0.0:
                continue
            sg = 1.0 if dth > 0.0 else -1.0
            den = w + sg * math.sqrt(disc)
            if den == 0.0:
                continue
            tt = 2.0 * dth / den
            if tt > 0.0 and tt < best:
                best = tt
    return best


@njit(cache=True)
def _log(st, t, c, kind, ratio, s):
    cap = (st.shape[0] - N_ST) // N_LOGCOL
    if cap <= 0:
        return
    i = int(st[ST_NLOG]) % cap
    b = N_ST + N_LOGCOL * i
    st[b] = t; st[b + 1] = c; st[b + 2] = kind; st[b + 3] = ratio; st[b + 4] = s
    st[ST_NLOG] += 1.0


@njit(cache=True)
def _ratio(rp, cw, c):
    lim = rp[RP_MU_S] * abs(cw[c, CW_F])
    return abs(cw[c, CW_F1]) / lim if lim > 0.0 else BIG


@njit(cache=True)
def _stick_end(c, t, mi, st, mf, kind, ratio, s):
    if mi[c, MI_STUCK] != 0:
        mi[c, MI_STUCK] = 0
        st[ST_STICKTIME] += t - mf[c, MF_T0]
        st[ST_STICKENDS] += 1.0
        _log(st, t, c, kind, ratio, s)


@njit(cache=True, inline="always")
def _scan_s(c, tau_base, ip, rp, cs, ci, pstag, pslot, base):
    """Position s of contact c in a scan over the contacts at one angle (tau_base: the pinion's
    phase in base pitches): contact_s's arithmetic written out (a call per contact costs more
    than the test it serves), the slot phase ``base`` computed once for consecutive slices of one
    (stagger, slot).  Returns (s, stagger, slot, base) to carry to the next contact."""
    stg = cs[c, CS_STAG]
    slot = ci[c, CI_SLOT]
    if stg != pstag or slot != pslot:
        Pslots = ip[IP_P]
        u = tau_base + stg + slot
        base = (u - math.floor(u / Pslots) * Pslots) * rp[RP_P_BT]
    return base - cs[c, CS_WSHIFT], stg, slot, base


@njit(cache=True, _nrt=False)
def kinematic_mode_changes(theta_mode, ip, rp, cs, ci, mi):
    """Whether a contact enters or leaves the mesh at theta_mode (the cheap test before
    apply_kinematic_mode, whose 32 arguments cost a reference-count round per call)."""
    tau_base = rp[RP_R_B1] * theta_mode / rp[RP_P_BT] + rp[RP_TAU0]
    ga = rp[RP_G_ALPHA]
    pstag = BIG
    pslot = -1
    base = 0.0
    for c in range(cs.shape[0]):
        s, pstag, pslot, base = _scan_s(c, tau_base, ip, rp, cs, ci, pstag, pslot, base)
        act = 1 if (s >= 0.0 and s <= ga) else 0
        if act != mi[c, MI_ACTIVE]:
            return True
    return False


@njit(cache=True)
def apply_kinematic_mode(t, y, theta_mode, ip, rp, cs, ci, fp, ktab, tec, fpin, fgear, evph, dofv, sij, skc, gtab, ginfo, gsig, mi, mf, ext, cw, aux, Aw, idx, gcur, gw, gs, dy, st, have_eval):
    """Set the in-mesh flags for the coming step (evaluated at theta_mode, inside the step) and
    account for the elastic energy that entering/leaving slices bring or take (W_switch).
    Returns True if the mode changed (W and dy then hold an evaluation in the new mode).
    (advance runs the same sequence with its own calls: this one has 32 arguments.)"""
    if not kinematic_mode_changes(theta_mode, ip, rp, cs, ci, mi):
        return False
    if not have_eval:
        evaluate(t, y, dy, ip, rp, cs, ci, fp, ktab, tec, fpin, fgear, evph, dofv, sij, skc, gtab, ginfo, gsig, mi, mf, ext, cw, aux, Aw, idx, gcur, gw, gs)
    e_before = mesh_energy(cw)
    switch_kinematic_mode(t, y, theta_mode, ip, rp, cs, ci, tec, fpin, fgear, gtab, ginfo, gsig, mi, mf, gcur, gw, st)
    evaluate(t, y, dy, ip, rp, cs, ci, fp, ktab, tec, fpin, fgear, evph, dofv, sij, skc, gtab, ginfo, gsig, mi, mf, ext, cw, aux, Aw, idx, gcur, gw, gs)
    st[ST_WSWITCH] += e_before - mesh_energy(cw)
    st[ST_NKIN] += 1.0
    return True


@njit(cache=True, _nrt=False)
def switch_kinematic_mode(t, y, theta_mode, ip, rp, cs, ci, tec, fpin, fgear, gtab, ginfo, gsig, mi, mf, gcur, gw, st):
    """The mode change of apply_kinematic_mode: contacts leaving the mesh at theta_mode end their
    stick and drop out; entering ones get their flank and sliding direction from the deflection
    and sliding speed at the current state (y)."""
    nc = cs.shape[0]
    nnew = 0
    for c in range(nc):
        s, umod, pair, tau = contact_s(theta_mode, rp, ip, cs, ci, c)
        act = 1 if (s >= 0.0 and s <= rp[RP_G_ALPHA]) else 0
        mf[c, MF_NEW] = 1.0 if (act == 1 and mi[c, MI_ACTIVE] == 0) else 0.0
        if act != mi[c, MI_ACTIVE]:
            if act == 0:
                _stick_end(c, t, mi, st, mf, LOG_LEFT, 0.0, s)
                mi[c, MI_ACTIVE] = 0
                mi[c, MI_FLANK] = 0
            else:
                mi[c, MI_ACTIVE] = 1
                mi[c, MI_FLANK] = 2  # marker: decide from the deflection below
                mi[c, MI_STUCK] = 0
                nnew += 1
    if nnew > 0:
        # flank and sliding direction of the entering contacts from their deflection and sliding
        # speed at the current state (the same expressions as in evaluate, for these contacts only)
        B2 = rp[RP_B2]
        group_projections(y, ip, rp, gtab, ginfo, gsig, gcur, gw)
        par = ip[IP_MESH] == MESH_PARALLEL
        for c in range(nc):
            if mi[c, MI_FLANK] == 2:
                g = ci[c, CI_GROUP]
                s, umod, pair, tau = contact_s(y[0], rp, ip, cs, ci, c)
                e, de = te_value(ip[IP_TE], tau, pair, umod, ci[c, CI_HALF], ci[c, CI_SLICE], tec, fpin,
                                 fgear, float(ip[IP_TEGRID]))
                a = s if par else 0.0
                b = cs[c, CS_B]
                d = gw[g, GW_P0] + a * gw[g, GW_P1] + b * gw[g, GW_P2] - e
                if d > 0.0:
                    mi[c, MI_FLANK] = 1
                elif d < -B2 or (B2 == 0.0 and d < 0.0):
                    mi[c, MI_FLANK] = -1
                else:
                    mi[c, MI_FLANK] = 0 if B2 > 0.0 else 1
                v = cs[c, CS_NU] * (gw[g, GW_U0] + a * gw[g, GW_U1] + b * (gw[g, GW_U2] + b * gw[g, GW_U3]))
                mf[c, MF_SDIR] = 1.0 if v >= 0.0 else -1.0


@njit(cache=True, _nrt=False)
def slice_impulse_correction(t, y, act0, cwo, ip, rp, cs, ci, dofv, mi, cw, gcur, dv):
    """slice_events = 'correct': after a kinematic mode switch at (t, y) that the step did not land
    on, the contacts whose in-mesh flag changed get the impulse the switch time misplaced.  A
    contact's entry/exit lies at t + tau, tau = (theta_e - theta_ref) / w (s is linear in
    theta_ref, ds/dtheta = r_b1); over |tau| its force Q_c = -h_c F + g_c f (F, f at t: from the
    new mode's evaluation cw for an entering contact, from the old one cwo for a leaving contact)
    was missed (sigma = +1) or applied in excess (sigma = -1).  Equivalent at t: dv = sigma |tau|
    M^-1 Q_c, du = +-sigma tau^2 / 2 M^-1 Q_c (+ for a past event, - for a future one).  dv holds
    the velocity change, then the position change (2 n); returns the number corrected."""
    n = ip[IP_NDOF]
    ov = 1 + n
    rb1 = rp[RP_R_B1]
    w = y[ov + ip[IP_IREF]]
    ncorr = 0
    for j in range(2 * n):
        dv[j] = 0.0
    if w == 0.0:
        return 0
    Pp = ip[IP_P] * rp[RP_P_BT]
    ga = rp[RP_G_ALPHA]
    for c in range(cs.shape[0]):
        a_now = mi[c, MI_ACTIVE]
        if a_now == act0[c]:
            continue
        s_now = contact_s(y[0], rp, ip, cs, ci, c)[0]
        # the nearer boundary (0 or g_alpha), wrapped distance
        best = BIG
        for sb in (0.0, ga):
            d = sb - s_now
            d -= Pp * math.floor(d / Pp + 0.5)
            if abs(d) < abs(best):
                best = d
        tau = best / (rb1 * w)
        if a_now != 0:
            F = cw[c, CW_F]; f = cw[c, CW_F1]; a = cw[c, CW_A]; b = cw[c, CW_B]
            sig = 1.0 if tau < 0.0 else -1.0  # entered in the past: missed; entering later: excess
        else:
            F = cwo[c, 0]; f = cwo[c, 1]; a = cwo[c, 2]; b = cwo[c, 3]
            sig = -1.0 if tau < 0.0 else 1.0  # left in the past: excess; leaving later: missed
        if F == 0.0 and f == 0.0:
            continue
        ncorr += 1
        g = ci[c, CI_GROUP]
        nu = cs[c, CS_NU]
        at = abs(tau)
        sq = sig if tau < 0.0 else -sig
        for j in range(n):
            Q = -(gcur[g, GV_H0, j] + a * gcur[g, GV_H1, j] + b * gcur[g, GV_H2, j]) * F
            Q += nu * (gcur[g, GV_G0, j] + a * gcur[g, GV_G1, j] + b * (gcur[g, GV_G2, j] + b * gcur[g, GV_G3, j])) * f
            acc = Q * dofv[DV_MINV, j]
            dv[j] += sig * at * acc
            dv[n + j] += sq * 0.5 * tau * tau * acc
    return ncorr


@njit(cache=True, _nrt=False)
def _total_energy(y, ip, dofv, sij, skc, cw):
    """Kinetic + structural + mesh (and bristle) elastic energy at (y, cw)."""
    n = ip[IP_NDOF]
    ov = 1 + n
    E = 0.0
    for j in range(n):
        E += 0.5 * y[ov + j] * y[ov + j] / dofv[DV_MINV, j]
    for e in range(sij.shape[0]):
        E += 0.5 * y[1 + sij[e, 0]] * skc[e, 0] * y[1 + sij[e, 1]]
    return E + mesh_energy(cw)


@njit(cache=True, _nrt=False)
def _rk4(t, y, h, rk, ip, rp, cs, ci, fp, ktab, tec, fpin, fgear, evph, dofv, sij, skc, gtab, ginfo, gsig, mi, mf, ext, cw, aux, Aw, idx, gcur, gw, gs):
    """One classical RK4 step from (t, y) with the slope rk[RK_K1] at the start; the result in
    rk[RK_OUT] (rk: one array for the stages, so that the call stays at <= 30 arguments)."""
    k1 = rk[RK_K1]; yn = rk[RK_OUT]; k2 = rk[2]; k3 = rk[3]; k4 = rk[4]; yt = rk[5]
    n = y.shape[0]
    if ip[IP_MU_STEP] != 0:
        aux[AX_MUX] = MUX_NODES
    aux[AX_STAGE] = 1.0  # (the stages' cw is not read after the step: see AX_STAGE)
    for i in range(n):
        yt[i] = y[i] + 0.5 * h * k1[i]
    evaluate(t + 0.5 * h, yt, k2, ip, rp, cs, ci, fp, ktab, tec, fpin, fgear, evph, dofv, sij, skc, gtab, ginfo, gsig, mi, mf, ext, cw, aux, Aw, idx, gcur, gw, gs)
    for i in range(n):
        yt[i] = y[i] + 0.5 * h * k2[i]
    evaluate(t + 0.5 * h, yt, k3, ip, rp, cs, ci, fp, ktab, tec, fpin, fgear, evph, dofv, sij, skc, gtab, ginfo, gsig, mi, mf, ext, cw, aux, Aw, idx, gcur, gw, gs)
    for i in range(n):
        yt[i] = y[i] + h * k3[i]
    evaluate(t + h, yt, k4, ip, rp, cs, ci, fp, ktab, tec, fpin, fgear, evph, dofv, sij, skc, gtab, ginfo, gsig, mi, mf, ext, cw, aux, Aw, idx, gcur, gw, gs)
    for i in range(n):
        yn[i] = y[i] + h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i])
    aux[AX_MUX] = MUX_LAW
    aux[AX_STAGE] = 0.0


@njit(cache=True, _nrt=False)
def push_mu_history(t, hmin, mi, mf, cw, st, aux):
    """mu_update = "step": the mu of the evaluation at the step start (t; cw) becomes the newest of
    each in-mesh contact's three kept values (mf), t the newest node time (st, copied to aux for
    evaluate); a start less than hmin after the newest node is skipped (the quadratic would
    extrapolate from too close nodes); a start before it (a state set back) starts afresh."""
    if t < st[ST_TH0] - hmin:
        for c in range(mi.shape[0]):
            mf[c, MF_MHN] = 0.0
        st[ST_TH1] = t; st[ST_TH2] = t
    elif t - st[ST_TH0] < hmin:
        return
    else:
        st[ST_TH2] = st[ST_TH1]; st[ST_TH1] = st[ST_TH0]
    st[ST_TH0] = t
    aux[AX_TH0] = st[ST_TH0]; aux[AX_TH1] = st[ST_TH1]; aux[AX_TH2] = st[ST_TH2]
    for c in range(mi.shape[0]):
        if mi[c, MI_ACTIVE] != 0:
            mf[c, MF_MH2] = mf[c, MF_MH1]; mf[c, MF_MH1] = mf[c, MF_MH0]; mf[c, MF_MH0] = cw[c, CW_MU]
            mf[c, MF_MW2] = mf[c, MF_MW1]; mf[c, MF_MW1] = mf[c, MF_MW0]; mf[c, MF_MW0] = abs(cw[c, CW_F])
            mf[c, MF_MV2] = mf[c, MF_MV1]; mf[c, MF_MV1] = mf[c, MF_MV0]; mf[c, MF_MV0] = abs(cw[c, CW_VS])
            # slopes of the law at this node from its exponents (mu / |F| beta, mu / |v_s| beta_v)
            aF0 = mf[c, MF_MW0]; av0 = mf[c, MF_MV0]; mu0 = mf[c, MF_MH0]
            mf[c, MF_MCF] = mu0 * cw[c, CW_BETA] / aF0 if aF0 > 0.0 else 0.0
            mf[c, MF_MCV] = mu0 * cw[c, CW_BETAV] / av0 if av0 > 0.0 else 0.0
            cF = mf[c, MF_MCF]; cV = mf[c, MF_MCV]
            mf[c, MF_MP0] = mu0 - cF * aF0 - cV * av0
            mf[c, MF_MP1] = mf[c, MF_MH1] - cF * mf[c, MF_MW1] - cV * mf[c, MF_MV1]
            mf[c, MF_MP2] = mf[c, MF_MH2] - cF * mf[c, MF_MW2] - cV * mf[c, MF_MV2]
            mf[c, MF_MHN] = min(mf[c, MF_MHN] + 1.0, 3.0)
        else:
            mf[c, MF_MHN] = 0.0


@njit(cache=True, _nrt=False)
def _all_events(cw, G):
    """Copy the event values of the last evaluation (computed in evaluate) into G."""
    for c in range(G.shape[0]):
        G[c, 0] = cw[c, CW_G0]; G[c, 1] = cw[c, CW_G1]; G[c, 2] = cw[c, CW_G2]


@njit(cache=True, _nrt=False)
def _watch_directions(rp, ip, mi, mf, cw):
    """Continuous friction laws: the stored direction follows the sliding speed between steps,
    but only once |v_s| exceeds v_tol -- a crossing that ends a step inside the +-v_tol band
    must still be seen as an event by the next step (a sign flip here would hide it)."""
    if ip[IP_FREEZE] != 0:
        return
    vt = rp[RP_V_TOL]
    for c in range(mi.shape[0]):
        if mi[c, MI_ACTIVE] != 0 and mi[c, MI_STUCK] == 0:
            v = cw[c, CW_VS]
            if v > vt:
                mf[c, MF_SDIR] = 1.0
            elif v < -vt:
                mf[c, MF_SDIR] = -1.0


@njit(cache=True, _nrt=False)
def _earliest(G0, G1):
    """Earliest violated event (G0 >= 0 > G1) by linear interpolation: (fraction, c, kind) or c=-1."""
    best = 2.0
    bc = -1
    bk = -1
    for c in range(G0.shape[0]):
        for k in range(3):
            if G1[c, k] < 0.0 and G0[c, k] >= 0.0 and G1[c, k] < BIG:
                th = G0[c, k] / (G0[c, k] - G1[c, k])
                if th < best:
                    best = th; bc = c; bk = k
    return best, bc, bk


@njit(cache=True)
def _stick_trial_ok(rp, mi, cw):
    """All stuck contacts within the static limit and in compression?  Returns the worst
    offender (or -1)."""
    worst = -1
    wv = 0.0
    for c in range(mi.shape[0]):
        if mi[c, MI_ACTIVE] != 0 and mi[c, MI_STUCK] != 0:
            F = cw[c, CW_F]
            v = abs(cw[c, CW_F1]) - rp[RP_MU_S] * abs(F)
            if F == 0.0:
                v = BIG
            if v >= 0.0 and v >= wv:
                wv = v; worst = c
    return worst


@njit(cache=True)
def _slip_direction(elastic, f, vs):
    """Sliding direction after a stick release: that of impending slip (against the stick force f);
    for the elastic model that of the sliding speed where it is not 0 -- a bristle whose load limit
    mu_s |F| falls below its force while it unloads (v_s against the impending slip) breaks and the
    contact slides the way it moves (else it would re-stick at once, and again)."""
    if elastic and vs != 0.0:
        return 1.0 if vs > 0.0 else -1.0
    return -1.0 if f > 0.0 else 1.0


@njit(cache=True)
def settle_stuck(t, y, ip, rp, cs, ci, fp, ktab, tec, fpin, fgear, evph, dofv, sij, skc, gtab, ginfo, gsig, mi, mf, ext, cw, aux, Aw, idx, gcur, gw, gs, dy, st):
    """Active-set loop of SPEC 7: release the worst offender (|f| >= mu_s |F|, or F = 0) and
    re-solve until every stuck contact is within its static limit.  A contact whose stick onset
    (at this very time) is refused keeps sliding in its new direction and is not counted."""
    nc = cs.shape[0]
    for it in range(nc + 1):
        evaluate(t, y, dy, ip, rp, cs, ci, fp, ktab, tec, fpin, fgear, evph, dofv, sij, skc, gtab, ginfo, gsig, mi, mf, ext, cw, aux, Aw, idx, gcur, gw, gs)
        w = _stick_trial_ok(rp, mi, cw)
        if w < 0:
            break
        f = cw[w, CW_F1]
        if mf[w, MF_T0] == t and mi[w, MI_STUCK] != 0:
            # stick onset refused at once: undo the count, keep sliding in the new direction
            mi[w, MI_STUCK] = 0
            st[ST_EVENTS] -= 1.0
            _log(st, t, w, LOG_REFUSED, _ratio(rp, cw, w), cw[w, CW_S])
            if ip[IP_STICK] == 3:  # the elastic model kept the old direction at the onset
                mf[w, MF_SDIR] = -1.0 if f > 0.0 else 1.0
        else:
            _stick_end(w, t, mi, st, mf, LOG_RELEASE, _ratio(rp, cw, w), cw[w, CW_S])
            mf[w, MF_SDIR] = _slip_direction(ip[IP_STICK] == 3, f, cw[w, CW_VS])


@njit(cache=True)
def initial_stick(t, y, ip, rp, cs, ci, fp, ktab, tec, fpin, fgear, evph, dofv, sij, skc, gtab, ginfo, gsig, mi, mf, ext, cw, aux, Aw, idx, gcur, gw, gs, dy, st):
    """At the start of a run: contacts loaded with |v_s| <= v_tol (e.g. a start from rest) are
    tested for stick at once (they have no zero crossing to detect)."""
    if ip[IP_STICK] != 1 and ip[IP_STICK] != 3:
        return
    evaluate(t, y, dy, ip, rp, cs, ci, fp, ktab, tec, fpin, fgear, evph, dofv, sij, skc, gtab, ginfo, gsig, mi, mf, ext, cw, aux, Aw, idx, gcur, gw, gs)
    oz = 1 + 2 * ip[IP_NDOF] + N_EXTRA
    for c in range(cs.shape[0]):
        if mi[c, MI_ACTIVE] != 0 and mi[c, MI_STUCK] == 0 and cw[c, CW_F] != 0.0 \
                and abs(cw[c, CW_VS]) <= rp[RP_V_TOL]:
            mi[c, MI_STUCK] = 1
            mf[c, MF_T0] = t
            st[ST_EVENTS] += 1.0
            if ip[IP_STICK] == 3:
                y[oz + c] = 0.0  # elastic: the bristle starts undeflected
    settle_stuck(t, y, ip, rp, cs, ci, fp, ktab, tec, fpin, fgear, evph, dofv, sij, skc, gtab, ginfo, gsig, mi, mf, ext, cw, aux, Aw, idx, gcur, gw, gs, dy, st)
    _log_onsets(t, rp, mi, mf, cw, st)


@njit(cache=True)
def _log_onsets(t, rp, mi, mf, cw, st):
    for c in range(mi.shape[0]):
        if mi[c, MI_STUCK] != 0 and mf[c, MF_T0] == t:
            _log(st, t, c, LOG_ONSET, _ratio(rp, cw, c), cw[c, CW_S])


@njit(cache=True)
def apply_state_events(t, y, ip, rp, cs, ci, fp, ktab, tec, fpin, fgear, evph, dofv, sij, skc, gtab, ginfo, gsig, mi, mf, ext, cw, aux, Aw, idx, gcur, gw, gs, dy, st, G):
    """Switch every contact whose event function is negative at (t, y), then settle the stuck set
    (a small active-set loop).  Leaves an evaluation of the new mode in W and dy."""
    nc = cs.shape[0]
    B2 = rp[RP_B2]
    elastic = ip[IP_STICK] == 3
    oz = 1 + 2 * ip[IP_NDOF] + N_EXTRA
    e_before = 0.0
    for rounds in range(8):
        evaluate(t, y, dy, ip, rp, cs, ci, fp, ktab, tec, fpin, fgear, evph, dofv, sij, skc, gtab, ginfo, gsig, mi, mf, ext, cw, aux, Aw, idx, gcur, gw, gs)
        if rounds == 0 and elastic:
            e_before = mesh_energy(cw)
        _all_events(cw, G)
        any_ev = False
        for c in range(nc):
            if mi[c, MI_ACTIVE] == 0:
                continue
            if G[c, 0] < 0.0:  # flank change
                any_ev = True
                d = cw[c, CW_DEL]
                if d > 0.0:
                    mi[c, MI_FLANK] = 1
                elif d < -B2 or B2 == 0.0:
                    mi[c, MI_FLANK] = -1
                else:
                    mi[c, MI_FLANK] = 0
                if mi[c, MI_FLANK] == 0:
                    _stick_end(c, t, mi, st, mf, LOG_LEFT, 0.0, cw[c, CW_S])
            if G[c, 2] < 0.0:  # stick release: slip in the direction of impending slip
                any_ev = True
                f = cw[c, CW_F1]
                _stick_end(c, t, mi, st, mf, LOG_RELEASE, _ratio(rp, cw, c), cw[c, CW_S])
                mf[c, MF_SDIR] = _slip_direction(elastic, f, cw[c, CW_VS])
            elif G[c, 1] < 0.0:  # sliding speed reversed
                any_ev = True
                if elastic and cw[c, CW_F] != 0.0:
                    # the bristle takes over holding the sliding force of this instant (the friction
                    # force is continuous); its direction of slip is kept until it breaks away
                    kt = cs[c, CS_KT]
                    y[oz + c] = (-cw[c, CW_F1] - rp[RP_C_PER_K] * kt * cw[c, CW_VS]) / kt
                    mi[c, MI_STUCK] = 1
                    mf[c, MF_T0] = t
                    st[ST_EVENTS] += 1.0
                elif ip[IP_STICK] == 1 and cw[c, CW_F] != 0.0 and rp[RP_MU_S] > 0.0:
                    mi[c, MI_STUCK] = 1  # tentatively stuck; checked below
                    mf[c, MF_T0] = t
                    mf[c, MF_SDIR] = -mf[c, MF_SDIR]
                    st[ST_EVENTS] += 1.0
                else:
                    mf[c, MF_SDIR] = -mf[c, MF_SDIR]
                    if ip[IP_STICK] == 2 and ci[c, CI_SLICE] == ip[IP_N] // 2 and cw[c, CW_F] != 0.0:
                        # pair_crossing: the pair's sliding speed crossed zero; a stick event when
                        # the total friction force (the pinion's x force) is within mu_s x the total
                        # mesh force
                        Ftot = 0.0
                        for cc in range(nc):
                            Ftot += cw[cc, CW_F]
                        if abs(aux[AX_SF]) <= rp[RP_MU_S] * abs(Ftot):
                            st[ST_EVENTS] += 1.0
        settle_stuck(t, y, ip, rp, cs, ci, fp, ktab, tec, fpin, fgear, evph, dofv, sij, skc, gtab, ginfo, gsig, mi, mf, ext, cw, aux, Aw, idx, gcur, gw, gs, dy, st)
        if not any_ev:
            break
        st[ST_NSTATE] += 1.0
    if elastic:  # the bristle energy that onsets bring and releases take (like slices entering/leaving)
        st[ST_WSWITCH] += e_before - mesh_energy(cw)
    _log_onsets(t, rp, mi, mf, cw, st)


@njit(cache=True, _nrt=False)
def write_output(row, t, y, ip, rp, cs, ci, fp, ktab, tec, fpin, fgear, evph, dofv, sij, skc, gtab, ginfo, gsig, cw, aux, Aw, idx, gcur, gw, gs, st):
    """One output row: OUT_NAMES, then position u_j and velocity v_j of every DOF (from the last
    evaluation at (t, y) in W)."""
    output_aggregates(y, ip, rp, cs, ci, fp, ktab, tec, fpin, fgear, evph, dofv, sij, skc, gtab, ginfo, gsig, cw, aux, Aw, idx, gcur, gw, gs)
    n = ip[IP_NDOF]
    ov = 1 + n
    ox = 1 + 2 * n
    th = y[0]
    jp = ip[IP_ODOF + 2 * OD_TH_P + 0]
    jg = ip[IP_ODOF + 2 * OD_TH_G + 0]
    row[0] = t
    row[1] = dofv[DV_RATIO, jp] * th + y[1 + jp]
    row[2] = dofv[DV_RATIO, jg] * th + y[1 + jg]
    row[3] = y[ov + jp]
    row[4] = y[ov + jg]
    for i in range(6):
        j = ip[IP_ODOF + 2 * (OD_X_P + i) + 0]
        row[5 + i] = y[1 + j] if j >= 0 else 0.0
    # transverse DTE r_b1 theta1 - r_b2 theta2 from the deviations (the rigid parts cancel)
    row[11] = rp[RP_DTE_R1] * y[1 + jp] - rp[RP_DTE_R2] * y[1 + jg]
    row[12] = aux[AX_S]
    row[13] = aux[AX_SF]
    row[14] = aux[AX_M1]
    row[15] = aux[AX_M2]
    row[16] = aux[AX_MUM]
    row[17] = aux[AX_LAMM]
    row[18] = aux[AX_NC]
    row[19] = aux[AX_NST]
    row[20] = st[ST_EVENTS]
    row[21] = aux[AX_PLOSS]
    row[22] = aux[AX_TD]
    row[23] = aux[AX_TL]
    row[24] = y[ox + X_WIN]
    row[25] = y[ox + X_WOUT]
    row[26] = y[ox + X_WFR]
    row[27] = y[ox + X_WDM] + y[ox + X_WDB]
    row[28] = st[ST_WSWITCH]
    row[29] = y[ox + X_WEX]
    ek = 0.0
    for j in range(n):
        ek += 0.5 * y[ov + j] * y[ov + j] / dofv[DV_MINV, j]
    row[30] = ek
    row[31] = aux[AX_ESTR] + aux[AX_EMESH]
    row[32] = aux[AX_FMZ]
    row[33] = aux[AX_FMX]
    row[34] = aux[AX_FMY]
    row[35] = aux[AX_FMZ]
    for j in range(n):
        row[N_OUT + j] = dofv[DV_RATIO, j] * th + y[1 + j]
        row[N_OUT + n + j] = y[ov + j]


@njit(cache=True, _nrt=False)
def write_contacts(crow, cw, mi):
    for c in range(cw.shape[0]):
        crow[c, 0] = cw[c, CW_F]
        crow[c, 1] = cw[c, CW_F1]
        crow[c, 2] = cw[c, CW_VS]
        crow[c, 3] = cw[c, CW_MU]
        crow[c, 4] = cw[c, CW_S] if mi[c, MI_ACTIVE] != 0 else np.nan
        crow[c, 5] = mi[c, MI_STUCK]
        crow[c, 6] = cw[c, CW_LAM]
        crow[c, 7] = cw[c, CW_PAIR]


N_COUT = 8
COUT_NAMES = ("F", "f_pinion", "v_s", "mu", "s", "stuck", "lambda", "pair")


#: the work limit allows a burst of this many nominal steps' worth on top (a contact sliding through
#: v_s = 0 under a friction law that jumps there, e.g. mixed at low speed and high load, chatters
#: for a while at every pass: measured 767 steps and iterations within 5 nominal steps)
WORK_BURST = 50.0


@njit(cache=True, _nrt=False)
def runaway(y, ip, rp, dofv, cw, mi, work, nominal):
    """Runaway check, once per step of ``advance`` (limits.py; a limit of 0 is off): 1 a speed
    beyond its DOF's limit (dofv[DV_VLIM]: the tip speed on the spins), 2 a displacement -- a DOF's
    deviation beyond dofv[DV_QLIM] (bearings, tilts) or the normal deflection of a contact in mesh
    beyond RP_D_LIM (one module plus the backlash) --, 3 the work of the call: more than
    RP_WORK_LIM steps (and event-location iterations, each an RK4 step too) per nominal step beyond
    the slice entries/exits and output rows, beyond a burst of WORK_BURST nominal steps' worth (``work`` such steps over ``nominal`` nominal steps
    elapsed); 0 none.  cw holds the evaluation at y."""
    n = ip[IP_NDOF]
    ov = 1 + n
    for j in range(n):
        lim = dofv[DV_VLIM, j]
        if lim > 0.0 and abs(y[ov + j]) > lim:
            return 1
    for j in range(n):
        lim = dofv[DV_QLIM, j]
        if lim > 0.0 and abs(y[1 + j]) > lim:
            return 2
    dl = rp[RP_D_LIM]
    if dl > 0.0:
        for c in range(cw.shape[0]):
            if mi[c, MI_ACTIVE] != 0 and abs(cw[c, CW_DEL]) > dl:
                return 2
    wl = rp[RP_WORK_LIM]
    if wl > 0.0 and work > wl * (WORK_BURST + nominal):
        return 3
    return 0


@njit(cache=True, _nrt=False)
def _flag_leaving(theta_mode, ip, rp, cs, ci, mi, mf):
    """MF_NEW = 1 for the contacts of mode (mi, mf) that are out of mesh at theta_mode, else 0;
    returns their number (the loop of kinematic_mode_changes)."""
    tau_base = rp[RP_R_B1] * theta_mode / rp[RP_P_BT] + rp[RP_TAU0]
    ga = rp[RP_G_ALPHA]
    pstag = BIG
    pslot = -1
    base = 0.0
    n = 0
    for c in range(cs.shape[0]):
        mf[c, MF_NEW] = 0.0
        if mi[c, MI_ACTIVE] == 0:
            continue
        s, pstag, pslot, base = _scan_s(c, tau_base, ip, rp, cs, ci, pstag, pslot, base)
        if not (s >= 0.0 and s <= ga):
            mf[c, MF_NEW] = 1.0
            n += 1
    return n


@njit(cache=True, _nrt=False)
def _flagged_energy(cw, mf):
    """mesh_energy of the contacts flagged in MF_NEW."""
    E = 0.0
    for c in range(cw.shape[0]):
        k = cw[c, CW_K]
        if mf[c, MF_NEW] != 0.0 and k > 0.0:
            E += 0.5 * cw[c, CW_FE] * cw[c, CW_FE] / k + cw[c, CW_EB]
    return E


@njit(cache=True, _nrt=False)
def _row_in_true_mode(out, cout, n, t, y, kt, want_contacts, fresh, ip, rp, cs, ci, fp, ktab, tec, fpin, fgear, evph,
                      dofv, sij, skc, gtab, ginfo, gsig, mi, mf, mi2, mf2, st, st2, ext, cw, aux, Aw, idx, gcur, gw, gs):
    """Output row n (and contact row n if want_contacts) at (t, y) with the slices in mesh at y's
    angle: W (cw, aux, ...) holds an evaluation at (t, y) in the mode (mi, mf), or, if fresh, is
    evaluated here (mu as aux[AX_MUX] says); if the kinematic mode differs at the row, the row is
    evaluated in a switched copy (mi2, mf2; the switch energy in the row's W_switch, st2) and True
    is returned (W then holds that copy's evaluation).  For slice_events != 'land', whose steps
    keep the mode of their middle."""
    if not kinematic_mode_changes(y[0], ip, rp, cs, ci, mi):
        if fresh:
            evaluate(t, y, kt, ip, rp, cs, ci, fp, ktab, tec, fpin, fgear, evph, dofv, sij, skc, gtab, ginfo, gsig, mi, mf, ext, cw, aux, Aw, idx, gcur, gw, gs)
        write_output(out[n], t, y, ip, rp, cs, ci, fp, ktab, tec, fpin, fgear, evph, dofv, sij, skc, gtab, ginfo, gsig, cw, aux, Aw, idx, gcur, gw, gs, st)
        if want_contacts:
            write_contacts(cout[n], cw, mi)
        return False
    for c in range(mi.shape[0]):
        for j in range(mi.shape[1]):
            mi2[c, j] = mi[c, j]
        for j in range(mf.shape[1]):
            mf2[c, j] = mf[c, j]
    for i in range(N_ST):  # (st2 is a scratch copy of the statistics, without the stick log)
        st2[i] = st[i]
    mux = aux[AX_MUX]
    if fresh:
        # the switch energy without evaluating the step's mode at the row: the contacts staying in
        # mesh have the same energy in both modes, so it is the energy the leaving ones had (their
        # evaluation alone, in the step's mode) minus the entering ones' after the switch
        e_before = 0.0
        if _flag_leaving(y[0], ip, rp, cs, ci, mi2, mf2) > 0:
            aux[AX_MUX] = MUX_NEW
            evaluate(t, y, kt, ip, rp, cs, ci, fp, ktab, tec, fpin, fgear, evph, dofv, sij, skc, gtab, ginfo, gsig, mi2, mf2, ext, cw, aux, Aw, idx, gcur, gw, gs)
            aux[AX_MUX] = mux
            e_before = _flagged_energy(cw, mf2)
    else:
        e_before = mesh_energy(cw)
    switch_kinematic_mode(t, y, y[0], ip, rp, cs, ci, tec, fpin, fgear, gtab, ginfo, gsig, mi2, mf2, gcur, gw, st2)
    evaluate(t, y, kt, ip, rp, cs, ci, fp, ktab, tec, fpin, fgear, evph, dofv, sij, skc, gtab, ginfo, gsig, mi2, mf2, ext, cw, aux, Aw, idx, gcur, gw, gs)
    # (switch_kinematic_mode flagged the entering contacts in MF_NEW)
    st2[ST_WSWITCH] += e_before - (_flagged_energy(cw, mf2) if fresh else mesh_energy(cw))
    write_output(out[n], t, y, ip, rp, cs, ci, fp, ktab, tec, fpin, fgear, evph, dofv, sij, skc, gtab, ginfo, gsig, cw, aux, Aw, idx, gcur, gw, gs, st2)
    if want_contacts:
        write_contacts(cout[n], cw, mi2)
    return True


@njit(cache=True, _nrt=False)
def _dense_rows(t0, h, y0c, k0c, y1, k1e, yt, kt, t_out_next, dt_out, n_rows, out, cout, want_contacts, ip, rp, cs, ci,
                fp, ktab, tec, fpin, fgear, evph, dofv, sij, skc, gtab, ginfo, gsig, mi, mf, mi2, mf2, st, st2, ext, cw,
                aux, Aw, idx, gcur, gw, gs):
    """slice_events != 'land': the output rows due inside the step (t0, t0 + h) from the step's cubic
    Hermite interpolant (y0c, k0c at t0; y1, k1e at t0 + h, the slopes in the step's mode), each
    evaluated in the step's mode with the slices in mesh at the row's angle (a copy of the mode,
    its switch energy in the row's W_switch) and mu as at the step's stages; a row at the step's end is written by advance after
    the step (after a controller sample there).  Called only when a row is due (more than 30
    arguments); returns the next row time and the row count."""
    tiny = 1e-13 * max(1.0, abs(t0 + h))
    nmax = out.shape[0]
    # a row takes mu as the step's stages did (mu_update = "step": from the contacts' nodes, whose
    # times the rows' work arrays get here), so it shows the friction the step integrated
    if ip[IP_MU_STEP] != 0:
        aux[AX_MUX] = MUX_NODES
        aux[AX_TH0] = st[ST_TH0]; aux[AX_TH1] = st[ST_TH1]; aux[AX_TH2] = st[ST_TH2]
    while t_out_next < t0 + h - tiny and n_rows < nmax:
        th = (t_out_next - t0) / h
        if th > 1.0:
            th = 1.0
        # cubic Hermite, written y0 + a1 (y1 - y0) + ... (the basis a0 = 1 - a1): a state held
        # constant over the step (the sampled controller's) is interpolated exactly
        b0 = th * (1.0 - th) * (1.0 - th) * h
        a1 = th * th * (3.0 - 2.0 * th)
        b1 = th * th * (th - 1.0) * h
        for i in range(y1.shape[0]):
            yt[i] = y0c[i] + a1 * (y1[i] - y0c[i]) + b0 * k0c[i] + b1 * k1e[i]
        tr = t0 + th * h
        _row_in_true_mode(out, cout, n_rows, tr, yt, kt, want_contacts, True, ip, rp, cs, ci, fp, ktab, tec, fpin, fgear,
                          evph, dofv, sij, skc, gtab, ginfo, gsig, mi, mf, mi2, mf2, st, st2, ext, cw, aux, Aw, idx,
                          gcur, gw, gs)
        n_rows += 1
        t_out_next += dt_out
    aux[AX_MUX] = MUX_LAW
    return t_out_next, n_rows


@njit(cache=True)
def advance(t, t_stop, h_nom, y, ip, rp, cs, ci, fp, ktab, tec, fpin, fgear, evph, dofv, sij, skc, gtab, ginfo, gsig, mi, mf, st, ext, out, cout, t_out_next, dt_out,
            want_contacts):
    """Integrate from t to t_stop (inputs ext held constant).

    Rows are written to ``out`` (and contact rows to ``cout`` if want_contacts) at t_out_next,
    t_out_next + dt_out, ...  (dt_out <= 0: no rows).  Stops early when ``out`` is full.
    Returns (t, number of rows written, next output time, status); status 0 ok, 1 buffer full,
    2 non-finite state, 3 runaway (``runaway``: a speed, displacement or the work beyond its limit).
    """
    nc = cs.shape[0]
    nstate = y.shape[0]
    iw = 1 + ip[IP_NDOF] + ip[IP_IREF]  # index of the reference speed in y
    cw, aux, Aw, idx, gcur, gw, gs = work_arrays(ip, cs, gtab, ginfo)
    rk = np.zeros((6, nstate))  # RK4 stages (_rk4); k1 = the slope at (t, y)
    k1 = rk[RK_K1]; k4 = np.zeros(nstate)
    yt = np.zeros(nstate); yn = np.zeros(nstate); k1n = np.zeros(nstate)
    G0 = np.zeros((nc, 3)); G1 = np.zeros((nc, 3)); Gt = np.zeros((nc, 3))
    act0 = np.zeros(nc, dtype=np.int64); cwo = np.zeros((nc, 4)); dvc = np.zeros(2 * ip[IP_NDOF])
    mi2 = np.zeros_like(mi); mf2 = np.zeros_like(mf); st2 = np.zeros(N_ST + N_LOGCOL)
    # steps over slice events also step over the output rows: rows from the step's interpolant
    dense = ip[IP_SLICE_EV] != 0
    mu_step = ip[IP_MU_STEP] != 0
    y0c = np.zeros(nstate); k0c = np.zeros(nstate)
    if dense and dt_out > 0.0:  # the rows' own work arrays (only _dense_rows uses them)
        cw2, aux2, Aw2, idx2, gcur2, gw2, gs2 = work_arrays(ip, cs, gtab, ginfo)
    else:  # no dense rows in this call (an FMU step without its row): not used
        cw2, aux2, Aw2, idx2, gcur2, gw2, gs2 = cw, aux, Aw, idx, gcur, gw, gs
    aux[AX_TH0] = st[ST_TH0]; aux[AX_TH1] = st[ST_TH1]; aux[AX_TH2] = st[ST_TH2]  # (mu_update = "step")
    n_rows = 0
    n_rows_max = out.shape[0]
    t_tol = rp[RP_T_TOL]
    have = False
    tiny = 1e-13 * max(1.0, abs(t_stop))
    # the sampled speed controller: steps land on its sample instants t_s0 + k Ts
    sampled = ip[IP_DRIVE] == 1 and rp[RP_TS] > 0.0
    ox = 1 + 2 * ip[IP_NDOF]
    t_samp = y[ox + X_TS0] + y[ox + X_KS] * rp[RP_TS] if sampled else BIG
    steps0 = st[ST_NSTEPS] + st[ST_NRETRY]  # work: steps and event-location iterations
    kin0 = st[ST_NKIN]
    nominal = 0.0  # nominal steps elapsed in this call (for the work limit)

    # output at the start time if due (as at a step's end: with the slices in mesh at t)
    if dt_out > 0.0 and t_out_next <= t + tiny:
        evaluate(t, y, k1, ip, rp, cs, ci, fp, ktab, tec, fpin, fgear, evph, dofv, sij, skc, gtab, ginfo, gsig, mi, mf, ext, cw, aux, Aw, idx, gcur, gw, gs)
        have = True
        if n_rows < n_rows_max:
            if dense:
                if _row_in_true_mode(out, cout, n_rows, t, y, k4, want_contacts, False, ip, rp, cs, ci, fp, ktab, tec,
                                     fpin, fgear, evph, dofv, sij, skc, gtab, ginfo, gsig, mi, mf, mi2, mf2, st, st2,
                                     ext, cw, aux, Aw, idx, gcur, gw, gs):
                    have = False  # W no longer holds the mode (mi, mf)
            else:
                write_output(out[n_rows], t, y, ip, rp, cs, ci, fp, ktab, tec, fpin, fgear, evph, dofv, sij, skc, gtab, ginfo, gsig, cw, aux, Aw, idx, gcur, gw, gs, st)
                if want_contacts:
                    write_contacts(cout[n_rows], cw, mi)
            n_rows += 1
            t_out_next += dt_out

    while t < t_stop - tiny:
        if dt_out > 0.0 and n_rows >= n_rows_max:
            return t, n_rows, t_out_next, 1
        t_prev = t
        hb = h_nom
        if ip[IP_LOAD] != 0 and rp[RP_LOAD_HK] > 0.0:
            # the load law's own damping d tau / dw = c1 + 2 c2 |w| on the load inertia: resolved
            # like a mode (its rate grows with the speed; limits.check_step refuses it up front
            # where it is known to beat the nominal step)
            wl = 0.0
            for j in range(ip[IP_NDOF]):
                wl += dofv[DV_WLD, j] * y[1 + ip[IP_NDOF] + j]
            dtl = abs(rp[RP_LOAD_C1] + 2.0 * rp[RP_LOAD_C2] * abs(wl))
            if dtl * hb > rp[RP_LOAD_HK]:
                hb = rp[RP_LOAD_HK] / dtl
        h = min(hb, t_stop - t)
        if dt_out > 0.0 and t_out_next - t < h and (not dense or n_rows_max - n_rows <= h / dt_out + 2.0):
            if dense and n_rows > 0:
                # dense rows that might not fit the buffer: return it full before the step (the
                # caller goes on with a new one), so the steps do not depend on the buffer's size
                return t, n_rows, t_out_next, 1
            # land on the row (dense rows: a buffer too small for one step's rows)
            h = max(t_out_next - t, tiny)
        if t_samp - t < h:
            h = max(t_samp - t, tiny)
        alpha = st[ST_ALPHA]
        if ip[IP_SLICE_EV] == 0:
            dk = time_to_kinematic_event(y, alpha, h, ip, rp, evph)
            if dk < h:
                h = dk
        theta_mode = y[0] + 0.5 * h * y[iw] + 0.125 * alpha * h * h
        if kinematic_mode_changes(theta_mode, ip, rp, cs, ci, mi):
            # apply_kinematic_mode, written out (calls of <= 30 arguments, see MODEL_ARRAYS)
            if not have:
                evaluate(t, y, k1, ip, rp, cs, ci, fp, ktab, tec, fpin, fgear, evph, dofv, sij, skc, gtab, ginfo, gsig, mi, mf, ext, cw, aux, Aw, idx, gcur, gw, gs)
            if mu_step:
                # the contacts staying in mesh keep the mu of this evaluation (t is the newest
                # node, weight 1), only the entering ones evaluate the law
                push_mu_history(t, 0.25 * h_nom, mi, mf, cw, st, aux)
            # the switch's energy change (W_switch): the mesh energy before it (old mode) minus after it
            # (new mode); with the correction, the total energy (the state changes too)
            corr = ip[IP_SLICE_EV] == 1
            e_before = _total_energy(y, ip, dofv, sij, skc, cw) if corr else mesh_energy(cw)
            if ip[IP_SLICE_EV] != 0:
                for c in range(nc):
                    act0[c] = mi[c, MI_ACTIVE]
                    cwo[c, 0] = cw[c, CW_F]; cwo[c, 1] = cw[c, CW_F1]; cwo[c, 2] = cw[c, CW_A]; cwo[c, 3] = cw[c, CW_B]
            switch_kinematic_mode(t, y, theta_mode, ip, rp, cs, ci, tec, fpin, fgear, gtab, ginfo, gsig, mi, mf, gcur, gw, st)
            st[ST_NKIN] += 1.0
            if corr:
                entering = False
                for c in range(nc):
                    if mf[c, MF_NEW] != 0.0:
                        entering = True
                        break
                if entering:
                    # the correction needs the entering contacts' forces at (t, y): evaluated for them alone
                    aux[AX_MUX] = MUX_NEW
                    evaluate(t, y, k1, ip, rp, cs, ci, fp, ktab, tec, fpin, fgear, evph, dofv, sij, skc, gtab, ginfo, gsig, mi, mf, ext, cw, aux, Aw, idx, gcur, gw, gs)
                if slice_impulse_correction(t, y, act0, cwo, ip, rp, cs, ci, dofv, mi, cw, gcur, dvc) > 0:
                    nd = ip[IP_NDOF]
                    iref = ip[IP_IREF]
                    dth = dvc[nd + iref]
                    y[0] += dth
                    for j in range(nd):
                        y[1 + nd + j] += dvc[j]
                        y[1 + j] += dvc[nd + j] - dofv[DV_RATIO, j] * dth
            aux[AX_MUX] = MUX_NODES if mu_step else MUX_LAW
            evaluate(t, y, k1, ip, rp, cs, ci, fp, ktab, tec, fpin, fgear, evph, dofv, sij, skc, gtab, ginfo, gsig, mi, mf, ext, cw, aux, Aw, idx, gcur, gw, gs)
            st[ST_WSWITCH] += e_before - (_total_energy(y, ip, dofv, sij, skc, cw) if corr else mesh_energy(cw))
            aux[AX_MUX] = MUX_LAW
            have = True
        if not have:
            evaluate(t, y, k1, ip, rp, cs, ci, fp, ktab, tec, fpin, fgear, evph, dofv, sij, skc, gtab, ginfo, gsig, mi, mf, ext, cw, aux, Aw, idx, gcur, gw, gs)
            have = True
        _all_events(cw, G0)
        pending = False
        for c in range(nc):
            if G0[c, 0] < 0.0 or G0[c, 2] < 0.0:
                pending = True
        if pending:
            # a mode change at the step start (slices entering/leaving change the stick forces of
            # the others) left a contact beyond its limit: switch it now, before stepping
            apply_state_events(t, y, ip, rp, cs, ci, fp, ktab, tec, fpin, fgear, evph, dofv, sij, skc, gtab, ginfo, gsig, mi, mf, ext, cw, aux, Aw, idx, gcur, gw, gs, k1, st, Gt)
            _all_events(cw, G0)
        if dense:
            for i in range(nstate):
                y0c[i] = y[i]; k0c[i] = k1[i]
        if mu_step:
            push_mu_history(t, 0.25 * h_nom, mi, mf, cw, st, aux)
        _rk4(t, y, h, rk, ip, rp, cs, ci, fp, ktab, tec, fpin, fgear, evph, dofv, sij, skc, gtab, ginfo, gsig, mi, mf, ext, cw, aux, Aw, idx, gcur, gw, gs)
        for i in range(nstate):
            yn[i] = rk[RK_OUT, i]
        evaluate(t + h, yn, k1n, ip, rp, cs, ci, fp, ktab, tec, fpin, fgear, evph, dofv, sij, skc, gtab, ginfo, gsig, mi, mf, ext, cw, aux, Aw, idx, gcur, gw, gs)
        _all_events(cw, G1)
        th, bc, bk = _earliest(G0, G1)
        if bc < 0:
            if dense and dt_out > 0.0 and t_out_next < t + h - tiny:
                t_out_next, n_rows = _dense_rows(t, h, y0c, k0c, yn, k1n, yt, k4, t_out_next, dt_out, n_rows, out, cout,
                                                 want_contacts, ip, rp, cs, ci, fp, ktab, tec, fpin, fgear, evph, dofv,
                                                 sij, skc, gtab, ginfo, gsig, mi, mf, mi2, mf2, st, st2, ext, cw2, aux2,
                                                 Aw2, idx2, gcur2, gw2, gs2)
            for i in range(nstate):
                y[i] = yn[i]; k1[i] = k1n[i]
            t += h
            _watch_directions(rp, ip, mi, mf, cw)
        else:
            # locate the earliest state event inside [0, h] (regula falsi with Illinois weighting)
            lo = 0.0
            hi = h
            glo = G0[bc, bk]
            ghi = G1[bc, bk]
            side = 0
            for it in range(40):
                if hi - lo <= t_tol:
                    break
                ht = lo + (hi - lo) * glo / (glo - ghi)
                margin = 0.02 * (hi - lo)
                if ht < lo + margin:
                    ht = lo + margin
                if ht > hi - margin:
                    ht = hi - margin
                _rk4(t, y, ht, rk, ip, rp, cs, ci, fp, ktab, tec, fpin, fgear, evph, dofv, sij, skc, gtab, ginfo, gsig, mi, mf, ext, cw, aux, Aw, idx, gcur, gw, gs)
                for i in range(nstate):
                    yt[i] = rk[RK_OUT, i]
                evaluate(t + ht, yt, k4, ip, rp, cs, ci, fp, ktab, tec, fpin, fgear, evph, dofv, sij, skc, gtab, ginfo, gsig, mi, mf, ext, cw, aux, Aw, idx, gcur, gw, gs)
                _all_events(cw, Gt)
                th2, c2, k2i = _earliest(G0, Gt)
                st[ST_NRETRY] += 1.0
                if c2 >= 0:
                    hi = ht
                    for i in range(nstate):
                        yn[i] = yt[i]
                    bc = c2; bk = k2i
                    ghi = Gt[bc, bk]
                    glo = G0[bc, bk] if lo == 0.0 else G1[bc, bk]
                    if side == -1:
                        glo *= 0.5
                    side = -1
                else:
                    lo = ht
                    for c in range(nc):
                        for kk in range(3):
                            G1[c, kk] = Gt[c, kk]
                    glo = Gt[bc, bk]
                    if side == 1:
                        ghi *= 0.5
                    side = 1
            if dense and dt_out > 0.0 and t_out_next < t + hi - tiny:
                evaluate(t + hi, yn, k1n, ip, rp, cs, ci, fp, ktab, tec, fpin, fgear, evph, dofv, sij, skc, gtab, ginfo, gsig, mi, mf, ext, cw, aux, Aw, idx, gcur, gw, gs)
                t_out_next, n_rows = _dense_rows(t, hi, y0c, k0c, yn, k1n, yt, k4, t_out_next, dt_out, n_rows, out, cout,
                                                 want_contacts, ip, rp, cs, ci, fp, ktab, tec, fpin, fgear, evph, dofv,
                                                 sij, skc, gtab, ginfo, gsig, mi, mf, mi2, mf2, st, st2, ext, cw2, aux2,
                                                 Aw2, idx2, gcur2, gw2, gs2)
            for i in range(nstate):
                y[i] = yn[i]
            t += hi
            st[ST_EV_FLANK + bk] += 1.0
            apply_state_events(t, y, ip, rp, cs, ci, fp, ktab, tec, fpin, fgear, evph, dofv, sij, skc, gtab, ginfo, gsig, mi, mf, ext, cw, aux, Aw, idx, gcur, gw, gs, k1, st, Gt)
        st[ST_NSTEPS] += 1.0
        if t >= t_samp - tiny:
            # a sample: the new torque acts from now on (k1 and W re-evaluated; a stuck contact
            # pushed beyond its limit by the torque step is switched at the next step's start)
            t_samp = drive_sample(t, y, ip, rp, dofv)
            evaluate(t, y, k1, ip, rp, cs, ci, fp, ktab, tec, fpin, fgear, evph, dofv, sij, skc, gtab, ginfo, gsig, mi, mf, ext, cw, aux, Aw, idx, gcur, gw, gs)
        st[ST_ALPHA] = k1[iw]
        for i in range(nstate):
            if not math.isfinite(y[i]):
                return t, n_rows, t_out_next, 2
        nominal += (t - t_prev) / hb
        if runaway(y, ip, rp, dofv, cw, mi, st[ST_NSTEPS] + st[ST_NRETRY] - steps0 - (st[ST_NKIN] - kin0) - n_rows,
                   nominal):
            return t, n_rows, t_out_next, 3
        if dt_out > 0.0 and t >= t_out_next - tiny:
            # W holds the evaluation at (t, y) in the current mode
            if n_rows < n_rows_max:
                if dense:
                    # steps over slice events: the step's mode was set at its middle, the row shows
                    # the slices in mesh at t
                    if _row_in_true_mode(out, cout, n_rows, t, y, k4, want_contacts, False, ip, rp, cs, ci, fp, ktab,
                                         tec, fpin, fgear, evph, dofv, sij, skc, gtab, ginfo, gsig, mi, mf, mi2, mf2,
                                         st, st2, ext, cw, aux, Aw, idx, gcur, gw, gs):
                        have = False  # W no longer holds the step's mode
                else:
                    write_output(out[n_rows], t, y, ip, rp, cs, ci, fp, ktab, tec, fpin, fgear, evph, dofv, sij, skc, gtab, ginfo, gsig, cw, aux, Aw, idx, gcur, gw, gs, st)
                    if want_contacts:
                        write_contacts(cout[n_rows], cw, mi)
                n_rows += 1
            t_out_next += dt_out
    return t, n_rows, t_out_next, 0
