"""The main job as a user runs it: ``gearmesh drivetrain`` (subprocess), its run-up plot, order map
and resonance crossings checked against the data and the linearised model; its option errors;
``gearmesh plot`` of its result; the order map of a library run-up (``gearmesh simulate``)."""
from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parent.parent
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

KEYS = ("speed_rpm", "order", "frequency_hz", "mode_hz", "peak_F_mesh", "peak_dte")


def gm(*args, timeout=600):
    return subprocess.run([sys.executable, "-m", "gearmesh_fmu.cli", *args], capture_output=True,
                          text=True, timeout=timeout, cwd=ROOT)


@pytest.fixture(scope="module")
def main_job(fmu_build, tmp_path_factory):
    """The README's main command, the whole 1 s run-up, with the session's FMUs."""
    out = tmp_path_factory.mktemp("main_job") / "acceleration_run"
    p = gm("drivetrain", "--fmu-dir", str(fmu_build[0]), "--out", str(out), "--no-progress")
    assert p.returncode == 0, p.stderr[-3000:]
    return out, p.stdout, json.loads((out / "summary.json").read_text())


def _detail(out):
    from drivetrain_examples.acceleration_run import read_detail
    return read_detail(out / "acceleration_run_detail.csv")


def _natural_frequencies_hz():
    import warnings
    from gearmesh_fmu import model
    from gearmesh_fmu.parameters import resolve
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        m = model.build_model(resolve("reference_run"))
    return model.natural_frequencies(m) / (2 * math.pi)


def test_main_job_crossings_are_order_times_mesh_frequency_at_a_natural_frequency(main_job):
    out, stdout, s = main_job
    cr = s["crossings"]
    assert cr, s.get("crossings_note")
    d = _detail(out)
    t, w, phi = d["t"], d["w_pinion"], d["phi_pinion"]
    z1 = 29
    assert s["z_pinion"] == z1
    rpm_up = np.maximum.accumulate(w * 60 / (2 * math.pi))
    fn = _natural_frequencies_hz()
    for c in cr:
        assert all(k in c for k in KEYS), c
        # the frequency is the order times the mesh frequency the log shows at that speed
        tc = float(np.interp(c["speed_rpm"], rpm_up, t))
        f_mesh = z1 * float(np.interp(tc, t, w)) / (2 * math.pi)
        assert c["frequency_hz"] == pytest.approx(c["order"] * f_mesh, rel=2e-3)
        # ... within 5 % of a natural frequency of the linearised model, the one it names
        j = int(np.argmin(np.abs(fn - c["frequency_hz"])))
        assert abs(c["frequency_hz"] / fn[j] - 1.0) <= 0.05, c
        assert c["mode_hz"] == pytest.approx(fn[j], rel=1e-9)
        # the amplitudes: a least-squares fit of that order over +-4 mesh cycles of the raw log
        sel = np.abs(t - tc) <= 4.0 / f_mesh
        tau = z1 * phi[sel] / (2 * math.pi)
        X = np.column_stack([np.ones(sel.sum()), t[sel] - tc, np.cos(2 * math.pi * c["order"] * tau),
                             np.sin(2 * math.pi * c["order"] * tau)])
        for sig, key in (("F_mesh", "peak_F_mesh"), ("dte", "peak_dte")):
            co = np.linalg.lstsq(X, d[sig][sel], rcond=None)[0]
            # (0.2: the drive's torque steps every 1 ms add broadband content that this short fit
            # partly absorbs; measured up to 18 % on the weak 2.27 kHz DTE crossing, 0.1 um)
            assert np.hypot(co[2], co[3]) == pytest.approx(c[key], rel=0.2), (c, sig)
    # the resonance visible in the run-up near 0.44 s: order 1 through a natural frequency, the
    # largest mesh-force response of the run
    top = max(cr, key=lambda c: c["peak_F_mesh"])
    assert top["order"] == 1
    assert 0.40 < np.interp(top["speed_rpm"], rpm_up, t) < 0.50
    assert top["peak_F_mesh"] > 2000.0
    # printed for the user, one line per crossing
    assert stdout.count("resonance crossing at") == len(cr)


