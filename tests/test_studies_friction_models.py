"""friction-models study (seed 004): the summary's numbers against independent recomputation."""
from __future__ import annotations

import math

import numpy as np
import pytest

from gearmesh_fmu.studies import friction_models as fm
from gearmesh_fmu.studies import runner
from gearmesh_fmu.studies.timefreq import spwvd, spectrogram


def test_spwvd_of_a_chirp_peaks_on_its_instantaneous_frequency():
    fs = 8000.0
    t = np.arange(0, 0.8, 1 / fs)
    f0, rate = 150.0, 1500.0  # f_i(t) = f0 + rate t
    x = np.cos(2 * np.pi * (f0 * t + 0.5 * rate * t * t))
    tw, f, W = spwvd(x, fs, n_frames=120, lag_half=200, time_half=20)
    inner = (tw > 0.05) & (tw < 0.75)
    ridge = f[np.argmax(W, axis=1)][inner]
    df = f[1] - f[0]
    assert np.max(np.abs(ridge - (f0 + rate * tw[inner]))) <= 2 * df
    # a pure tone: all the energy at its frequency, none at negative/aliased bins
    tw, f, W = spwvd(np.cos(2 * np.pi * 1000.0 * t), fs, n_frames=40, lag_half=128, time_half=10)
    peak = f[np.argmax(W[5:-5].mean(axis=0))]
    assert abs(peak - 1000.0) <= f[1] - f[0]
    ts, fsg, S = spectrogram(x, fs, nperseg=256)
    inner = (ts > 0.05) & (ts < 0.75)
    assert np.max(np.abs(fsg[np.argmax(S, axis=1)][inner] - (f0 + rate * ts[inner]))) <= 2 * (fsg[1] - fsg[0])


@pytest.fixture(scope="module")
def quick(tmp_path_factory):
    out = tmp_path_factory.mktemp("friction_models")
    args = runner.default_args(out=str(out), quick=True, no_progress=True, workers=2)
    for k, v in dict(t_end=None, dt_output=1e-4, mu_const=0.02, set=[], frames=200).items():
        setattr(args, k, v)
    return out, fm.run(args)


def _series(out, name):
    rows = runner.read_csv(out / f"timeseries_{name}.csv")
    return {k: np.array([r[k] for r in rows]) for k in rows[0]}


def _ac_rms(t, x, t_skip):
    # independent of the study's helper: numpy.polyfit on a scaled time axis
    s = t >= t_skip
    u = (t[s] - t[s][0]) / (t[s][-1] - t[s][0])
    c = np.polyfit(u, x[s], 3)
    return math.sqrt(np.mean((x[s] - np.polyval(c, u)) ** 2))


def test_rms_in_summary_equals_rms_from_saved_csv(quick):
    out, s = quick
    assert set(s["runs"]) == ({fm.run_name(f, te) for f in fm.FRICTIONS for te in fm.TES}
                              | {"seed004_" + fm.run_name(f, fm.TES[0]) for f in fm.FRICTIONS})
    for name, m in s["runs"].items():
        d = _series(out, name)
        for sig in fm.SIGNALS:
            ref = _ac_rms(d["t"], d[sig], s["t_skip"])
            assert m[f"rms_{sig}"] == pytest.approx(ref, rel=1e-6, abs=1e-30), (name, sig)
        # the saved acceleration is the derivative of the saved speed
        assert np.allclose(d["alpha1"], np.gradient(d["w1"], d["t"]), rtol=1e-6, atol=1e-6 * np.abs(d["alpha1"]).max())


