"""gearmesh study hypoid (--quick): files and findings, every comparison number recomputed here from
the saved signals, the runs' operating points (speed held, torque carried by the mesh), resume and
re-plot."""
import json
import math

import numpy as np
import pytest

from gearmesh_fmu.cli import main
from gearmesh_fmu.studies import runner

SIGNALS = ("delta", "dte", "F_mesh_x", "F_mesh_y", "F_mesh_z")


@pytest.fixture(scope="module")
def result(tmp_path_factory):
    out = tmp_path_factory.mktemp("hypoid")
    assert main(["study", "hypoid", "--quick", "--out", str(out), "--workers", "1", "--no-progress"]) == 0
    return out, json.loads((out / "summary.json").read_text())


def test_files_grid_and_findings(result):
    out, S = result
    assert S["study"] == "hypoid"
    assert S["source_studies"] == ["Effect of Time-Varying Friction on Hypoid Bevel Gear Dynamics"]
    for f in ("points.csv", "mu_cycle.csv", "mu_cycle.png", "mu_trends.png", "dynamics.png"):
        assert (out / f).is_file()
    st = S["settings"]
    assert len(S["points"]) == len(st["series"]) * len(st["speeds"]) * len(st["torques"]) == 4
    F = S["findings"]
    assert [f["finding"] for f in F] == ["mu_mix varies little over a mesh cycle", "mean mu falls notably with speed",
                                         "mean mu rises very slightly with load"] + [
        "the dynamic response is barely changed by time-varying vs constant mu"] * 2
    assert all(set(f) == {"seed", "finding", "model", "value", "reproduced", "why"} for f in F)
    assert all(f["seed"] == "002" and isinstance(f["reproduced"], bool) and f["why"] for f in F)
    assert all(f["model"]["case"] == "hypoid" and f["model"]["series"] == "seed" and f["model"]["friction_model"]
               == "mixed" and f["model"]["roughness"] == pytest.approx(0.07e-6) for f in F)
    assert [f["model"].get("compared_with", {}).get("mu_const") for f in F] == [
        None, None, None, "the mean of mu_mix at each point", 0.1]
    # the one-line statement names every finding and its verdict
    for f in F:
        assert f"{f['finding']} [seed" in S["statement"]
    assert S["statement"].count("not reproduced") == sum(not f["reproduced"] for f in F)


def _rms(x):
    return float(np.sqrt(np.mean(np.square(x))))


def test_numbers_recomputed_from_the_saved_signals(result):
    out, S = result
    for pt in S["points"]:
        d = runner.load_point(out, pt["key"])
        mu = d["mu"]
        assert pt["mu_mean"] == pytest.approx(mu.mean(), rel=1e-12)
        assert d["cavg_mu"] == pytest.approx(mu.mean(), rel=1e-12)
        # fold onto the mesh phase (pinion angle x 10 / 2 pi), 50 bins
        b = np.minimum((d["phase"] * 50).astype(int), 49)
        curve = np.array([mu[b == i].mean() for i in range(50) if np.any(b == i)])
        assert pt["mu_cycle_p2p_pct"] == pytest.approx(100 * (curve.max() - curve.min()) / mu.mean(), rel=1e-9)
        for run in ("c01", "cavg"):
            for s in SIGNALS:
                a, m = d[f"{run}_{s}"], d[f"mixed_{s}"]
                va, vm = a - a.mean(), m - m.mean()
                assert pt[f"{run}_{s}_rms_change_pct"] == pytest.approx(100 * (_rms(vm) - _rms(va)) / _rms(va),
                                                                         rel=1e-9, abs=1e-9)
                assert pt[f"{run}_{s}_diff_rms_pct"] == pytest.approx(100 * _rms(vm - va) / _rms(va), rel=1e-9)
        # the operating point: speed held by the PI drive, the load torque carried by the mesh
        w = pt["rpm"] * 2 * math.pi / 60
        assert np.abs(d["mixed_w_pinion"] / w - 1).max() < 0.01
        lam_p = 0.02516085901983452  # directional rotation radius of the case (tests/test_hypoid.py)
        assert d["F_mesh"].mean() == pytest.approx(pt["torque"] / lam_p, rel=0.03)
        assert d["mixed_tau_drive"].mean() > pt["torque"]  # the drive also covers the friction loss


