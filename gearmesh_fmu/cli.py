"""Command line: ``gearmesh cases | params | geometry | modes | simulate | drivetrain | study | plot | ehl``.

The CLI only parses, dispatches to library functions and maps errors to exit codes
(0 ok, 2 invalid input -- one line, no traceback, 1 simulation failure, 130 interrupted by Ctrl-C
after saving what was computed).
"""
from __future__ import annotations

import argparse
import json
import logging
import sys
import warnings
from pathlib import Path

from .parameters import (PARAMETERS, ParameterError, case_description, case_names, docs_table, load_toml,
                         resolve, without_effect)

EXIT_INTERRUPTED = 130  # 128 + SIGINT, as shells report it


class _Parser(argparse.ArgumentParser):
    """argparse with one-line errors ("gearmesh simulate: error: ... (see --help)"), exit 2."""

    def error(self, message):
        self.exit(2, f"{self.prog}: error: {message} (see '{self.prog} --help')\n")


class _HelpFormatter(argparse.HelpFormatter):
    """Appends "(default: X)" to an option's help unless it has no default or already names it."""

    def _get_help_string(self, action):
        h = action.help or ""
        d = action.default
        if d is None or d is False or d == [] or d is argparse.SUPPRESS or "default" in h \
                or action.option_strings == [] or isinstance(action, argparse._HelpAction):
            return h
        if isinstance(d, (list, tuple)):
            d = " ".join(str(x) for x in d)
        if f"({d})" in h or f"({d};" in h:
            return h
        return f"{h} (default: {d})"


def _new_parser(**kw):
    kw.setdefault("formatter_class", _HelpFormatter)
    return _Parser(**kw)


def _overrides(pairs):
    out = {}
    for item in pairs or []:
        if "=" not in item:
            raise ParameterError(f"--set expects NAME=VALUE, got {item!r}")
        k, v = item.split("=", 1)
        v = v.strip()
        if v.lower() in ("true", "false"):
            out[k.strip()] = v.lower() == "true"
            continue
        try:
            out[k.strip()] = int(v)
        except ValueError:
            try:
                out[k.strip()] = float(v)
            except ValueError:
                out[k.strip()] = v
    return out


def _params(args):
    sets = _overrides(args.set)
    ov = dict(sets)
    for name in ("t_end", "dt_output"):
        v = getattr(args, name, None)
        if v is not None:
            ov[name] = v
    p = resolve(case=args.case, config_file=args.config, overrides=ov)
    # values the user set that another parameter or a model choice makes ineffective
    raw = {k.strip(): v for k, v in (item.split("=", 1) for item in args.set or [])}
    for name, reason in without_effect(p, sets):
        _warn(f"--set {name}={raw.get(name, sets[name])} has no effect: {reason}")
    if args.config:
        cfg = {k for k in load_toml(args.config) if k in PARAMETERS and k not in sets}
        for name, reason in without_effect(p, cfg):
            _warn(f"{name} in config file {args.config!r} has no effect: {reason}")
    return p


def _warn(msg: str) -> None:
    from .log import warn_once
    warn_once(msg)


def _add_param_args(sp):
    sp.add_argument("--case", help="named parameter set (see 'gearmesh cases')")
    sp.add_argument("--config", help="TOML parameter file (may name a 'case' to start from)")
    sp.add_argument("--set", action="append", metavar="NAME=VALUE",
                    help="override one parameter (repeatable); see 'gearmesh params'")


def cmd_cases(args):
    for name in case_names():
        print(f"{name:22s} {case_description(name)}")
    return 0


def cmd_params(args):
    print(docs_table())
    return 0


def _geometry(p):
    """The pair's geometry (checked): parallel axes (geometry.py) or hypoid (hypoid.py)."""
    if p["gear_type"] == "hypoid":
        from .hypoid import hypoid_geometry
        return hypoid_geometry(p)
    from .geometry import build_geometry
    return build_geometry(p)


