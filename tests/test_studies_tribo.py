"""gearmesh study tribo-dynamics on a small window: the saved histories against the findings and
statements of summary.json (recomputed from the data), the static-load reference against the torque
balance, the sweep peaks against a parabola through the saved points, the resume and the re-plot."""
import json
import math

import numpy as np
import pytest

from gearmesh_fmu.cli import main
from gearmesh_fmu.studies import tribo_dynamics as td

ARGS = ["--cycles", "1", "--samples-per-cycle", "12", "--warmup-cycles", "10", "--sweep-cycles", "2",
        "--speeds", "470,495,520", "--no-coupled-sweep", "--workers", "1", "--no-progress"]


@pytest.fixture(scope="module")
def result(tmp_path_factory):
    out = tmp_path_factory.mktemp("tribo")
    assert main(["study", "tribo-dynamics", "--out", str(out), *ARGS]) == 0
    return out, json.loads((out / "summary.json").read_text())


def test_summary_points_and_histories(result):
    out, s = result
    assert s["source_studies"] == ["Analysis of Friction Dynamic Characteristics of High-Speed and Heavy-Load "
                                   "Helical Gear Transmission"]
    assert set(s["points"]) == {"operating", "resonance"}
    from gearmesh_fmu.parameters import resolve
    from gearmesh_fmu.model import build_model
    p = resolve("helical_hshl")
    g = build_model(p).geo
    F_n = p["T_drive"] / (g.r_b1 * math.cos(g.beta_b))
    for name, pt in s["points"].items():
        assert pt["converged"] and pt["n_iterations"] == len(pt["iterations"]) >= 2
        assert pt["iterations"][-1]["d_mu"] < 1e-3 and pt["iterations"][-1]["d_F"] < 1e-3
        d = np.load(out / f"tribo_{name}.npz")
        np.testing.assert_allclose(d["F_mesh_static"], F_n, rtol=1e-9)  # the static loads carry the torque
        f = pt["findings"]
        hd, hs = d["h_contacts_dyn"], d["h_contacts_static"]
        ok = np.isfinite(hd) & np.isfinite(hs)
        assert f["h_ratio_min"] == pytest.approx(np.min(hd[ok] / hs[ok]), rel=1e-12)
        md, ms = d["mu_contacts_dyn"], d["mu_contacts_static"]
        both = np.isfinite(md) & np.isfinite(ms)
        assert f["share_mu_lower"] == pytest.approx(np.mean(md[both] < ms[both]), rel=1e-12)
        assert f["dynamic"]["mu_mean"] == pytest.approx(np.nanmean(md), rel=1e-12)
        mt = d["mu_dyn"]
        assert f["dynamic"]["mu_t_fluctuation"] == pytest.approx((np.nanmax(mt) - np.nanmin(mt)) / np.nanmean(mt),
                                                                 rel=1e-12)
        assert f"{100 * f['share_mu_lower']:.0f} %" in s["reproduced"][f"{name}_mu"]
    assert s["settings"]["w_resonance"] == pytest.approx(495, rel=0.01)
    assert s["points"]["resonance"]["findings"]["h_ratio_min"] < 0.95


def test_sweep_peaks_from_the_saved_points(result):
    out, s = result
    rows = s["sweep"]
    assert [r["w"] for r in rows] == [470.0, 495.0, 520.0]
    for m in ("none", "table"):
        y = [r[f"{m}_dte_std"] for r in rows]
        a, b, c = np.polyfit([470.0, 495.0, 520.0], y, 2)
        i = int(np.argmax(y))
        want = -b / (2 * a) if (a < 0 and i == 1) else rows[i]["w"]  # the vertex, or the largest sample
        assert s["sweep_peaks"][m]["dte_std"]["speed"] == pytest.approx(want, rel=1e-9)
    assert "resonance peak" in s["reproduced"]["resonance"]


def test_resume_and_replot(result):
    out, s = result
    for f in ("mu_film_operating.png", "mu_film_resonance.png", "sweep.png", "sweep.csv"):
        assert (out / f).stat().st_size > 0
    (out / "sweep.png").unlink()
    assert main(["plot", str(out)]) == 0 and (out / "sweep.png").exists()
    assert main(["study", "tribo-dynamics", "--out", str(out), *ARGS]) == 0  # every point from the store
    s2 = json.loads((out / "summary.json").read_text())
    assert s2["run"]["computed"] == [] and len(s2["run"]["cached"]) == 5
    assert s2["points"]["resonance"]["findings"] == s["points"]["resonance"]["findings"]


@pytest.mark.parametrize("bad, word", [(["--set", "z_pinion=3"], "z_pinion"), (["--tol", "2"], "tol"),
                                       (["--speeds", "-5"], "--speeds"), (["--samples-per-cycle", "2"],
                                                                           "samples_per_cycle")])
def test_bad_option_one_line_error(capsys, tmp_path, bad, word):
    assert main(["study", "tribo-dynamics", "--out", str(tmp_path), *ARGS, *bad]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and word in err[0]
