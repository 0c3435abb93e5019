"""stick_model elastic (issue 10): a tangential spring (bristle) per contact holds a reversing
slice until its force reaches mu_s |F|.  Checked against the bristle's travel time computed by
hand, the constraint model it tends to as the bristle stiffens, the energy balance with the
bristle's stored energy, the step, and the state round trip."""
from __future__ import annotations

import math
import re
import warnings

import numpy as np
import pytest

from gearmesh_fmu import kernel as K
from gearmesh_fmu.model import build_model
from gearmesh_fmu.parameters import ParameterError, resolve
from gearmesh_fmu.simulation import Simulator
from gearmesh_fmu.studies._steady import steady_simulator
from gearmesh_fmu.studies.stickslip import sweep_point

warnings.filterwarnings("ignore", message="profile shifts")

# helical_stickslip by hand (tests/test_stick_models.py): r_b1, g_alpha, p_bt, 20 slices, beta_b 20 deg
RB1, GA, PBT, N_SL, Z1, Z2 = 0.097082380, 0.029670638, 0.021034020, 20, 29, 69
MU_S = 0.1


def _point(rpm, T=1000.0, cycles=6, **ov):
    return sweep_point(dict(case="helical_stickslip", rpm=rpm, torque=T, overrides=dict(dict(stick_model="elastic"), **ov),
                            cycles=cycles, max_time=0.3, warmup_cycles=2.0))


def _kt(ratio):
    p = resolve("helical_stickslip", overrides=dict(stick_model="elastic", stick_stiffness_ratio=ratio))
    m = build_model(p)
    return m, float(m.cs[0, K.CS_KT])


def test_bristle_stiffness_is_the_contacts_share_of_the_mesh_stiffness():
    m, kt = _kt(3.0)
    n_mean = N_SL * GA / PBT  # slices in mesh on average: 20 eps_alpha
    assert kt == pytest.approx(3.0 * m.k_mean / n_mean, rel=1e-7)  # (8-digit hand geometry)
    assert np.all(m.cs[:, K.CS_KT] == kt)
    assert m.ny == K.n_state(m.n_dof) + m.n_contacts  # one bristle deflection per contact


@pytest.mark.parametrize("rpm", [1000.0, 3000.0])
@pytest.mark.parametrize("ratio", [1.0, 16.0])
def test_micro_stick_at_speed_lasts_the_bristle_travel(rpm, ratio):
    """Above the constraint model's barrier (46 rpm at 1000 N.m) nothing sticks with the constraint
    model, while each slice's bristle holds it once per passage, at the pitch point.  Held from
    +mu_s F_c (the Stribeck law at v_s = 0) to -mu_s F_c while rigid rolling drives v_s = r t,
    r = r_b1 w1 (w1 + w2), the bristle force k_t (z + c_per_k v_s) travels 2 mu_s F_c in t*:
    r t*^2 / 2 + c_per_k r t* = 2 mu_s F_c / k_t.  (The bristle's own push on the bodies changes
    v_s by A mu_s F_c t, 0.2 % of r t here.)"""
    m, kt = _kt(ratio)
    cpk = m.r("c_per_k")
    w1 = rpm * math.pi / 30
    r = RB1 * w1 * (w1 * (1 + Z1 / Z2))
    Fc = 1000.0 / (RB1 * math.cos(math.radians(20.0))) / (N_SL * GA / PBT)
    t_star = -cpk + math.sqrt(cpk ** 2 + 2 * (2 * MU_S * Fc / kt) / r)
    d = _point(rpm, stick_stiffness_ratio=ratio)
    assert d["events_per_slice_passage"] == pytest.approx(1.0, abs=0.02)
    assert d["mean_stick_duration"] == pytest.approx(t_star, rel=0.04), (d["mean_stick_duration"], t_star)
    assert _point(rpm, stick_model="constraint")["stick_events"] == 0


