#!/usr/bin/env python
"""A two-stage gearbox from the project's FMUs: motor, two compliant gear stages joined by an
intermediate shaft inertia, a load.

    Motor --tau--> Rotor (Inertia) <=phi,w / tau_in=> Stage1 (GearMeshCompliant, 29/69)
      Stage1 <=tau_out / phi,w=> Shaft (Inertia) <=phi,w / tau_in=> Stage2 (GearMeshCompliant, 21/37)
      Stage2 <=tau_out / phi,w=> Output (Inertia) <--tau_load-- Load

Every gear stage takes the angle and speed of its two flanges from the neighbouring inertias and
returns the flange torques (compliant element); the inertias integrate the torques.  The speed-PI
Motor ramps the rotor to ``W_END`` rad/s against a quadratic Load on the output.  Overall ratio =
(29/69)(21/37).  Jacobi stepping (all FMUs from the values exchanged at t), as OSP libcosim does.

    python drivetrain_examples/two_stage_gearbox.py [--fmu-dir dist] [--stop-time 0.2] [--run libcosim]

``build_ssp`` writes ``two_stage_gearbox.ssp`` (SSP 1.0, the case parameters expanded into numbers)
from the built FMUs; ``run_cosim`` runs the system in ``gearmesh_fmu.cosim.CoSimulation``,
``run_libcosim`` the .ssp in libcosim; ``energy_balance`` checks the bookkeeping from the
exchanged signals.
"""
from __future__ import annotations

import argparse
import sys
import zipfile
from pathlib import Path
from xml.sax.saxutils import quoteattr

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

SSP_PATH = HERE / "two_stage_gearbox.ssp"
STEP = 2e-4
W_END = 100.0
#: component -> FMU model identifier
COMPONENTS = {"Motor": "Motor", "Rotor": "Inertia", "Stage1": "GearMeshCompliant", "Shaft": "Inertia",
              "Stage2": "GearMeshCompliant", "Output": "Inertia", "Load": "Load"}
CONNECTIONS = [
    ("Rotor.w", "Motor.w"), ("Motor.tau", "Rotor.tau_a"),
    ("Rotor.phi", "Stage1.phi_in"), ("Rotor.w", "Stage1.w_in"), ("Stage1.tau_in", "Rotor.tau_b"),
    ("Shaft.phi", "Stage1.phi_out"), ("Shaft.w", "Stage1.w_out"), ("Stage1.tau_out", "Shaft.tau_a"),
    ("Shaft.phi", "Stage2.phi_in"), ("Shaft.w", "Stage2.w_in"), ("Stage2.tau_in", "Shaft.tau_b"),
    ("Output.phi", "Stage2.phi_out"), ("Output.w", "Stage2.w_out"), ("Stage2.tau_out", "Output.tau_a"),
    ("Output.w", "Load.w"), ("Load.tau", "Output.tau_load"),
]
STAGE_CASES = {"Stage1": "helical_stickslip", "Stage2": "helical_hshl"}
#: on top of each stage's case: start at rest with the inertias (the cases' own operating points
#: set w_pinion_start), 6 slices, the shafts
_STAGE_OVERRIDES = {"w_pinion_start": 0.0, "n_slices": 6, "k_shaft_in": 2e4, "c_shaft_in": 5.0,
                    "k_shaft_out": 2e5, "c_shaft_out": 20.0}
GEAR_EXTRA = ("w_pinion_start", "start_static", "steps_per_period", "h_max",
              "k_shaft_in", "c_shaft_in", "k_shaft_out", "c_shaft_out")


def stage_ratio(case: str) -> float:
    from gearmesh_fmu.parameters import resolve
    p = resolve(case)
    return p["z_pinion"] / p["z_gear"]


def overall_ratio() -> float:
    return stage_ratio(STAGE_CASES["Stage1"]) * stage_ratio(STAGE_CASES["Stage2"])


def parameters() -> dict[str, dict]:
    """Parameters by component; the gear stages' cases expanded into numbers (SSP, libcosim)."""
    from gearmesh_fmu.parameters import PARAMETERS, resolve
    out_w = W_END * overall_ratio()
    tau_out = 300.0  # load torque at the output at full speed [N.m]
    p = {"Motor": {"mode": 0, "w_start": 0.0, "w_end": W_END, "t_ramp_start": 0.0, "t_ramp_end": 0.1,
                   "kp": 20.0, "ki": 400.0, "tau_max": 3000.0},
         "Rotor": {"J": 0.05}, "Shaft": {"J": 0.2}, "Output": {"J": 2.0},
         "Load": {"load_c2": tau_out / out_w ** 2}}
    for comp, case in STAGE_CASES.items():
        r = resolve(case, overrides=_STAGE_OVERRIDES)
        vals = {}
        for k, v in r.items():
            q = PARAMETERS.get(k)
            if q is None or not (q.group == "model" or k in GEAR_EXTRA):
                continue
            vals[k] = q.choices.index(v) if q.kind == "choice" else v
        p[comp] = vals
    return p


