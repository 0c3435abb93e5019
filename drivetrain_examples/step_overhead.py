#!/usr/bin/env python
"""Cost of one GearMesh doStep against the library's ``Simulator.advance`` on the same 1 ms step.

Both run the case ``reference_run`` from the same initial state (pinion at ``--w`` rad/s, static
deflection, input torques balancing the quadratic load at that speed) for ``--steps`` steps of
``--h`` s with the torques held constant, and repeat that ``--repeat`` times (best and median
reported; the machines here are noisy).  The FMU is loaded with fmpy's ``FMU2Slave`` and driven as
a master does it: per step two setReal (tau_drive, tau_load), doStep, and either the two speeds only
(``speeds``: what the drivetrain exchanges) or every Real output (``all``: what a full recorder
reads) -- through the binary's FMI functions with their argument arrays made once (what
gearmesh_fmu.cosim does: the FMU's own cost), and once more every output through fmpy's
``getReal``/``setReal`` methods (``all, fmpy``: they build the ctypes arrays and check the call
each time, ~1 us per value).

    python drivetrain_examples/step_overhead.py [--fmu dist/GearMesh.fmu] [--w 200] [--steps 200]
"""
from __future__ import annotations

import argparse
import statistics
import sys
import time
import warnings
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))


def _torques(p, w):
    ratio = p["z_pinion"] / p["z_gear"]
    tl = p["load_tau0"] + p["load_c1"] * w * ratio + p["load_c2"] * (w * ratio) ** 2
    return tl * ratio, tl


def library_us(w, steps, h):
    from gearmesh_fmu.parameters import resolve
    from gearmesh_fmu.simulation import Simulator
    p = resolve("reference_run", overrides={"w_pinion_start": w})
    td, tl = _torques(p, w)
    sim = Simulator(p)
    sim.use_input_torques()
    sim.initialize(td, tl)
    t0 = time.perf_counter()
    for k in range(steps):
        sim.advance((k + 1) * h, td, tl)
    dt = time.perf_counter() - t0
    return dt / steps * 1e6, sim.outputs()["w_pinion"]


class _Timed:
    """Accumulate the wall time spent inside Simulator.advance / Simulator.outputs.

    The FMU, loaded in this process, uses the gearmesh_fmu already imported here, so patching the
    class times exactly the library calls made inside the doSteps; total minus advance is the
    FMU's own overhead, measured over the same steps (robust to machine load, unlike a difference
    of two separately timed runs).
    """

    def __init__(self):
        from gearmesh_fmu.simulation import Simulator
        self.cls = Simulator
        self.t = {"advance": 0.0, "outputs": 0.0}
        self.n = {"advance": 0, "outputs": 0}
        self.orig = {k: getattr(Simulator, k) for k in self.t}

    def __enter__(self):
        for k, f in self.orig.items():
            def wrapped(*a, _f=f, _k=k, **kw):
                t0 = time.perf_counter()
                try:
                    return _f(*a, **kw)
                finally:
                    self.t[_k] += time.perf_counter() - t0
                    self.n[_k] += 1
            setattr(self.cls, k, wrapped)
        return self

    def __exit__(self, *exc):
        for k, f in self.orig.items():
            setattr(self.cls, k, f)

    def reset(self):
        for k in self.t:
            self.t[k], self.n[k] = 0.0, 0


