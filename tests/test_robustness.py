"""Robustness inside the declared parameter ranges (issue 14): no NaN, no hang, clear refusals.

The named cases of the issue are regression tests here; the property-based sweep over the
declared ranges is ``test_fuzz.py``, the FMU-level cases and the instantiate/free soak are in
``test_fmu_robustness.py``.
"""
from __future__ import annotations

import math
import warnings

import numpy as np
import pytest

from gearmesh_fmu import kernel as K
from gearmesh_fmu.parameters import resolve
from gearmesh_fmu.simulation import Simulator, simulate

pytestmark = pytest.mark.filterwarnings("ignore:profile shifts")

FRICTION_OUTPUTS = ("F_friction", "M_friction_pinion", "M_friction_gear", "mu_mean", "P_loss")


# ------------------------------------------------------------------------------------------------
# item 4: the stick solve with a singular (rank <= 2) matrix
# ------------------------------------------------------------------------------------------------
def _spec_matrix(r1, r2, J1, J2, m1, m2):
    """A_ab = 1/m1 + 1/m2 + rho1_a rho1_b / J1 + rho2_a rho2_b / J2, assembled as SPEC 7 writes it."""
    return 1 / m1 + 1 / m2 + np.outer(r1, r1) / J1 + np.outer(r2, r2) / J2


def _kernel_stick_forces(r1, r2, b, J1, J2, m1, m2):
    n = r1.size
    cw = np.zeros((n, K.N_CW))
    cw[:, K.CW_RHO1] = r1
    cw[:, K.CW_RHO2] = r2
    idx = np.arange(n, dtype=np.int64)
    out = np.array(b, dtype=float)
    K._stick_forces(cw, idx, out, n, J1, J2, m1, m2)
    return out


@pytest.mark.parametrize("case", ["two distinct", "many distinct", "herringbone twins", "one position",
                                  "single"])
def test_stick_forces_are_the_minimum_norm_solution(case):
    """The kernel's stick forces equal numpy's pseudo-inverse solution pinv(A) b of the SPEC 7
    system (A assembled independently), which is singular for > 2 contacts or coincident ones, and
    keep every stuck contact's sliding acceleration at the required value (A f = b)."""
    rng = np.random.default_rng(7)
    T1T2, J1, J2, m1, m2 = 0.12, 0.8, 9.5, 40.0, 210.0
    r1 = {"two distinct": np.array([0.041, 0.058]),
          "many distinct": rng.uniform(0.03, 0.07, 9),
          "herringbone twins": np.repeat(rng.uniform(0.03, 0.07, 4), 2),
          "one position": np.full(5, 0.052),
          "single": np.array([0.047])}[case]
    r2 = T1T2 - r1
    # a consistent right-hand side: sliding speed and body accelerations are common, so b is affine
    # in rho1 (plus rounding-level noise, which the least-squares solution absorbs)
    b = 3.0 - 250.0 * r1 + 1e-12 * rng.standard_normal(r1.size)
    if case in ("one position", "single"):
        b = np.full(r1.size, 3.0 - 250.0 * r1[0])
    A = _spec_matrix(r1, r2, J1, J2, m1, m2)
    f = _kernel_stick_forces(r1, r2, b, J1, J2, m1, m2)
    f_ref = np.linalg.pinv(A, rcond=1e-10) @ b
    assert np.all(np.isfinite(f))
    np.testing.assert_allclose(f, f_ref, rtol=1e-7, atol=1e-9 * np.abs(f_ref).max())
    np.testing.assert_allclose(A @ f, b, rtol=1e-9, atol=1e-9 * np.abs(b).max())
    if case == "herringbone twins":  # the two halves of a twin pair share the force equally
        np.testing.assert_allclose(f[0::2], f[1::2], rtol=1e-12)


@pytest.mark.parametrize("gear_type", ["helical", "herringbone"])
def test_start_from_rest_with_stick_slip_has_finite_friction_outputs(gear_type):
    """Issue 14 item 4: a herringbone with stick-slip gave NaN F_friction, M_friction_*, mu_mean and
    P_loss at t = 0 (every contact starts stuck, the stick matrix is singular)."""
    p = resolve(overrides=dict(gear_type=gear_type, stick_slip=True, t_end=2e-3, dt_output=2e-4))
    r = simulate(p)
    for k in FRICTION_OUTPUTS:
        assert np.all(np.isfinite(r[k])), (k, r[k][:3])
    sim = Simulator(p)
    sim.use_input_torques()
    sim.initialize(p["T_drive"], 0.0)
    out = sim.outputs()  # what the FMU reports right after initialisation
    assert all(math.isfinite(out[k]) for k in FRICTION_OUTPUTS), out


@pytest.mark.parametrize("gear_type", ["helical", "herringbone"])
def test_balanced_start_from_rest_stays_stuck_and_at_rest(gear_type):
    """Drive and load torques in static balance from rest: every loaded contact sticks, the needed
    friction is ~0 and the gears stay at rest (before the fix the herringbone's NaN stick forces
    released every contact and set it moving at 0.026 rad/s)."""
    p = resolve(overrides=dict(gear_type=gear_type, stick_slip=True, T_drive=1000.0,
                               load_tau0=1000.0 * 69 / 29, t_end=2e-3, dt_output=5e-4))
    r = simulate(p)
    n_loaded = r["n_contacts"][0]
    assert n_loaded > 2 and np.all(r["n_stuck"] == n_loaded)
    assert np.max(np.abs(r["w_pinion"])) < 1e-12
    assert np.max(np.abs(r["F_friction"])) < 1e-9 * r["F_mesh"][0]
    assert np.max(r["mu_mean"]) < 1e-12
