#!/usr/bin/env python
"""The main job: the Motor -> GearMesh -> Load run-up as a co-simulation of the three FMUs (fmpy).

helical_stickslip pair, xu friction with stick-slip, sine transmission error, the pinion accelerated
0 -> 3000 rpm in 1 s by the speed-PI Motor against a quadratic Load, 1e-3 s communication step --
the library case ``reference_run`` (``gearmesh_fmu/cases/reference_run.toml``): GearMesh is given
``case = "reference_run"``, Motor and Load the case's drive and load values:

    Motor.w  <- GearMesh.w_pinion      GearMesh.tau_drive <- Motor.tau
    Load.w   <- GearMesh.w_gear        GearMesh.tau_load  <- Load.tau

Writes into the output folder:

* ``acceleration_run.csv``: the recorded variables at the communication points;
* ``acceleration_run_detail.csv``: GearMesh's high-rate log (``detail_file``, every model output
  every ``--detail-dt``, 5e-5 s = 20 kHz by default), which resolves the mesh frequency (up to
  1450 Hz) and its first harmonics -- the 1 ms communication points cannot (Nyquist 500 Hz);
* ``acceleration_run.png``: speeds, torques, and from the high-rate log the mesh force, dynamic
  transmission error, mean friction coefficient and friction power loss, with the resonance
  crossings marked;
* ``acceleration_run_order_map.png``: the order map (Campbell diagram) of F_mesh and DTE against
  pinion speed, mesh orders 1-3 as rays, the natural frequencies of the linearised structure as
  lines, the crossings found in the data marked (``gearmesh_fmu.orders``);
* ``summary.json``: the run's settings, the start-up and stepping times, the natural
  frequencies, and each resonance crossing ``{"speed_rpm", "order", "frequency_hz", "mode_hz",
  "peak_F_mesh", "peak_dte", ...}``.

    gearmesh drivetrain [--out out/acceleration_run] [--stop-time 1] [--step 1e-3] ...
    python drivetrain_examples/acceleration_run.py ...     (the same)
    gearmesh plot out/acceleration_run                     (re-draws both PNGs)

or ``from drivetrain_examples.acceleration_run import run_acceleration``.  Builds the FMUs with
``build_fmu.py`` when ``--fmu-dir`` does not hold them.
"""
from __future__ import annotations

import argparse
import json
import math
import os
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

#: the library case this run is (GearMesh parameters, and the drive/load values of Motor and Load)
CASE = "reference_run"

MOTOR_KEYS = ("w_start", "w_end", "t_ramp_start", "t_ramp_end", "kp", "ki", "tau_max", "w_base",
              "drive_sample_time", "speed_filter_time", "T_drive_start", "T_drive")
LOAD_KEYS = ("load_tau0", "load_c1", "load_c2", "load_ramp_time")
_MOTOR_MODES = ("speed_pi", "torque_ramp")  # the Motor FMU's mode codes


def reference_parameters(case: str = CASE) -> dict[str, dict]:
    """The parameters of the reference run, by FMU, all taken from the library case ``case``.

    GearMesh gets ``case`` itself (the FMU resolves it); Motor and Load get the case's drive and
    load values, so that the case file is the one source.  The SSP (``acceleration_ssp.py``) expands
    the same case into explicit numbers.
    """
    from gearmesh_fmu.parameters import resolve

    p = resolve(case)
    if p["drive_mode"] not in _MOTOR_MODES:
        raise ValueError(f"case {case!r}: drive_mode {p['drive_mode']!r} has no Motor FMU mode "
                         f"(expected one of {', '.join(_MOTOR_MODES)})")
    motor = {"mode": _MOTOR_MODES.index(p["drive_mode"])}
    motor.update({k: float(p[k]) for k in MOTOR_KEYS})
    return {"Motor": motor, "GearMesh": {"case": case},
            "Load": {k: float(p[k]) for k in LOAD_KEYS}}


def __getattr__(name):  # REFERENCE_PARAMETERS on first use (keeps this module import light)
    if name == "REFERENCE_PARAMETERS":
        value = reference_parameters()
        globals()[name] = value
        return value
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


CONNECTIONS = [
    ("GearMesh.w_input", "Motor.w"),
    ("Motor.tau", "GearMesh.tau_drive"),
    ("GearMesh.w_gear", "Load.w"),
    ("Load.tau", "GearMesh.tau_load"),
]

