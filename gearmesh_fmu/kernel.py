"""The compiled time loop (numba): equations of motion (SPEC 9), contacts (SPEC 3-5), friction
(SPEC 6), stick-slip (SPEC 7), excitation (SPEC 8) and the event-resolving RK4 integrator.

Only ints, floats and arrays enter here (no dicts or objects); ``model.py`` packs them.
The readable oracle of the same equations is ``reference.py``; both call the same constitutive
functions of ``friction.py``, ``stiffness.py``, ``excitation.py`` and ``drives.py``.

State vector y (SI):
  0 theta1, 1 q = r_b1 theta1 - r_b2 theta2 (transverse relative coordinate, kept as its own
  state so the deflection stays accurate in long runs), 2 w1, 3 w2, 4..9 x1 y1 z1 x2 y2 z2,
  10..15 their velocities, 16 integral of the speed error (PI drive),
  17 W_in, 18 W_out, 19 W_friction, 20 W_damping_mesh, 21 W_damping_bearing, 22 W_excitation.

Contact c = (half, slot j, slice k).  Slot j holds one tooth pair at a time: with the helix's
mesh phase tau_h = r_b1 theta1 / p_bt + tau0 + stagger_h and u = tau_h + j, the pair number is
m P - j (m = floor(u/P)), its phase since entering the slot u_mod = u - m P and its transverse
position s = u_mod p_bt - w_k tan(beta_b); it is in mesh for 0 <= s <= g_alpha.

Integrator (documented in docs/physics.md): classical RK4 with the discrete mode frozen within a
step.  Tooth/slice entry and exit depend on theta1 only: the step is shortened to land on them
(quadratic prediction of theta1).  State events -- flank contact/separation (backlash), the zero
of the sliding speed (friction reversal, stick onset) and stick release -- are located inside the
step by regula falsi on the step length to ``t_tol``.  Accuracy control: the nominal step is
2 pi / (omega_max * steps_per_period) (omega_max: highest linearised mode), capped at h_max.
"""
from __future__ import annotations

import math

import numpy as np

from ._jit import njit
from .drives import load_torque, pi_drive, ramp
from .excitation import te_value
from .friction import (FAST, FP_B, FP_E_2PI, FP_LG_NU0, FP_MU_CAP, FP_VE_FLOOR, FP_XU_CONST, contact_mu,
                       xu_mu_scalar)
from .stiffness import fourier_k, table_k

# ---- state layout
NY = 23
Y_TH1, Y_Q, Y_W1, Y_W2 = 0, 1, 2, 3
Y_X1, Y_Y1, Y_Z1, Y_X2, Y_Y2, Y_Z2 = 4, 5, 6, 7, 8, 9
Y_VX1 = 10
Y_INT, Y_WIN, Y_WOUT, Y_WFR, Y_WDM, Y_WDB, Y_WEX = 16, 17, 18, 19, 20, 21, 22

# ---- integer parameters ip[]
IP_NHALF, IP_P, IP_N, IP_LAW, IP_STIFF, IP_TE, IP_STICK, IP_DRIVE, IP_LOAD, IP_FREEZE, IP_TEGRID = range(11)
N_IP = 11

# ---- real parameters rp[]
RP_NAMES = (
    "r_b1", "r_b2", "p_bt", "g_alpha", "T1A", "T1T2", "cb", "sb", "tau0",
    "m1", "m2", "J1", "J2", "kx1", "ky1", "kz1", "kx2", "ky2", "kz2",
    "cx1", "cy1", "cz1", "cx2", "cy2", "cz2",
    "k_u", "dl", "c_per_k", "B2", "k_fourier", "mu_s", "kappa",
    "T_drive", "T_drive_start", "w_start", "w_end", "t0", "t1", "kp", "ki", "tau_max", "w_base",
    "load_tau0", "load_c1", "load_c2", "load_ramp", "k_scale", "pe_s0", "pe_ds", "t_tol", "v_tol",
    # runaway limits (limits.set_runaway_limits; 0 = off): |w1|, |w2|, mesh deflection and bearing
    # displacements, work per nominal step
    "w1_lim", "w2_lim", "d_lim", "work_lim",
)
# index constants of rp[], one per name above (written out so that readers and linters see them)
(RP_R_B1, RP_R_B2, RP_P_BT, RP_G_ALPHA, RP_T1A, RP_T1T2, RP_CB, RP_SB, RP_TAU0, RP_M1, RP_M2,
 RP_J1, RP_J2, RP_KX1, RP_KY1, RP_KZ1, RP_KX2, RP_KY2, RP_KZ2, RP_CX1, RP_CY1, RP_CZ1, RP_CX2,
 RP_CY2, RP_CZ2, RP_K_U, RP_DL, RP_C_PER_K, RP_B2, RP_K_FOURIER, RP_MU_S, RP_KAPPA, RP_T_DRIVE,
 RP_T_DRIVE_START, RP_W_START, RP_W_END, RP_T0, RP_T1, RP_KP, RP_KI, RP_TAU_MAX, RP_W_BASE,
 RP_LOAD_TAU0, RP_LOAD_C1, RP_LOAD_C2, RP_LOAD_RAMP, RP_K_SCALE, RP_PE_S0, RP_PE_DS, RP_T_TOL,
 RP_V_TOL, RP_W1_LIM, RP_W2_LIM, RP_D_LIM, RP_WORK_LIM) = range(55)
N_RP = len(RP_NAMES)
assert N_RP == RP_WORK_LIM + 1

# ---- per-contact static columns (cs[]) and mode columns
CS_WSHIFT, CS_H, CS_STAG = 0, 1, 2
CI_HALF, CI_SLOT, CI_SLICE = 0, 1, 2
MI_ACTIVE, MI_FLANK, MI_STUCK = 0, 1, 2
MF_SDIR, MF_T0 = 0, 1

