"""The drive elements of issue 13 against hand values: the digital speed controller (sampled speed,
first-order filter, PI, torque held between samples), the motor rotor on its flexible coupling
(natural frequency and damping of the coupling mode), and the energy bookkeeping with the rotor and
the coupling included."""
from __future__ import annotations

import math
import warnings

import numpy as np
import pytest

from gearmesh_fmu.drives import filter_gain, pi_sample
from gearmesh_fmu.parameters import resolve
from gearmesh_fmu.simulation import Simulator

warnings.filterwarnings("ignore", message="profile shifts")


def _sim(case, **ov):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        p = resolve(case, overrides=ov)
    sim = Simulator(p)
    sim.initialize(p["T_drive"] if p["drive_mode"] == "torque" else 0.0, 0.0)
    return sim


# ------------------------------------------------------------------ the controller law
def test_speed_filter_step_response_is_the_sampled_first_order_lag():
    """A unit step of the measured speed after the first sample: w_f(k Ts) = 1 - exp(-k Ts / Tf),
    the continuous lag Tf w_f' = w - w_f sampled (Ts 1 ms, Tf 2 ms: 0.39347, 0.63212, 0.77687,
    0.86466, ... 0.99326 at k = 10)."""
    Ts, Tf = 1e-3, 2e-3
    hand = {1: 0.3934693403, 2: 0.6321205588, 3: 0.7768698399, 4: 0.8646647168, 10: 0.9932620530}
    assert filter_gain(Ts, Tf) == pytest.approx(hand[1], rel=1e-10)
    assert filter_gain(Ts, 0.0) == 1.0  # no filter
    wf, integ = 0.0, 0.0
    _, wf, integ = pi_sample(0.0, 0.0, wf, integ, True, Ts, Tf, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1e9, 0.0)
    assert wf == 0.0
    for k in range(1, 11):
        _, wf, integ = pi_sample(k * Ts, 1.0, wf, integ, False, Ts, Tf, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1e9, 0.0)
        if k in hand:
            assert wf == pytest.approx(hand[k], rel=1e-9), k
    # the first sample of a run takes the measurement itself (no start-up transient of the filter)
    assert pi_sample(0.0, 7.0, 0.0, 0.0, True, Ts, Tf, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1e9, 0.0)[1] == 7.0


def test_sampled_pi_against_hand_values():
    """Set-point 100 rad/s, measured speed 0 at sample 0 and 10 rad/s after, kp 2, ki 30, Ts 1 ms,
    Tf 2 ms: sample 0: e = 100, integral 0.1, tau = 200 + 3 = 203; sample 1: w_f = 10 (1 - e^-0.5) =
    3.934693, e = 96.065307, integral 0.1960653, tau = 192.130613 + 5.881959 = 198.012572.
    Limits: tau_max 150 clips, the integral is held while saturated (anti-windup); above w_base the
    limit is tau_max w_base / w_f."""
    sp = dict(w_start=100.0, w_end=100.0, t0=0.0, t1=0.0)

    def step(t, w, wf, integ, first, tau_max=1e9, w_base=0.0):
        return pi_sample(t, w, wf, integ, first, 1e-3, 2e-3, sp["w_start"], sp["w_end"], sp["t0"], sp["t1"],
                         2.0, 30.0, tau_max, w_base)
    tau, wf, integ = step(0.0, 0.0, 0.0, 0.0, True)
    assert (tau, wf, integ) == pytest.approx((203.0, 0.0, 0.1), rel=1e-12)
    tau, wf, integ = step(1e-3, 10.0, wf, integ, False)
    assert wf == pytest.approx(3.934693403, rel=1e-9)
    assert integ == pytest.approx(0.1960653066, rel=1e-9)
    assert tau == pytest.approx(198.0125724, rel=1e-9)
    # saturated: clipped to tau_max and the integral not advanced
    tau, wf2, integ2 = step(2e-3, 10.0, wf, integ, False, tau_max=150.0)
    assert tau == 150.0 and integ2 == integ
    # constant power above w_base = 2 rad/s: limit 150 * 2 / w_f
    tau, wf3, _ = step(2e-3, 10.0, wf, integ, False, tau_max=150.0, w_base=2.0)
    assert tau == pytest.approx(150.0 * 2.0 / wf3, rel=1e-12)