#: Gauss-Seidel step order.  GearMesh first: its outputs depend on no input in step mode, so Motor and
#: Load then step with w(t + h) and, after the exchange at t + h, every FMU holds over each step
#: exactly the input values recorded at its start (Motor first would hand GearMesh a torque computed
#: at t + h from the stale w(t), which is not the recorded one: 5-6 % more work in this run)
STEP_ORDER = ["GearMesh", "Motor", "Load"]

RECORD = ["GearMesh.w_pinion", "GearMesh.w_gear", "GearMesh.w_input", "Motor.w_set", "Motor.tau", "Load.tau",
          "GearMesh.F_mesh", "GearMesh.F_friction", "GearMesh.mu_mean", "GearMesh.P_loss",
          "GearMesh.dte", "GearMesh.n_contacts", "GearMesh.n_stuck", "GearMesh.stick_events",
          "GearMesh.W_in", "GearMesh.W_out", "GearMesh.W_friction", "GearMesh.W_damping",
          "GearMesh.W_switch", "GearMesh.W_excitation", "GearMesh.E_kinetic", "GearMesh.E_elastic"]


#: GearMesh's high-rate log: every model output at this interval (20 kHz: the mesh frequency of the
#: run reaches 1450 Hz, its third harmonic 4350 Hz)
DETAIL_DT = 5e-5
CSV_NAME = "acceleration_run.csv"
DETAIL_NAME = "acceleration_run_detail.csv"
PLOT_NAME = "acceleration_run.png"
ORDER_MAP_NAME = "acceleration_run_order_map.png"
SUMMARY_NAME = "summary.json"
ORDERS = (1, 2, 3)


def _error(msg: str):
    from gearmesh_fmu.parameters import ParameterError
    return ParameterError(msg)


def check_settings(stop_time: float, step_size: float, detail_dt: float = 0.0,
                   w_max: float | None = None, z1: int | None = None) -> None:
    """Raise ParameterError (one line naming the option) for settings the run cannot use."""
    if not (isinstance(stop_time, (int, float)) and math.isfinite(stop_time) and stop_time > 0):
        raise _error(f"--stop-time = {stop_time!r} is invalid: expected a finite simulated time > 0 s")
    if not (isinstance(step_size, (int, float)) and math.isfinite(step_size) and step_size > 0):
        raise _error(f"--step = {step_size!r} is invalid: expected a finite communication step > 0 s")
    if step_size > stop_time:
        raise _error(f"--step = {step_size!r} is invalid: expected at most --stop-time = {stop_time!r} s")
    if int(round(stop_time / step_size)) > 10_000_000:
        raise _error(f"--step = {step_size!r} is invalid: {stop_time / step_size:.3g} steps to "
                     f"--stop-time = {stop_time!r} s (at most 1e7)")
    if not (math.isfinite(detail_dt) and 0 <= detail_dt <= 1.0):
        raise _error(f"--detail-dt = {detail_dt!r} is invalid: expected 0 (no high-rate log) or an "
                     "interval in (0, 1] s")
    if detail_dt > 0 and w_max and z1:
        f_mesh = z1 * w_max / (2 * math.pi)
        if 1.0 / detail_dt <= 2.0 * f_mesh:
            raise _error(f"--detail-dt = {detail_dt!r} is invalid: the mesh frequency reaches "
                         f"{f_mesh:.0f} Hz in this run, so the log needs an interval below "
                         f"{1 / (2 * f_mesh):.3g} s (0 = no high-rate log)")
        if detail_dt > 0 and stop_time / detail_dt > 2e7:
            raise _error(f"--detail-dt = {detail_dt!r} is invalid: {stop_time / detail_dt:.3g} rows "
                         "(at most 2e7; 0 = no high-rate log)")


def _check_sample_time(step_size: float, motor: dict) -> None:
    """Warn (one line) when the communication step does not divide the Motor's controller sample
    time: samples inside a step see the speed of the step start, a delay the drive does not have
    (docs/fmus.md, "Communication step and accuracy")."""
    if motor.get("mode", "speed_pi") not in ("speed_pi", 0):
        return
    ts = float(motor.get("drive_sample_time", 0.0))
    if ts <= 0.0:
        return
    n = ts / step_size
    if abs(n - round(n)) > 1e-6 * max(n, 1.0) or round(n) < 1:
        from gearmesh_fmu.log import warn_once
        warn_once(f"--step = {step_size!r} s does not divide the Motor's drive_sample_time = {ts!r} s: "
                  f"controller samples inside a step see the speed of the step start (a delay the "
                  f"drive does not have; the reference run goes unstable at 5e-3 s); use a step that divides it")


