"""The friction law ``ehl`` (friction_model 4: the steady-EHL mu table interpolated per contact in
the kernel) and the prescribed per-contact mu (internal law 5, the coupled iteration's law).

Independent numbers: the table function of ``ehl.py`` (the kernel's flat copy must agree with it),
the steady solver itself (the table's interpolation error along the contact states of a run), the
constant law (a prescribed constant mu must reproduce it), the prescribed values (exact at the
nodes)."""
from __future__ import annotations

import math
import warnings

import numpy as np
import pytest

from gearmesh_fmu import ehl, ehl_law
from gearmesh_fmu import kernel as K
from gearmesh_fmu.friction import LAW_PRESCRIBED
from gearmesh_fmu.parameters import ParameterError, resolve
from gearmesh_fmu.simulation import Simulator
from gearmesh_fmu.tribo import contact_states

ROUGH = ehl.ehl_params(sigma=0.4e-6)


def _sim(**ov):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        p = resolve("helical_hshl", overrides=ov)
        sim = Simulator(p)
    sim.initialize(p["T_drive"])
    return sim


def _period(sim):
    return 2 * math.pi / (sim.p["w_pinion_start"] * sim.model.geo.z1)


def test_flat_table_is_the_table_function():
    """ehl_table_mu_flat (the kernel's layout: one float array at an offset) == ehl_table_mu,
    inside, at and outside the table's box, at SR below its first node, for reversed sliding."""
    T = ehl.build_table(ROUGH, w_range=(1e5, 1e6), ue_range=(2.0, 20.0), R_range=(0.01, 0.04), n_w=4, n_ue=4,
                        n_R=3)
    flat = np.concatenate([np.full(7, -1.0), ehl.pack_table(T)])  # at an offset, as in fp
    rng = np.random.default_rng(3)
    for _ in range(300):
        w = 10 ** rng.uniform(4.5, 6.5)
        ue = 10 ** rng.uniform(0, 1.6) * rng.choice([-1, 1])
        R = 10 ** rng.uniform(-2.2, -1.2)
        vs = ue * rng.choice([0.0, 1e-6, 1e-3, 0.05, 0.5, 3.0]) * rng.choice([-1, 1])
        a = ehl.ehl_table_mu(w, R, vs, ue, T.ax, T.tab)
        b = ehl.ehl_table_mu_flat(w, R, vs, ue, flat, 7)
        assert b[0] == pytest.approx(a[0], rel=1e-13, abs=1e-300) and b[1] == pytest.approx(a[1], rel=1e-13)
    assert ehl.ehl_table_mu_flat(0.0, 0.02, 1.0, 10.0, flat, 7) == (0.0, 0.0)


@pytest.mark.parametrize("w_pinion, in_range_error", [(200.0, 0.005), (500.0, 0.12)])
def test_kernel_ehl_law_is_the_case_table_and_the_solver(w_pinion, in_range_error):
    """friction_model 'ehl' on helical_hshl: the mu the kernel records per contact is the case
    table evaluated at the recorded contact state (to round-off), and that table is within the
    measured interpolation error of the steady solver at the loaded contacts (docs/ehl.md, 60
    samples: 0.29 % at the operating point; 9.6 % at the mesh-mode resonance, 500 rad/s, where
    contacts unload to w ~ 10^4 N/m; below the table's lowest load the edge value is used, and the
    friction force error stays below 1 % of the mean)."""
    sim = _sim(friction_model="ehl", w_pinion_start=w_pinion)
    Tm = _period(sim)
    sim.run(10 * Tm, dt_output=10 * Tm)
    res = sim.run(sim.t + Tm, dt_output=Tm / 40, contacts=True)
    st = contact_states(sim.model, res)
    T = ehl_law.case_table(sim.p, sim.model.geo)
    loaded = np.isfinite(st["s"]) & (st["F"] > 0)
    idx = np.argwhere(loaded)
    assert idx.shape[0] > 200
    for i, c in idx:
        m, _ = ehl.ehl_table_mu(st["w"][i, c], st["R"][i, c], st["vs"][i, c], st["ue"][i, c], T.ax, T.tab)
        assert st["mu"][i, c] == pytest.approx(m, rel=1e-12)
    ep = ehl.ehl_params(sim.p)
    w_lo = T.axes()[0][0]
    rng = np.random.default_rng(5)
    err, fric_err = [], []
    for i, c in idx[rng.choice(idx.shape[0], 25, replace=False)]:
        s = ehl.solve_steady(st["w"][i, c], st["R"][i, c], abs(st["ue"][i, c]), abs(st["sr"][i, c]), ep)
        assert s.converged
        e = st["mu"][i, c] / s.mu - 1
        fric_err.append(abs(st["mu"][i, c] - s.mu) * st["F"][i, c])
        if st["w"][i, c] >= w_lo:
            err.append(e)
    assert len(err) > 15 and np.max(np.abs(err)) < in_range_error
    mean_friction = np.mean((st["mu"] * st["F"])[loaded])
    assert np.max(fric_err) < 0.01 * mean_friction