# ---- per-contact work columns
(CW_F, CW_F1, CW_MU, CW_VS, CW_DEL, CW_DDEL, CW_K, CW_RHO1, CW_RHO2, CW_LAM, CW_S, CW_FE,
 CW_G, CW_PAIR, CW_G0, CW_G1, CW_G2) = range(17)
N_CW = 17

# ---- aggregated quantities aux[]
(AX_S, AX_SF, AX_M1, AX_M2, AX_SZ, AX_PF, AX_PDM, AX_PEX, AX_MUM, AX_LAMM, AX_NC, AX_NST,
 AX_TD, AX_TL, AX_EMESH, AX_PLOSS) = range(16)
N_AX = 16

# ---- statistics st[]
(ST_EVENTS, ST_STICKTIME, ST_STICKENDS, ST_WSWITCH, ST_NSTEPS, ST_NSTATE, ST_NKIN, ST_NRETRY,
 ST_ALPHA, ST_EV_FLANK, ST_EV_REV, ST_EV_REL, ST_NLOG) = range(13)
N_ST = 13
# st[N_ST:] is an optional ring log of stick transitions, rows of N_LOGCOL values:
# t, contact, kind (1 onset, 2 release, 3 onset refused at once, 4 left the mesh/unloaded while
# stuck), |f| / (mu_s |F|) at that moment, s (position on the path of contact)
N_LOGCOL = 5
LOG_ONSET, LOG_RELEASE, LOG_REFUSED, LOG_LEFT = 1, 2, 3, 4

# ---- output columns (library outputs; docs/outputs.md)
OUT_NAMES = (
    "t", "phi_pinion", "phi_gear", "w_pinion", "w_gear", "x_pinion", "y_pinion", "z_pinion",
    "x_gear", "y_gear", "z_gear", "dte", "F_mesh", "F_friction", "M_friction_pinion",
    "M_friction_gear", "mu_mean", "lambda_mean", "n_contacts", "n_stuck", "stick_events",
    "P_loss", "tau_drive", "tau_load", "W_in", "W_out", "W_friction", "W_damping", "W_switch",
    "W_excitation", "E_kinetic", "E_elastic", "F_axial_net",
)
N_OUT = len(OUT_NAMES)


@njit(cache=True, inline="always")
def _floor_div(u, P):
    m = math.floor(u / P)
    return m, u - m * P


@njit(cache=True, inline="always")
def contact_s(theta1, rp, ip, cs, ci, c):
    """Transverse position s of contact c, its slot phase u_mod and pair number."""
    P = ip[IP_P]
    tau = rp[RP_R_B1] * theta1 / rp[RP_P_BT] + rp[RP_TAU0] + cs[c, CS_STAG]
    u = tau + ci[c, CI_SLOT]
    m, umod = _floor_div(u, P)
    s = umod * rp[RP_P_BT] - cs[c, CS_WSHIFT]
    return s, umod, int(m) * P - ci[c, CI_SLOT], tau


BIG = 1e300