def test_kernel_holds_the_torque_of_each_sample_computed_from_the_rotor_speed():
    """The library run of the reference case: the drive torque changes only at the sample instants
    k Ts and equals the controller law applied to the rotor speed (v_theta_input) recorded there --
    recomputed here with the filter and PI written out, not with drives.pi_sample.  The first
    sample is at the start (t = 0), where the rotor turns at the set-point."""
    Ts, Tf, kp, ki = 1e-3, 1e-3, 160.0, 4000.0
    sim = _sim("reference_run", w_start=100.0, w_end=120.0, t_ramp_end=0.02, w_pinion_start=100.0,
               stick_slip=False)
    res = sim.run(0.02, 2.5e-4)
    t, tau, w_in = res["t"], res["tau_drive"], res["v_theta_input"]
    at_sample = np.isclose(np.mod(t + 1e-9, Ts), 1e-9, atol=1e-7)
    assert at_sample.sum() == 21
    # between samples the torque is held (rows 1..3 of each sample period equal the sample row)
    for k in range(4 * 20):
        assert tau[k] == tau[4 * (k // 4)], k
    # the run starts in balance: the integral holds the load torque c2 w_gear^2 referred to the
    # pinion (29/69), 0.136474 (100 29/69)^2 29/69 = 101.32 N.m
    r = 29.0 / 69.0
    wf, integ = None, 0.136474 * (100.0 * r) ** 2 * r / ki
    for j in np.flatnonzero(at_sample):
        w = w_in[j]
        wf = w if wf is None else wf + (1.0 - math.exp(-Ts / Tf)) * (w - wf)
        e = min(100.0 + 20.0 * t[j] / 0.02, 120.0) - wf
        integ += Ts * e
        assert abs(kp * e + ki * integ) < 5000.0  # (never saturated here)
        assert tau[j] == pytest.approx(kp * e + ki * integ, rel=1e-9, abs=1e-9), t[j]


# ------------------------------------------------------------------ rotor and coupling
def test_coupling_natural_frequency_and_damping_against_hand_values():
    """Rotor J_r = 0.5 kg m^2 on a coupling k = 2e4 N.m/rad to the pinion (J_p = 0.12), the gear
    (J_g = 4.0, z 29/69) free: the coupling mode is the rotor against the pinion and gear turning
    rigidly through the much stiffer mesh, J_eq = J_p + J_g (29/69)^2 = 0.82657 kg m^2,
    f = sqrt(k (1/J_r + 1/J_eq)) / 2 pi = 40.325 Hz (the mesh and bearing compliances, left out of
    the hand value, lower it by 0.4 %: the linearised model says 40.155 Hz).  The coupling damping
    is c = 2 zeta sqrt(k m_red) with m_red = J_r J_p / (J_r + J_p) of the two bodies it joins
    (shaft_damping_ratio zeta = 0.02): c = 1.7598 N.m.s/rad, so the mode (modal inertia
    J_r J_eq / (J_r + J_eq) = 0.31155) decays at c / (2 * 0.31155) = 2.824 1/s.  A drive-torque step
    from the undeflected state rings the coupling."""
    k, Jr, Jp, Jg, zeta = 2e4, 0.5, 0.12, 4.0, 0.02
    sim = _sim("helical_stickslip", J_input=Jr, k_input_shaft=k, J_pinion=Jp, J_gear=Jg,
               shaft_damping_ratio=zeta, friction_model="none", te_model="none", drive_mode="torque",
               T_drive=500.0, load_tau0=0.0, w_pinion_start=50.0, start_static=False)
    res = sim.run(0.26, 1e-4)
    t = res["t"]
    twist = res["q_theta_input"] - res["q_theta_pinion"]
    Jeq = Jp + Jg * (29.0 / 69.0) ** 2
    w_hand = math.sqrt(k * (1.0 / Jr + 1.0 / Jeq))
    assert w_hand / (2 * math.pi) == pytest.approx(40.325, abs=1e-3)
    # about the twist that transmits the accelerating torque, T J_eq / (J_r + J_eq) / k
    x = twist - 500.0 * Jeq / (Jr + Jeq) / k
    up = np.flatnonzero((x[:-1] < 0) & (x[1:] >= 0))
    tz = t[up] - x[up] * (t[up + 1] - t[up]) / (x[up + 1] - x[up])
    assert len(tz) >= 10
    f_meas = (len(tz) - 1) / (tz[-1] - tz[0])
    assert f_meas == pytest.approx(w_hand / (2 * math.pi), rel=0.01), (f_meas, w_hand / (2 * math.pi))
    # damping: decay of the cycle amplitudes
    peaks = np.array([np.abs(x[a:b]).max() for a, b in zip(up[:-1], up[1:])])
    decay = -np.polyfit(tz[:-1], np.log(peaks), 1)[0]
    c = 2.0 * zeta * math.sqrt(k * Jr * Jp / (Jr + Jp))
    decay_hand = c / (2.0 * Jr * Jeq / (Jr + Jeq))
    assert decay_hand == pytest.approx(2.824, abs=1e-3)
    assert decay == pytest.approx(decay_hand, rel=0.1), (decay, decay_hand)


def test_energy_bookkeeping_with_rotor_and_coupling():
    """The reference run's first 0.15 s: the drive works on the rotor (W_in = int tau_drive w_input
    dt), the kinetic energy holds the rotor's 1/2 J_r w_r^2 and the elastic energy the coupling's
    1/2 k twist^2, and the balance W_in = W_out + losses + stored closes."""
    sim = _sim("reference_run", stick_slip=True)
    res = sim.run(0.15, 5e-5)
    t = res["t"]
    W_in_hand = np.trapezoid(res["tau_drive"] * res["v_theta_input"], t)
    # (the torque is held between the samples; the rotor speed is smooth: trapezoid to 1e-4)
    assert res["W_in"][-1] == pytest.approx(W_in_hand, rel=1e-4)
    assert res["W_in"][-1] > 100.0
    E_rotor = 0.5 * 0.5 * res["v_theta_input"] ** 2
    E_coupling = 0.5 * 2e5 * (res["q_theta_input"] - res["q_theta_pinion"]) ** 2
    assert np.all(res["E_kinetic"] >= E_rotor)
    assert E_rotor[-1] > 0.3 * res["E_kinetic"][-1]  # the rotor is a large part of it
    assert np.all(res["E_elastic"] >= E_coupling * (1 - 1e-9))
    stored = res["E_kinetic"] - res["E_kinetic"][0] + res["E_elastic"] - res["E_elastic"][0]
    losses = res["W_friction"] + res["W_damping"] + res["W_switch"] + res["W_excitation"]
    resid = res["W_in"] - res["W_out"] - losses - stored
    assert np.abs(resid).max() < 1e-6 * res["W_in"][-1]
    # the balance would not close without the rotor's kinetic energy
    assert E_rotor[-1] - E_rotor[0] > 1e3 * np.abs(resid).max()