def cmd_geometry(args):
    p = _params(args)
    g = _geometry(p)
    d = g.summary()
    if args.json:
        print(json.dumps(d, indent=2, sort_keys=True))
    else:
        for k, unit, what in (HYPOID_GEOMETRY_TEXT if p["gear_type"] == "hypoid" else GEOMETRY_TEXT):
            v = d[k]
            if unit == "mm":
                v = v * 1e3
            num = f"{v:.6g}" if isinstance(v, float) else f"{v}"
            print(f"{k:16s} {num:>10s} {unit:4s} {what}")
        print("(lengths in mm here; 'gearmesh geometry --json' gives every value in SI units: m, deg)")
    return 0


def cmd_modes(args):
    """Natural frequencies of the linearised structure at the mean mesh stiffness."""
    from .model import build_model, modes
    d = modes(build_model(_params(args)))
    if args.json:
        print(json.dumps(d, indent=2))
    else:
        print(f"{d['n_dof']} DOF: {', '.join(d['dof_names'])}")
        print("natural frequencies of the linearised structure at the mean mesh stiffness "
              "(rigid rotation removed):")
        for i, f in enumerate(d["frequencies_hz"], 1):
            print(f"  mode {i:2d}  {f:12.2f} Hz")
    return 0

#: the same for a hypoid pair (hypoid.HypoidGeometry.summary)
HYPOID_GEOMETRY_TEXT = (
    ("z1", "", "teeth of the pinion"), ("z2", "", "teeth of the gear"), ("offset", "mm", "offset of the axes"),
    ("gamma1_deg", "deg", "pitch angle, pinion"), ("Gamma2_deg", "deg", "pitch angle, gear"),
    ("psi1_deg", "deg", "mean spiral angle, pinion"), ("psi2_deg", "deg", "mean spiral angle, gear"),
    ("eps_prime_deg", "deg", "offset angle in the pitch plane"), ("alpha_n_deg", "deg", "normal pressure angle"),
    ("r1m", "mm", "mean pitch radius, pinion"), ("r2m", "mm", "mean pitch radius, gear"),
    ("A2m", "mm", "mean cone distance, gear"), ("r_b1", "mm", "directional rotation radius, pinion"),
    ("r_b2", "mm", "directional rotation radius, gear"), ("Rx", "mm", "relative profile radius at the mean point"),
    ("eps_alpha", "", "contact ratio"),
)

#: (summary key, unit shown, meaning) of the text output of 'gearmesh geometry'
GEOMETRY_TEXT = (
    ("z1", "", "teeth of the pinion"), ("z2", "", "teeth of the gear"),
    ("m_n", "mm", "normal module"), ("beta_deg", "deg", "reference helix angle"),
    ("beta_b_deg", "deg", "base helix angle"), ("alpha_wt_deg", "deg", "working transverse pressure angle"),
    ("center_distance", "mm", "working centre distance"), ("a0", "mm", "reference centre distance"),
    ("sum_x", "", "sum of the profile shift coefficients"), ("r_b1", "mm", "base radius, pinion"),
    ("r_b2", "mm", "base radius, gear"), ("r_a1", "mm", "tip radius, pinion"), ("r_a2", "mm", "tip radius, gear"),
    ("p_bt", "mm", "transverse base pitch"), ("g_alpha", "mm", "length of the path of contact"),
    ("eps_alpha", "", "transverse contact ratio"), ("eps_beta", "", "overlap ratio"),
    ("eps_gamma", "", "total contact ratio"),
)