@njit(cache=True, fastmath=FAST)
def evaluate(t, y, dy, rp, ip, cs, ci, fp, kco, pet, tec, fpin, fgear, mi, mf, cw, aux, ext, Aw, bw, idx):
    """Right-hand side dy = f(t, y) with the discrete mode (mi, mf) frozen; fills cw and aux."""
    nc = cs.shape[0]
    th1 = y[Y_TH1]
    w1 = y[Y_W1]
    w2 = y[Y_W2]
    x1 = y[Y_X1]; y1 = y[Y_Y1]; z1 = y[Y_Z1]
    x2 = y[Y_X2]; y2 = y[Y_Y2]; z2 = y[Y_Z2]
    vx1 = y[Y_VX1]; vy1 = y[Y_VX1 + 1]; vz1 = y[Y_VX1 + 2]
    vx2 = y[Y_VX1 + 3]; vy2 = y[Y_VX1 + 4]; vz2 = y[Y_VX1 + 5]
    rb1 = rp[RP_R_B1]; rb2 = rp[RP_R_B2]; pbt = rp[RP_P_BT]
    cb = rp[RP_CB]; sb = rp[RP_SB]
    qd = rb1 * w1 - rb2 * w2

    # drive and load torques (SPEC 9 sign convention: T_load opposes the gear's rotation)
    dint = 0.0
    mode = ip[IP_DRIVE]
    if mode == 0:
        Td = ext[0]
    elif mode == 1:
        Td, dint = pi_drive(t, w1, y[Y_INT], rp[RP_W_START], rp[RP_W_END], rp[RP_T0], rp[RP_T1],
                            rp[RP_KP], rp[RP_KI], rp[RP_TAU_MAX], rp[RP_W_BASE])
    else:
        Td = ramp(t, rp[RP_T0], rp[RP_T1], rp[RP_T_DRIVE_START], rp[RP_T_DRIVE])
    if ip[IP_LOAD] == 0:
        Tl = ext[1]
    else:
        Tl = load_torque(t, w2, rp[RP_LOAD_TAU0], rp[RP_LOAD_C1], rp[RP_LOAD_C2], rp[RP_LOAD_RAMP])

    base = (y[Y_Q] + y1 - y2) * cb
    based = (qd + vy1 - vy2) * cb
    law = ip[IP_LAW]
    stiff = ip[IP_STIFF]
    B2 = rp[RP_B2]
    dl = rp[RP_DL]
    cpk = rp[RP_C_PER_K]
    ksc = rp[RP_K_SCALE]

    # fourier model: total stiffness shared over the active contact-line length
    n_act = 0
    if stiff == 2:
        for c in range(nc):
            if mi[c, MI_ACTIVE] != 0:
                n_act += 1
    S = 0.0; SF = 0.0; M1 = 0.0; M2 = 0.0; SZ = 0.0
    Pdm = 0.0; Pex = 0.0; sum_absf = 0.0; sum_absF = 0.0; sum_lamF = 0.0; Emesh = 0.0
    ncont = 0
    nst = 0  # stuck contacts: idx[0:nst]
    npend = 0  # slip contacts whose reversal needs the stick-plausibility check: idx[nc-1-j]
    Pf = 0.0
    Ploss = 0.0
    freeze = ip[IP_FREEZE]
    watch = freeze != 0 or ip[IP_STICK] != 0
    vtol = rp[RP_V_TOL]
    # per-evaluation constants (scalars, so that the per-contact code below touches no extra arrays)
    tau_base = rb1 * th1 / pbt + rp[RP_TAU0]
    Pslots = ip[IP_P]
    te = ip[IP_TE]
    tegrid = float(ip[IP_TEGRID])
    T1A = rp[RP_T1A]; T1T2 = rp[RP_T1T2]
    xv0 = fp[FP_VE_FLOOR]; xe = fp[FP_E_2PI]; xl = fp[FP_LG_NU0]; xc = fp[FP_XU_CONST]
    xb2 = fp[FP_B + 1]; xb3 = fp[FP_B + 2]; xb4 = fp[FP_B + 3]; xb5 = fp[FP_B + 4]; xb6 = fp[FP_B + 5]
    xb8 = fp[FP_B + 7]; xcap = fp[FP_MU_CAP]
    # sine/fourier TE is the same for every contact of a helix: evaluate it once per half
    e_h0 = 0.0; de_h0 = 0.0; e_h1 = 0.0; de_h1 = 0.0
    if te == 1 or te == 2:
        e_h0, de_h0 = te_value(te, tau_base, 0, 0.0, 0, 0, tec, fpin, fgear, tegrid)
        if ip[IP_NHALF] > 1:
            stag_h1 = cs[nc - 1, CS_STAG]  # the last contacts belong to the second half
            e_h1, de_h1 = te_value(te, tau_base + stag_h1, 0, 0.0, 1, 0, tec, fpin, fgear, tegrid)
    for c in range(nc):
        if mi[c, MI_ACTIVE] == 0:
            if cw[c, CW_F] != 0.0 or cw[c, CW_F1] != 0.0 or cw[c, CW_K] != 0.0:
                for col in range(N_CW):
                    cw[c, col] = 0.0
            cw[c, CW_G0] = BIG; cw[c, CW_G1] = BIG; cw[c, CW_G2] = BIG
            continue
        # contact position (same arithmetic as contact_s)
        tau = tau_base + cs[c, CS_STAG]
        u = tau + ci[c, CI_SLOT]
        mflo = math.floor(u / Pslots)
        umod = u - mflo * Pslots
        s = umod * pbt - cs[c, CS_WSHIFT]
        pair = int(mflo) * Pslots - ci[c, CI_SLOT]
        rho1 = T1A + s
        rho2 = T1T2 - rho1
        if te == 3:
            e, de = te_value(te, tau, pair, umod, ci[c, CI_HALF], ci[c, CI_SLICE], tec, fpin, fgear, tegrid)
        elif ci[c, CI_HALF] == 0:
            e = e_h0; de = de_h0
        else:
            e = e_h1; de = de_h1
        ed = de * rb1 * w1 / pbt
        h = cs[c, CS_H]
        dlt = base + h * (z1 - z2) * sb - e
        ddlt = based + h * (vz1 - vz2) * sb - ed
        # stiffness of this contact and its rate (for the excitation-work bookkeeping)
        if stiff == 0:
            k = rp[RP_K_U] * dl * ksc
            kd = 0.0
        elif stiff == 1:
            kk, slope = table_k(s, rp[RP_PE_S0], rp[RP_PE_DS], pet)
            k = kk * dl * ksc
            kd = slope * rb1 * w1 * dl * ksc
        else:
            kt, dkt = fourier_k(tau, rp[RP_K_FOURIER], kco)
            share = ksc / n_act
            k = kt * share
            kd = dkt * rb1 * w1 / pbt * share
        cdmp = cpk * k
        fl = mi[c, MI_FLANK]
        if fl > 0:
            g = dlt
            F = k * g + cdmp * ddlt
            if F < 0.0:
                F = 0.0
        elif fl < 0:
            g = dlt + B2
            F = k * g + cdmp * ddlt
            if F > 0.0:
                F = 0.0
        else:
            g = 0.0
            F = 0.0
        Fe = k * g
        Pdm += (F - Fe) * ddlt
        Pex += F * ed - 0.5 * kd * g * g
        Emesh += 0.5 * k * g * g
        # kinematics (SPEC 4)
        u1 = w1 * rho1 + vx1
        u2 = w2 * rho2 + vx2
        vs = u1 - u2
        ve = 0.5 * (u1 + u2)
        r1n = rho1 / cb
        r2n = rho2 / cb
        R = r1n * r2n / (r1n + r2n) if (r1n > 0.0 and r2n > 0.0) else 0.0
        aF = abs(F)
        if law == 2:  # xu: scalar call on the hot path (same function as contact_mu uses)
            mu = xu_mu_scalar(aF / dl, R, vs, ve, xv0, xe, xl, xc, xb2, xb3, xb4, xb5, xb6, xb8, xcap)
            lam = 0.0
        else:
            mu, lam = contact_mu(law, aF / dl, R, vs, ve, fp)
        # Event functions of this contact in its current mode (G < 0 = event).  G0: flank change
        # (backlash contact / separation); G1: reversal of the sliding speed against the stored
        # direction (slip contacts; with a continuous law such as xu only armed when a stick onset
        # is plausible, checked after the accelerations are known); G2: stick release
        # mu_s |F| - |f| (stuck contacts, after the stick solve).
        if fl > 0:
            cw[c, CW_G0] = dlt
        elif fl < 0:
            cw[c, CW_G0] = -(dlt + B2)
        else:
            cw[c, CW_G0] = min(-dlt, dlt + B2)
        cw[c, CW_G1] = BIG
        cw[c, CW_G2] = BIG
        if mi[c, MI_STUCK] != 0:
            idx[nst] = c
            nst += 1
            f1 = 0.0  # solved below
        else:
            if freeze != 0:
                d = mf[c, MF_SDIR]
            else:
                d = 1.0 if vs > 0.0 else (-1.0 if vs < 0.0 else 0.0)
            f1 = -d * mu * aF
            pw = f1 * vs
            Pf -= pw
            Ploss += abs(pw)
            sum_absf += abs(f1)
            if watch:
                gv = vs * mf[c, MF_SDIR] + vtol
                cw[c, CW_G1] = gv
                if gv < 0.0 and freeze == 0:
                    idx[nc - 1 - npend] = c
                    npend += 1
        cw[c, CW_F] = F; cw[c, CW_F1] = f1; cw[c, CW_MU] = mu; cw[c, CW_VS] = vs
        cw[c, CW_DEL] = dlt; cw[c, CW_DDEL] = ddlt; cw[c, CW_K] = k
        cw[c, CW_RHO1] = rho1; cw[c, CW_RHO2] = rho2; cw[c, CW_LAM] = lam; cw[c, CW_S] = s
        cw[c, CW_FE] = Fe; cw[c, CW_PAIR] = pair
        S += F
        SZ += h * F
        SF += f1
        M1 += rho1 * f1
        M2 -= rho2 * f1
        if F != 0.0:
            ncont += 1
        sum_absF += aF
        sum_lamF += lam * aF

    J1 = rp[RP_J1]; J2 = rp[RP_J2]; m1 = rp[RP_M1]; m2 = rp[RP_M2]
    wd1 = (Td - rb1 * S * cb + M1) / J1
    wd2 = (-Tl + rb2 * S * cb + M2) / J2
    ax1 = (SF - rp[RP_CX1] * vx1 - rp[RP_KX1] * x1) / m1
    ax2 = (-SF - rp[RP_CX2] * vx2 - rp[RP_KX2] * x2) / m2

    if nst > 0:
        # stick forces of the stuck set: A f = -kappa v_s - b0 (SPEC 7)
        roll = rb1 * w1 * (w1 + w2)
        for a in range(nst):
            ca = idx[a]
            r1a = cw[ca, CW_RHO1]; r2a = cw[ca, CW_RHO2]
            bw[a] = -rp[RP_KAPPA] * cw[ca, CW_VS] - (r1a * wd1 - r2a * wd2 + ax1 - ax2 + roll)
        _stick_forces(cw, idx, bw, nst, J1, J2, m1, m2)
        for a in range(nst):
            ca = idx[a]
            f = bw[a]
            cw[ca, CW_F1] = f
            SF += f
            M1 += cw[ca, CW_RHO1] * f
            M2 -= cw[ca, CW_RHO2] * f
            wd1 += cw[ca, CW_RHO1] * f / J1
            wd2 -= cw[ca, CW_RHO2] * f / J2
            ax1 += f / m1
            ax2 -= f / m2
            pw = f * cw[ca, CW_VS]
            Pf -= pw
            Ploss += abs(pw)
            sum_absf += abs(f)
            cw[ca, CW_G2] = rp[RP_MU_S] * abs(cw[ca, CW_F]) - abs(f)

    dy[Y_TH1] = w1
    dy[Y_Q] = qd
    dy[Y_W1] = wd1
    dy[Y_W2] = wd2
    for i in range(6):
        dy[Y_X1 + i] = y[Y_VX1 + i]
    dy[Y_VX1] = ax1
    dy[Y_VX1 + 1] = (-S * cb - rp[RP_CY1] * vy1 - rp[RP_KY1] * y1) / m1
    dy[Y_VX1 + 2] = (-SZ * sb - rp[RP_CZ1] * vz1 - rp[RP_KZ1] * z1) / m1
    dy[Y_VX1 + 3] = ax2
    dy[Y_VX1 + 4] = (S * cb - rp[RP_CY2] * vy2 - rp[RP_KY2] * y2) / m2
    dy[Y_VX1 + 5] = (SZ * sb - rp[RP_CZ2] * vz2 - rp[RP_KZ2] * z2) / m2
    dy[Y_INT] = dint
    dy[Y_WIN] = Td * w1
    dy[Y_WOUT] = Tl * w2
    dy[Y_WFR] = Pf
    dy[Y_WDM] = Pdm
    dy[Y_WDB] = (rp[RP_CX1] * vx1 * vx1 + rp[RP_CY1] * vy1 * vy1 + rp[RP_CZ1] * vz1 * vz1
                 + rp[RP_CX2] * vx2 * vx2 + rp[RP_CY2] * vy2 * vy2 + rp[RP_CZ2] * vz2 * vz2)
    dy[Y_WEX] = Pex

    # continuous friction law: a reversal matters only if the contact could stick -- the
    # single-contact stick force needed at this state must be below 1.5 mu_s |F|
    for j in range(npend):
        c = idx[nc - 1 - j]
        r1 = cw[c, CW_RHO1]; r2 = cw[c, CW_RHO2]
        dvs = (r1 * wd1 - r2 * wd2 + ax1 - ax2 + rb1 * w1 * (w1 + w2))
        A = r1 * r1 / J1 + r2 * r2 / J2 + 1.0 / m1 + 1.0 / m2
        if abs(dvs / A) > 1.5 * rp[RP_MU_S] * abs(cw[c, CW_F]):
            cw[c, CW_G1] = BIG

    aux[AX_S] = S; aux[AX_SF] = SF; aux[AX_M1] = M1; aux[AX_M2] = M2; aux[AX_SZ] = SZ
    aux[AX_PF] = Pf; aux[AX_PDM] = Pdm; aux[AX_PEX] = Pex
    aux[AX_MUM] = sum_absf / sum_absF if sum_absF > 0.0 else 0.0
    aux[AX_LAMM] = sum_lamF / sum_absF if sum_absF > 0.0 else 0.0
    aux[AX_NC] = ncont; aux[AX_NST] = nst; aux[AX_TD] = Td; aux[AX_TL] = Tl
    aux[AX_EMESH] = Emesh; aux[AX_PLOSS] = Ploss


