"""The command line as a user meets it: errors, Ctrl-C, help, warnings, docs (issue 11).

Every test runs ``python -m gearmesh_fmu.cli ...`` in a subprocess and checks the exit code and
the message; the library-level tests beside them check the behaviour the messages promise.
"""
from __future__ import annotations

import glob
import json
import logging
import math
import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from gearmesh_fmu.geometry import build_geometry
from gearmesh_fmu.parameters import PARAMETERS, PRECEDENCE, ParameterError, case_names, resolve, without_effect

ROOT = Path(__file__).resolve().parent.parent
HYPOID_TCA = ROOT / "tests" / "data" / "hypoid_tca_example.csv"
CLI = [sys.executable, "-m", "gearmesh_fmu.cli"]


def gm(*args, timeout=300, cwd=ROOT):
    return subprocess.run([*CLI, *map(str, args)], capture_output=True, text=True, timeout=timeout, cwd=cwd)


def lines(text):
    return [ln for ln in text.splitlines() if ln.strip()]


def assert_one_line_error(p, *words, code=2):
    """Exit ``code``, no traceback, exactly one 'error' line on stderr that names ``words``."""
    assert p.returncode == code, (p.returncode, p.stderr[-2000:])
    assert "Traceback" not in p.stderr, p.stderr
    err = [ln for ln in lines(p.stderr) if "error" in ln]
    assert len(err) == 1, p.stderr
    for w in words:
        assert w in err[0], (w, err[0])
    return err[0]


def read_csv(path):
    header = Path(path).read_text().splitlines()[0].split(",")
    data = np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2)
    return [h.split(" [")[0] for h in header], data


# ============================================================ 1. output size, streaming
@pytest.mark.parametrize("t_end", ["1e4", "1e6"])
def test_oversized_output_is_refused_before_running(tmp_path, t_end):
    out = tmp_path / "new" / "run.csv"
    p = gm("simulate", "--case", "helical_stickslip", "--t-end", t_end, "--out", out, timeout=60)
    msg = assert_one_line_error(p, "--dt-output", "--t-end")
    # the estimate: 1e4 s at 1e-4 s = 1e8 rows of the model's columns (~17 characters each):
    # 36 named outputs and the position and velocity of each of the 8 DOFs = 52 values, 88 GB
    rows = round(float(t_end) / 1e-4) + 1
    assert f"{rows:,} rows" in msg
    est = rows * 52 * 17
    assert re.search(r"about ([0-9.]+) (GB|TB)", msg)
    val, unit = re.search(r"about ([0-9.]+) (GB|TB)", msg).groups()
    assert float(val) * {"GB": 1e9, "TB": 1e12}[unit] == pytest.approx(est, rel=5e-3)
    assert not out.parent.exists()  # nothing created


def test_library_run_without_sink_refuses_rows_that_do_not_fit_in_memory():
    from gearmesh_fmu.simulation import Simulator
    sim = Simulator(resolve("helical_stickslip", overrides=dict(n_slices=4)))
    sim.initialize(1000.0)
    with pytest.raises(ParameterError, match=r"t_end.*dt_output"):
        sim.run(t_end=1e6, dt_output=1e-6)  # 1e12 rows x 52 floats = 416 TB