def fmu_paths(fmu_dir) -> dict[str, str]:
    return {c: str(Path(fmu_dir) / f"{m}.fmu") for c, m in COMPONENTS.items()}


RECORD = ["Motor.tau", "Rotor.phi", "Rotor.w", "Shaft.phi", "Shaft.w", "Output.phi", "Output.w",
          "Load.tau", "Stage1.tau_in", "Stage1.tau_out", "Stage2.tau_in", "Stage2.tau_out"] + [
    f"{s}.{v}" for s in ("Stage1", "Stage2")
    for v in ("W_in", "W_out", "W_friction", "W_damping", "W_switch", "W_excitation", "E_kinetic",
              "E_elastic")]


def run_cosim(fmu_dir=ROOT / "dist", stop_time: float = 0.2, step_size: float = STEP,
              exchange: str = "resolved", progress: bool = False, record=RECORD):
    from gearmesh_fmu.cosim import CoSimulation
    cs = CoSimulation(fmu_paths(fmu_dir), CONNECTIONS, parameters(), record=list(record),
                      order="jacobi", exchange=exchange, progress=progress)
    return cs.run(stop_time, step_size)


def energy_balance(r, p=None) -> dict[str, float]:
    """Motor work, load work, losses and stored energy from the recorded signals.

    The works use the torque each inertia held over a step: sum tau_k (phi_{k+1} - phi_k).
    """
    import numpy as np
    p = p or parameters()

    def zoh(tau, phi):
        return float(np.sum(r[tau][:-1] * np.diff(r[phi])))

    def ek(comp):
        w = r[f"{comp}.w"]
        return 0.5 * p[comp]["J"] * (w[-1] ** 2 - w[0] ** 2)

    motor = zoh("Motor.tau", "Rotor.phi")
    load = zoh("Load.tau", "Output.phi")
    losses = sum(r[f"{s}.{v}"][-1] for s in ("Stage1", "Stage2")
                 for v in ("W_friction", "W_damping", "W_switch", "W_excitation"))
    stored = sum(ek(c) for c in ("Rotor", "Shaft", "Output")) + sum(
        r[f"{s}.{v}"][-1] - r[f"{s}.{v}"][0] for s in ("Stage1", "Stage2") for v in ("E_kinetic", "E_elastic"))
    return {"motor": motor, "load": load, "losses": float(losses), "stored": float(stored),
            "residual": motor - load - float(losses) - float(stored)}


# ------------------------------------------------------------------------------------------------ SSP
def ssd_text(stop_time: float = 0.2) -> str:
    params = parameters()
    L = ['<?xml version="1.0" encoding="UTF-8"?>',
         '<ssd:SystemStructureDescription xmlns:ssc="http://ssp-standard.org/SSP1/SystemStructureCommon"'
         ' xmlns:ssd="http://ssp-standard.org/SSP1/SystemStructureDescription"'
         ' xmlns:ssv="http://ssp-standard.org/SSP1/SystemStructureParameterValues"'
         ' version="1.0" name="two_stage_gearbox">',
         '  <ssd:System name="gearbox" description="Motor, two compliant gear stages, intermediate shaft, load">',
         '    <ssd:Elements>']
    ports: dict[str, list[tuple[str, str]]] = {c: [] for c in COMPONENTS}
    for a, b in CONNECTIONS:
        (ca, va), (cb, vb) = a.split("."), b.split(".")
        if (va, "output") not in ports[ca]:
            ports[ca].append((va, "output"))
        ports[cb].append((vb, "input"))
    for comp, model in COMPONENTS.items():
        L.append(f'      <ssd:Component name="{comp}" type="application/x-fmu-sharedlibrary" '
                 f'source="resources/{model}.fmu">')
        L.append('        <ssd:Connectors>')
        for name, kind in ports[comp]:
            L.append(f'          <ssd:Connector name="{name}" kind="{kind}"><ssc:Real/></ssd:Connector>')
        L.append('        </ssd:Connectors>')
        L.append('        <ssd:ParameterBindings><ssd:ParameterBinding><ssd:ParameterValues>')
        L.append(f'          <ssv:ParameterSet version="1.0" name="{comp}_parameters"><ssv:Parameters>')
        for k, v in params[comp].items():
            if isinstance(v, bool):
                typ, val = "Boolean", "true" if v else "false"
            elif isinstance(v, int):
                typ, val = "Integer", str(v)
            elif isinstance(v, str):  # (e.g. tca_file; the empty default is left unbound)
                if not v:
                    continue
                typ, val = "String", quoteattr(v)[1:-1]
            else:
                typ, val = "Real", repr(float(v))
            L.append(f'            <ssv:Parameter name={quoteattr(k)}><ssv:{typ} value="{val}"/></ssv:Parameter>')
        L.append('          </ssv:Parameters></ssv:ParameterSet>')
        L.append('        </ssd:ParameterValues></ssd:ParameterBinding></ssd:ParameterBindings>')
        L.append('      </ssd:Component>')
    L.append('    </ssd:Elements>')
    L.append('    <ssd:Connections>')
    for a, b in CONNECTIONS:
        (sa, sv), (da, dv) = a.split("."), b.split(".")
        L.append(f'      <ssd:Connection startElement="{sa}" startConnector="{sv}" '
                 f'endElement="{da}" endConnector="{dv}"/>')
    L.append('    </ssd:Connections>')
    L.append('  </ssd:System>')
    L.append(f'  <ssd:DefaultExperiment startTime="0.0" stopTime="{stop_time!r}"/>')
    L.append('</ssd:SystemStructureDescription>')
    return "\n".join(L) + "\n"


