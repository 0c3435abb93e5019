"""The coupled tribo-dynamic iteration (gearmesh_fmu/tribo.py): dynamics with mu^(k)(t) -> contact
load histories -> transient EHL along the path of contact -> mu^(k+1)(t), on helical_hshl (the
pair of "Analysis of Friction Dynamic Characteristics of High-Speed and Heavy-Load Helical Gear
Transmission", seed 001), its static-load reference and the study's comparisons.

Independent numbers: the torque balance (static contact loads sum to T / (r_b1 cos beta_b); the
dynamic mesh force has that mean), the energy balance of every iteration, the fixed point (the
kernel uses exactly the mu the EHL gave), the mesh-mode frequency of the linearised structure
(``model.modes``: the resonance of the sweep), hand-made arrays for the bookkeeping."""
from __future__ import annotations

import math
import warnings

import numpy as np
import pytest

from gearmesh_fmu import tribo
from gearmesh_fmu.model import build_model, modes
from gearmesh_fmu.parameters import ParameterError, resolve


def _p(**ov):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return resolve("helical_hshl", overrides=ov)


def test_passages_and_out_of_mesh_fill():
    m = np.array([[0, 1], [1, 1], [1, 0], [0, 0], [1, 0], [0, 1]], dtype=bool)
    assert tribo.passages(m) == [(0, 1, 3), (0, 4, 5), (1, 0, 2), (1, 5, 6)]
    mu = np.where(m, np.arange(12.0).reshape(6, 2), np.nan)
    f = tribo.fill_out_of_mesh(mu, m)
    # contact 0: samples 0 <- 1 (nearest), 3 <- 2 (tie: the earlier), 5 <- 4
    np.testing.assert_array_equal(f[:, 0], [2, 2, 4, 4, 8, 8])
    np.testing.assert_array_equal(f[:, 1], [1, 3, 3, 3, 11, 11])
    assert np.all(tribo.fill_out_of_mesh(mu, np.zeros_like(m)) == 0)


def test_static_contact_loads_balance_the_drive_torque():
    """At every angle of two mesh cycles (tooth pairs and slices entering and leaving) the static
    contact loads carry T_drive: sum F_c = T / (r_b1 cos beta_b); unloaded contacts carry 0."""
    p = _p()
    g = build_model(p).geo
    Tm = 2 * math.pi / g.z1
    th = np.linspace(0.0, 2 * Tm, 23) + 0.1234
    F = tribo.static_contact_loads(p, th / p["w_pinion_start"], th)
    F_n = p["T_drive"] / (g.r_b1 * math.cos(g.beta_b))
    np.testing.assert_allclose(F.sum(axis=1), F_n, rtol=1e-9)
    assert np.all(F >= 0) and np.all((F > 0).sum(axis=1) >= 10)


def test_coupled_iteration_converges_with_a_closed_energy_balance():
    """helical_hshl at its operating point: the iteration converges (largest relative change of mu
    and of F_mesh < 1e-3) in a few iterations; every iteration's energy balance closes; the last
    dynamics used exactly the mu of the previous EHL pass (at the nodes), and the mean mesh force
    is the torque balance's."""
    p = _p()
    s = tribo.CouplingSettings(cycles=2, warmup_cycles=10, samples_per_cycle=20, max_iterations=6)
    r = tribo.coupled_iteration(p, s, keep_history=True)
    assert r.converged and 2 <= len(r.iterations) <= 4
    last = r.iterations[-1]
    assert last["d_mu"] < 1e-3 and last["d_F"] < 1e-3
    for it in r.iterations:
        assert abs(it["energy_residual"]) < 1e-6
        assert it["ehl_not_converged"] == 0
    # the first iteration starts from the table law: its change is the table's error against the
    # transient solver, about 1 % here
    assert 1e-3 < r.iterations[0]["d_mu"] < 0.05
    (d1, e1), (d2, _) = r.history[-2], r.history[-1]
    on = d2.in_mesh & (d2.F != 0)
    np.testing.assert_array_equal(d2.mu[on], tribo.fill_out_of_mesh(np.where(d1.in_mesh, e1.mu, np.nan),
                                                                    d1.in_mesh)[on])
    g = build_model(r.params).geo
    F_n = p["T_drive"] / (g.r_b1 * math.cos(g.beta_b))
    assert np.mean(r.dynamics.F_mesh) == pytest.approx(F_n, rel=5e-3)
    assert r.summary()["converged"] is True


