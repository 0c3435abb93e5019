"""mu_update = "step" (issue 12): the xu law evaluated once per step, the RK4 stages inside the step
taking each contact's mu from its last three step-start values moved along the law's load and
sliding-speed slopes (kernel._mu_from_nodes, push_mu_history)."""
from __future__ import annotations

import math
import warnings

import numpy as np
import pytest

from gearmesh_fmu import friction as Fr
from gearmesh_fmu import kernel as K
from gearmesh_fmu.parameters import ParameterError, resolve
from gearmesh_fmu.reference import reference_run
from gearmesh_fmu.simulation import Simulator

warnings.filterwarnings("ignore", message="profile shifts")

# the oracle comparison of tests/test_reference_agreement.py (sampled_drive_rotor: the reference
# run's pair and drive at 100 rad/s, unloaded, sliding, steps landing on the slice events at 20 per
# period, 2 ms, rows every 20 us)
OV = dict(w_start=100.0, w_end=105.0, t_ramp_end=2e-3, w_pinion_start=100.0, load_tau0=0.0, slice_events="land",
          steps_per_period=20.0, stick_slip=False)


def _sim(**ov):
    p = resolve("reference_run", overrides=dict(OV, **ov))
    sim = Simulator(p)
    sim.initialize(0.0, 0.0)
    return sim


def _rel_rms(a, b):
    return float(np.sqrt(np.mean((a - b) ** 2)) / np.sqrt(np.mean(b ** 2)))


def test_step_agrees_with_the_exact_law_oracle():
    """Against the solve_ivp oracle (the law at every evaluation): the motion as close as with the
    exact law at every stage (5.9e-5 of F_mesh's RMS), the friction-driven quantities within
    their bounds -- x_pinion (moved by the net friction force only, a difference of the approach
    and recess contacts' forces) 4.9e-4 measured, W_friction 1.0e-4.  Without the move along the
    slopes (plain extrapolation of mu) x_pinion was off by 3.2e-3."""
    sim = _sim(mu_update="stage")
    ref = reference_run(sim, 2e-3, 2e-5)
    res = _sim(mu_update="step").run(2e-3, 2e-5)
    assert res.stats["steps"] > 50
    for n in ("w_pinion", "dte", "F_mesh", "mu_mean"):
        scale = ref[n] - ref[n][0] if n == "w_pinion" else ref[n]
        err = float(np.sqrt(np.mean((res[n] - ref[n]) ** 2)) / np.sqrt(np.mean(scale ** 2)))
        assert err < 3e-4, (n, err)
    assert _rel_rms(res["x_pinion"], ref["x_pinion"]) < 1e-3
    assert _rel_rms(res["W_friction"], ref["W_friction"]) < 3e-4


def _node_row(F0, vs0, R, ve, fp):
    """One contact's history after three step starts at the same (F0, vs0, R, ve): the mf row as
    push_mu_history leaves it, and the exact mu there."""
    mi = np.zeros((1, 3), dtype=np.int64)
    mi[0, K.MI_ACTIVE] = 1
    mf = np.zeros((1, K.N_MF))
    cw = np.zeros((1, K.N_CW))
    st = np.zeros(K.N_ST)
    aux = np.zeros(K.N_AX)
    mu, beta = _xu(F0, vs0, R, ve, fp)
    cw[0, K.CW_MU] = mu
    cw[0, K.CW_F] = F0
    cw[0, K.CW_VS] = vs0
    cw[0, K.CW_BETA] = beta
    cw[0, K.CW_BETAV] = fp[Fr.FP_B + 2] - fp[Fr.FP_B + 1] + 2.0 * beta
    for t in (1e-3, 2e-3, 3e-3):
        K.push_mu_history.py_func(t, 1e-5, mi, mf, cw, st, aux)
    assert mf[0, K.MF_MHN] == 3.0 and list(st[K.ST_TH0:K.ST_TH2 + 1]) == [3e-3, 2e-3, 1e-3]
    return mf, st, mu


def _xu(F, vs, R, ve, fp):
    return K.xu_mu_beta.py_func(F, R, vs, ve, fp[Fr.FP_VE_FLOOR], fp[Fr.FP_E_2PI], fp[Fr.FP_LG_NU0],
                                fp[Fr.FP_XU_CONST], fp[Fr.FP_B + 1], fp[Fr.FP_B + 2], fp[Fr.FP_B + 3],
                                fp[Fr.FP_B + 4], fp[Fr.FP_B + 5], fp[Fr.FP_B + 7], fp[Fr.FP_MU_CAP])