def build_ssp(fmu_dir=ROOT / "dist", out=SSP_PATH) -> Path:
    fmu_dir, out = Path(fmu_dir), Path(out)
    with zipfile.ZipFile(out, "w", zipfile.ZIP_DEFLATED) as z:
        z.writestr("SystemStructure.ssd", ssd_text())
        for model in sorted(set(COMPONENTS.values())):
            z.write(fmu_dir / f"{model}.fmu", f"resources/{model}.fmu")
    return out


def run_libcosim(ssp=SSP_PATH, stop_time: float = 0.2, step_size: float = STEP,
                 names=("Rotor.w", "Shaft.w", "Output.w", "Rotor.phi", "Output.phi")):
    """Run the .ssp in OSP libcosim; returns {"Component.variable": final value}."""
    import tempfile
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimObserver import CosimObserver
    try:
        from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
        log_output_level(CosimLogLevel.WARNING)
    except Exception:  # noqa: BLE001
        pass
    with tempfile.TemporaryDirectory(prefix="gmfmu_ssp2_") as td:
        with zipfile.ZipFile(ssp) as z:
            z.extractall(td)
        ex = CosimExecution.from_ssp_file(td, step_size=int(round(step_size * 1e9)))
        obs = CosimObserver.create_last_value()
        ex.add_observer(obs)
        idx = {(s.name.decode() if isinstance(s.name, bytes) else s.name): s.index for s in ex.slave_infos()}
        if not ex.simulate_until(int(round(stop_time * 1e9))):
            raise RuntimeError("libcosim: simulate_until failed")
        out = {}
        for n in names:
            comp, var = n.split(".")
            vrs = {(v.name.decode() if isinstance(v.name, bytes) else v.name): v.reference
                   for v in ex.slave_variables(idx[comp])}
            out[n] = float(obs.last_real_values(idx[comp], [vrs[var]])[0])
        return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--fmu-dir", default=str(ROOT / "dist"))
    ap.add_argument("--stop-time", type=float, default=0.2)
    ap.add_argument("--run", choices=["cosim", "libcosim"], default="cosim")
    ap.add_argument("--ssp", default=str(SSP_PATH))
    a = ap.parse_args(argv)
    if a.run == "libcosim":
        print(run_libcosim(build_ssp(a.fmu_dir, a.ssp), a.stop_time))
        return 0
    r = run_cosim(a.fmu_dir, a.stop_time, progress=True)
    e = energy_balance(r)
    print(f"speeds at {a.stop_time:g} s: rotor {r['Rotor.w'][-1]:.6g}, shaft {r['Shaft.w'][-1]:.6g}, "
          f"output {r['Output.w'][-1]:.6g} rad/s; overall ratio (angles) "
          f"{r['Output.phi'][-1] / r['Rotor.phi'][-1]:.6g}, product of the stage ratios {overall_ratio():.6g}")
    print(f"energy: motor {e['motor']:.6g} J = load {e['load']:.6g} + losses {e['losses']:.6g} + stored "
          f"{e['stored']:.6g} (residual {e['residual']:.3g} J, {e['residual'] / e['motor']:.2%})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
