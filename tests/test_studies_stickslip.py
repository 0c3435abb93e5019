"""gearmesh study stickslip (--quick): numbers in the summary against independent recomputation
from the saved data, resume after deleting a point, Dask scheduler, re-plot."""
import json
import math

import numpy as np
import pytest

from gearmesh_fmu.cli import main
from gearmesh_fmu.studies import runner

SPEEDS = ["30", "300", "3000"]
LOADS = ["500", "2000"]


def _argv(out, *extra):
    return ["study", "stickslip", "--quick", "--out", str(out), "--workers", "1", "--no-progress",
            "--speeds", *SPEEDS, "--loads", *LOADS, *extra]


@pytest.fixture(scope="module")
def result(tmp_path_factory):
    out = tmp_path_factory.mktemp("stickslip")
    assert main(_argv(out)) == 0
    return out, json.loads((out / "summary.json").read_text())


def test_summary_and_files(result):
    out, S = result
    assert S["study"] == "stickslip"
    for f in ("sweep_speed.csv", "sweep_load.csv", "vs_contact.png", "pair_forces.png", "mesh_force.png",
              "sweep.png"):
        assert (out / f).is_file(), f
    assert [r["rpm"] for r in S["sweep_speed"]["rows"]] == [float(v) for v in SPEEDS]
    assert [r["torque"] for r in S["sweep_load"]["rows"]] == [float(v) for v in LOADS]


def test_events_per_cycle_recomputed_from_table(result):
    out, S = result
    z1 = 29
    for name in ("sweep_speed.csv", "sweep_load.csv"):
        rows = runner.read_csv(out / name)
        assert rows
        for r in rows:
            w = r["rpm"] * 2 * math.pi / 60
            cycles = w * r["t_measured"] * z1 / (2 * math.pi)
            assert r["events_per_cycle"] == pytest.approx(r["stick_events"] / cycles, rel=1e-9, abs=1e-12)
            assert r["stick_events"] == int(r["stick_events"]) and r["stick_events"] >= 0
            if r["stick_ends"] > 0:
                assert r["mean_stick_duration"] == pytest.approx(r["stick_time"] / r["stick_ends"], rel=1e-9)
                # a stick phase is shorter than the measured window and at least one (located) instant
                assert 0 < r["mean_stick_duration"] < r["t_measured"]
            else:
                assert math.isnan(r["mean_stick_duration"])
            # steady run: the speed stays at its set value and the mean mesh force carries the torque
            assert r["w_pinion_mean"] == pytest.approx(w, rel=5e-3)


def test_events_per_model_and_findings_recomputed_from_the_tables(result):
    """events_per_cycle {stick_model: {rpm: value}}, the per-passage normalisations and the
    findings list from the saved CSVs (issue 10)."""
    out, S = result
    from gearmesh_fmu.studies.stickslip import trend
    tables = {"constraint": runner.read_csv(out / "sweep_speed.csv"),
              "pair_crossing": runner.read_csv(out / "sweep_speed_pair_crossing.csv"),
              "elastic": runner.read_csv(out / "sweep_speed_elastic.csv")}
    for model, rows in tables.items():
        assert [r["rpm"] for r in rows] == [float(v) for v in SPEEDS]
        for r in rows:
            key = f"{r['rpm']:g}"
            assert S["events_per_cycle"][model][key] == pytest.approx(r["events_per_cycle"], rel=1e-12)
            # helical: one tooth pair of 20 slices enters per mesh cycle
            assert S["events_per_pair_passage"][model][key] == pytest.approx(r["events_per_cycle"], rel=1e-12)
            assert S["events_per_slice_passage"][model][key] == pytest.approx(r["events_per_cycle"] / 20, rel=1e-12)
            assert S["stick_time_fraction"][model][key] == pytest.approx(
                r["stuck_time_in_window"] / r["contact_time"], rel=1e-12)
    F = S["findings"]
    assert all(set(f) == {"seed", "finding", "model", "value", "reproduced", "why"} for f in F)
    speed = [f for f in F if "speed" in f["finding"]]
    assert [f["model"]["stick_model"] for f in speed] == ["constraint", "pair_crossing", "elastic"]
    for f, model in zip(speed, ("constraint", "pair_crossing", "elastic")):
        t = trend([r["rpm"] for r in tables[model]], [r["events_per_cycle"] for r in tables[model]], "e", "speed")
        assert f["value"] == pytest.approx(t["slope_per_decade"], abs=1e-12)
        assert f["reproduced"] == (t["slope_per_decade"] > 0)
    # the constraint model: nothing sticks above the barrier (46 rpm at 1000 N.m)
    assert S["constraint_barrier_rpm"] == pytest.approx(45.96, rel=2e-3)
    for r in tables["constraint"]:
        if r["rpm"] > S["constraint_barrier_rpm"]:
            assert r["stick_events"] == 0
    # pair_crossing above the barrier: the one pitch-point crossing per pair passage
    for r in tables["pair_crossing"]:
        if r["rpm"] >= 300:
            assert r["events_per_pair_passage"] == pytest.approx(1.0, abs=0.02)
    # elastic: micro-stick at every speed -- above the barrier one per slice passage, held a while
    for r in tables["elastic"]:
        assert r["stick_events"] > 0 and r["stuck_time_in_window"] > 0
        if r["rpm"] >= 300:
            assert r["events_per_slice_passage"] == pytest.approx(1.0, abs=0.02)


