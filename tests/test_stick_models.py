"""stick_model (issue 10): the constraint model against its speed barrier computed by hand, the
pair_crossing model (the formulation of "Stick-slip dynamics of a helical gear pair with
time-varying friction", seed 000) against its kinematic limit and against the oracle."""
from __future__ import annotations

import math
import warnings

import numpy as np
import pytest

from gearmesh_fmu.parameters import resolve
from gearmesh_fmu.reference import reference_run
from gearmesh_fmu.simulation import Simulator
from gearmesh_fmu.studies.stickslip import sweep_point

warnings.filterwarnings("ignore", message="profile shifts")


def barrier_rpm_by_hand(T):
    """helical_stickslip (29/69, m_n 7 mm, alpha_n 26 deg, beta_b 20 deg, a 363 mm, b 70 mm, 20
    slices), numbers of its geometry: r_b1 = 97.082 mm, r_b2 = 230.989 mm, T1T2 = 155.364 mm,
    g_alpha = 29.671 mm, p_bt = 21.034 mm; bodies m1 18.925 kg, J1 0.12425 kg m2, m2 107.134 kg,
    J2 3.98193 kg m2 (steel discs).  Stick at the pitch point needs m_t r_b1 w1 (w1 + w2) <= mu_s F_c."""
    rb1, rb2, T1T2, ga, pbt = 0.097082380, 0.230989110, 0.155364403, 0.029670638, 0.021034020
    rho1 = T1T2 * rb1 / (rb1 + rb2)
    rho2 = T1T2 - rho1
    A = 1 / 18.92456 + rho1 ** 2 / 0.1242479 + 1 / 107.13416 + rho2 ** 2 / 3.981929
    Fc = T / (rb1 * math.cos(math.radians(20.0))) / (20 * ga / pbt)
    w1 = math.sqrt(0.1 * Fc * A / (rb1 * (1 + 29 / 69)))
    return w1 * 30 / math.pi


def _point(model, rpm, T=1000.0, **ov):
    return sweep_point(dict(case="helical_stickslip", rpm=rpm, torque=T, overrides=dict(ov, stick_model=model),
                            cycles=6, max_time=0.3, warmup_cycles=2.0))


def test_barrier_by_hand_matches_the_study_function():
    from gearmesh_fmu.studies.stickslip import barrier_rpm
    for T in (250.0, 1000.0, 4000.0):
        assert barrier_rpm("helical_stickslip", T) == pytest.approx(barrier_rpm_by_hand(T), rel=1e-5)
    assert barrier_rpm_by_hand(1000.0) == pytest.approx(46.0, abs=0.1)


@pytest.mark.parametrize("T", [250.0, 1000.0, 4000.0])
def test_constraint_model_sticks_below_its_barrier_only(T):
    """Sticks at half the hand barrier, never at 3x it.  (Between 1x and 3x the vibration of the
    mesh force and of the speeds still lets a few slices stick -- measured at 6 cycles: 0-12 events
    at 1.2-2.5x -- because the barrier is for the mean slice force and rigid rolling.)"""
    b = barrier_rpm_by_hand(T)
    assert _point("constraint", 0.5 * b, T)["stick_events"] > 0
    assert _point("constraint", 3.0 * b, T)["stick_events"] == 0
    assert _point("constraint", 4.0 * b, T)["stick_events"] == 0


def test_pair_crossing_counts_one_crossing_per_pair_passage_at_speed():
    """Kinematic limit: above the barrier the only zero of a pair's sliding speed is its pitch-point
    crossing, and the static limit always holds (|sum f| = mu_xu F << mu_s F), so events per pair
    passage are 1; at low speed the mesh ringing after slice entries and exits (a velocity that does
    not scale with speed) crosses the small sliding speed several times (measured 9 at 12 rpm with
    a 5 um sine TE) -- a falling, not a rising, trend."""
    for rpm in (300.0, 3000.0):
        d = _point("pair_crossing", rpm)
        assert d["events_per_pair_passage"] == pytest.approx(1.0, abs=0.02), (rpm, d["events_per_pair_passage"])
        assert d["events_per_slice_passage"] == pytest.approx(d["events_per_pair_passage"] / 20, rel=1e-12)
        assert _point("constraint", rpm)["stick_events"] == 0
    low = _point("pair_crossing", 12.0, te_model="sine", te_amplitude=5e-6)
    assert low["events_per_pair_passage"] > 2.0


@pytest.mark.parametrize("ov", [dict(), dict(friction_model="constant", mu_const=0.05, te_model="sine",
                                             te_amplitude=3e-6)])
def test_pair_crossing_counts_equal_the_oracle(ov):
    """The kernel and the oracle (which locates each reference-slice crossing with solve_ivp events)
    count the same crossings and the same dynamics (nothing sticks)."""
    p = resolve("helical_stickslip", overrides=dict(ov, stick_model="pair_crossing", w_pinion_start=100.0,
                                                    load_tau0=0.0))
    sim = Simulator(p)
    sim.initialize(p["T_drive"], 0.0)
    ref = reference_run(sim, 5e-3, 2e-5)
    res = sim.run(5e-3, 2e-5)
    assert ref["_stats"]["pair_crossings"] >= 2
    np.testing.assert_array_equal(res["stick_events"], ref["stick_events"])
    x = ref["x_pinion"]
    assert np.sqrt(np.mean((res["x_pinion"] - x) ** 2)) < 1e-4 * np.sqrt(np.mean(x ** 2))
    assert np.all(res["n_stuck"] == 0)