def test_main_job_plots_mesh_quantities_from_the_high_rate_log(main_job):
    from drivetrain_examples.acceleration_run import _Recorded, gearmesh_parameters, plot_result
    out, _, s = main_job
    for name in ("acceleration_run.png", "acceleration_run_order_map.png"):
        assert (out / name).stat().st_size > 50_000
    rec = _Recorded(out / "acceleration_run.csv")
    d = _detail(out)
    f_mesh_max = 29 * np.max(np.abs(rec["GearMesh.w_pinion"])) / (2 * math.pi)
    assert f_mesh_max > 1400.0  # 3000 rpm x 29 teeth / 60
    _, plotted = plot_result(rec, out / "replot_check.png", detail=d,
                             gp=gearmesh_parameters(s["parameters"]), summary=s)
    assert {"F_mesh", "dte", "mu_mean", "P_loss"} <= set(plotted)
    for name in ("F_mesh", "dte", "mu_mean", "P_loss"):
        tp, yp = plotted[name]
        rate = 1.0 / np.max(np.diff(tp))
        assert rate > 2.0 * f_mesh_max, (name, rate)
        assert len(tp) > 10 * len(rec.time)  # not the 1 ms communication points
        assert np.ptp(yp) > 0
    # the log holds the model outputs only (detail_contacts = false) at the summary's rate
    assert "F_0" not in d and "F_mesh" in d and "phi_pinion" in d
    assert 1.0 / np.median(np.diff(d["t"])) == pytest.approx(s["detail_sample_rate_hz"], rel=1e-6)


def test_main_job_recording_is_its_high_rate_log_at_the_communication_points(main_job):
    """GearMesh's values at each 1 ms communication point are the kernel's output row there, the
    same row the 20 kHz log holds (to the log's 9 digits) -- also at the steps whose slices change
    in their second half (before, 10 % of the points showed the step's own mode instead)."""
    from drivetrain_examples.acceleration_run import _Recorded
    out, _, _ = main_job
    rec = _Recorded(out / "acceleration_run.csv")
    d = _detail(out)
    i = np.searchsorted(d["t"], rec.time - 1e-12)
    assert np.abs(d["t"][i] - rec.time).max() < 1e-9  # every communication point is in the log
    for name in ("F_mesh", "F_friction", "mu_mean", "P_loss", "dte", "n_contacts", "n_stuck",
                 "W_switch", "E_elastic", "E_kinetic", "W_friction"):
        x, y = rec[f"GearMesh.{name}"], d[name][i]
        bad = np.abs(x - y) > 1e-8 * np.abs(x) + 1e-9 * np.abs(x).max()
        assert not bad.any(), (name, int(bad.sum()), rec.time[bad][:5])


def test_main_job_reports_start_up_and_stepping_separately(main_job):
    out, stdout, s = main_job
    tm = s["timing_s"]
    assert tm["start_up"] > 0 and tm["stepping"] > 0 and tm["post_processing"] > 0
    assert tm["total"] >= tm["start_up"] + tm["stepping"]
    assert tm["co_simulation"] == pytest.approx(tm["start_up"] + tm["stepping"], rel=1e-9)
    assert s["real_time_factor_stepping"] == pytest.approx(tm["stepping"] / (1.0 - 1e-3), rel=1e-9)
    line = next(ln for ln in stdout.splitlines() if ln.startswith("co-simulation:"))
    assert f"start-up {tm['start_up']:.2f} s" in line and f"stepping {tm['stepping']:.2f} s" in line


def test_gearmesh_plot_redraws_the_main_job(main_job):
    out, _, _ = main_job
    png = out / "acceleration_run_order_map.png"
    before = png.stat().st_mtime_ns
    png.unlink()
    p = gm("plot", str(out))
    assert p.returncode == 0, p.stderr[-2000:]
    assert "acceleration_run_order_map.png" in p.stdout and "acceleration_run.png" in p.stdout
    assert png.is_file() and png.stat().st_mtime_ns >= before