@njit(cache=True)
def _stick_forces(cw, idx, b, n, J1, J2, m1, m2):
    """Stick forces of the stuck set idx[:n]: the minimum-norm solution of A f = b (SPEC 7), in b.

    A_ab = 1/m1 + 1/m2 + rho1_a rho1_b / J1 + rho2_a rho2_b / J2 is only positive *semi*-definite:
    with rho2 = T1T2 - rho1 every row is affine in rho1, so A = G Mc G^T with G = [1, e]
    (e_a = rho1_a - mean rho1) and rank A <= 2.  Three stuck contacts at distinct positions, or
    two at the same position (the twin slices of a herringbone's halves), already make A singular
    (Gaussian elimination then gave inf/NaN forces, e.g. at a start from rest with every contact
    stuck).  Physically the bodies only feel the resultant force and moment of the stuck set, which
    are determined; their split among the contacts is not (rigid contacts).  b is affine in rho1
    too (sliding speeds and the common body accelerations), so A f = b is consistent and the
    minimum-norm solution f = A^+ b = G N^-1 Mc^-1 N^-1 G^T b (N = G^T G = diag(n, sum e^2)) keeps
    every stuck contact stuck with the least sum f^2 -- for two distinct contacts it is the unique
    solution.  A stuck set whose positions spread by less than 1e-9 of the lever arms counts as
    one position (rank 1: f_a = sum b / (n^2 Mc00)).  O(n); A itself is not formed.
    """
    r1m = 0.0
    r2m = 0.0
    for a in range(n):
        r1m += cw[idx[a], CW_RHO1]
        r2m += cw[idx[a], CW_RHO2]
    r1m /= n
    r2m /= n
    g0 = 0.0
    g1 = 0.0
    ee = 0.0
    for a in range(n):
        e = cw[idx[a], CW_RHO1] - r1m
        g0 += b[a]
        g1 += e * b[a]
        ee += e * e
    k = 1.0 / m1 + 1.0 / m2
    c00 = k + r1m * r1m / J1 + r2m * r2m / J2  # inverse effective mass at the mean position
    scale = 1e-9 * max(abs(r1m), abs(r2m))
    if ee <= n * scale * scale:
        f0 = g0 / (n * n * c00)
        for a in range(n):
            b[a] = f0
        return
    c01 = r1m / J1 - r2m / J2
    c11 = 1.0 / J1 + 1.0 / J2
    # least-squares affine fit of b over e, then the resultants (sum f, sum e f) from Mc s = fit
    q0 = g0 / n
    q1 = g1 / ee
    det = c00 * c11 - c01 * c01
    s0 = (c11 * q0 - c01 * q1) / det
    s1 = (c00 * q1 - c01 * q0) / det
    d0 = s0 / n
    d1 = s1 / ee
    for a in range(n):
        b[a] = d0 + d1 * (cw[idx[a], CW_RHO1] - r1m)