def test_sink_gets_bounded_chunks_equal_to_the_collected_rows():
    """With a sink the rows arrive in chunks of a fixed size (memory independent of the run's
    length) and are the same numbers as a run that collects them; the Result keeps none."""
    from gearmesh_fmu import kernel as K
    from gearmesh_fmu.simulation import Simulator
    p = resolve("helical_stickslip", overrides=dict(n_slices=4, te_model="sine", te_amplitude=2e-6))
    ref = Simulator(p)
    ref.initialize(1000.0)
    r0 = ref.run(t_end=0.02, dt_output=2e-6, contacts=True)
    chunks, cchunks = [], []
    sim = Simulator(p)
    sim.initialize(1000.0)
    r1 = sim.run(t_end=0.02, dt_output=2e-6, contacts=True,
                 sink=lambda o, c: (chunks.append(o.copy()), cchunks.append(c.copy())))
    n = r0["t"].size
    assert n == 10001 and r1["t"].size == 0 and r1.contacts.shape[0] == 0
    sizes = [c.shape[0] for c in chunks]
    per_row = K.N_OUT + sim.model.n_contacts * K.N_COUT
    assert max(sizes) <= max(1, min(n // 100, 4_000_000 // per_row)) and sum(sizes) == n
    rows = np.concatenate(chunks)
    for i, name in enumerate(K.OUT_NAMES):
        np.testing.assert_array_equal(rows[:, i], r0[name], err_msg=name)
    np.testing.assert_array_equal(np.concatenate(cchunks), r0.contacts)
    assert r1.stats == r0.stats


def test_simulate_streams_csv_and_contacts_npz(tmp_path):
    out = tmp_path / "a" / "b" / "run.csv"
    p = gm("simulate", "--case", "helical_stickslip", "--set", "n_slices=4", "--t-end", "0.004",
           "--contacts", "--out", out, "--no-progress")
    assert p.returncode == 0, p.stderr
    # the folders it created are said, and every file written is named
    assert f"created folder {out.parent.parent}" in p.stdout and f"created folder {out.parent}" in p.stdout
    npz = out.with_suffix(".contacts.npz")
    assert f"{out} (41 rows)" in p.stdout and str(out.with_suffix(".json")) in p.stdout and str(npz) in p.stdout
    names, data = read_csv(out)
    meta = json.loads(out.with_suffix(".json").read_text())
    assert meta["partial"] is False and meta["rows"] == 41 == data.shape[0]
    # the same run in the library
    from gearmesh_fmu.simulation import simulate
    res = simulate(resolve("helical_stickslip", overrides=dict(n_slices=4, t_end=0.004)), contacts=True)
    for n in ("t", "F_mesh", "w_pinion", "stick_events"):
        np.testing.assert_allclose(data[:, names.index(n)], res[n], rtol=1e-9, atol=0)
    with np.load(npz) as z:
        np.testing.assert_array_equal(z["t"], res["t"])
        np.testing.assert_array_equal(z["contacts"], res.contacts)
    assert not list(out.parent.glob("*.tmp"))  # scratch files removed
    # the summary line is computed from the streamed rows
    m = re.search(r"mean F_mesh ([0-9.e+]+) N", p.stdout)
    assert float(m.group(1)) == pytest.approx(res["F_mesh"].mean(), rel=1e-5)


# ============================================================ 2. Ctrl-C
def _wait_for(cond, proc, timeout=120):
    t0 = time.monotonic()
    while not cond():
        if proc.poll() is not None:
            raise AssertionError(f"finished before the interrupt: {proc.returncode} {proc.stderr.read()}")
        if time.monotonic() - t0 > timeout:
            proc.kill()
            raise AssertionError("timed out")
        time.sleep(0.05)


def test_ctrl_c_in_simulate_keeps_the_rows(tmp_path):
    out = tmp_path / "run.csv"
    proc = subprocess.Popen([*CLI, "simulate", "--case", "helical_stickslip", "--t-end", "20", "--out", str(out),
                             "--no-progress"], cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    _wait_for(lambda: out.exists() and out.stat().st_size > 50_000, proc)
    proc.send_signal(signal.SIGINT)
    so, se = proc.communicate(timeout=120)
    assert proc.returncode == 130, se
    assert "Traceback" not in se and "KeyboardInterrupt" not in se
    msg = [ln for ln in lines(se) if "interrupted" in ln]
    assert len(msg) == 1
    m = re.fullmatch(r"gearmesh: interrupted at t = ([0-9.e+-]+) s; partial results in (.+) \((\d+) rows\), (.+)",
                     msg[0])
    assert m and m.group(2) == str(out) and m.group(4) == str(out.with_suffix(".json"))
    names, data = read_csv(out)
    meta = json.loads(out.with_suffix(".json").read_text())
    n = data.shape[0]
    assert meta["partial"] is True and meta["rows"] == n == int(m.group(3)) and n > 10
    assert data.shape[1] == len(names)  # the file ends on a complete row
    t = data[:, 0]
    assert t[-1] == pytest.approx(meta["t_last_row"], abs=1e-12)
    assert float(m.group(1)) == pytest.approx(meta["t_end_reached"], rel=1e-6)
    assert meta["t_end_reached"] < 20 and meta["stats"]["steps"] > 0
    np.testing.assert_allclose(np.diff(t), 1e-4, rtol=1e-6)
    # the rows kept are those of an uninterrupted run
    from gearmesh_fmu.simulation import Simulator
    p = resolve("helical_stickslip")
    sim = Simulator(p)
    sim.initialize(p["T_drive"])
    res = sim.run(t_end=t[-1], dt_output=1e-4)
    for name in ("F_mesh", "w_pinion", "dte"):
        np.testing.assert_allclose(data[:, names.index(name)], res[name], rtol=1e-9, atol=0, err_msg=name)


def test_ctrl_c_in_a_study_keeps_the_finished_points(tmp_path):
    out = tmp_path / "st"
    proc = subprocess.Popen([*CLI, "study", "stickslip", "--quick", "--workers", "2", "--sweep-cycles", "200",
                             "--out", str(out), "--no-progress"], cwd=ROOT, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    _wait_for(lambda: len(glob.glob(str(out / "points" / "*.json"))) >= 1, proc)
    t_sig = time.monotonic()
    proc.send_signal(signal.SIGINT)
    so, se = proc.communicate(timeout=120)
    assert time.monotonic() - t_sig < 30  # the workers were ended, not waited for
    assert proc.returncode == 130, se
    assert "Traceback" not in se and "KeyboardInterrupt" not in se
    msg = [ln for ln in lines(se) if "interrupted" in ln]
    assert len(msg) == 1, se
    m = re.fullmatch(r"gearmesh: interrupted after (\d+) of (\d+) points; partial results in (.+?) \(summary (.+), (.+)\); "
                     r"run the same command again to compute only the missing ones", msg[0])
    assert m, msg[0]
    done, total = int(m.group(1)), int(m.group(2))
    stored = sorted(Path(f).stem for f in glob.glob(str(out / "points" / "*.json")))
    assert done == len(stored) >= 1 and total == 13  # 2 comparisons, 5 sweep points, 3 pair_crossing, 3 elastic points
    part = json.loads((out / "partial.json").read_text())
    assert part["partial"] is True and sorted(part["done"]) == stored and len(part["missing"]) == total - done
    rows = (out / "partial.csv").read_text().splitlines()
    assert len(rows) == done + 1 and rows[0].startswith("key,")
    assert not (out / "summary.json").exists()
    # the ISO fit-range warning: once, one line, although every point (in two workers) builds the model
    iso = [ln for ln in lines(se) if "profile shifts" in ln]
    assert len(iso) == 1 and iso[0].startswith("gearmesh: warning: profile shifts")


# ============================================================ 3. user errors
def test_unwritable_output_is_refused_before_running(tmp_path):
    # a run of 1000 s would take about 20 min: the error must come first
    for out in ("/proc/run.csv", "/proc/nonexistent/run.csv"):
        p = gm("simulate", "--case", "helical_stickslip", "--t-end", "1000", "--dt-output", "1", "--out", out,
               timeout=60)
        assert_one_line_error(p, "--out", out)
    p = gm("simulate", "--case", "helical_stickslip", "--out", tmp_path, timeout=60)
    assert_one_line_error(p, "--out", "is a folder")
    p = gm("study", "sweep", "--out", "/proc/sweep", timeout=60)
    assert_one_line_error(p, "--out", "/proc/sweep")


def test_other_user_errors_are_one_line():
    for args, words in ((("simulate", "--t-end", "abc"), ("--t-end", "abc")),
                        (("simulate", "--set", "t_end"), ("NAME=VALUE",)),
                        (("simulate", "--set", "t_end=-1"), ("t_end", "-1")),
                        (("geometry", "--config", "/nonexistent.toml"), ("config_file",)),
                        (("study", "no-such-study"), ("no-such-study",)),
                        (("study", "stickslip", "--quick", "--set", "z_pinion=3"), ("z_pinion", "3")),
                        (("study", "sweep", "--omega-min", "x"), ("--omega-min",)),
                        (("plot", "/nonexistent"), ("summary.json",))):
        assert_one_line_error(gm(*args, timeout=60), *words)


# ============================================================ 4. help and options
@pytest.mark.parametrize("flag", ["--help", "-h"])
def test_study_help_lists_the_studies(flag):
    from gearmesh_fmu.studies import DESCRIPTIONS, STUDIES
    p = gm("study", flag, timeout=60)
    assert p.returncode == 0 and "required" not in p.stdout + p.stderr
    for name in STUDIES:
        assert re.search(rf"^  {re.escape(name)} +\S", p.stdout, re.M), name
        assert DESCRIPTIONS[name] in p.stdout
    assert f"default: the number of CPUs, {os.cpu_count() or 1} here" in p.stdout
    p = gm("study", timeout=60)
    assert p.returncode == 2 and "stickslip" in p.stderr and "NAME is required" in p.stderr


def test_option_help_shows_defaults():
    p = gm("simulate", "--help", timeout=60)
    assert p.returncode == 0
    text = " ".join(p.stdout.split())
    assert "(default: results/simulate.csv)" in text and "(default: 16.0)" in text
    assert f"the case's t_end; {PARAMETERS['t_end'].default:g} without one" in text
    assert ".contacts.npz" in text and "folder is created" in text
    p = gm("study", "stickslip", "--help", timeout=60)
    text = " ".join(p.stdout.split())
    assert p.returncode == 0 and "usage: gearmesh study stickslip" in text
    assert "(default: 30.0)" in text and "(default: 1000.0)" in text  # --rpm, --torque
    assert "(default: results/<study>)" in text and f"{os.cpu_count() or 1} here" in text


def test_workers_must_be_positive(tmp_path):
    for w in ("0", "-1", "x"):
        p = gm("study", "stickslip", "--quick", "--workers", w, "--out", tmp_path / "w", timeout=60)
        assert_one_line_error(p, "--workers", "expected an integer >= 1")
    assert not (tmp_path / "w").exists()
    from gearmesh_fmu.studies.runner import default_args, map_points
    with pytest.raises(ValueError, match="workers"):
        map_points(abs, [1, 2], default_args(workers=0))


def test_geometry_text_has_units():
    p = gm("geometry", "--case", "helical_stickslip", timeout=60)
    assert p.returncode == 0
    rows = {ln.split()[0]: ln.split()[1:] for ln in p.stdout.splitlines() if ln and not ln.startswith("(")}
    g = build_geometry(resolve("helical_stickslip"))
    # lengths in mm, angles in degrees, each with its unit
    assert rows["m_n"][:2] == ["7", "mm"] and rows["center_distance"][:2] == ["363", "mm"]
    assert float(rows["r_b1"][0]) == pytest.approx(g.r_b1 * 1e3, rel=1e-5) and rows["r_b1"][1] == "mm"
    assert float(rows["p_bt"][0]) == pytest.approx(21.0340, abs=1e-4) and rows["p_bt"][1] == "mm"
    assert float(rows["beta_deg"][0]) == pytest.approx(22.3667, abs=1e-4) and rows["beta_deg"][1] == "deg"
    assert rows["eps_alpha"][1] == "transverse"  # dimensionless: no unit column
    assert "SI units" in p.stdout


# ============================================================ 5. values without effect
def test_a_set_value_overridden_by_the_case_is_warned(tmp_path):
    p = gm("geometry", "--case", "helical_stickslip", "--json", "--set", "beta_deg=45", "--set", "x_pinion_shift=0.2",
           "--set", "mu_const=0.05", timeout=60)
    assert p.returncode == 0
    warn = [ln for ln in lines(p.stderr) if "no effect" in ln]
    assert len(warn) == 3
    assert warn[0].startswith("gearmesh: warning: --set beta_deg=45 has no effect: beta_b_deg = 20 > 0 takes precedence")
    assert "center_distance_set = 0.363 m > 0 takes precedence" in warn[1]
    assert "friction_model = 'xu'" in warn[2]
    d = json.loads(p.stdout)  # and indeed: nothing changed
    ref = build_geometry(resolve("helical_stickslip")).summary()
    assert d["beta_deg"] == pytest.approx(ref["beta_deg"], abs=1e-12) and d["sum_x"] == pytest.approx(ref["sum_x"])
    # a config file's value the same way; an effective --set is not warned about
    cfg = tmp_path / "c.toml"
    cfg.write_text('case = "helical_stickslip"\nx_gear_shift = 0.1\n')
    p = gm("geometry", "--config", cfg, "--set", "beta_b_deg=0", "--set", "beta_deg=21", timeout=60)
    warn = [ln for ln in lines(p.stderr) if "no effect" in ln]
    assert p.returncode == 0 and len(warn) == 1 and "x_gear_shift in config file" in warn[0]


def _changed(p, name):
    spec = PARAMETERS[name]
    v = p[name]
    if spec.kind == "bool":
        return not v
    if spec.kind == "choice":
        return next(c for c in spec.choices if c != v)
    if spec.kind == "str":  # (tca_file: a valid table, so that a run that did read it would change)
        return str(HYPOID_TCA) if name == "tca_file" else v + "x"
    if spec.kind == "int":
        return v + 1 if spec.hi is None or v + 1 <= spec.hi else v - 1
    lo = spec.lo if spec.lo is not None else -1e9
    hi = spec.hi if spec.hi is not None else 1e9
    for cand in (v * 1.1 + 0.01, v * 0.9 - 0.01, (lo + hi) / 2):
        if lo < cand <= hi:
            return cand
    raise AssertionError(name)


# one configuration per rule where the rule applies (the flagged parameters must then change nothing)
_RULE_CASES = [
    ("helical_stickslip", {}),
    ("herringbone_marine", {}),  # all masses given; fourier stiffness
    ("helical_hshl", dict(friction_model="none", te_model="sine")),
    ("helical_stickslip", dict(friction_model="constant", stick_slip=False, drive_mode="speed_pi")),
    ("herringbone_accel", dict(te_model="none", drive_mode="torque_ramp")),
    ("hypoid", dict(tca_file=str(HYPOID_TCA))),  # parallel-axis parameters; the table's precedence
]


@pytest.mark.parametrize("case,ov", _RULE_CASES)
def test_every_flagged_parameter_really_has_no_effect(case, ov):
    """Independent check of the precedence table: each parameter it flags is changed and a short
    run (all outputs, contact-level data included) stays bit for bit the same."""
    from gearmesh_fmu.simulation import simulate
    base = resolve(case, overrides=dict(ov, n_slices=4, t_end=1e-3, dt_output=1e-4, w_pinion_start=80.0))
    flagged = [n for n, _ in without_effect(base, list(PARAMETERS))]
    assert flagged
    ref = simulate(base, contacts=True)
    for name in flagged:
        p = dict(base)
        p[name] = _changed(base, name)
        res = simulate(p, contacts=True)
        for k in ref.data:
            np.testing.assert_array_equal(res[k], ref[k], err_msg=f"{case}: {name} changed {k}")
        np.testing.assert_array_equal(res.contacts, ref.contacts, err_msg=name)


def test_every_rule_is_exercised_and_would_notice_an_effective_value():
    applied = set()
    for case, ov in _RULE_CASES:
        base = resolve(case, overrides=dict(ov, n_slices=4))
        applied |= {n for n, _ in without_effect(base, list(PARAMETERS))}
    assert applied == {n for params, _, _ in PRECEDENCE for n in params}
    # the same check fails for a parameter that is in effect (beta_deg without beta_b_deg)
    p = resolve("helical_stickslip", overrides=dict(beta_b_deg=0.0))
    assert "beta_deg" not in dict(without_effect(p, ["beta_deg"]))
    assert build_geometry(dict(p, beta_deg=25.0)).beta != build_geometry(p).beta


# ============================================================ 6. case defaults, speed limit
@pytest.mark.parametrize("case", case_names())
def test_named_cases_default_to_a_loaded_run_with_a_speed_limit(case):
    p = resolve(case)
    if p["gear_type"] == "hypoid":  # base radii: the directional rotation radii of the mean point
        from gearmesh_fmu.hypoid import hypoid_geometry
        g = hypoid_geometry(p)
    else:
        g = build_geometry(p)
    assert p["w_pinion_max"] > 0
    if p["drive_mode"] == "torque" and p["load_c2"] > 0:
        # a constant-torque run-up against a quadratic load: its terminal speed (drive torque on the
        # gear = c2 w2^2) within the limit
        w2 = ((p["T_drive"] * g.r_b2 / g.r_b1 - p["load_tau0"]) / p["load_c2"]) ** 0.5
        assert 0 < p["w_pinion_start"] < w2 * g.r_b2 / g.r_b1 <= p["w_pinion_max"]
    elif p["drive_mode"] == "torque":
        # a balanced load (independent: the torque ratio of the base radii) at a speed within the limit
        assert p["load_tau0"] == pytest.approx(p["T_drive"] * g.r_b2 / g.r_b1, rel=1e-8)
        assert 0 < p["w_pinion_start"] < p["w_pinion_max"]
    else:
        assert p["drive_mode"] == "speed_pi" and p["load_c2"] > 0 and 0 < p["w_end"] < p["w_pinion_max"]


def test_default_simulate_is_a_steady_loaded_run(tmp_path):
    out = tmp_path / "run.csv"
    p = gm("simulate", "--case", "helical_stickslip", "--t-end", "0.02", "--out", out, "--no-progress")
    assert p.returncode == 0 and "w_pinion_max" not in p.stderr
    names, d = read_csv(out)
    g = build_geometry(resolve("helical_stickslip"))
    w = d[:, names.index("w_pinion")]
    assert np.all(np.abs(w / 100.0 - 1) < 2e-3)  # was 0 -> 129 rad/s in 0.1 s unloaded
    # the mesh carries the drive torque: F cos(beta_b) r_b1 = 1000 N.m
    assert d[:, names.index("F_mesh")].mean() * math.cos(g.beta_b) * g.r_b1 == pytest.approx(1000.0, rel=5e-3)


def test_exceeding_the_speed_limit_is_warned_once(tmp_path):
    # unloaded from 100 rad/s the pinion gains ~1300 rad/s^2: past 110 rad/s after ~8 ms
    p = gm("simulate", "--case", "helical_stickslip", "--set", "load_tau0=0", "--set", "w_pinion_max=110",
           "--t-end", "0.03", "--out", tmp_path / "r.csv", "--no-progress")
    assert p.returncode == 0
    warn = [ln for ln in lines(p.stderr) if "w_pinion_max" in ln]
    assert len(warn) == 1 and warn[0].startswith("gearmesh: warning: the pinion speed 110")
    t = float(re.search(r"at t = ([0-9.e-]+) s", warn[0]).group(1))
    names, d = read_csv(tmp_path / "r.csv")
    w = d[:, names.index("w_pinion")]
    i = int(np.argmax(w > 110.0))  # the first row above the limit
    assert t == pytest.approx(d[i, 0], abs=1e-9) and w[i - 1] <= 110.0


# ============================================================ 7. the ISO 6336 fit-range warning
def test_fit_range_warning_is_one_line_once_per_run(tmp_path):
    p = gm("simulate", "--case", "helical_stickslip", "--t-end", "0.002", "--out", tmp_path / "r.csv",
           "--no-progress")
    assert p.returncode == 0
    assert lines(p.stderr) == ["gearmesh: warning: profile shifts x1 = -0.5419, x2 = -0.5419 (sum -1.0837) are "
                               "outside the fit range of ISO 6336-1 method B (x1 >= x2, -0.5 <= x1 + x2 <= 2): "
                               "the iso stiffness is an extrapolation"]


def test_fit_range_warning_goes_through_logging_once(caplog):
    import warnings
    from gearmesh_fmu import log
    from gearmesh_fmu.model import build_model
    log.reset()
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # no Python warning any more
        with caplog.at_level(logging.WARNING, logger="gearmesh_fmu"):
            for _ in range(3):
                build_model(resolve("helical_stickslip", overrides=dict(n_slices=2)))
    recs = [r for r in caplog.records if "profile shifts" in r.getMessage()]
    assert len(recs) == 1 and recs[0].name == "gearmesh_fmu" and "\n" not in recs[0].getMessage()
    with log.capture() as msgs:  # what the FMU adapter and the study workers collect
        build_model(resolve("helical_stickslip", overrides=dict(n_slices=2)))
    assert len(msgs) == 1 and msgs[0] == recs[0].getMessage()


def test_fit_range_warning_in_the_fmu_logger(fmu_build):
    from test_fmu_fmus import Inst
    g = Inst(fmu_build[1]["GearMesh"])
    g.set(case="helical_stickslip", n_slices=4, tau_drive=100.0, tau_load=238.0)
    g.s.exitInitializationMode()
    for n in range(3):
        g.s.doStep(n * 1e-3, 1e-3)
    msgs = [m for s, m in g.log if "profile shifts" in m]
    assert len(msgs) == 1 and "UserWarning" not in msgs[0] and "\n" not in msgs[0]
    assert [s for s, m in g.log if "profile shifts" in m] == [1]  # fmi2Warning
    g.close()


# ============================================================ 10. self-contained docs
DOCS = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]
TITLES = [
    "Stick-slip dynamics of a helical gear pair with time-varying friction",
    "Analysis of Friction Dynamic Characteristics of High-Speed and Heavy-Load Helical Gear Transmission",
    "Effect of Time-Varying Friction on Hypoid Bevel Gear Dynamics",
    "Effect of Tooth Surface Friction on the Nonlinear Dynamics of Marine Herringbone Gear Transmission Systems",
    "Construction of a Model of Variable Speed Process for Herringbone Gears Including Friction Calculated by "
    "Variable Friction Coefficient",
]


def test_docs_cite_no_internal_spec_or_seed():
    bad = re.compile(r"SPEC ?(§|[0-9])|seed 00[0-9]|seeds? 00[0-9]")
    hits = [f"{p.name}:{i + 1}: {ln}" for p in DOCS for i, ln in enumerate(p.read_text().splitlines())
            if bad.search(ln)]
    assert hits == []
    text = (ROOT / "docs" / "sources.md").read_text()
    for t in TITLES:
        assert f'"{t}"' in text, t
    # what the CLI shows a user is as self-contained
    assert not bad.search(gm("cases", timeout=60).stdout)
    assert not bad.search(gm("study", "--help", timeout=60).stdout)


def test_doc_links_resolve():
    link = re.compile(r"\]\(([^)#\s]+)(#[^)]*)?\)")
    missing = []
    for p in DOCS:
        for target, _ in link.findall(p.read_text()):
            if "://" in target:
                continue
            if not (p.parent / target).exists():
                missing.append(f"{p.name} -> {target}")
    assert missing == []
    ref = (ROOT / "docs" / "reference_run.md").read_text()
    p = resolve("reference_run")
    # the definition matches the case
    assert "0 → 314.16 rad/s (3000 rpm) in 1 s" in ref and f"c2 = {p['load_c2']:g}" in ref
    assert p["w_end"] == pytest.approx(314.16, abs=0.01) and p["t_ramp_end"] == 1.0