def cmd_simulate(args):
    from .output import (DeferredInterrupt, RowWriter, check_location, check_output_size, output_rows,
                         prepare_output)
    from .simulation import SimulationError, Simulator
    p = _params(args)
    out = Path(args.out)
    n_rows = output_rows(0.0, p["t_end"], p["dt_output"])
    # before anything is run or written: where the output goes, and its size (the model's columns)
    check_location(out)
    from .model import build_model
    model = build_model(p)
    check_output_size(n_rows, 0, False, out, p["t_end"], p["dt_output"], args.max_output_gb,
                      len(model.out_names))
    prepare_output(out)
    meta_path = out.with_suffix(".json")
    writer = sim = bar = failure = None
    partial = False
    with DeferredInterrupt() as intr:
        try:
            sim = Simulator(model=model)
            if args.contacts:
                check_output_size(n_rows, sim.model.n_contacts, True, out, p["t_end"], p["dt_output"],
                                  args.max_output_gb, len(sim.model.out_names))
            if not args.no_progress:
                from tqdm import tqdm
                bar = tqdm(total=n_rows, unit="row", desc="simulate", file=sys.stderr, dynamic_ncols=True)
            writer = RowWriter(out, sim.model.n_contacts, args.contacts, p["w_pinion_max"], intr, bar,
                               names=sim.model.out_names)
            sim.initialize(p["T_drive"] if p["drive_mode"] == "torque" else 0.0, 0.0)
            intr.deferring = True  # Ctrl-C from here on: stop after the rows being written
            res = sim.run(contacts=args.contacts, sink=writer)
        except KeyboardInterrupt:
            partial = True
        except SimulationError as e:  # keep the rows up to the failure too
            if writer is None:
                raise
            partial, failure = True, e
        finally:
            intr.deferring = False
            if bar is not None:
                bar.close()
        if writer is None:  # interrupted while the model was being built
            print("gearmesh: interrupted before the run started; nothing written", file=sys.stderr)
            return EXIT_INTERRUPTED
        npz = writer.close()
        stats = sim.stats() if partial else res.stats
        meta = {"partial": partial, "rows": writer.rows, "t_end_reached": sim.t,
                "t_last_row": writer.t_last, "params": p, "stats": stats, "calculated": sim.calculated()}
        if failure is not None:
            meta["error"] = str(failure)
        meta_path.write_text(json.dumps(meta, indent=2, default=float))
    files = f"{out} ({writer.rows} rows), {meta_path}" + (f" and {npz}" if npz else "")
    if failure is not None:
        raise SimulationError(f"{failure}; the rows computed before are in {files}")
    if partial:
        print(f"gearmesh: interrupted at t = {sim.t:.6g} s; partial results in {files}", file=sys.stderr)
        return EXIT_INTERRUPTED
    print(f"wrote {files}")
    kept = writer.kept()
    if kept is not None:  # run-ups: the order map and resonance crossings
        from .orders_plot import write_run_order_map
        for f in write_run_order_map(out, kept, p):
            print(f"wrote {f}")
    print(f"mean F_mesh {writer.mean('F_mesh'):.6g} N, mean mu {writer.mean('mu_mean'):.4g}, "
          f"stick events {int(stats['stick_events'])}, step {stats['step']:.3g} s")
    return 0


def _acceleration_run():
    here = Path(__file__).resolve().parent.parent / "drivetrain_examples"
    sys.path.insert(0, str(here))
    try:
        import acceleration_run  # noqa: E402
    finally:
        sys.path.remove(str(here))
    return acceleration_run


def cmd_drivetrain(args):
    return _acceleration_run().main(args.rest, prog="gearmesh drivetrain")


def cmd_study(args):
    from .output import prepare_output
    from .studies import DESCRIPTIONS, load
    from .studies.runner import StudyInterrupted
    try:
        mod = load(args.name)
    except KeyError as e:
        raise ParameterError(str(e.args[0])) from None
    sp = _new_parser(prog=f"gearmesh study {args.name}", description=DESCRIPTIONS.get(args.name, mod.HELP))
    mod.add_arguments(sp)
    sargs = sp.parse_args(args.rest)
    if getattr(sargs, "out", None) is None:
        sargs.out = f"results/{args.name}"
    _check_study_parameters(mod, sargs)
    # the result folder is created (and said so) and checked before the study runs
    prepare_output(Path(sargs.out) / "summary.json", label=f"--out {sargs.out!r}")
    try:
        summary = mod.run(sargs)
    except StudyInterrupted as e:
        print(f"gearmesh: {e.message}", file=sys.stderr)
        return EXIT_INTERRUPTED
    except KeyboardInterrupt:
        from .studies.runner import POINTS_DIR, stored_keys
        n = len(stored_keys(sargs.out))
        print(f"gearmesh: interrupted; {n} finished points are stored in {Path(sargs.out) / POINTS_DIR}: "
              f"run the same command again to resume", file=sys.stderr)
        return EXIT_INTERRUPTED
    print(f"wrote {sargs.out}/summary.json")
    for k in ("verdict", "statement"):
        if isinstance(summary, dict) and summary.get(k):
            print(summary[k])
    return 0