@njit(cache=True)
def _sign(x):
    return 1.0 if x > 0.0 else (-1.0 if x < 0.0 else 0.0)


@njit(cache=True)
def time_to_kinematic_event(y, alpha, hmax, rp, evph, stag):
    """Time until the next slice entry/exit (a function of theta1 only), or BIG if beyond hmax.

    theta1(t + dt) is predicted as theta1 + w1 dt + alpha dt^2 / 2; events closer than 1e-7 base
    pitch count as passed (the landing error of the prediction is far below that).
    """
    w = y[Y_W1]
    rb1 = rp[RP_R_B1]; pbt = rp[RP_P_BT]
    dtau_max = rb1 * (w * hmax + 0.5 * alpha * hmax * hmax) / pbt
    if dtau_max == 0.0:
        return BIG
    tol = 1e-7
    best = BIG
    for hf in range(evph.shape[0]):
        tau = rb1 * y[Y_TH1] / pbt + rp[RP_TAU0] + stag[hf]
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


@njit(cache=True)
def apply_kinematic_mode(t, y, theta_mode, rp, ip, cs, ci, fp, kco, pet, tec, fpin, fgear, mi, mf, cw,
                         aux, ext, Aw, bw, idx, dy, st, have_eval):
    """Set the in-mesh flags for the coming step (evaluated at theta_mode, inside the step) and
    account for the elastic energy that entering/leaving slices bring or take (W_switch).
    Returns True if the mode changed (cw/aux/dy then hold an evaluation in the new mode)."""
    nc = cs.shape[0]
    changed = False
    tau_base = rp[RP_R_B1] * theta_mode / rp[RP_P_BT] + rp[RP_TAU0]
    Pslots = ip[IP_P]
    pbt = rp[RP_P_BT]
    ga = rp[RP_G_ALPHA]
    for c in range(nc):
        # same arithmetic as contact_s, written out (a call per contact costs more than the check)
        u = tau_base + cs[c, CS_STAG] + ci[c, CI_SLOT]
        s = (u - math.floor(u / Pslots) * Pslots) * pbt - cs[c, CS_WSHIFT]
        act = 1 if (s >= 0.0 and s <= ga) else 0
        if act != mi[c, MI_ACTIVE]:
            changed = True
            break
    if not changed:
        return False
    if not have_eval:
        evaluate(t, y, dy, rp, ip, cs, ci, fp, kco, pet, tec, fpin, fgear, mi, mf, cw, aux, ext, Aw, bw, idx)
    e_before = aux[AX_EMESH]
    nnew = 0
    for c in range(nc):
        s, umod, pair, tau = contact_s(theta_mode, rp, ip, cs, ci, c)
        act = 1 if (s >= 0.0 and s <= rp[RP_G_ALPHA]) else 0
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
        cb = rp[RP_CB]; sb = rp[RP_SB]
        base = (y[Y_Q] + y[Y_Y1] - y[Y_Y2]) * cb
        for c in range(nc):
            if mi[c, MI_FLANK] == 2:
                s, umod, pair, tau = contact_s(y[Y_TH1], rp, ip, cs, ci, c)
                e, de = te_value(ip[IP_TE], tau, pair, umod, ci[c, CI_HALF], ci[c, CI_SLICE], tec, fpin,
                                 fgear, float(ip[IP_TEGRID]))
                d = base + cs[c, CS_H] * (y[Y_Z1] - y[Y_Z2]) * sb - e
                if d > 0.0:
                    mi[c, MI_FLANK] = 1
                elif d < -B2 or (B2 == 0.0 and d < 0.0):
                    mi[c, MI_FLANK] = -1
                else:
                    mi[c, MI_FLANK] = 0 if B2 > 0.0 else 1
                rho1 = rp[RP_T1A] + s
                v = y[Y_W1] * rho1 + y[Y_VX1] - y[Y_W2] * (rp[RP_T1T2] - rho1) - y[Y_VX1 + 3]
                mf[c, MF_SDIR] = 1.0 if v >= 0.0 else -1.0
    evaluate(t, y, dy, rp, ip, cs, ci, fp, kco, pet, tec, fpin, fgear, mi, mf, cw, aux, ext, Aw, bw, idx)
    st[ST_WSWITCH] += e_before - aux[AX_EMESH]
    st[ST_NKIN] += 1.0
    return True


