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
    statements = [f["statement"] for f in S["findings"]]
    assert statements == ["mu_mix varies little over a mesh cycle", "mean mu falls notably with speed",
                          "mean mu rises very slightly with load"] + [
        "the dynamic response is barely changed by time-varying vs constant mu"] * 2
    assert all(isinstance(f["reproduced"], bool) and f["detail"] for f in S["findings"])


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


def test_findings_follow_the_numbers(result):
    _, S = result
    P = {(p["rpm"], p["torque"]): p for p in S["points"]}
    F = {(f["statement"], f.get("comparison")): f for f in S["findings"]}
    p2p = max(p["mu_cycle_p2p_pct"] for p in S["points"])
    assert F[("mu_mix varies little over a mesh cycle", None)]["reproduced"] == (p2p < 20)
    falls = all(P[(5000.0, T)]["mu_mean"] < 0.9 * P[(1000.0, T)]["mu_mean"] for T in (50.0, 2000.0))
    assert F[("mean mu falls notably with speed", None)]["reproduced"] == falls
    cavg = max(abs(p[f"cavg_{s}_rms_change_pct"]) for p in S["points"] for s in SIGNALS)
    assert F[("the dynamic response is barely changed by time-varying vs constant mu", "cavg")]["reproduced"] \
        == (cavg < 5)
    # the seed's lubricant: full film or near it, mu far below 0.1
    assert all(p["lambda_mean"] > 1.0 and p["mu_mean"] < 0.02 for p in S["points"])


def test_resume_and_replot(result):
    out, S = result
    assert main(["study", "hypoid", "--quick", "--out", str(out), "--workers", "1", "--no-progress"]) == 0
    S2 = json.loads((out / "summary.json").read_text())
    assert S2["run"]["computed"] == [] and len(S2["run"]["cached"]) == 4
    assert S2["points"] == S["points"]
    (out / "mu_trends.png").unlink()
    assert main(["plot", str(out)]) == 0
    assert (out / "mu_trends.png").is_file()