def test_table_ranges_cover_the_case():
    """The automatic ranges: R over the whole path of contact (hand formula of the reduced normal
    radius at its ends), u_e over the speed range, w from 4 x the nominal line load down 3 decades."""
    p = resolve("helical_hshl", overrides=dict(friction_model="ehl"))
    sim = Simulator(p)
    g = sim.model.geo
    r = ehl_law.table_ranges(p, g)
    cb = math.cos(g.beta_b)
    R_end = [(g.T1A + s) * (g.T1T2 - g.T1A - s) / g.T1T2 / cb for s in (0.0, g.g_alpha)]
    assert r["R_range"][0] <= min(R_end) and r["R_range"][1] >= max(R_end)
    assert r["w_range"][1] / r["w_range"][0] == pytest.approx(1000.0)
    F_n = p["T_drive"] / (g.r_b1 * cb)
    L_mean = g.eps_alpha * p["face_width"] / cb  # mean total contact-line length (>= the shortest)
    assert r["w_range"][1] >= 4 * F_n / L_mean
    u_op = 0.5 * p["w_pinion_start"] * (g.T1A + (g.T1T2 - g.T1A) * g.r_b1 / g.r_b2)  # at the path's start
    assert r["ue_range"][0] < u_op < r["ue_range"][1]


def _prescribe(sim, times, mu):
    m = sim.model
    m.fp = ehl_law.attach_prescribed(m.fp, times, mu)
    m.ip[K.IP_LAW] = LAW_PRESCRIBED
    m.ip[K.IP_FREEZE] = 1
    sim.M = m.M


def test_prescribed_constant_mu_reproduces_the_constant_law():
    """Law 5 with mu = 0.03 at every node and contact gives the run of friction_model 'constant'
    with mu_const = 0.03 (the same arithmetic on the same values: to round-off)."""
    a = _sim(friction_model="constant", mu_const=0.03)
    b = _sim(friction_model="ehl")
    Tm = _period(a)
    t_end = 3 * Tm
    times = np.linspace(0.0, t_end, 31)
    _prescribe(b, times, np.full((times.size, b.model.n_contacts), 0.03))
    b.initialize(b.p["T_drive"])
    ra = a.run(t_end, dt_output=Tm / 20)
    rb = b.run(t_end, dt_output=Tm / 20)
    for k in ("F_mesh", "dte", "F_friction", "W_friction"):
        np.testing.assert_allclose(rb.data[k], ra.data[k], rtol=1e-9, atol=1e-12 * np.abs(ra.data[k]).max())


def test_prescribed_mu_is_exact_at_its_nodes():
    """A prescribed mu varying per contact and node: the kernel's mu at the node times (the output
    times) is the node value bit for bit at every loaded contact; between nodes it is linear."""
    b = _sim(friction_model="ehl")
    Tm = _period(b)
    dt = Tm / 10
    times = b.run(20 * dt, dt_output=dt).data["t"]  # the output times (as the coupling takes them)
    nc = b.model.n_contacts
    rng = np.random.default_rng(11)
    mu = rng.uniform(0.005, 0.05, (times.size, nc))
    _prescribe(b, times, mu)
    b.initialize(b.p["T_drive"])
    res = b.run(20 * dt, dt_output=dt, contacts=True)
    assert np.array_equal(res.data["t"], times)
    F = res.contacts[:, :, K.COUT_NAMES.index("F")]
    got = res.contacts[:, :, K.COUT_NAMES.index("mu")]
    on = F != 0
    assert on.sum() > 100
    assert np.array_equal(got[on], mu[on])
    # halfway between two nodes: the mean of the node values
    b.initialize(b.p["T_drive"])
    res = b.run(19.5 * dt, dt_output=0.5 * dt, contacts=True)
    F = res.contacts[1::2, :, K.COUT_NAMES.index("F")]
    got = res.contacts[1::2, :, K.COUT_NAMES.index("mu")]
    want = 0.5 * (mu[:-1] + mu[1:])[:got.shape[0]]
    on = F != 0
    np.testing.assert_allclose(got[on], want[on], rtol=1e-12)


def test_bad_inputs():
    fp = np.zeros(30)
    with pytest.raises(ParameterError, match="strictly increasing"):
        ehl_law.attach_prescribed(fp, [0.0, 0.0], np.zeros((2, 3)))
    with pytest.raises(ParameterError, match="do not match"):
        ehl_law.attach_prescribed(fp, [0.0, 1.0], np.zeros((3, 3)))
    with pytest.raises(ParameterError, match=">= 0"):
        ehl_law.attach_prescribed(fp, [0.0, 1.0], -np.ones((2, 3)))
    from gearmesh_fmu.model import build_model
    with pytest.raises(ParameterError, match="'friction_model' = 'ehl' is invalid for gear_type = 'hypoid'"):
        build_model(resolve("hypoid", overrides=dict(friction_model="ehl")))
