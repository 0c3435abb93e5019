"""Drive and load laws (SPEC 9, 12): one source used by the library's runs and by the Motor/Load FMUs.

Sign convention: the drive torque acts on the pinion in its forward sense; the load torque acts
on the gear *opposing* its forward rotation (positive load torque brakes a forward-turning gear).

All functions are plain scalar Python, compiled with numba where the kernel calls them
(``njit`` falls back to the plain function when numba is missing).
"""
from __future__ import annotations

import math

from ._jit import njit

DRIVE_TORQUE, DRIVE_SPEED_PI, DRIVE_TORQUE_RAMP = 0, 1, 2
#: compliant flanges (GearMeshCompliant): torsional shafts from the pinion and the gear to outer
#: flanges whose angle and speed are inputs; see flange_shaft and gearmesh_fmu.compliant
DRIVE_FLANGE = 3
#: layout of one flange in the kernel's ext[] array, from its offset: angle at t_c, speed, t_c,
#: shaft stiffness, shaft damping
FL_PHI, FL_W, FL_TC, FL_K, FL_C = 0, 1, 2, 3, 4
FL_N = 5
EXT_FLANGE_IN, EXT_FLANGE_OUT = 2, 2 + FL_N
N_EXT_FLANGES = 2 + 2 * FL_N


@njit(cache=True)
def ramp(t, t0, t1, v0, v1):
    """Linear ramp from v0 (t <= t0) to v1 (t >= t1)."""
    if t <= t0:
        return v0
    if t >= t1 or t1 <= t0:
        return v1
    return v0 + (v1 - v0) * (t - t0) / (t1 - t0)


@njit(cache=True)
def torque_limit(w, tau_max, w_base):
    """Torque limit: tau_max below base speed, constant power tau_max*w_base above (w_base > 0)."""
    aw = abs(w)
    if w_base > 0.0 and aw > w_base:
        return tau_max * w_base / aw
    return tau_max


@njit(cache=True)
def pi_drive(t, w, integ, w_start, w_end, t0, t1, kp, ki, tau_max, w_base):
    """Speed-PI drive following the set-point ramp.

    Returns (tau, d_integ/dt).  ``integ`` is the integral of the speed error.  Anti-windup by
    conditional integration: the integrator stops while the output is saturated and the error
    would drive it further into saturation.
    """
    w_set = ramp(t, t0, t1, w_start, w_end)
    e = w_set - w
    tau_u = kp * e + ki * integ
    lim = torque_limit(w, tau_max, w_base)
    tau = tau_u
    dint = e
    if tau_u > lim:
        tau = lim
        if e > 0.0:
            dint = 0.0
    elif tau_u < -lim:
        tau = -lim
        if e < 0.0:
            dint = 0.0
    return tau, dint


@njit(cache=True)
def filter_gain(Ts, Tf):
    """Gain 1 - a, a = exp(-Ts / Tf), of the sampled first-order speed filter (Tf <= 0: 1, no filter).

    It is the exact discretisation of the lag Tf w_f' = w - w_f for a measurement held between
    samples: after a unit step of the measurement at sample 0 the filter reads 1 - a^k at sample k
    (the first sample of a run sets w_f to the measurement itself, see pi_sample)."""
    if Tf <= 0.0:
        return 1.0
    return 1.0 - math.exp(-Ts / Tf)


@njit(cache=True)
def pi_sample(t, w, wf, integ, first, Ts, Tf, w_start, w_end, t0, t1, kp, ki, tau_max, w_base):
    """One sample at time t of the digital speed controller; returns (tau, w_f, integ) after it.

    The measured speed w (of the drive DOF: the motor rotor) is sampled every Ts and filtered,
    w_f <- w_f + (1 - a) (w - w_f) with a = exp(-Ts / Tf) (``filter_gain``; the run's first sample,
    ``first`` true, sets w_f = w).  The PI acts on e = w_set(t) - w_f with a backward-Euler
    integral integ <- integ + Ts e, conditional anti-windup as ``pi_drive`` (the integral is held
    while the output is beyond the limit and e would drive it further), and the torque limit
    ``torque_limit(w_f, ...)``.  The electromagnetic torque tau = clip(kp e + ki integ, +-limit) is
    held until the next sample (zero-order hold: the drive applies it as computed).
    """
    if first:
        wf_new = w
    else:
        wf_new = wf + filter_gain(Ts, Tf) * (w - wf)
    e = ramp(t, t0, t1, w_start, w_end) - wf_new
    lim = torque_limit(wf_new, tau_max, w_base)
    i_new = integ + Ts * e
    u = kp * e + ki * i_new
    if (u > lim and e > 0.0) or (u < -lim and e < 0.0):
        i_new = integ  # anti-windup: no integration further into the limit
        u = kp * e + ki * i_new
    if u > lim:
        u = lim
    elif u < -lim:
        u = -lim
    return u, wf_new, i_new


@njit(cache=True)
def load_torque(t, w, tau0, c1, c2, ramp_time):
    """Load torque tau0 + c1 w + c2 w|w| (opposing rotation), ramped in over ramp_time."""
    tau = tau0 + c1 * w + c2 * w * abs(w)
    if ramp_time > 0.0 and t < ramp_time:
        tau *= t / ramp_time
    return tau


@njit(cache=True)
def flange_shaft(t, ext, i, theta, omega):
    """Torsional shaft from a body (angle theta, speed omega) to an outer flange (ext[i:i+FL_N]).

    The flange moves with its input speed from its input angle at the communication point t_c:
    phi_f(t) = phi + w (t - t_c) (inputs held / extrapolated over the step).  Returns
    (tau, P_port, P_damp): the shaft torque on the body, positive in the body's forward sense,
    tau = k (phi_f - theta) + c (w - omega); the power flowing in through the flange, tau w; and
    the shaft's damping power c (w - omega)^2 >= 0.  With the shaft's elastic energy
    E = k (phi_f - theta)^2 / 2:  P_port = tau omega + dE/dt + P_damp.
    """
    w = ext[i + FL_W]
    d = ext[i + FL_PHI] + w * (t - ext[i + FL_TC]) - theta
    dw = w - omega
    c = ext[i + FL_C]
    tau = ext[i + FL_K] * d + c * dw
    return tau, tau * w, c * dw * dw


@njit(cache=True)
def shaft_energy(t, ext, i, theta):
    """Elastic energy k (phi_f - theta)^2 / 2 of a flange shaft (see flange_shaft)."""
    d = ext[i + FL_PHI] + ext[i + FL_W] * (t - ext[i + FL_TC]) - theta
    return 0.5 * ext[i + FL_K] * d * d


@njit(cache=True)
def inertia_step(phi, w, tau, J, h):
    """Rigid body J under a torque tau held over h: exact (phi, w, acceleration) at t + h."""
    a = tau / J
    return phi + w * h + 0.5 * a * h * h, w + a * h, a