def prepare_output(out_dir) -> tuple[Path, bool]:
    """Create the output folder and check it is writable, before anything runs.

    Returns (folder, created).  Raises ParameterError naming ``--out`` when it cannot be used."""
    out = Path(out_dir)
    created = not out.exists()
    try:
        if out.exists() and not out.is_dir():
            raise _error(f"--out = {str(out_dir)!r} is invalid: it is a file, expected a folder")
        out.mkdir(parents=True, exist_ok=True)
        probe = out / f".write-test-{os.getpid()}"
        probe.write_bytes(b"")
        probe.unlink()
    except OSError as e:
        raise _error(f"--out = {str(out_dir)!r} is invalid: cannot write there "
                     f"({e.strerror or type(e).__name__})") from None
    return out, created


def gearmesh_parameters(params: dict) -> dict:
    """The library parameters GearMesh runs with: its case plus the registry parameters set on it."""
    from gearmesh_fmu.parameters import PARAMETERS, resolve
    g = dict(params.get("GearMesh", {}))
    case = g.pop("case", None) or None
    over = {}
    for k, v in g.items():
        if k in PARAMETERS:
            p = PARAMETERS[k]
            over[k] = p.choices[int(v)] if p.kind == "choice" and not isinstance(v, str) else v
    return resolve(case, overrides=over)


def run_acceleration(out_dir: str | Path | None = "out/acceleration_run",
                     fmu_dir: str | Path = ROOT / "dist", stop_time: float = 1.0,
                     step_size: float = 1e-3, order: str = "gauss-seidel", progress: bool = True,
                     overrides: dict[str, dict] | None = None, build: bool = False, plot: bool = True,
                     record=None, exchange: str = "resolved", detail_dt: float | None = None):
    """Run the reference co-simulation; returns the :class:`gearmesh_fmu.cosim.CoSimResult`.

    ``overrides`` = {FMU: {parameter: value}} on top of :func:`reference_parameters`; ``record``
    replaces :data:`RECORD`; ``order``/``exchange`` as in :class:`gearmesh_fmu.cosim.CoSimulation`.
    With ``out_dir`` the results go there (see the module docs) and GearMesh writes its high-rate
    log every ``detail_dt`` (default :data:`DETAIL_DT`; 0 = none); the result then carries
    ``summary`` (the summary.json dict) and ``analysis`` (the order analysis, or None).
    Without ``out_dir`` nothing is written (no high-rate log unless ``detail_dt`` and an
    explicit GearMesh ``detail_file`` override ask for it).
    """
    from gearmesh_fmu.cosim import CoSimulation

    t_job = time.perf_counter()
    params = reference_parameters()
    for k, v in (overrides or {}).items():
        params.setdefault(k, {}).update(v)
    if detail_dt is None:
        detail_dt = DETAIL_DT if out_dir is not None else 0.0
    gp = gearmesh_parameters(params)
    w_max = max(abs(float(params["Motor"].get("w_end", 0.0))), abs(float(params["Motor"].get("w_start", 0.0))))
    check_settings(stop_time, step_size, detail_dt if out_dir is not None else 0.0, w_max, int(gp["z_pinion"]))
    _check_sample_time(step_size, params["Motor"])
    out = created = None
    if out_dir is not None:
        out, created = prepare_output(out_dir)
        if detail_dt > 0:
            params["GearMesh"].update(detail_file=str((out / DETAIL_NAME).resolve()), detail_dt=detail_dt,
                                      detail_contacts=False)
    cs = CoSimulation(fmu_paths(fmu_dir, build), connections=CONNECTIONS, parameters=params,
                      record=RECORD if record is None else record, order=order,
                      exchange=exchange, step_order=STEP_ORDER,
                      progress=progress)
    res = cs.run(stop_time=stop_time, step_size=step_size)
    res.timing = timing(res)
    res.kernel_compiled = _kernel_compiled()
    res.summary = None
    res.analysis = None
    if out is None:
        return res
    t_post = time.perf_counter()
    res.to_csv(out / CSV_NAME)
    files = [CSV_NAME]
    detail = None
    if detail_dt > 0 and (out / DETAIL_NAME).is_file():
        files.append(DETAIL_NAME)
        detail = read_detail(out / DETAIL_NAME)
    analysis = analyse(detail, gp) if detail is not None else None
    summary = {
        "job": "drivetrain",
        "description": "Motor -> GearMesh -> Load run-up, FMI 2.0 co-simulation (fmpy master)",
        "case": params["GearMesh"].get("case", ""),
        "stop_time_s": stop_time, "step_s": step_size, "order": res.order, "exchange": res.exchange,
        "steps": len(res.time) - 1, "completed": res.completed,
        "detail_dt_s": detail_dt if detail is not None else None,
        "detail_sample_rate_hz": 1.0 / detail_dt if detail is not None else None,
        "z_pinion": int(gp["z_pinion"]), "z_gear": int(gp["z_gear"]),
        "final_speed_rpm": float(res["GearMesh.w_pinion"][-1] * 60 / (2 * math.pi))
        if "GearMesh.w_pinion" in res.data else None,
        "parameters": params,
        "created_output_folder": bool(created),
        "files": files,
    }
    if "GearMesh.w_pinion" in res.data:
        summary["max_mesh_frequency_hz"] = float(gp["z_pinion"] * abs(res["GearMesh.w_pinion"]).max()
                                                 / (2 * math.pi))
    summary.update(order_summary(analysis, gp))
    res.analysis = analysis
    if plot:
        summary["plots"] = [p.name for p in plots(out, res, detail, analysis, gp, summary)]
    summary["timing_s"] = dict(res.timing, post_processing=time.perf_counter() - t_post,
                               total=time.perf_counter() - t_job)
    summary["timing_s"]["kernel_compiled_in_this_run"] = res.kernel_compiled
    summary["real_time_factor_stepping"] = res.timing["stepping"] / max(stop_time - step_size, 1e-300)
    (out / SUMMARY_NAME).write_text(json.dumps(_jsonable(summary), indent=2))
    res.summary = summary
    return res