def test_findings_recomputed_from_the_saved_series(quick):
    """findings (issue 10): per model (our case, the source study's choices), the AC RMS ratios of
    y1 and F_mesh with friction to without, recomputed from the saved time series."""
    out, s = quick
    F = s["findings"]
    assert all(set(f) == {"seed", "finding", "model", "value", "reproduced", "why"} for f in F)
    assert [f["model"]["case"] for f in F] == [fm.CASE] * 3 + [fm.MIRROR_CASE] * 3
    for f in [f for f in F if "speed" in f["finding"]]:
        prefix = "seed004_" if f["model"]["case"] == fm.MIRROR_CASE else ""
        w = {law: _series(out, prefix + f"{law}_te")["w1"][-1] for law in fm.FRICTIONS}
        assert f["value"] == pytest.approx({f"w1_final_{law}": w[law] for law in fm.FRICTIONS}, rel=1e-9)
        assert f["reproduced"] == (bool(prefix) and w["none"] > max(w["constant"], w["xu"]))
    for f in [f for f in F if "speed" not in f["finding"]]:
        prefix = "seed004_" if f["model"]["case"] == fm.MIRROR_CASE else ""
        sig = "y1" if "y1" in f["finding"] else "F_mesh"
        n = _series(out, prefix + "none_te")
        r0 = _ac_rms(n["t"], n[sig], s["t_skip"])
        for law in ("constant", "xu"):
            d = _series(out, prefix + f"{law}_te")
            assert f["value"][f"rms_ratio_{law}_to_none"] == pytest.approx(_ac_rms(d["t"], d[sig], s["t_skip"]) / r0,
                                                                         rel=1e-6)
        assert f["reproduced"] == (f["value"]["rms_ratio_constant_to_none"] < 0.95
                                   and f["value"]["rms_ratio_xu_to_none"] < 0.95)
    # the mirror runs have no damping at all
    assert all(s["runs"][f"seed004_{law}_te"]["mean_tau_drive"] == pytest.approx(230.0) for law in fm.FRICTIONS)
    assert (out / "mirror_time_histories.png").exists()


def test_x1_exactly_zero_without_friction_and_nonzero_with(quick):
    out, s = quick
    for te in fm.TES:
        assert np.all(_series(out, fm.run_name("none", te))["x1"] == 0.0)
        for f in ("constant", "xu"):
            assert np.max(np.abs(_series(out, fm.run_name(f, te))["x1"])) > 1e-10
    assert s["comparisons"]["x1_exactly_zero_without_friction"] is True


def test_z1_vanishes_without_profile_error(quick):
    out, s = quick
    z_no = max(np.max(np.abs(_series(out, fm.run_name(f, "none"))["z1"])) for f in fm.FRICTIONS)
    z_te = min(np.sqrt(np.mean(_series(out, fm.run_name(f, "profile_random"))["z1"] ** 2)) for f in fm.FRICTIONS)
    assert z_no < 1e-15 < 1e-9 < z_te
    assert s["comparisons"]["z1_vanishes_without_profile_error"] is True
    assert s["comparisons"]["max_abs_z1_without_profile_error"] == pytest.approx(z_no, rel=1e-6, abs=1e-30)


def test_comparisons_follow_from_the_rms_table(quick):
    out, s = quick
    rows = {r["run"]: r for r in runner.read_csv(out / "rms.csv")}
    for te, tag in (("profile_random", "with_profile_error"), ("none", "without_profile_error")):
        n, k, x = (rows[fm.run_name(f, te)] for f in fm.FRICTIONS)
        for sig in ("y1", "F_mesh", "alpha1"):
            lowers = k[f"rms_{sig}"] < n[f"rms_{sig}"] and x[f"rms_{sig}"] < n[f"rms_{sig}"]
            assert s["comparisons"][tag][f"friction_lowers_{sig}"] == lowers
            assert s["comparisons"][tag][f"{sig}_rms_ratio_constant_to_none"] == pytest.approx(
                k[f"rms_{sig}"] / n[f"rms_{sig}"], rel=1e-9)


def test_mean_mu_of_the_xu_run(quick):
    out, s = quick
    for te in fm.TES:
        d = _series(out, fm.run_name("xu", te))
        sel = d["t"] >= s["t_skip"]
        assert s["mean_mu_xu"][te] == pytest.approx(np.mean(d["mu_mean"][sel]), rel=1e-6)
        assert 0.0 < s["mean_mu_xu"][te] < 0.15
    dk = _series(out, fm.run_name("constant", "none"))
    sel = (dk["t"] >= s["t_skip"]) & (dk["mu_mean"] > 0)
    assert np.allclose(dk["mu_mean"][sel], 0.02)


def test_plots_written(quick):
    out, s = quick
    for name in ["time_histories.png", "mu_xu.png"] + [f"tf_{sig}.png" for sig in fm.SIGNALS]:
        assert (out / name).stat().st_size > 10_000
    z = np.load(out / "tf_maps.npz")
    # the time-frequency maps cover the mesh-frequency range of the run
    assert z["wvd_f"][-1] >= s["mesh_frequency_final_Hz"]