def _weights(t, st):
    T0, T1, T2 = st[K.ST_TH0], st[K.ST_TH1], st[K.ST_TH2]
    return ((t - T1) * (t - T2) / ((T0 - T1) * (T0 - T2)), (t - T0) * (t - T2) / ((T1 - T0) * (T1 - T2)),
            (t - T0) * (t - T1) / ((T2 - T0) * (T2 - T1)))


@pytest.mark.parametrize("F0,vs0", [(2e5, 0.8), (6e5, 2.5), (1e5, 0.2)])
def test_the_stage_mu_is_the_law_to_first_order_in_load_and_sliding_speed(F0, vs0):
    """With the slow arguments (radius, entrainment speed) fixed, a stage's mu is the law's at the
    stage's load and sliding speed up to second-order terms: the error falls 4x when the excursion
    halves (a wrong slope would leave a first-order error, falling 2x), and it is the second-order
    Taylor term of the power law mu ~ F^b_F v^b_v; beyond MU_STEP_REL the law is evaluated (-1)."""
    fp = Simulator(resolve("reference_run")).model.M[4]
    R, ve = 0.012, 6.0
    mf, st, mu0 = _node_row(F0, vs0, R, ve, fp)
    l0, l1, l2 = _weights(3.5e-3, st)
    assert (l0, l1, l2) == pytest.approx((3.0 / 8.0 * 5.0, -1.25, 3.0 / 8.0))  # 15/8, -5/4, 3/8
    err = {}
    for eps in (0.04, 0.02):
        F, vs = F0 * (1.0 + eps), vs0 * (1.0 - 0.5 * eps)
        exact = _xu(F, vs, R, ve, fp)[0]
        got = K._mu_from_nodes.py_func(0, mf, l0, l1, l2, F, vs)
        err[eps] = got - exact
        assert abs(got - exact) < 2e-3 * exact
    assert 3.5 < err[0.04] / err[0.02] < 4.5
    # and beyond the bound the law is evaluated
    assert K._mu_from_nodes.py_func(0, mf, l0, l1, l2, F0 * (1.0 + 1.5 * K.MU_STEP_REL), vs0) == -1.0
    assert K._mu_from_nodes.py_func(0, mf, l0, l1, l2, F0, vs0 * (1.0 - 1.5 * K.MU_STEP_REL)) == -1.0
    # unchanged load and speed: the node value itself
    assert K._mu_from_nodes.py_func(0, mf, l0, l1, l2, F0, vs0) == pytest.approx(mu0, rel=1e-12)


def test_the_kept_values_are_part_of_the_state():
    """The three kept values per contact and their times live in the saved state (mf, st): a run
    continued in a new simulator from a saved state is the run continued in place, bit for bit (an
    FMU restoring its state, a co-simulation stepping in pieces); with the kept values dropped it
    is not."""
    b = _sim(mu_update="step")
    b.run(1e-3, 2e-5)
    assert b.mf[:, K.MF_MHN].max() == 3.0 and b.st[K.ST_TH0] > b.st[K.ST_TH1] > b.st[K.ST_TH2] > 0.0
    s = b.get_state()
    c = _sim(mu_update="step")
    c.set_state(s)
    rc = c.run(2e-3, 2e-5)
    rb = b.run(2e-3, 2e-5)
    assert np.array_equal(rc["F_mesh"], rb["F_mesh"]) and np.array_equal(c.y, b.y)
    d = _sim(mu_update="step")
    d.set_state(s)
    d.mf[:, K.MF_MHN] = 0.0
    assert not np.array_equal(d.run(2e-3, 2e-5)["F_mesh"], rb["F_mesh"])


def test_mu_update_is_refused_where_the_slopes_are_not_known():
    with pytest.raises(ParameterError, match="'mu_update' = 'step' is invalid with friction_model = 'mixed'"):
        Simulator(resolve("reference_run", overrides=dict(friction_model="mixed")))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        with pytest.raises(ParameterError, match="'mu_update' = 'step' is invalid for gear_type 'hypoid'"):
            Simulator(resolve("hypoid", overrides=dict(mu_update="step")))
    # a law whose mu does not depend on the state is the same either way
    r = {m: _sim(mu_update=m, friction_model="constant", mu_const=0.08).run(5e-4, 5e-5) for m in ("stage", "step")}
    assert np.array_equal(r["stage"]["F_friction"], r["step"]["F_friction"])
    assert math.isfinite(float(r["step"]["F_friction"][-1]))