def timing(res) -> dict:
    """Start-up (loading the FMUs, initialisation, the first step with any JIT compilation) and
    stepping (all later steps) wall times of a CoSimResult [s]."""
    first = res.first_step_wall_time if math.isfinite(res.first_step_wall_time) else 0.0
    return {"start_up": res.wall_time - res.step_wall_time + first,
            "first_step": first,
            "stepping": res.step_wall_time - first,
            "co_simulation": res.wall_time}


def _kernel_compiled() -> bool | None:
    """Whether the kernel was compiled in this process (numba cache miss), if it ran here."""
    try:
        k = sys.modules.get("gearmesh_fmu.kernel")
        if k is None or not hasattr(k.advance, "stats"):
            return None
        return bool(sum(k.advance.stats.cache_misses.values()))
    except Exception:  # noqa: BLE001 - information only
        return None


def _jsonable(x):
    import numpy as np
    if isinstance(x, dict):
        return {str(k): _jsonable(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_jsonable(v) for v in x]
    if isinstance(x, np.generic):
        x = x.item()
    if isinstance(x, float) and not math.isfinite(x):
        return None
    if isinstance(x, Path):
        return str(x)
    return x


def read_detail(path) -> dict:
    """GearMesh's detail CSV as {column: array} (library output names, SI units)."""
    import numpy as np
    with open(path) as fh:
        names = fh.readline().strip().split(",")
    arr = np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2)
    return {n: arr[:, i] for i, n in enumerate(names)}


def analyse(detail: dict, gp: dict):
    """Order analysis (gearmesh_fmu.orders) of the high-rate log, or None if it is not a run-up."""
    from gearmesh_fmu.orders import analyse_run
    return analyse_run(detail["t"], detail, gp, signals=("F_mesh", "dte"), orders=ORDERS)