def test_time_histories_draw_no_noise_and_no_start_up(quick):
    """What time_histories.png draws: only t >= t_skip (the start-up from rest, with its mesh-force
    spike, is left out), and no series of round-off amplitude: z1 without profile error
    (~1e-22 m against ~1e-6 m with it) and x1 without friction are drawn as 0 and noted."""
    out, s = quick
    series = {fm.run_name(f, te): fm._load_series(out, fm.run_name(f, te)) for te in fm.TES for f in fm.FRICTIONS}
    panels = fm.history_panels(series, s["t_skip"])
    for (te, sig), entries in panels.items():
        ref = max(np.max(np.abs(d[sig][d["t"] >= s["t_skip"]])) for d in series.values())
        for e in entries:
            assert e["t"].min() >= s["t_skip"]
            if e["zero"]:
                assert np.all(e["y"] == 0.0) and e["max_abs"] <= 1e-9 * ref
            else:
                assert np.max(np.abs(e["y"])) > 1e-9 * ref
        note = fm.zero_note(entries, sig)
        if sig == "z1" and te == "none":
            # (the symmetric halves' axial forces cancel: exactly, or to round-off)
            assert all(e["zero"] for e in entries) and note.startswith("all three: z1 \u2261 0") and \
                ("round-off" in note or "(exactly)" in note)
        if sig == "x1":
            zero = [e["friction"] for e in entries if e["zero"]]
            assert zero == ["none"] and "(exactly)" in note
    # the start-up transient is where the mesh force's extreme is, and it is not drawn
    for name, d in series.items():
        early = d["t"] < s["t_skip"]
        drawn = [e for e in panels[("profile_random" if name.endswith("_te") else "none", "F_mesh")]
                 if fm.run_name(e["friction"], "profile_random" if name.endswith("_te") else "none") == name][0]
        assert drawn["y"].min() > 0.0
        if name.endswith("_te"):
            assert d["F_mesh"][early].min() < 0.0  # the spike of the start from rest


def test_dominant_frequencies_from_the_signed_time_average(quick):
    out, s = quick
    z = np.load(out / "tf_maps.npz")
    from gearmesh_fmu.studies import timefreq as tf
    series = {fm.run_name(f, te): fm._load_series(out, fm.run_name(f, te)) for te in fm.TES for f in fm.FRICTIONS}
    panels = fm.history_panels(series, s["t_skip"])
    for name, per in s["spwvd_dominant_frequencies_Hz"].items():
        if name.startswith("seed004_"):  # the mirror runs (same code path; their panels are not drawn here)
            continue
        te = "none" if name.endswith("_note") else "profile_random"
        for sig, dom in per.items():
            zero = [e for e in panels[(te, sig)] if fm.run_name(e["friction"], te) == name][0]["zero"]
            if zero:  # exactly 0 or round-off: no dominant frequency of rounding noise
                assert dom == []
                continue
            M = z[f"{name}__wvd_mean_{sig}"]
            assert dom == pytest.approx(tf.dominant_frequencies(z["wvd_f"], M, n=3, f_min=20.0, rel_height=0.05,
                                                                min_sep=40.0))
            info = s["spwvd"]["time_smoothing"][name][sig]
            # the stated cross-term figures belong to the time window used
            assert int(z[f"{name}__time_half_{sig}"]) == info["time_half"]
            assert info["suppressed_above_Hz"] == pytest.approx(tf.suppression_spacing(s["spwvd"]["fs_Hz"], info["time_half"]))
            assert info["time_half"] <= max(info["P_cross"], 1) and info["time_half"] <= max(info["P_rate"], 1)
    # the maps are densities: the frame sum x df is the detrended signal's mean square
    d = _series(out, "none_te")
    sel = d["t"] >= s["t_skip"]
    x = tf.detrend_poly(d["t"][sel], d["y1"][sel])
    W = z["none_te__wvd_y1"].astype(float)
    df = z["wvd_f"][1] - z["wvd_f"][0]
    assert np.mean(W.sum(axis=1)) * df == pytest.approx(np.mean(x * x), rel=0.15)  # f <= 3 kHz kept