@njit(cache=True)
def _rk4(t, y, h, k1, yn, k2, k3, k4, yt, rp, ip, cs, ci, fp, kco, pet, tec, fpin, fgear, mi, mf, cw,
         aux, ext, Aw, bw, idx):
    n = y.shape[0]
    for i in range(n):
        yt[i] = y[i] + 0.5 * h * k1[i]
    evaluate(t + 0.5 * h, yt, k2, rp, ip, cs, ci, fp, kco, pet, tec, fpin, fgear, mi, mf, cw, aux, ext, Aw, bw, idx)
    for i in range(n):
        yt[i] = y[i] + 0.5 * h * k2[i]
    evaluate(t + 0.5 * h, yt, k3, rp, ip, cs, ci, fp, kco, pet, tec, fpin, fgear, mi, mf, cw, aux, ext, Aw, bw, idx)
    for i in range(n):
        yt[i] = y[i] + h * k3[i]
    evaluate(t + h, yt, k4, rp, ip, cs, ci, fp, kco, pet, tec, fpin, fgear, mi, mf, cw, aux, ext, Aw, bw, idx)
    for i in range(n):
        yn[i] = y[i] + h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i])


@njit(cache=True)
def _all_events(rp, ip, mi, mf, cw, dy, G):
    """Copy the event values of the last evaluation (computed in evaluate) into G."""
    for c in range(G.shape[0]):
        G[c, 0] = cw[c, CW_G0]; G[c, 1] = cw[c, CW_G1]; G[c, 2] = cw[c, CW_G2]


@njit(cache=True)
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


@njit(cache=True)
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
def _stick_trial_ok(rp, ip, mi, cw):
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
def settle_stuck(t, y, rp, ip, cs, ci, fp, kco, pet, tec, fpin, fgear, mi, mf, cw, aux, ext, Aw, bw, idx, dy, st):
    """Active-set loop of SPEC 7: release the worst offender (|f| >= mu_s |F|, or F = 0) and
    re-solve until every stuck contact is within its static limit.  A contact whose stick onset
    (at this very time) is refused keeps sliding in its new direction and is not counted."""
    nc = cs.shape[0]
    for it in range(nc + 1):
        evaluate(t, y, dy, rp, ip, cs, ci, fp, kco, pet, tec, fpin, fgear, mi, mf, cw, aux, ext, Aw, bw, idx)
        w = _stick_trial_ok(rp, ip, mi, cw)
        if w < 0:
            break
        f = cw[w, CW_F1]
        if mf[w, MF_T0] == t and mi[w, MI_STUCK] != 0:
            # stick onset refused at once: undo the count, keep sliding in the new direction
            mi[w, MI_STUCK] = 0
            st[ST_EVENTS] -= 1.0
            _log(st, t, w, LOG_REFUSED, _ratio(rp, cw, w), cw[w, CW_S])
        else:
            _stick_end(w, t, mi, st, mf, LOG_RELEASE, _ratio(rp, cw, w), cw[w, CW_S])
            mf[w, MF_SDIR] = -1.0 if f > 0.0 else 1.0


@njit(cache=True)
def initial_stick(t, y, rp, ip, cs, ci, fp, kco, pet, tec, fpin, fgear, mi, mf, cw, aux, ext, Aw, bw, idx, dy, st):
    """At the start of a run: contacts loaded with |v_s| <= v_tol (e.g. a start from rest) are
    tested for stick at once (they have no zero crossing to detect)."""
    if ip[IP_STICK] == 0:
        return
    evaluate(t, y, dy, rp, ip, cs, ci, fp, kco, pet, tec, fpin, fgear, mi, mf, cw, aux, ext, Aw, bw, idx)
    for c in range(cs.shape[0]):
        if mi[c, MI_ACTIVE] != 0 and mi[c, MI_STUCK] == 0 and cw[c, CW_F] != 0.0 \
                and abs(cw[c, CW_VS]) <= rp[RP_V_TOL]:
            mi[c, MI_STUCK] = 1
            mf[c, MF_T0] = t
            st[ST_EVENTS] += 1.0
    settle_stuck(t, y, rp, ip, cs, ci, fp, kco, pet, tec, fpin, fgear, mi, mf, cw, aux, ext, Aw, bw, idx, dy, st)
    _log_onsets(t, rp, mi, mf, cw, st)