def test_mesh_force_carries_the_torque(result):
    out, S = result
    # independent: F_n cos(beta_b) r_b1 = T_drive (SPEC 11), r_b1 from the seed's geometry; the
    # friction moment on the pinion (a few % of T at these loads) is the allowed difference
    from gearmesh_fmu.geometry import build_geometry
    from gearmesh_fmu.parameters import resolve
    g = build_geometry(resolve("helical_stickslip"))
    for r in runner.read_csv(out / "sweep_load.csv"):
        assert r["F_mesh_mean"] * math.cos(g.beta_b) * g.r_b1 == pytest.approx(r["torque"], rel=0.03)


def test_sliding_model_has_no_stick(result):
    out, S = result
    c = S["comparison"]
    assert c["sliding"]["stick_events"] == 0
    assert c["sliding"]["contact_stuck_samples"] == 0 and c["sliding"]["max_n_stuck"] == 0
    d = runner.load_point(out, c["point_keys"]["sliding"])
    assert not d["c_stuck"].any()
    assert float(d["stick_time"]) == 0.0


def test_pair_forces_sum_to_mesh_force(result):
    out, S = result
    c = S["comparison"]
    for m in ("sliding", "stickslip"):
        d = runner.load_point(out, c["point_keys"][m])
        F = d["c_F"].astype(float)
        pairs = np.unique(d["c_pair"][F > 0])
        total = sum(np.where(d["c_pair"] == p, F, 0.0).sum(axis=1) for p in pairs)
        np.testing.assert_allclose(total, d["F_mesh"], rtol=1e-5, atol=1e-2)
        # the pair shown carries part of the load, never more than the total
        Fp = np.where(d["c_pair"] == c["pair_shown"], F, 0.0).sum(axis=1)
        assert Fp.max() > 0 and np.all(Fp <= d["F_mesh"] * (1 + 1e-5) + 1e-2)
        f = d["c_f"].astype(float)
        np.testing.assert_allclose(f.sum(axis=1), d["F_friction"], rtol=1e-4, atol=1e-2)
    assert c["stickslip"]["stick_events"] == S["comparison"]["stickslip"]["stick_events"] >= 0


def _slope(x, y):
    x, y = np.asarray(x, float), np.asarray(y, float)
    ok = np.isfinite(y)
    if ok.sum() < 2:
        return None
    if np.ptp(y[ok]) == 0:
        return 0.0
    return np.polyfit(np.log10(x[ok]), y[ok], 1)[0]


def test_trend_statements_match_data(result):
    out, S = result
    sp = runner.read_csv(out / "sweep_speed.csv")
    ld = runner.read_csv(out / "sweep_load.csv")
    checks = [
        ("events_per_cycle_vs_speed", [r["rpm"] for r in sp], [r["events_per_cycle"] for r in sp],
         "events_grow_with_speed"),
        ("mean_duration_vs_load", [r["torque"] for r in ld], [r["mean_stick_duration"] for r in ld],
         "durations_grow_with_load"),
    ]
    for name, x, y, flag in checks:
        t = S["trends"][name]
        k = _slope(x, y)
        if k is None:
            assert t["sign"] == 0 and "undetermined" in t["statement"]
            assert S["seed_trends_reproduced"][flag] is False
            continue
        assert t["slope_per_decade"] == pytest.approx(k, rel=1e-9, abs=1e-15)
        assert t["sign"] == int(np.sign(k))
        if k > 0:
            assert " grow with " in t["statement"] and S["seed_trends_reproduced"][flag] is True
        elif k < 0:
            assert "DECREASE" in t["statement"] and S["seed_trends_reproduced"][flag] is False
        else:
            assert "do not change" in t["statement"] and S["seed_trends_reproduced"][flag] is False
        assert t["statement"] in S["verdict"]
    both = all(S["seed_trends_reproduced"].values())
    assert ("reproduces both" in S["verdict"]) == both


def test_replot(result, tmp_path):
    out, S = result
    for f in out.glob("*.png"):
        f.unlink()
    assert main(["plot", str(out)]) == 0
    assert (out / "sweep.png").is_file() and (out / "pair_forces.png").is_file()