def order_summary(analysis, gp: dict) -> dict:
    from gearmesh_fmu.orders import modes_of
    if analysis is None:
        return {"modes": modes_of(gp), "crossings": None,
                "crossings_note": "no order analysis: no high-rate log, or the run does not sweep speed"}
    s = analysis.summary()
    return {"modes": s["modes"], "orders": s["orders"], "crossings": s["crossings"],
            "crossings_note": ("resonance crossings found in the data: peaks of the order-tracked "
                               "amplitude near where the order ray k f_mesh meets a natural "
                               "frequency; peak_F_mesh [N] and peak_dte [m] are the 0-peak amplitudes "
                               "of that order at the crossing")}


def plots(out: Path, res_or_csv, detail, analysis, gp: dict, summary: dict) -> list[Path]:
    paths = [plot_result(res_or_csv, out / PLOT_NAME, detail=detail, analysis=analysis, gp=gp,
                         summary=summary)[0]]
    if analysis is not None:
        from gearmesh_fmu.orders_plot import folding_note, plot_order_map
        title = (f"Order map of the run-up (case {summary.get('case') or 'custom'}): GearMesh "
                 f"high-rate log at {summary['detail_sample_rate_hz'] / 1e3:g} kHz, "
                 "co-simulation Motor → GearMesh → Load")
        paths.append(plot_order_map(analysis, out / ORDER_MAP_NAME, title=title,
                                    note=folding_note(analysis, gp)))
    return paths


class _Recorded:
    """acceleration_run.csv read back, indexable like a CoSimResult."""

    def __init__(self, path):
        import numpy as np
        with open(path) as fh:
            names = fh.readline().strip().split(",")
        arr = np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2)
        self.time = arr[:, 0]
        self.data = {n: arr[:, i] for i, n in enumerate(names) if i}

    def __getitem__(self, name):
        return self.time if name in ("t", "time") else self.data[name]


def replot(result_dir) -> list[Path]:
    """Re-draw both PNGs of a saved run from its CSV, detail log and summary.json
    (``gearmesh plot DIR``)."""
    out = Path(result_dir)
    summary = json.loads((out / SUMMARY_NAME).read_text())
    gp = gearmesh_parameters(summary.get("parameters") or reference_parameters())
    rec = _Recorded(out / CSV_NAME)
    detail = read_detail(out / DETAIL_NAME) if (out / DETAIL_NAME).is_file() else None
    analysis = analyse(detail, gp) if detail is not None else None
    return plots(out, rec, detail, analysis, gp, summary)


