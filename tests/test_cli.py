"""The command line as a user runs it (subprocesses), including the README's main command."""
import json
import math
import subprocess
import sys

import numpy as np
import pytest

from gearmesh_fmu.geometry import build_geometry
from gearmesh_fmu.parameters import resolve


def gm(*args, check=True):
    p = subprocess.run([sys.executable, "-m", "gearmesh_fmu.cli", *args], capture_output=True, text=True,
                       timeout=600)
    if check and p.returncode != 0:
        raise AssertionError(f"exit {p.returncode}: {p.stderr[-2000:]}")
    return p


def test_geometry_json_reference_numbers():
    d = json.loads(gm("geometry", "--case", "helical_stickslip", "--json").stdout)
    for k in ("eps_alpha", "eps_beta", "eps_gamma", "center_distance", "alpha_wt_deg", "p_bt", "g_alpha",
              "r_b1", "r_b2", "beta_deg", "beta_b_deg"):
        assert k in d
    assert d["eps_alpha"] == pytest.approx(1.4106, abs=5e-5)
    assert d["eps_beta"] == pytest.approx(1.2113, abs=5e-5)
    assert d["center_distance"] == pytest.approx(0.363, abs=1e-12)
    assert d["p_bt"] == pytest.approx(21.0340e-3, abs=5e-8)


def test_bad_input_exit_code_and_message(tmp_path):
    p = gm("geometry", "--case", "helical_stickslip", "--set", "z_pinion=3", check=False)
    assert p.returncode == 2 and "z_pinion" in p.stderr and "3" in p.stderr
    p = gm("simulate", "--case", "no_such_case", check=False)
    assert p.returncode == 2 and "helical_stickslip" in p.stderr  # lists the valid cases
    cfg = tmp_path / "bad.toml"
    cfg.write_text('case = "helical_stickslip"\nfrction_model = "xu"\n')
    p = gm("geometry", "--config", str(cfg), check=False)
    assert p.returncode == 2 and "frction_model" in p.stderr and "friction_model" in p.stderr


def test_runaway_exits_1_with_the_cause_and_keeps_the_rows(tmp_path):
    """Issue 14: a run whose speed runs away stops (exit 1, no traceback) naming what ran away, and
    the rows computed before the stop are written; a refused set exits 2 naming the parameter."""
    out = tmp_path / "run.csv"
    p = gm("simulate", "--set", "T_drive=1e5", "--set", "load_tau0=-1e5", "--set", "t_end=1",
           "--out", str(out), "--no-progress", check=False)
    assert p.returncode == 1 and "runaway" in p.stderr and "speed of theta_pinion" in p.stderr
    assert "Traceback" not in p.stderr
    rows = np.loadtxt(out, delimiter=",", skiprows=1)
    assert 10 < rows.shape[0] < 1000 and np.all(np.isfinite(rows))
    p = gm("simulate", "--set", "face_width=5e-324", "--out", str(tmp_path / "x.csv"), check=False)
    assert p.returncode == 2 and "face_width" in p.stderr and "Traceback" not in p.stderr


def test_simulate_writes_csv_with_units_and_static_force(tmp_path):
    g = build_geometry(resolve("helical_stickslip"))
    TL = 1000.0 * g.r_b2 / g.r_b1
    out = tmp_path / "run.csv"
    gm("simulate", "--case", "helical_stickslip", "--set", "w_pinion_start=50", "--set", f"load_tau0={TL}",
       "--set", "te_model=none", "--set", "friction_model=none", "--t-end", "0.005", "--dt-output", "1e-4",
       "--out", str(out), "--no-progress")
    header = out.read_text().splitlines()[0].split(",")
    assert header[0] == "t [s]" and "F_mesh [N]" in header and "w_pinion [rad/s]" in header
    data = np.loadtxt(out, delimiter=",", skiprows=1)
    assert data.shape[0] == 51
    F = data[:, header.index("F_mesh [N]")]
    assert F.mean() * math.cos(g.beta_b) * g.r_b1 == pytest.approx(1000.0, rel=5e-3)
    meta = json.loads(out.with_suffix(".json").read_text())
    assert meta["params"]["w_pinion_start"] == 50 and meta["stats"]["steps"] > 0


@pytest.fixture(scope="module")
def fmu_dir(fmu_build):
    return fmu_build[0]


def test_drivetrain_command_writes_results_and_plot(fmu_dir, tmp_path):
    """README's main command, shortened: the co-simulation runs and writes CSV + PNG."""
    out = tmp_path / "accel"
    gm("drivetrain", "--fmu-dir", str(fmu_dir), "--out", str(out), "--stop-time", "0.05", "--no-progress")
    csv = out / "acceleration_run.csv"
    png = out / "acceleration_run.png"
    assert csv.is_file() and png.is_file() and png.stat().st_size > 10_000
    lines = csv.read_text().splitlines()
    header = [h.split(" [")[0] for h in lines[0].split(",")]
    data = np.loadtxt(csv, delimiter=",", skiprows=1)
    w = data[:, header.index("GearMesh.w_pinion")]
    # the set-point ramp reaches 314.16 rad/s at 1 s: at 0.05 s it is 15.7 rad/s; the PI (kp 50,
    # ki 2000 against the drivetrain's inertia) follows it with a lag of about 11 % at this time
    w_set = 0.05 * 3000 * 2 * math.pi / 60
    assert 0.8 * w_set < w[-1] < 1.02 * w_set