def test_findings_recomputed_from_points_csv(result):
    """Every finding's value and verdict from points.csv and the saved signals, by hand (criteria
    typed in here)."""
    out, S = result
    rows = runner.read_csv(out / "points.csv")
    P = {(r["rpm"], r["torque"]): r for r in rows if r["series"] == "seed"}
    F = {(f["finding"], (f["model"].get("compared_with") or {}).get("mu_const")): f for f in S["findings"]}
    # mu_mix over a mesh cycle, folded by hand from the saved samples
    p2p = []
    for pt in S["points"]:
        d = runner.load_point(out, pt["key"])
        b = np.minimum((d["phase"] * 50).astype(int), 49)
        curve = np.array([d["mu"][b == i].mean() for i in range(50) if np.any(b == i)])
        p2p.append(100 * (curve.max() - curve.min()) / d["mu"].mean())
        assert P[(pt["rpm"], pt["torque"])]["mu_cycle_p2p_pct"] == pytest.approx(p2p[-1], rel=1e-9)
    f = F[("mu_mix varies little over a mesh cycle", None)]
    assert f["value"]["mu_cycle_p2p_pct_largest"] == pytest.approx(max(p2p), rel=1e-9)
    assert f["value"]["mu_cycle_p2p_pct_smallest"] == pytest.approx(min(p2p), rel=1e-9)
    assert f["reproduced"] == (max(p2p) < 20)
    # mean mu against speed and load
    fall = {T: P[(5000.0, T)]["mu_mean"] / P[(1000.0, T)]["mu_mean"] - 1 for T in (50.0, 2000.0)}
    f = F[("mean mu falls notably with speed", None)]
    assert f["value"]["speeds"] == [1000.0, 5000.0]
    for T, v in fall.items():
        assert f["value"]["rel_change_at_torque"][f"{T:g}"] == pytest.approx(v, rel=1e-9)
    assert f["reproduced"] == all(v <= -0.1 for v in fall.values())
    rise = {w: P[(w, 2000.0)]["mu_mean"] / P[(w, 50.0)]["mu_mean"] - 1 for w in (1000.0, 5000.0)}
    f = F[("mean mu rises very slightly with load", None)]
    assert f["value"]["rel_change_largest"] == pytest.approx(max(rise.values()), rel=1e-9)
    assert f["reproduced"] == all(0 < v <= 0.3 for v in rise.values())
    # the dynamic response: vibration RMS changes recomputed from the saved signals of both runs
    for run, mu_c in (("cavg", "the mean of mu_mix at each point"), ("c01", 0.1)):
        f = F[("the dynamic response is barely changed by time-varying vs constant mu", mu_c)]
        worst = {s: 0.0 for s in SIGNALS}
        for pt in S["points"]:
            d = runner.load_point(out, pt["key"])
            for s in SIGNALS:
                a, m = d[f"{run}_{s}"], d[f"mixed_{s}"]
                ch = 100 * abs(_rms(m - m.mean()) - _rms(a - a.mean())) / _rms(a - a.mean())
                worst[s] = max(worst[s], ch)
        for s in SIGNALS:
            assert f["value"]["max_abs_rms_change_pct"][s] == pytest.approx(worst[s], rel=1e-6, abs=1e-9)
        assert f["value"]["worst_abs_rms_change_pct"] == pytest.approx(max(worst.values()), rel=1e-6)
        assert f["reproduced"] == (max(worst.values()) < 5)
    # the seed's lubricant: full film or near it, mu far below 0.1; the mean as the constant
    # reproduces the study's comparison, mu = 0.1 (10-20 x the mean) does not (quick run)
    assert all(p["lambda_mean"] > 1.0 and p["mu_mean"] < 0.02 for p in S["points"])
    assert F[("the dynamic response is barely changed by time-varying vs constant mu", 0.1)]["reproduced"] is False


def test_resume_and_replot(result):
    out, S = result
    assert main(["study", "hypoid", "--quick", "--out", str(out), "--workers", "1", "--no-progress"]) == 0
    S2 = json.loads((out / "summary.json").read_text())
    assert S2["run"]["computed"] == [] and len(S2["run"]["cached"]) == 4
    assert S2["points"] == S["points"]
    (out / "mu_trends.png").unlink()
    assert main(["plot", str(out)]) == 0
    assert (out / "mu_trends.png").is_file()