def test_resume_recomputes_only_missing_point(tmp_path):
    out = tmp_path / "resume"
    argv = ["study", "stickslip", "--quick", "--out", str(out), "--workers", "1", "--no-progress",
            "--speeds", "300", "3000", "--loads", "2000", "--cycles", "1", "--sweep-cycles", "2"]
    assert main(argv) == 0
    S1 = json.loads((out / "summary.json").read_text())
    keys = sorted(S1["points"]["computed"])
    assert len(keys) == 9 and not S1["points"]["cached"]  # 2 compare, 3 constraint, 2 pair_crossing, 2 elastic sweeps
    victim = next(k for k in keys if k.startswith("sweep_rpm3000"))
    (out / "points" / f"{victim}.json").unlink()
    before = {k: (out / "points" / f"{k}.json").stat().st_mtime_ns for k in keys if k != victim}
    assert main(argv) == 0
    S2 = json.loads((out / "summary.json").read_text())
    assert S2["points"]["computed"] == [victim]
    assert sorted(S2["points"]["cached"]) == sorted(k for k in keys if k != victim)
    after = {k: (out / "points" / f"{k}.json").stat().st_mtime_ns for k in before}
    assert before == after
    strip = lambda rows: [{k: v for k, v in r.items() if k != "wall_time"} for r in rows]  # noqa: E731
    assert strip(S2["sweep_speed"]["rows"]) == strip(S1["sweep_speed"]["rows"])


def test_dask_scheduler(tmp_path):
    import distributed  # a dependency (dask[distributed]): missing must fail, not skip
    argv = ["--quick", "--no-progress", "--speeds", "300", "3000", "--loads", "2000", "--cycles", "1",
            "--sweep-cycles", "2"]
    local = tmp_path / "local"
    assert main(["study", "stickslip", "--out", str(local), "--workers", "1", *argv]) == 0
    with distributed.LocalCluster(n_workers=1, threads_per_worker=1, processes=False,
                                  dashboard_address=None) as cluster:
        remote = tmp_path / "dask"
        assert main(["study", "stickslip", "--out", str(remote), "--scheduler", cluster.scheduler_address,
                     *argv]) == 0
    a = json.loads((local / "summary.json").read_text())
    b = json.loads((remote / "summary.json").read_text())
    assert len(b["points"]["computed"]) == 9 and not b["points"]["failed"]
    for k in ("sweep_speed", "sweep_load"):
        for ra, rb in zip(a[k]["rows"], b[k]["rows"]):
            assert ra["stick_events"] == rb["stick_events"]
            assert ra["F_mesh_mean"] == pytest.approx(rb["F_mesh_mean"], rel=1e-12)


def test_stick_time_fraction_is_contact_time_stuck_in_the_window(result):
    out, S = result
    for name in ("sweep_speed.csv", "sweep_load.csv"):
        for r in runner.read_csv(out / name):
            assert 0.0 <= r["stick_time_fraction"] <= 1.0
            assert r["stick_time_fraction"] == pytest.approx(r["stuck_time_in_window"] / r["contact_time"], rel=1e-12)
            # contact-time = window x mean number of contacts in mesh (29 teeth, ~28 slices loaded)
            assert r["contact_time"] == pytest.approx(r["mean_contacts_in_mesh"] * r["t_measured"], rel=1e-6)
            assert 5 < r["mean_contacts_in_mesh"] < 100
            if r["sticks_running_at_start"] == 0 and r["sticks_running_at_end"] == 0:
                assert r["stuck_time_in_window"] == pytest.approx(r["stick_time"], abs=1e-15)


def test_sweep_plot_data(result):
    """sweep.png: every panel of a column over all swept points (the points without stick are
    marked, not dropped), durations in ms."""
    out, S = result
    sp = runner.read_csv(out / "sweep_speed.csv")
    ld = runner.read_csv(out / "sweep_load.csv")
    from gearmesh_fmu.studies import stickslip as ss
    P = ss.sweep_panels(sp, ld)
    for col, rows, key in (("speed", sp, "rpm"), ("load", ld, "torque")):
        xs = [r[key] for r in rows]
        for name in ("events", "duration_ms", "fraction_pct"):
            assert list(P[col][name]["x"]) == xs
        dur = P[col]["duration_ms"]
        for r, y, ok in zip(rows, dur["y"], dur["defined"]):
            if r["stick_ends"] > 0:
                assert ok and y == pytest.approx(r["mean_stick_duration"] * 1e3)
            else:
                assert not ok
        assert list(dur["undefined_x"]) == [r[key] for r in rows if r["stick_ends"] == 0]
        assert np.allclose(P[col]["fraction_pct"]["y"], [100 * r["stick_time_fraction"] for r in rows])
    assert any(not ok for ok in P["speed"]["duration_ms"]["defined"])  # 300 and 3000 rpm: no stick