def _check_study_parameters(mod, sargs) -> None:
    """The study's case and --set values, checked (one-line error, exit 2) before any point runs;
    values without effect are warned about as in 'gearmesh simulate'."""
    case = getattr(sargs, "case", None) or getattr(mod, "CASE", None)
    sets = _overrides(getattr(sargs, "set", None) or [])
    p = resolve(case=case, overrides=sets)
    _geometry(p)
    raw = {k.strip(): v for k, v in (item.split("=", 1) for item in getattr(sargs, "set", None) or [])}
    for name, reason in without_effect(p, sets):
        _warn(f"--set {name}={raw.get(name, sets[name])} has no effect: {reason}")


def study_help() -> str:
    from .studies import DESCRIPTIONS, STUDIES
    import os
    lines = ["usage: gearmesh study NAME [options]", "",
             "Run one of the studies; 'gearmesh study NAME --help' lists its options.", "", "studies:"]
    for name in STUDIES:
        lines.append(f"  {name:16s} {DESCRIPTIONS.get(name, '')}")
    lines += ["", "options of every study:",
              "  --out DIR          result folder (default: results/NAME; created if missing)",
              "  --quick            a small, fast version of the study",
              f"  --workers N        local worker processes, >= 1 (default: the number of CPUs, "
              f"{os.cpu_count() or 1} here)",
              "  --scheduler ADDR   run the points on a Dask cluster (e.g. tcp://host:8786)",
              "  --no-progress      no progress bar",
              "",
              "Finished points are stored in DIR/points; after Ctrl-C (exit 130) the same command resumes."]
    return "\n".join(lines)


def cmd_plot(args):
    from .studies import load
    from .studies.runner import read_summary
    d = Path(args.result_dir)
    if not (d / "summary.json").exists():
        raise ParameterError(f"{d}: no summary.json (not a study or drivetrain result folder)")
    try:
        summ = read_summary(d)
        name = summ.get("study")
    except (ValueError, AttributeError) as e:
        raise ParameterError(f"{d / 'summary.json'}: not a study summary ({e})") from None
    if summ.get("job") == "drivetrain":  # a 'gearmesh drivetrain' result folder
        for f in _acceleration_run().replot(d):
            print(f"wrote {f}")
        return 0
    try:
        mod = load(name)
    except KeyError as e:
        raise ParameterError(f"{d}/summary.json: {e.args[0]}") from None
    for f in mod.plot(d):
        print(f"wrote {f}")
    return 0


