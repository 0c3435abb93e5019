#!/usr/bin/env python
"""The acceleration run as an SSP 1.0 system: ``drivetrain_examples/acceleration_run.ssp``.

The .ssp is a zip of ``SystemStructure.ssd`` (the three components, their four connections, inline
parameter bindings, a default experiment) and ``resources/{Motor,GearMesh,Load}.fmu``.  It is
generated from the freshly built FMUs (``python build_fmu.py`` writes it; or run this script),
never committed, so that the FMUs inside always match the source.

The GearMesh parameters are bound as explicit numbers (the ``reference_run`` case resolved and
expanded into every GearMesh parameter, choices as Integer codes) rather than the String ``case``:
fmpy's SSP runner cannot set String variables.  Motor and Load get the case's drive/load values
(``acceleration_run.reference_parameters``).

Every component's bindings form one parameter set of the same name, :data:`PARAMETER_SET`
(``initialValues``), which is what the three hosts need:

* OSP libcosim (``run_libcosim``) applies each component's first parameter set by default;
* ecos (``run_ecos``) applies SSD bindings only as a named parameter set chosen at initialisation
  (ecospy ``sim.init(parameter_set="initialValues")``, ecos CLI ``--parameterSet initialValues``),
  collected by name across the components: without the name nothing is applied (alpha_n_deg reads
  back 20 instead of 26), and with one set name per component only that component's values are;
* fmpy's SSP runner (``run_fmpy``) ignores SSD parameter bindings, so the same values are passed
  to it explicitly as a parameter set.

    python drivetrain_examples/acceleration_ssp.py [--fmu-dir dist] [--run libcosim|fmpy|ecos]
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

from drivetrain_examples.acceleration_run import CONNECTIONS, reference_parameters  # noqa: E402

SSP_PATH = HERE / "acceleration_run.ssp"
#: name of the parameter set that holds every component's bindings (see the module docstring)
PARAMETER_SET = "initialValues"
COMPONENTS = ("Motor", "GearMesh", "Load")
PORTS = {"Motor": (("w", "input"), ("tau", "output")),
         "GearMesh": (("tau_drive", "input"), ("tau_load", "input"), ("w_input", "output"),
                      ("w_pinion", "output"), ("w_gear", "output")),
         "Load": (("w", "input"), ("tau", "output"))}


def explicit_parameters(reference: dict | None = None) -> dict[str, dict[str, tuple[str, object]]]:
    """{component: {name: (ssv type, value)}}: the reference run with the GearMesh case expanded.

    GearMesh gets every parameter it has (registry group "model" plus w_pinion_start, start_static,
    steps_per_period, h_max) with the value the case resolves to, other explicit GearMesh values on
    top; Motor and Load take :func:`reference_parameters` as they are.
    """
    from gearmesh_fmu.parameters import PARAMETERS, resolve

    gm_extra = ("w_pinion_start", "start_static", "steps_per_period", "h_max")
    out: dict[str, dict[str, tuple[str, object]]] = {}
    for comp, values in (reference or reference_parameters()).items():
        values = dict(values)
        if comp == "GearMesh":
            case = values.pop("case", None) or None
            over = {k: (PARAMETERS[k].choices[int(v)]
                        if PARAMETERS[k].kind == "choice" and not isinstance(v, str) else v)
                    for k, v in values.items()}  # FMU Integer codes -> choice names
            merged = resolve(case, overrides=over)
            values = {k: v for k, v in merged.items()
                      if k in PARAMETERS and (PARAMETERS[k].group == "model" or k in gm_extra)}
        typed = {}
        for k, v in values.items():
            p = PARAMETERS.get(k)
            if p is not None and p.kind == "choice":
                typed[k] = ("Integer", p.choices.index(v) if isinstance(v, str) else int(v))
            elif isinstance(v, bool) or (p is not None and p.kind == "bool"):
                typed[k] = ("Boolean", bool(v))
            elif p is not None and p.kind == "str":
                if v != p.default:  # (e.g. tca_file; an empty default needs no binding)
                    typed[k] = ("String", str(v))
            elif isinstance(v, int) or (p is not None and p.kind == "int") or k == "mode":
                typed[k] = ("Integer", int(v))
            else:
                typed[k] = ("Real", float(v))
        out[comp] = typed
    return out


def cosim_parameters(reference: dict | None = None) -> dict[str, dict[str, object]]:
    """The SSD's bindings as a :class:`gearmesh_fmu.cosim.CoSimulation` parameter set."""
    return {c: {k: v for k, (_, v) in vals.items()}
            for c, vals in explicit_parameters(reference).items()}