def plot_result(res, path, detail: dict | None = None, analysis=None, gp: dict | None = None,
                summary: dict | None = None):
    """The run-up figure; returns (path, plotted) with plotted = {name: (t, values)} as drawn.

    Mesh-frequency quantities (F_mesh, DTE, μ, P_loss) are drawn from the high-rate log
    ``detail`` only, never from the communication points (which alias the mesh frequency);
    without it only the friction power is drawn, as its exact mean over each communication step
    (ΔW_friction / h: the mesh-frequency ripple is averaged, not sampled; a residue of it remains).
    """
    import matplotlib
    matplotlib.use("Agg", force=True)
    import matplotlib.pyplot as plt
    import numpy as np

    gp = gp or gearmesh_parameters(reference_parameters())
    z1, z2 = int(gp["z_pinion"]), int(gp["z_gear"])
    t = res.time
    rpm = 60.0 / (2.0 * math.pi)
    plotted = {}
    n_rows = 6 if detail is not None else 3
    fig, ax = plt.subplots(n_rows, 1, figsize=(10, 2.15 * n_rows + 1.2), sharex=True)
    a = ax[0]
    a.plot(t, res["GearMesh.w_pinion"] * rpm, label="pinion")
    a.plot(t, res["GearMesh.w_gear"] * rpm, label="gear")
    a.plot(t, res["Motor.w_set"] * rpm, "k--", lw=0.8, label="Motor set-point (motor rotor)")
    a.set_ylabel("speed [rpm]")
    a.legend(loc="upper left", fontsize=8)
    a2 = a.twinx()  # the same pinion curve read as mesh frequency: f_mesh = z1 n / 60
    lo, hi = a.get_ylim()
    a2.set_ylim(lo * z1 / 60.0, hi * z1 / 60.0)
    a2.set_ylabel(f"mesh frequency\nz1 n1 / 60 [Hz] (z1 = {z1})", fontsize=8)
    a = ax[1]
    a.plot(t, res["Motor.tau"], label="drive torque on the motor rotor (Motor.tau)")
    a.plot(t, res["Load.tau"], label="load torque on the gear shaft (Load.tau)")
    a.plot(t, res["Load.tau"] * z1 / z2, "--", color="tab:orange", lw=0.9,
           label=f"load torque referred to the pinion (Load.tau × {z1}/{z2})")
    a.set_ylabel("torque [N m]")
    a.legend(loc="upper left", fontsize=8)
    if detail is not None:
        td = detail["t"]
        rows = (("F_mesh", 1e-3, "mesh force F_mesh [kN]"),
                ("dte", 1e6, "DTE r_b1 θ1 − r_b2 θ2 [µm]"),
                ("mu_mean", 1.0, "load-weighted mean μ [-]"),
                ("P_loss", 1e-3, "friction power loss [kW]"))
        for a, (name, fac, label) in zip(ax[2:], rows):
            a.plot(td, detail[name] * fac, lw=0.35, color="tab:blue")
            plotted[name] = (td, detail[name])
            a.set_ylabel(label)
        if "GearMesh.W_friction" in res.data and len(t) > 1:
            p_avg = np.diff(res["GearMesh.W_friction"]) / np.diff(t)
            ax[5].step(t[1:], p_avg * 1e-3, where="pre", color="tab:red", lw=0.9,
                       label="mean over each communication step (ΔW_friction / h)")
            ax[5].legend(loc="upper left", fontsize=8)
        fs = 1.0 / float(np.median(np.diff(td)))
        src = f"mesh quantities from GearMesh's high-rate log ({fs / 1e3:g} kHz)"
    else:
        a = ax[2]
        p_avg = np.diff(res["GearMesh.W_friction"]) / np.diff(t)
        a.step(t[1:], p_avg * 1e-3, where="pre", color="tab:red", lw=0.9)
        plotted["P_loss_step_mean"] = (t[1:], p_avg)
        a.set_ylabel("friction power loss,\nmean per step [kW]")
        src = ("no high-rate log: mesh-frequency quantities not drawn, friction power as its mean "
               "over each step")
    crossings = (summary or {}).get("crossings") or []
    if crossings:
        w = res["GearMesh.w_pinion"] * rpm
        up = np.maximum.accumulate(w)
        for c in crossings:
            tc = float(np.interp(c["speed_rpm"], up, t))
            for a in ax:
                a.axvline(tc, color="0.4", lw=0.7, ls=":")
            ax[0].annotate(f"order {c['order']} meets {c['mode_hz']:.0f} Hz", (tc, c["speed_rpm"]),
                           textcoords="offset points", xytext=(3, -12), fontsize=7, color="0.25")
    for a in ax:
        a.grid(True, alpha=0.3)
    ax[-1].set_xlabel("time [s]")
    step = getattr(res, "step_size", None) or float(np.median(np.diff(t)))
    order = getattr(res, "order", None) or (summary or {}).get("order", "")
    fig.suptitle(f"Motor → GearMesh → Load run-up, case {(summary or {}).get('case') or 'reference_run'}: "
                 f"FMI co-simulation with fmpy ({order}, {step * 1e3:g} ms communication step);\n"
                 f"{src}" + ("; dotted lines: resonance crossings (order map)" if crossings else ""),
                 fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return Path(path), plotted


def fmu_paths(fmu_dir: str | Path, build: bool = False) -> dict[str, Path]:
    fmu_dir = Path(fmu_dir)
    paths = {m: fmu_dir / f"{m}.fmu" for m in ("Motor", "GearMesh", "Load")}
    import build_fmu
    here = build_fmu.source_hash()
    stale = [m for m, p in paths.items() if p.is_file() and build_fmu.bundled_hash(p) != here]
    if stale:  # built from other sources (an older tree): their variables may differ from this master's
        print(f"gearmesh drivetrain: {', '.join(f'{m}.fmu' for m in stale)} in {fmu_dir} were built from other "
              f"sources than this tree's gearmesh_fmu: rebuilding them", file=sys.stderr)
    if build or stale or not all(p.is_file() for p in paths.values()):
        build_fmu.build_all(fmu_dir, verbose=False)
    return paths


class _Help(argparse.ArgumentDefaultsHelpFormatter):
    """Shows defaults, except for on/off flags."""

    def _get_help_string(self, action):
        if action.default in (False, None) or action.default is argparse.SUPPRESS:
            return action.help
        return super()._get_help_string(action)


class _Parser(argparse.ArgumentParser):
    """argparse with one-line errors (exit 2)."""

    def error(self, message):
        self.exit(2, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


def make_parser(prog: str = "gearmesh drivetrain") -> argparse.ArgumentParser:
    ap = _Parser(prog=prog, formatter_class=_Help,
                 description="The Motor -> GearMesh -> Load run-up (case reference_run: pinion "
                             "0 -> 3000 rpm in 1 s) as an FMI co-simulation of the three FMUs with "
                             "fmpy. Writes the recorded variables (CSV), GearMesh's high-rate log, "
                             "the run-up plot, the order map (Campbell diagram) and summary.json "
                             "with the resonance crossings into --out.")
    ap.add_argument("--out", default="out/acceleration_run", help="output folder (created if needed)")
    ap.add_argument("--fmu-dir", default=str(ROOT / "dist"),
                    help="folder with Motor.fmu, GearMesh.fmu, Load.fmu (built there if missing)")
    ap.add_argument("--build", action="store_true", help="rebuild the FMUs first")
    ap.add_argument("--stop-time", type=float, default=1.0, help="simulated time [s]")
    ap.add_argument("--step", type=float, default=1e-3, help="communication step [s]")
    ap.add_argument("--detail-dt", type=float, default=DETAIL_DT,
                    help="interval of GearMesh's high-rate log [s] (0 = none: no order map)")
    ap.add_argument("--order", choices=["gauss-seidel", "jacobi"], default="gauss-seidel",
                    help="how the master steps the FMUs")
    ap.add_argument("--no-progress", action="store_true", help="no progress bar")
    ap.add_argument("--no-plot", action="store_true", help="no PNGs (CSV, log and summary.json only)")
    return ap


def report(res, out) -> str:
    """The lines printed after a run."""
    tm = res.timing
    n = len(res.time) - 1
    lines = [f"co-simulation: {n} steps of {res.step_size:g} s; start-up {tm['start_up']:.2f} s "
             "(loading the FMUs, initialisation, first step), stepping "
             f"{tm['stepping']:.2f} s (real-time factor "
             f"{tm['stepping'] / max(res.time[-1] - res.time[0] - res.step_size, 1e-300):.2f})"]
    if res.kernel_compiled:
        lines.append("  the start-up includes compiling the numba kernel (first run after an install or "
                     "a change of the package; cached for later runs)")
    s = res.summary
    if s is not None:
        lines.append(f"post-processing (order analysis, plots) {s['timing_s']['post_processing']:.2f} s")
        for c in s.get("crossings") or []:
            lines.append(f"resonance crossing at {c['speed_rpm']:.0f} rpm: order {c['order']} × f_mesh = "
                         f"{c['frequency_hz']:.0f} Hz, mode {c['mode_hz']:.0f} Hz; "
                         f"F_mesh {c['peak_F_mesh']:.3g} N, DTE {c['peak_dte'] * 1e6:.3g} µm (0-peak)")
        names = ", ".join(s["files"] + s.get("plots", []) + [SUMMARY_NAME])
        lines.append(f"final pinion speed {s['final_speed_rpm']:.0f} rpm; "
                     + ("created " if s["created_output_folder"] else "") + f"{out}/: {names}")
    return "\n".join(lines)


def main(argv=None, prog: str | None = None) -> int:
    from gearmesh_fmu.parameters import ParameterError
    prog = prog or ("gearmesh drivetrain" if Path(sys.argv[0]).name in ("gearmesh", "cli.py", "__main__.py")
                    else Path(sys.argv[0]).name)
    a = make_parser(prog).parse_args(argv)
    try:
        res = run_acceleration(a.out, a.fmu_dir, a.stop_time, a.step, a.order, not a.no_progress,
                               build=a.build, plot=not a.no_plot, detail_dt=a.detail_dt)
    except ParameterError as e:
        print(f"{prog}: error: {e}", file=sys.stderr)
        return 2
    except RuntimeError as e:
        print(f"{prog}: simulation failed: {e}", file=sys.stderr)
        return 1
    print(report(res, a.out))
    return 0


if __name__ == "__main__":
    sys.exit(main())