@njit(cache=True)
def _log_onsets(t, rp, mi, mf, cw, st):
    for c in range(mi.shape[0]):
        if mi[c, MI_STUCK] != 0 and mf[c, MF_T0] == t:
            _log(st, t, c, LOG_ONSET, _ratio(rp, cw, c), cw[c, CW_S])


@njit(cache=True)
def apply_state_events(t, y, rp, ip, cs, ci, fp, kco, pet, tec, fpin, fgear, mi, mf, cw, aux, ext,
                       Aw, bw, idx, dy, st, G):
    """Switch every contact whose event function is negative at (t, y), then settle the stuck set
    (a small active-set loop).  Leaves an evaluation of the new mode in cw/aux/dy."""
    nc = cs.shape[0]
    B2 = rp[RP_B2]
    for rounds in range(8):
        evaluate(t, y, dy, rp, ip, cs, ci, fp, kco, pet, tec, fpin, fgear, mi, mf, cw, aux, ext, Aw, bw, idx)
        _all_events(rp, ip, mi, mf, cw, dy, G)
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
                mf[c, MF_SDIR] = -1.0 if f > 0.0 else 1.0
            elif G[c, 1] < 0.0:  # sliding speed reversed
                any_ev = True
                if ip[IP_STICK] != 0 and cw[c, CW_F] != 0.0 and rp[RP_MU_S] > 0.0:
                    mi[c, MI_STUCK] = 1  # tentatively stuck; checked below
                    mf[c, MF_T0] = t
                    mf[c, MF_SDIR] = -mf[c, MF_SDIR]
                    st[ST_EVENTS] += 1.0
                else:
                    mf[c, MF_SDIR] = -mf[c, MF_SDIR]
        settle_stuck(t, y, rp, ip, cs, ci, fp, kco, pet, tec, fpin, fgear, mi, mf, cw, aux, ext, Aw, bw, idx, dy, st)
        if not any_ev:
            break
        st[ST_NSTATE] += 1.0
    _log_onsets(t, rp, mi, mf, cw, st)


@njit(cache=True)
def write_output(row, t, y, rp, aux, st):
    rb1 = rp[RP_R_B1]; rb2 = rp[RP_R_B2]
    row[0] = t
    row[1] = y[Y_TH1]
    row[2] = (rb1 * y[Y_TH1] - y[Y_Q]) / rb2
    row[3] = y[Y_W1]
    row[4] = y[Y_W2]
    for i in range(6):
        row[5 + i] = y[Y_X1 + i]
    row[11] = y[Y_Q]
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
    row[24] = y[Y_WIN]
    row[25] = y[Y_WOUT]
    row[26] = y[Y_WFR]
    row[27] = y[Y_WDM] + y[Y_WDB]
    row[28] = st[ST_WSWITCH]
    row[29] = y[Y_WEX]
    m1 = rp[RP_M1]; m2 = rp[RP_M2]
    ek = 0.5 * (rp[RP_J1] * y[Y_W1] ** 2 + rp[RP_J2] * y[Y_W2] ** 2)
    for i in range(3):
        ek += 0.5 * (m1 * y[Y_VX1 + i] ** 2 + m2 * y[Y_VX1 + 3 + i] ** 2)
    row[30] = ek
    eb = 0.5 * (rp[RP_KX1] * y[Y_X1] ** 2 + rp[RP_KY1] * y[Y_Y1] ** 2 + rp[RP_KZ1] * y[Y_Z1] ** 2
                + rp[RP_KX2] * y[Y_X2] ** 2 + rp[RP_KY2] * y[Y_Y2] ** 2 + rp[RP_KZ2] * y[Y_Z2] ** 2)
    row[31] = eb + aux[AX_EMESH]
    row[32] = aux[AX_SZ] * rp[RP_SB]


@njit(cache=True)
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


@njit(cache=True)
def runaway(y, rp, work, elapsed, h_nom):
    """Runaway check, once per step of ``advance`` (limits in rp, 0 = off; limits.py): 1 a speed
    (|w1| or |w2|), 2 a displacement (the mesh's normal deflection, either helix, without the
    excitation, or a bearing displacement), 3 the work of the call (steps that were neither slice
    entries/exits nor output rows) beyond its limit; 0 none."""
    if rp[RP_W1_LIM] > 0.0 and (abs(y[Y_W1]) > rp[RP_W1_LIM] or abs(y[Y_W2]) > rp[RP_W2_LIM]):
        return 1
    if rp[RP_D_LIM] > 0.0:
        dmesh = (abs((y[Y_Q] + y[Y_Y1] - y[Y_Y2]) * rp[RP_CB])
                 + abs((y[Y_Z1] - y[Y_Z2]) * rp[RP_SB]))
        if dmesh > rp[RP_D_LIM]:
            return 2
        for i in range(6):
            if abs(y[Y_X1 + i]) > rp[RP_D_LIM]:
                return 2
    if rp[RP_WORK_LIM] > 0.0 and work > rp[RP_WORK_LIM] * (1.0 + elapsed / h_nom):
        return 3
    return 0