def fmu_us(fmu, w, steps, h, read="speeds", timed=None):
    import shutil
    from fmpy import extract, read_model_description
    from fmpy.fmi2 import FMU2Slave
    from gearmesh_fmu.parameters import resolve
    p = resolve("reference_run", overrides={"w_pinion_start": w})
    td, tl = _torques(p, w)
    md = read_model_description(str(fmu))
    d = extract(str(fmu))
    v = {x.name: x.valueReference for x in md.modelVariables}
    outs = [x.valueReference for x in md.modelVariables
            if x.causality == "output" and x.type == "Real"]
    s = FMU2Slave(guid=md.guid, unzipDirectory=d, modelIdentifier="GearMesh", instanceName="g")
    s.instantiate()
    try:
        s.setupExperiment(startTime=0.0)
        s.enterInitializationMode()
        s.setString([v["case"]], ["reference_run"])
        s.setReal([v["w_pinion_start"], v["tau_drive"], v["tau_load"]], [w, td, tl])
        s.exitInitializationMode()
        ins = [v["tau_drive"], v["tau_load"]]
        speeds = [v["w_pinion"], v["w_gear"]]
        get = speeds if read == "speeds" else outs
        if timed is not None:
            timed.reset()
        if read == "all, fmpy":
            t0 = time.perf_counter()
            for k in range(steps):
                s.setReal(ins, [td, tl])
                s.doStep(k * h, h)
                s.getReal(get)
            dt = time.perf_counter() - t0
        else:
            import ctypes
            from fmpy.fmi2 import fmi2Real, fmi2ValueReference
            set_real, do_step, get_real = s.dll.fmi2SetReal, s.dll.fmi2DoStep, s.dll.fmi2GetReal
            c = s.component
            vin, xin = (fmi2ValueReference * 2)(*ins), (fmi2Real * 2)(td, tl)
            vout, xout = (fmi2ValueReference * len(get))(*get), (fmi2Real * len(get))()
            t0 = time.perf_counter()
            for k in range(steps):
                status = max(set_real(c, vin, 2, xin), do_step(c, ctypes.c_double(k * h), ctypes.c_double(h), 1),
                             get_real(c, vout, len(get), xout))
                if status > 1:  # worse than fmi2Warning, as fmpy's methods check
                    raise RuntimeError(f"an FMI call failed at step {k} (status {status})")
            dt = time.perf_counter() - t0
        w_end = s.getReal([v["w_pinion"]])[0]
        s.terminate()
    finally:
        s.freeInstance()
        shutil.rmtree(d, ignore_errors=True)
    return dt / steps * 1e6, w_end


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--fmu", default=str(ROOT / "dist" / "GearMesh.fmu"))
    ap.add_argument("--w", type=float, default=200.0, help="pinion speed [rad/s]")
    ap.add_argument("--steps", type=int, default=200)
    ap.add_argument("--h", type=float, default=1e-3, help="communication step [s]")
    ap.add_argument("--repeat", type=int, default=3)
    a = ap.parse_args(argv)
    warnings.simplefilter("ignore")
    library_us(a.w, 2, a.h)  # warm-up (numba cache load)
    fmu_us(a.fmu, a.w, 2, a.h)
    modes = ("speeds", "all", "all, fmpy")
    res = {"library": [], **{f"fmu_{m}": [] for m in modes}}
    split = {f"fmu_{m}": [] for m in modes}  # (advance us, outputs us, outputs calls) per step
    finals = {}
    with _Timed() as timed:
        for _ in range(a.repeat):  # interleaved, so that load changes hit all three alike
            us, finals["library"] = library_us(a.w, a.steps, a.h)
            res["library"].append(us)
            for mode in modes:
                k = f"fmu_{mode}"
                us, finals[k] = fmu_us(a.fmu, a.w, a.steps, a.h, mode, timed)
                res[k].append(us)
                split[k].append((timed.t["advance"] / a.steps * 1e6,
                                 timed.t["outputs"] / a.steps * 1e6, timed.n["outputs"] / a.steps))
    lib = min(res["library"])
    print(f"reference_run at {a.w:g} rad/s, {a.steps} steps of {a.h:g} s, best / median of "
          f"{a.repeat} (us per step):")
    print(f"  library advance alone     {lib:9.1f} / {statistics.median(res['library']):9.1f}"
          f"   final w_pinion {finals['library']:.9g} rad/s")
    for k in split:
        tot = res[k]
        over = [t - adv for t, (adv, _, _) in zip(tot, split[k])]
        outs = [o for _, o, _ in split[k]]
        calls = split[k][0][2]
        print(f"  GearMesh doStep, read {k[4:]:9s} {min(tot):9.1f} / {statistics.median(tot):9.1f}"
              f"   of which FMU overhead (doStep - advance) {min(over):6.1f} / "
              f"{statistics.median(over):6.1f} (outputs() {statistics.median(outs):5.1f} us, "
              f"{calls:.0f} call/step)   final w_pinion {finals[k]:.9g} rad/s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