def ssd_text(stop_time: float = 1.0) -> str:
    params = explicit_parameters()
    L = ['<?xml version="1.0" encoding="UTF-8"?>',
         '<ssd:SystemStructureDescription xmlns:ssc="http://ssp-standard.org/SSP1/SystemStructureCommon"'
         ' xmlns:ssd="http://ssp-standard.org/SSP1/SystemStructureDescription"'
         ' xmlns:ssv="http://ssp-standard.org/SSP1/SystemStructureParameterValues"'
         ' version="1.0" name="acceleration_run">',
         '  <ssd:System name="drivetrain" description="Motor -> GearMesh -> Load acceleration run (SPEC 13)">',
         '    <ssd:Elements>']
    for comp in COMPONENTS:
        L.append(f'      <ssd:Component name="{comp}" type="application/x-fmu-sharedlibrary" '
                 f'source="resources/{comp}.fmu">')
        L.append('        <ssd:Connectors>')
        for name, kind in PORTS[comp]:
            L.append(f'          <ssd:Connector name="{name}" kind="{kind}"><ssc:Real/></ssd:Connector>')
        L.append('        </ssd:Connectors>')
        L.append('        <ssd:ParameterBindings>')
        L.append('          <ssd:ParameterBinding>')
        L.append('            <ssd:ParameterValues>')
        L.append(f'              <ssv:ParameterSet version="1.0" name="{PARAMETER_SET}">')
        L.append('                <ssv:Parameters>')
        for k, (typ, v) in params[comp].items():
            if typ == "String":
                val = quoteattr(v)
            else:
                val = '"' + (("true" if v else "false") if typ == "Boolean" else (
                    str(v) if typ == "Integer" else repr(float(v)))) + '"'
            L.append(f'                  <ssv:Parameter name={quoteattr(k)}><ssv:{typ} value={val}/>'
                     '</ssv:Parameter>')
        L.append('                </ssv:Parameters>')
        L.append('              </ssv:ParameterSet>')
        L.append('            </ssd:ParameterValues>')
        L.append('          </ssd:ParameterBinding>')
        L.append('        </ssd:ParameterBindings>')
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


def build_ssp(fmu_dir: str | Path = ROOT / "dist", out: str | Path = SSP_PATH) -> Path:
    fmu_dir, out = Path(fmu_dir), Path(out)
    with zipfile.ZipFile(out, "w", zipfile.ZIP_DEFLATED) as z:
        z.writestr("SystemStructure.ssd", ssd_text())
        for comp in COMPONENTS:
            z.write(fmu_dir / f"{comp}.fmu", f"resources/{comp}.fmu")
    return out


def run_libcosim(ssp: str | Path = SSP_PATH, stop_time: float = 1.0, step_size: float = 1e-3):
    """Run the .ssp in OSP libcosim; returns {"Component.variable": final value} of the ports."""
    import tempfile
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimObserver import CosimObserver
    try:
        from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
        log_output_level(CosimLogLevel.WARNING)
    except Exception:  # noqa: BLE001
        pass

    with tempfile.TemporaryDirectory(prefix="gmfmu_ssp_") as td:
        with zipfile.ZipFile(ssp) as z:  # libcosim reads an extracted SSP folder
            z.extractall(td)
        ex = CosimExecution.from_ssp_file(td, step_size=int(round(step_size * 1e9)))
        obs = CosimObserver.create_last_value()
        ex.add_observer(obs)
        idx = {s.name.decode() if isinstance(s.name, bytes) else s.name: s.index
               for s in ex.slave_infos()}
        ok = ex.simulate_until(int(round(stop_time * 1e9)))
        if not ok:
            raise RuntimeError("libcosim: simulate_until failed")
        out = {}
        for comp in COMPONENTS:
            vrs = {v.name.decode() if isinstance(v.name, bytes) else v.name: v.reference
                   for v in ex.slave_variables(idx[comp])}
            names = [n for n, _ in PORTS[comp]]
            vals = obs.last_real_values(idx[comp], [vrs[n] for n in names])
            out.update({f"{comp}.{n}": float(v) for n, v in zip(names, vals)})
        return out