def cmd_ehl(args):
    from .ehl import plot_solution, steady_contact

    def num(opt, v, unit):
        if v is None:
            return None
        try:
            return float(v)
        except ValueError:
            raise ParameterError(f"{opt} = {v!r} is invalid: expected a number ({unit})") from None

    vals = {}
    for opt, attr, unit in (("--w", "w", "N/m"), ("--R", "R", "m"), ("--ue", "ue", "m/s"), ("--sr", "sr", "1")):
        vals[attr] = num(opt, getattr(args, attr), unit)
        if vals[attr] is None and attr != "sr":
            raise ParameterError(f"{opt} is required ({unit})")
    ov = _overrides(args.set)
    for opt, attr, name, unit in (("--viscosity", "viscosity", "viscosity", "Pa.s"),
                                  ("--alpha", "alpha", "pv_coeff", "1/Pa"),
                                  ("--roughness", "roughness", "roughness", "m")):
        v = num(opt, getattr(args, attr), unit)
        if v is not None:
            ov[name] = v
    p = resolve(case=args.case, config_file=args.config, overrides=ov)
    sol = steady_contact(vals["w"], vals["R"], vals["ue"], vals["sr"] or 0.0, p,
                         e_reduced=num("--E-reduced", args.E_reduced, "Pa"))
    d = sol.summary()
    if args.json:
        print(json.dumps(d, indent=2))
    else:
        for k, unit in (("h_central", "m"), ("h_min", "m"), ("p_max", "Pa"), ("mu", ""),
                        ("converged", ""), ("iterations", "")):
            print(f"{k:12s} {d[k]:.6g} {unit}" if isinstance(d[k], float) else f"{k:12s} {d[k]}")
        print(f"{'lambda':12s} {sol.lam:.4g}  (mean-plane separation at x = 0 / sigma)")
        print(f"{'asperity':12s} {sol.asperity_share:.4g}  (share of the load on asperities)")
    if args.plot:
        plot_solution(sol, args.plot)
        print(f"wrote {args.plot}", file=sys.stderr if args.json else sys.stdout)
    if not sol.converged:
        print(f"gearmesh: simulation failed: EHL solution not converged (residual {sol.residual:.2g} after "
              f"{sol.iterations} iterations)", file=sys.stderr)
        return 1
    return 0


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    _setup_logging()
    if argv and argv[0] == "drivetrain":  # its options belong to drivetrain_examples/acceleration_run.py
        return _run(cmd_drivetrain, argparse.Namespace(rest=argv[1:]))
    if argv[:1] == ["study"] and (len(argv) == 1 or argv[1] in ("-h", "--help")):
        if len(argv) == 1:
            print(study_help(), file=sys.stderr)
            print("gearmesh study: error: a study NAME is required", file=sys.stderr)
            return 2
        print(study_help())
        return 0
    ap = _new_parser(prog="gearmesh", description=__doc__.splitlines()[0])
    sub = ap.add_subparsers(dest="cmd", required=True, parser_class=_Parser)
    sub.add_parser("cases", help="list the named parameter sets").set_defaults(fn=cmd_cases)
    sub.add_parser("params", help="print the parameter table (markdown)").set_defaults(fn=cmd_params)
    sp = sub.add_parser("geometry", help="gear geometry (docs/physics.md)", formatter_class=_HelpFormatter,
                        description="Gear geometry of a parameter set: tooth numbers, radii, pitch, contact ratios.")
    _add_param_args(sp)
    sp.add_argument("--json", action="store_true", help="print JSON (SI units: m, deg)")
    sp.set_defaults(fn=cmd_geometry)
    sp = sub.add_parser("modes", help="natural frequencies of the linearised structure (any topology)",
                        formatter_class=_HelpFormatter,
                        description="Natural frequencies [Hz] of the linearised structure at the mean mesh "
                                    "stiffness, rigid rotation removed, with the model's DOF names.")
    _add_param_args(sp)
    sp.add_argument("--json", action="store_true",
                    help='print {"n_dof", "dof_names", "frequencies_hz"} as JSON')
    sp.set_defaults(fn=cmd_modes)
    sp = sub.add_parser("simulate", help="a library run with the model's drive and load laws",
                        formatter_class=_HelpFormatter,
                        description="A library run with the model's drive and load laws. The rows are "
                                    "written to the CSV while the run goes on; Ctrl-C stops it and keeps "
                                    "the rows so far (JSON marked \"partial\": true, exit 130).")
    _add_param_args(sp)
    sp.add_argument("--t-end", dest="t_end", type=float,
                    help=f"simulated time [s] (default: the case's t_end; {PARAMETERS['t_end'].default:g} "
                         f"without one)")
    sp.add_argument("--dt-output", dest="dt_output", type=float,
                    help=f"output interval [s] (default: the case's dt_output; "
                         f"{PARAMETERS['dt_output'].default:g} without one)")
    sp.add_argument("--out", default="results/simulate.csv",
                    help="CSV to write; its folder is created if missing, the resolved parameters and "
                         "run statistics go to a .json beside it")
    sp.add_argument("--contacts", action="store_true",
                    help="also save contact-level data to <out>.contacts.npz (arrays t, contacts)")
    from .output import DEFAULT_MAX_OUTPUT_GB
    sp.add_argument("--max-output-gb", dest="max_output_gb", type=float, default=DEFAULT_MAX_OUTPUT_GB,
                    help="refuse to start a run whose files would exceed this size [GB]")
    sp.add_argument("--no-progress", action="store_true", help="no progress bar")
    sp.set_defaults(fn=cmd_simulate)
    sp = sub.add_parser("drivetrain", help="Motor -> GearMesh -> Load FMU co-simulation (acceleration run)",
                        add_help=False)
    sp.add_argument("rest", nargs=argparse.REMAINDER)
    sp.set_defaults(fn=cmd_drivetrain)
    from .studies import STUDIES
    sp = sub.add_parser("study", help="run one of the studies: " + ", ".join(STUDIES)
                        + " ('gearmesh study --help' describes them)", add_help=False,
                        description="gearmesh study NAME [options]; 'gearmesh study NAME --help' lists its options")
    sp.add_argument("name", choices=list(STUDIES), help="study name")
    sp.add_argument("rest", nargs=argparse.REMAINDER)
    sp.set_defaults(fn=cmd_study)
    sp = sub.add_parser("plot", help="re-plot a saved study or drivetrain result (from its summary.json)")
    sp.add_argument("result_dir", help="result folder of 'gearmesh study' or 'gearmesh drivetrain'")
    sp.set_defaults(fn=cmd_plot)
    sp = sub.add_parser("ehl", help="one steady line contact from the numerical EHL solver (SI units)")
    sp.add_argument("--w", metavar="N_PER_M", help="load per unit contact length [N/m]")
    sp.add_argument("--R", metavar="M", help="reduced radius of curvature [m]")
    sp.add_argument("--ue", metavar="M_PER_S", help="entrainment speed (u1 + u2)/2 [m/s]")
    sp.add_argument("--sr", metavar="SR", help="slide-to-roll ratio (u1 - u2)/u_e, |SR| <= 2 (default 0)")
    sp.add_argument("--viscosity", metavar="PA_S", help="inlet dynamic viscosity [Pa.s] (parameter viscosity)")
    sp.add_argument("--alpha", metavar="1_PER_PA", help="pressure-viscosity coefficient [1/Pa] (pv_coeff)")
    sp.add_argument("--E-reduced", dest="E_reduced", metavar="PA",
                    help="reduced modulus E' = 2/[(1-nu1^2)/E1 + (1-nu2^2)/E2] [Pa] (default from E_*, nu_*)")
    sp.add_argument("--roughness", metavar="M", help="composite RMS roughness [m] (parameter roughness)")
    _add_param_args(sp)
    sp.add_argument("--json", action="store_true", help="print h_central, h_min, p_max, mu, converged, iterations")
    sp.add_argument("--plot", metavar="FILE.png", help="also plot the pressure and film profiles")
    sp.set_defaults(fn=cmd_ehl)
    args = ap.parse_args(argv)
    return _run(args.fn, args)


