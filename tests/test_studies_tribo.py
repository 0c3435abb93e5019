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


def _peak(x, y):
    """The largest sample, or the vertex of the parabola through it and its neighbours."""
    i = int(np.argmax(y))
    if 0 < i < len(x) - 1:
        a, b, c = np.polyfit(x[i - 1:i + 2], y[i - 1:i + 2], 2)
        if a < 0:
            return -b / (2 * a), c - b * b / (4 * a)
    return x[i], y[i]


def test_findings_recomputed_from_the_saved_histories(result):
    """The summary's findings list: every value and verdict from tribo_<point>.npz and sweep.csv, by
    hand (criteria typed in here)."""
    out, s = result
    F = s["findings"]
    assert all(set(f) == {"seed", "finding", "model", "value", "reproduced", "why"} for f in F)
    assert all(f["seed"] == "001" and isinstance(f["reproduced"], bool) and f["why"] for f in F)
    assert len(F) == 4 * 2 + 1  # four per coupled point, the resonance peaks of the table law
    by = {(f["finding"], f["model"].get("point")): f for f in F}
    for name in ("operating", "resonance"):
        d = np.load(out / f"tribo_{name}.npz")
        fl = {k: (np.nanmax(d[k]) - np.nanmin(d[k])) / np.nanmean(d[k]) for k in ("mu_dyn", "mu_static")}
        f = by[("under dynamic load mu fluctuates substantially over a mesh cycle", name)]
        assert f["model"]["w_pinion"] == s["points"][name]["w"] and f["model"]["case"] == "helical_hshl"
        assert f["value"]["mu_t_fluctuation_dynamic"] == pytest.approx(fl["mu_dyn"], rel=1e-9)
        assert f["value"]["mu_t_fluctuation_static"] == pytest.approx(fl["mu_static"], rel=1e-9)
        assert f["reproduced"] == (fl["mu_dyn"] >= 0.1)
        md, ms = d["mu_contacts_dyn"], d["mu_contacts_static"]
        both = np.isfinite(md) & np.isfinite(ms)
        ratio, share = np.nanmean(md) / np.nanmean(ms), np.mean(md[both] < ms[both])
        f = by[("the dynamic mu is generally lower than under static load", name)]
        assert f["value"]["mu_mean_ratio"] == pytest.approx(ratio, rel=1e-9)
        assert f["value"]["share_mu_lower"] == pytest.approx(share, rel=1e-12)
        assert f["reproduced"] == (ratio <= 0.99 and share > 0.5)
        hd, hs = d["h_contacts_dyn"], d["h_contacts_static"]
        ok = np.isfinite(hd) & np.isfinite(hs)
        cv = {k: np.nanstd(h) / np.nanmean(h) for k, h in (("dyn", hd), ("static", hs))}
        f = by[("under dynamic load the film is more variable and thinner at certain instants", name)]
        r = np.min(hd[ok] / hs[ok])
        assert f["value"]["h_ratio_min"] == pytest.approx(r, rel=1e-12)
        assert f["value"]["h_min_cv_dynamic"] == pytest.approx(cv["dyn"], rel=1e-9)
        assert f["value"]["h_min_cv_static"] == pytest.approx(cv["static"], rel=1e-9)
        assert f["reproduced"] == (r < 0.95 and cv["dyn"] > cv["static"])
        Fd, Fs = d["F_mesh_dyn"], d["F_mesh_static"]
        f = by[("the dynamic load oscillates around the nominal static load", name)]
        assert f["value"]["F_mesh_mean_over_static"] == pytest.approx(Fd.mean() / Fs.mean(), rel=1e-9)
        assert f["value"]["F_mesh_min_over_static"] == pytest.approx(Fd.min() / Fs.mean(), rel=1e-6)
        assert f["value"]["F_mesh_max_over_static"] == pytest.approx(Fd.max() / Fs.mean(), rel=1e-6)
        assert f["reproduced"] == (abs(Fd.mean() / Fs.mean() - 1) < 0.05 and Fd.min() < Fs.mean() < Fd.max())
    # the resonance peaks without friction and with the table law, from sweep.csv
    from gearmesh_fmu.studies import runner
    rows = runner.read_csv(out / "sweep.csv")
    w = np.array([r["w"] for r in rows])
    f = by[("coupling the friction makes the resonance peaks more pronounced and shifts them slightly", None)]
    assert f["model"]["friction"].startswith("table law")
    (x0, y0), (x1, y1) = (_peak(w, np.array([r[f"{m}_dte_std"] for r in rows])) for m in ("none", "table"))
    shift, rise = 100 * (x1 / x0 - 1), 100 * (y1 / y0 - 1)
    assert f["value"]["dte_std_peak_speed_shift_pct"] == pytest.approx(shift, abs=1e-6)
    assert f["value"]["dte_std_peak_height_change_pct"] == pytest.approx(rise, abs=1e-6)
    assert f["reproduced"] == (rise >= 1.0 and abs(shift) >= 0.2)
    # the resonance: the film under dynamic load thinner at some instant (0.78 x with the defaults)
    assert by[("under dynamic load the film is more variable and thinner at certain instants",
               "resonance")]["value"]["h_ratio_min"] < 0.95