def load_ecos():
    """Import ecospy; its library needs libtbb.so.12, shipped by the pip package ``tbb`` outside the
    loader's search path, so that copy is loaded first (RTLD_GLOBAL)."""
    import ctypes
    import importlib.metadata
    if sys.platform.startswith("linux"):
        libs = [f for f in importlib.metadata.files("tbb") or () if str(f).endswith("libtbb.so.12")]
        if libs:
            ctypes.CDLL(str(libs[0].locate()), mode=ctypes.RTLD_GLOBAL)
    import ecospy
    return ecospy


def run_ecos(ssp: str | Path = SSP_PATH, stop_time: float = 1.0, step_size: float = 1e-3,
             read: tuple[str, ...] = ()):
    """Run the .ssp in ecos with the parameter set :data:`PARAMETER_SET` applied; returns
    {"Component.variable": final value} of the ports and of the Real variables in ``read``."""
    ecospy = load_ecos()
    names = [f"{c}.{n}" for c in COMPONENTS for n, _ in PORTS[c]] + list(read)
    with ecospy.EcosSimulation(ssp_path=str(ssp), step_size=step_size) as sim:
        sim.init(parameter_set=PARAMETER_SET)
        sim.step_until(stop_time)
        out = {n: float(sim.get_real(n.replace(".", "::", 1))) for n in names}
        sim.terminate()
    return out


class _Param:
    def __init__(self, name, value):
        self.name, self.value = name, value


class _ParamSet:
    def __init__(self, parameters):
        self.parameters = parameters


def fmpy_parameter_set():
    """The SSD's bindings as the explicit parameter set fmpy.ssp.simulate_ssp takes."""
    return _ParamSet([_Param(f"{c}.{k}", v) for c, vals in explicit_parameters().items()
                      for k, (_, v) in vals.items()])


def run_fmpy(ssp: str | Path = SSP_PATH, stop_time: float = 1.0, step_size: float = 1e-3):
    from fmpy.ssp.simulation import simulate_ssp
    return simulate_ssp(str(ssp), stop_time=stop_time, step_size=step_size,
                        parameter_set=fmpy_parameter_set())


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description="Write (and optionally run) acceleration_run.ssp")
    ap.add_argument("--fmu-dir", default=str(ROOT / "dist"))
    ap.add_argument("--out", default=str(SSP_PATH))
    ap.add_argument("--run", choices=["libcosim", "fmpy", "ecos"], help="run it after writing")
    ap.add_argument("--stop-time", type=float, default=0.1)
    ap.add_argument("--ssp", help="run this existing .ssp instead of writing one (needs --run)")
    a = ap.parse_args(argv)
    if a.ssp:
        if not a.run:
            ap.error("--ssp needs --run")
        p = Path(a.ssp)
    else:
        p = build_ssp(a.fmu_dir, a.out)
        print(f"wrote {p}")
    if a.run == "libcosim":
        print(run_libcosim(p, a.stop_time))
    elif a.run == "ecos":
        print(run_ecos(p, a.stop_time))
    elif a.run == "fmpy":
        r = run_fmpy(p, a.stop_time)
        print({n: float(r[n][-1]) for n in r.dtype.names})
    return 0


if __name__ == "__main__":
    sys.exit(main())