class _LogHandler(logging.Handler):
    """The library's warnings as one line each: "gearmesh: warning: ..." on stderr."""

    def emit(self, record):
        try:
            msg = f"gearmesh: {record.levelname.lower()}: {record.getMessage()}"
            print(msg, file=sys.stderr, flush=True)
        except Exception:  # noqa: BLE001
            self.handleError(record)


def _setup_logging() -> None:
    from .log import logger, reset
    reset()  # a new run: every warning is shown (once)
    if not any(isinstance(h, _LogHandler) for h in logger.handlers):
        logger.addHandler(_LogHandler())
    logger.propagate = False
    logger.setLevel(logging.INFO)


def _showwarning(message, category, filename, lineno, file=None, line=None):
    """Python warnings (e.g. numpy's) as one line, without the source line."""
    print(f"gearmesh: warning: {category.__name__}: {message}", file=sys.stderr)


def _run(fn, args) -> int:
    """Run a command, mapping errors to exit codes: 2 invalid input, 1 simulation failure,
    130 interrupted."""
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("default")
            warnings.showwarning = _showwarning
            return int(fn(args) or 0)
    except ParameterError as e:
        print(f"gearmesh: error: {e}", file=sys.stderr)
        return 2
    except RuntimeError as e:
        print(f"gearmesh: simulation failed: {e}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print("gearmesh: interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED
    except OSError as e:  # a file the user named cannot be read or written
        where = f": {e.filename!r}" if getattr(e, "filename", None) else ""
        print(f"gearmesh: error: {e.strerror or e}{where}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