@pytest.mark.parametrize("args,name", [
    (["--stop-time", "-1"], "--stop-time"),
    (["--step", "0"], "--step"),
    (["--out", "/proc/x"], "--out"),
    (["--step", "abc"], "--step"),
    (["--stop-time", "nan"], "--stop-time"),
    (["--detail-dt", "0.001"], "--detail-dt"),
])
def test_drivetrain_user_errors_are_one_line_exit_2_before_running(args, name, tmp_path):
    fmu_dir = tmp_path / "no_fmus"  # the FMUs would be built here if the run started
    out = ["--out", str(tmp_path / "out")] if "--out" not in args else []
    p = gm("drivetrain", "--fmu-dir", str(fmu_dir), "--no-progress", *out, *args, timeout=120)
    assert p.returncode == 2, (p.returncode, p.stderr)
    lines = p.stderr.strip().splitlines()
    assert len(lines) == 1, p.stderr
    assert lines[0].startswith("gearmesh drivetrain: error:") and name in lines[0]
    assert "Traceback" not in p.stderr and p.stdout == ""
    assert not fmu_dir.exists() and not (tmp_path / "out").exists()


def test_drivetrain_help_names_the_command_and_shows_defaults():
    p = gm("drivetrain", "--help", timeout=120)
    assert p.returncode == 0
    assert p.stdout.startswith("usage: gearmesh drivetrain")
    for opt, default in (("--out", "out/acceleration_run"), ("--stop-time", "1.0"), ("--step", "0.001"),
                         ("--detail-dt", "5e-05"), ("--order", "gauss-seidel")):
        line = p.stdout[p.stdout.index("\n  " + opt):]
        assert f"(default: {default})" in " ".join(line[:400].split()), opt
    for opt in ("--fmu-dir", "--build", "--no-progress", "--no-plot"):  # help text, no default
        seg = p.stdout[p.stdout.index("\n  " + opt) + 3:].splitlines()
        text = seg[0][len(opt):].strip() or seg[1].strip()
        assert len(text.split()) >= 3, (opt, text)


def test_simulate_run_up_writes_its_order_map(tmp_path):
    """A library run-up (herringbone case, mesh stiffness only): order map and crossings beside the
    CSV; each crossing within 5 % of a natural frequency of its model."""
    import warnings
    from gearmesh_fmu import model
    from gearmesh_fmu.parameters import resolve
    out = tmp_path / "run.csv"
    p = gm("simulate", "--case", "herringbone_accel", "--set", "te_model=none", "--t-end", "0.35",
           "--out", str(out), "--no-progress")
    assert p.returncode == 0, p.stderr[-2000:]
    png, js = tmp_path / "run.order_map.png", tmp_path / "run.orders.json"
    assert png.stat().st_size > 50_000 and f"wrote {png}" in p.stdout
    s = json.loads(js.read_text())
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        fn = model.natural_frequencies(model.build_model(
            resolve("herringbone_accel", overrides={"te_model": "none"}))) / (2 * math.pi)
    assert s["crossings"], s
    for c in s["crossings"]:
        assert all(k in c for k in KEYS)
        assert c["frequency_hz"] == pytest.approx(c["order"] * 25 * c["speed_rpm"] / 60, rel=1e-12)
        assert np.min(np.abs(fn / c["frequency_hz"] - 1.0)) <= 0.05
    # a run at constant speed is no run-up: no order map
    out2 = tmp_path / "steady.csv"
    p = gm("simulate", "--case", "helical_stickslip", "--set", "w_pinion_start=100", "--set",
           "load_tau0=2379.3", "--t-end", "0.01", "--out", str(out2), "--no-progress")
    assert p.returncode == 0, p.stderr[-2000:]
    assert not (tmp_path / "steady.order_map.png").exists()