@njit(cache=True)
def advance(t, t_stop, h_nom, y, rp, ip, cs, ci, fp, kco, pet, tec, fpin, fgear, evph, stag,
            mi, mf, st, ext, out, cout, t_out_next, dt_out, want_contacts):
    """Integrate from t to t_stop (inputs ext held constant).

    Rows are written to ``out`` (and contact rows to ``cout`` if want_contacts) at t_out_next,
    t_out_next + dt_out, ...  (dt_out <= 0: no rows).  Stops early when ``out`` is full.
    Returns (t, number of rows written, next output time, status); status 0 ok, 1 buffer full,
    2 non-finite state, 3 runaway (``runaway``: speed, displacement or work beyond the limits).
    """
    nc = cs.shape[0]
    n = y.shape[0]
    cw = np.zeros((nc, N_CW))
    aux = np.zeros(N_AX)
    Aw = np.zeros((nc, nc))
    bw = np.zeros(nc)
    idx = np.zeros(nc, dtype=np.int64)
    k1 = np.zeros(n); k2 = np.zeros(n); k3 = np.zeros(n); k4 = np.zeros(n)
    yt = np.zeros(n); yn = np.zeros(n); k1n = np.zeros(n); ylo = np.zeros(n)
    G0 = np.zeros((nc, 3)); G1 = np.zeros((nc, 3)); Gt = np.zeros((nc, 3))
    # snapshots of the mode for retries (the mode itself is not changed during a trial)
    n_rows = 0
    n_rows_max = out.shape[0]
    t_tol = rp[RP_T_TOL]
    have = False
    tiny = 1e-13 * max(1.0, abs(t_stop))
    t_start = t
    steps0 = st[ST_NSTEPS]
    kin0 = st[ST_NKIN]

    # output at the start time if due
    if dt_out > 0.0 and t_out_next <= t + tiny:
        evaluate(t, y, k1, rp, ip, cs, ci, fp, kco, pet, tec, fpin, fgear, mi, mf, cw, aux, ext, Aw, bw, idx)
        have = True
        if n_rows < n_rows_max:
            write_output(out[n_rows], t, y, rp, aux, st)
            if want_contacts:
                write_contacts(cout[n_rows], cw, mi)
            n_rows += 1
            t_out_next += dt_out

    while t < t_stop - tiny:
        if dt_out > 0.0 and n_rows >= n_rows_max:
            return t, n_rows, t_out_next, 1
        h = min(h_nom, t_stop - t)
        if dt_out > 0.0 and t_out_next - t < h:
            h = max(t_out_next - t, tiny)
        alpha = st[ST_ALPHA]
        dk = time_to_kinematic_event(y, alpha, h, rp, evph, stag)
        if dk < h:
            h = dk
        theta_mode = y[Y_TH1] + 0.5 * h * y[Y_W1] + 0.125 * alpha * h * h
        if apply_kinematic_mode(t, y, theta_mode, rp, ip, cs, ci, fp, kco, pet, tec, fpin, fgear, mi, mf,
                                cw, aux, ext, Aw, bw, idx, k1, st, have):
            have = True
        if not have:
            evaluate(t, y, k1, rp, ip, cs, ci, fp, kco, pet, tec, fpin, fgear, mi, mf, cw, aux, ext, Aw, bw, idx)
            have = True
        _all_events(rp, ip, mi, mf, cw, k1, G0)
        pending = False
        for c in range(nc):
            if G0[c, 0] < 0.0 or G0[c, 2] < 0.0:
                pending = True
        if pending:
            # a mode change at the step start (slices entering/leaving change the stick forces of
            # the others) left a contact beyond its limit: switch it now, before stepping
            apply_state_events(t, y, rp, ip, cs, ci, fp, kco, pet, tec, fpin, fgear, mi, mf, cw, aux, ext,
                               Aw, bw, idx, k1, st, Gt)
            _all_events(rp, ip, mi, mf, cw, k1, G0)
        _rk4(t, y, h, k1, yn, k2, k3, k4, yt, rp, ip, cs, ci, fp, kco, pet, tec, fpin, fgear, mi, mf, cw,
             aux, ext, Aw, bw, idx)
        evaluate(t + h, yn, k1n, rp, ip, cs, ci, fp, kco, pet, tec, fpin, fgear, mi, mf, cw, aux, ext, Aw, bw, idx)
        _all_events(rp, ip, mi, mf, cw, k1n, G1)
        th, bc, bk = _earliest(G0, G1)
        if bc < 0:
            for i in range(n):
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
                _rk4(t, y, ht, k1, yt, k2, k3, k4, ylo, rp, ip, cs, ci, fp, kco, pet, tec, fpin, fgear, mi,
                     mf, cw, aux, ext, Aw, bw, idx)
                evaluate(t + ht, yt, k4, rp, ip, cs, ci, fp, kco, pet, tec, fpin, fgear, mi, mf, cw, aux, ext,
                         Aw, bw, idx)
                _all_events(rp, ip, mi, mf, cw, k4, Gt)
                th2, c2, k2i = _earliest(G0, Gt)
                st[ST_NRETRY] += 1.0
                if c2 >= 0:
                    hi = ht
                    for i in range(n):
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
            for i in range(n):
                y[i] = yn[i]
            t += hi
            st[ST_EV_FLANK + bk] += 1.0
            apply_state_events(t, y, rp, ip, cs, ci, fp, kco, pet, tec, fpin, fgear, mi, mf, cw, aux, ext,
                               Aw, bw, idx, k1, st, Gt)
        st[ST_NSTEPS] += 1.0
        st[ST_ALPHA] = k1[Y_W1]
        for i in range(n):
            if not math.isfinite(y[i]):
                return t, n_rows, t_out_next, 2
        if runaway(y, rp, st[ST_NSTEPS] - steps0 - (st[ST_NKIN] - kin0) - n_rows, t - t_start, h_nom):
            return t, n_rows, t_out_next, 3
        if dt_out > 0.0 and t >= t_out_next - tiny:
            # cw/aux hold the evaluation at (t, y) in the current mode
            if n_rows < n_rows_max:
                write_output(out[n_rows], t, y, rp, aux, st)
                if want_contacts:
                    write_contacts(cout[n_rows], cw, mi)
                n_rows += 1
            t_out_next += dt_out
    return t, n_rows, t_out_next, 0
