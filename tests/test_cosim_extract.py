"""The co-simulation master's extraction cache (gearmesh_fmu.cosim.extracted): an FMU is extracted
once per content and reused by later runs; off, every run extracts afresh and removes its folder;
old folders are pruned, recent ones kept."""
from __future__ import annotations

import os
import shutil
import time

import numpy as np
import pytest

from gearmesh_fmu import cosim


@pytest.fixture()
def cache(tmp_path, monkeypatch):
    root = tmp_path / "extracted"
    monkeypatch.setenv("GEARMESH_FMU_EXTRACT_CACHE", str(root))
    return root


def _load_run(fmus):
    cs = cosim.CoSimulation({"Load": fmus["Load"]}, parameters={"Load": {"load_c2": 0.01}},
                            record=["Load.tau"], progress=False)
    return cs.run(stop_time=0.01, step_size=1e-3)


def test_an_fmu_is_extracted_once_and_reused(fmu_build, cache):
    fmus = fmu_build[1]
    d1, cached1 = cosim.extracted(fmus["Load"])
    assert cached1 and os.path.dirname(d1) == str(cache)
    assert os.path.isfile(os.path.join(d1, "modelDescription.xml"))
    marker = os.path.join(d1, "resources", "marker")
    open(marker, "w").close()  # the same folder comes back (not a new extraction)
    d2, cached2 = cosim.extracted(fmus["Load"])
    assert (d2, cached2) == (d1, True) and os.path.exists(marker)
    os.remove(marker)
    a = _load_run(fmus)
    b = _load_run(fmus)
    assert np.array_equal(a["Load.tau"], b["Load.tau"])
    assert sorted(p.name for p in cache.iterdir()) == [os.path.basename(d1)]  # kept, one folder
    # a different file gets its own folder
    other = cache.parent / "Other.fmu"
    shutil.copy(fmus["Motor"], other)
    d3, _ = cosim.extracted(other)
    assert d3 != d1 and os.path.basename(d3).startswith("Other-")


def test_with_the_cache_off_each_run_extracts_afresh_and_cleans_up(fmu_build, monkeypatch, tmp_path):
    monkeypatch.setenv("GEARMESH_FMU_EXTRACT_CACHE", "0")
    monkeypatch.setenv("TMPDIR", str(tmp_path))
    import tempfile
    monkeypatch.setattr(tempfile, "tempdir", None)  # re-read TMPDIR
    d, cached = cosim.extracted(fmu_build[1]["Load"])
    assert not cached and d.startswith(str(tmp_path))
    shutil.rmtree(d)
    before = set(os.listdir(tmp_path))
    _load_run(fmu_build[1])
    assert set(os.listdir(tmp_path)) == before  # the run's folder was removed


def test_old_folders_are_pruned_recent_ones_kept(fmu_build, cache):
    cache.mkdir(parents=True)
    old = time.time() - 2 * cosim._EXTRACT_IDLE_S
    for k in range(cosim._EXTRACT_KEEP + 4):
        p = cache / f"X-{k:02d}"
        p.mkdir()
        t = old - k if k >= 2 else time.time() - 60  # two recently used ones
        os.utime(p, (t, t))
    d, _ = cosim.extracted(fmu_build[1]["Load"])
    left = sorted(p.name for p in cache.iterdir())
    assert os.path.basename(d) in left and "X-00" in left and "X-01" in left
    assert len(left) == cosim._EXTRACT_KEEP  # the oldest unused ones went
    assert f"X-{cosim._EXTRACT_KEEP + 3:02d}" not in left


def _extract_in_child(args):
    path, start_at = args
    from gearmesh_fmu import cosim as c
    time.sleep(max(0.0, start_at - time.time()))  # all at once
    d, cached = c.extracted(path)
    return d, cached, os.path.isfile(os.path.join(d, "modelDescription.xml"))


def test_processes_extracting_at_once_share_one_complete_folder(fmu_build, cache):
    """Several processes extracting the same new FMU at the same time (a parallel sweep's first
    runs): each extracts beside the cache and renames; one wins, the others use its folder."""
    import concurrent.futures
    import multiprocessing
    ctx = multiprocessing.get_context("spawn")  # (the environment variable is inherited)
    start_at = time.time() + 5.0  # after the workers' start-up
    with concurrent.futures.ProcessPoolExecutor(4, mp_context=ctx) as ex:
        got = list(ex.map(_extract_in_child, [(str(fmu_build[1]["GearMesh"]), start_at)] * 4))
    assert len({d for d, _, _ in got}) == 1
    assert all(cached and complete for _, cached, complete in got)
    assert [p.name for p in cache.iterdir()] == [os.path.basename(got[0][0])]  # no temporary left
