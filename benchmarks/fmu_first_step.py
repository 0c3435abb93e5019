"""Time from a new process to the end of its first doStep, for a freshly built GearMesh.fmu.

Two builds, each in a fresh package cache and numba cache (temporary folders, through
GEARMESH_FMU_PKG_CACHE and NUMBA_CACHE_DIR, so the figures do not depend on this machine's caches):

* default: ``python build_fmu.py`` (the kernel compiled ahead of time into the FMU, gearmesh_fmu.aot);
  the user's first process, and a second one after it;
* jit: built with ``--no-aot --no-warm``; the first process compiles the kernel just in time, the
  second loads it from numba's cache (what every FMU did before the ahead-of-time kernel).

Targets (docs/performance.md, "First run"): <= 3 s for the first process after a build, <= 1 s
when run again.

    python benchmarks/fmu_first_step.py [--repeat 3]
"""
from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

CHILD = """
import sys, time
t_parent = float(sys.argv[2])
from fmpy import read_model_description, extract
from fmpy.fmi2 import FMU2Slave
md = read_model_description(sys.argv[1])
d = extract(sys.argv[1])
fmu = FMU2Slave(guid=md.guid, unzipDirectory=d, modelIdentifier=md.coSimulation.modelIdentifier,
                instanceName="first")
fmu.instantiate()
fmu.setupExperiment(startTime=0.0)
fmu.enterInitializationMode()
fmu.exitInitializationMode()
fmu.doStep(currentCommunicationPoint=0.0, communicationStepSize=1e-3)
print(time.time() - t_parent, "numba" in sys.modules, flush=True)
fmu.terminate()
fmu.freeInstance()
"""


def first_step(fmu: Path, env: dict) -> float:
    t0 = time.time()
    r = subprocess.run([sys.executable, "-c", CHILD, str(fmu), repr(t0)], env=env, capture_output=True,
                       text=True, cwd=tempfile.gettempdir())
    if r.returncode != 0:
        raise SystemExit(r.stderr[-2000:])
    t = r.stdout.strip().splitlines()[-1].split()[0]
    return float(t)


def one_round() -> dict[str, float]:
    import build_fmu
    out = {}
    with tempfile.TemporaryDirectory() as td:
        td = Path(td)
        for case, flags in (("jit", dict(warm=False, aot=False)), ("default", {})):
            env = dict(os.environ, GEARMESH_FMU_PKG_CACHE=str(td / case / "pkg"),
                       NUMBA_CACHE_DIR=str(td / case / "numba"))
            old = {k: os.environ.get(k) for k in ("GEARMESH_FMU_PKG_CACHE", "NUMBA_CACHE_DIR")}
            os.environ.update({k: env[k] for k in old})
            try:
                t0 = time.perf_counter()
                fmu = build_fmu.build_all(td / case / "dist", models=["GearMesh"], verbose=False, **flags)["GearMesh"]
                out[f"build ({case})"] = time.perf_counter() - t0
            finally:
                for k, v in old.items():
                    if v is None:
                        os.environ.pop(k, None)
                    else:
                        os.environ[k] = v
            out[f"first process ({case})"] = first_step(fmu, env)
            out[f"second process ({case})"] = first_step(fmu, env)
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=1)
    args = ap.parse_args(argv)
    rounds = [one_round() for _ in range(args.repeat)]
    targets = {"first process (default)": 3.0, "second process (default)": 1.0}
    for k in rounds[0]:
        vals = [r[k] for r in rounds]
        tgt = f"   target <= {targets[k]:.0f} s: {'met' if min(vals) <= targets[k] else 'NOT met'}" if k in targets else ""
        print(f"{k:26s} {' '.join(f'{v:6.2f}' for v in vals)} s{tgt}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