def test_tends_to_the_constraint_model_as_the_bristle_stiffens():
    """Without the Stribeck rise (the constraint model has none), the stuck share of the contact
    time approaches the constraint model's as k_t grows: at 1000 rpm (constraint: 0) and at 20 rpm,
    below the barrier (constraint: a few sticks)."""
    fr = [_point(1000.0, stribeck_speed=0.0, stick_stiffness_ratio=r)["stick_time_fraction"] for r in (1, 16, 256)]
    assert fr[0] > fr[1] > fr[2] > 0 and fr[2] < fr[0] / 30, fr
    c = _point(20.0, cycles=4, stick_model="constraint")
    assert c["stick_events"] > 0
    gap = [abs(_point(20.0, cycles=4, stribeck_speed=0.0, stick_stiffness_ratio=r)["stick_time_fraction"]
               - c["stick_time_fraction"]) for r in (1, 16, 256)]
    assert gap[0] > gap[1] > gap[2] and gap[2] < 0.1 * gap[0], (gap, c["stick_time_fraction"])


def test_low_speed_stick_slip_converges_with_the_step():
    """At 20 rpm the bristle and mesh vibrations re-stick the slices many times per passage; the
    counts and the stuck share are properties of the model, not of the step (h vs h/2)."""
    a = _point(20.0, cycles=3)
    b = _point(20.0, cycles=3, steps_per_period=80)
    assert a["events_per_slice_passage"] > 5
    assert b["events_per_slice_passage"] == pytest.approx(a["events_per_slice_passage"], rel=0.03)
    assert b["stick_time_fraction"] == pytest.approx(a["stick_time_fraction"], rel=0.03)


@pytest.mark.parametrize("rpm", [20.0, 1000.0])
def test_energy_balance_closes_with_the_bristle_energy(rpm):
    """W_in - W_out = dE + W_friction + W_damping + W_switch + W_excitation with E_elastic holding
    the stuck bristles' k_t z^2 / 2 (onsets and releases enter W_switch, the bristle damper
    W_friction)."""
    sim = steady_simulator("helical_stickslip", rpm, 1000.0, dict(stick_slip=True, stick_model="elastic"),
                           drive="pi")
    Tm = 60.0 / rpm / Z1
    r = sim.run(2 * Tm, dt_output=Tm / 50)
    assert r["stick_events"][-1] > 20
    E = r["E_kinetic"] + r["E_elastic"]
    res = r["W_in"] - r["W_out"] - (E - E[0]) - (r["W_friction"] + r["W_damping"] + r["W_switch"]
                                                  + r["W_excitation"])
    assert np.abs(res).max() < 1e-8 * abs(r["W_in"][-1])
    # the bristles do hold energy: find a stuck moment and compare with the state's deflections
    oz = K.n_state(sim.model.n_dof)
    kt = sim.model.cs[:, K.CS_KT]
    for _ in range(400):
        sim.run(sim.t + Tm / 400, dt_output=Tm / 400)
        stuck = sim.mi[:, K.MI_STUCK] != 0
        if stuck.any():
            break
    assert stuck.any()
    Eb = float(np.sum(0.5 * kt[stuck] * sim.y[oz:][stuck] ** 2))
    _, cw, _ = sim._evaluate()
    assert Eb > 0 and cw[:, K.CW_EB].sum() == pytest.approx(Eb, rel=1e-12)


def test_state_round_trip():
    sim = steady_simulator("helical_stickslip", 20.0, 1000.0, dict(stick_slip=True, stick_model="elastic"),
                           drive="pi")
    sim.run(0.02, dt_output=0.01)
    s = sim.get_state()
    a = sim.run(0.03, dt_output=1e-3)
    sim.set_state(s)
    b = sim.run(0.03, dt_output=1e-3)
    assert a["stick_events"][-1] > 0
    for k in ("F_mesh", "F_friction", "n_stuck", "stick_events", "W_switch"):
        np.testing.assert_array_equal(a[k], b[k])


def test_a_bristle_beyond_the_step_is_refused_with_the_largest_allowed_ratio():
    p = resolve("helical_stickslip", overrides=dict(stick_model="elastic", stick_stiffness_ratio=4096.0))
    with pytest.raises(ParameterError) as e:
        Simulator(p)
    msg = str(e.value)
    assert "'stick_stiffness_ratio' = 4096.0" in msg and "\n" not in msg
    top = float(re.search(r"lower it to ([0-9.e+]+)", msg).group(1))
    assert 256 < top < 4096
    Simulator(resolve("helical_stickslip", overrides=dict(stick_model="elastic", stick_stiffness_ratio=0.99 * top)))