def test_findings_under_dynamic_load_at_the_mesh_resonance():
    """At the mesh-mode resonance (500 rad/s) the dynamic load swings far around the static one:
    against the same EHL along the static contact loads, the film is thinner at some instants and
    more variable, and mu fluctuates over the mesh cycle (findings of the source study; the measured
    values are in docs/ehl.md)."""
    p = _p(w_pinion_start=500.0)
    s = tribo.CouplingSettings(cycles=1, warmup_cycles=30, samples_per_cycle=25, max_iterations=5)
    r = tribo.coupled_iteration(p, s)
    assert r.converged
    sr = tribo.static_reference(r)
    g = build_model(r.params).geo
    F_n = p["T_drive"] / (g.r_b1 * math.cos(g.beta_b))
    np.testing.assert_allclose(sr.F.sum(axis=1), F_n, rtol=1e-9)
    f = tribo.findings(r, sr)
    assert f["dynamic"]["F_mesh_max"] > 1.5 * F_n  # a resonance
    assert f["h_ratio_min"] < 0.95 and f["h_ratio_max"] > 1.05
    assert f["dynamic"]["h_min_cv"] > f["static"]["h_min_cv"]
    assert f["dynamic"]["mu_t_fluctuation"] > 0.1
    # whether the mean mu is lower than under static load depends on the window here (docs/ehl.md)
    assert 0.8 < f["mu_mean_ratio"] < 1.2


def test_sweep_resonance_at_the_mesh_mode_and_the_friction_effect():
    """A short speed sweep without friction and with the table law: the DTE amplitude peaks where
    the mesh frequency z1 w / 2 pi meets the mesh mode of the linearised structure (the highest
    mode, within 3 %); friction changes the peak's height by well under 1 % (measured -0.1 %)."""
    p = _p()
    f_mode = max(modes(build_model(p))["frequencies_hz"])
    w_mode = 2 * math.pi * f_mode / 21
    s = tribo.CouplingSettings(cycles=6, warmup_cycles=30, samples_per_cycle=25)
    out = tribo.speed_sweep(p, [0.95 * w_mode, w_mode, 1.05 * w_mode], modes=("none", "table"), settings=s)
    for m in ("none", "table"):
        assert out["peaks"][m]["dte_std"]["speed"] == pytest.approx(w_mode, rel=0.03)
    h0 = out["peaks"]["none"]["dte_std"]["value"]
    h1 = out["peaks"]["table"]["dte_std"]["value"]
    assert abs(h1 / h0 - 1) < 0.01


def test_bad_settings_and_pairs():
    with pytest.raises(ParameterError, match="samples_per_cycle"):
        tribo.CouplingSettings(samples_per_cycle=2).check()
    with pytest.raises(ParameterError, match="initial"):
        tribo.CouplingSettings(initial="steady").check()
    with pytest.raises(ParameterError, match="w_pinion_start"):
        tribo.coupled_iteration(_p(w_pinion_start=0.0), tribo.CouplingSettings(cycles=1, warmup_cycles=0))


def test_zero_and_table_starts_reach_the_same_fixed_point():
    """mu^(0) = 0 (the source study's start) and mu^(0) from the table law converge to the same
    mu(t) and mesh force (to the tolerance)."""
    p = _p()
    out = {}
    for start in ("zero", "table"):
        s = tribo.CouplingSettings(cycles=1, warmup_cycles=5, samples_per_cycle=10, initial=start)
        out[start] = tribo.coupled_iteration(p, s)
        assert out[start].converged
    a, b = out["zero"], out["table"]
    assert a.iterations[0]["d_mu"] == pytest.approx(1.0)  # from mu = 0
    on = a.dynamics.in_mesh & (a.dynamics.F > 0)
    assert np.max(np.abs(a.ehl.mu[on] - b.ehl.mu[on])) < 2e-3 * np.max(b.ehl.mu[on])
    assert np.max(np.abs(a.dynamics.F_mesh - b.dynamics.F_mesh)) < 2e-3 * np.max(b.dynamics.F_mesh)
