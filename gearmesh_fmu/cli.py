"""Command line: ``gearmesh cases | params | geometry | simulate | drivetrain | study | plot``.

The CLI only parses, dispatches to library functions and maps errors to exit codes
(0 ok, 2 invalid input, 1 simulation failure).
"""
from __future__ import annotations

import argparse
import json
import sys
import warnings
from pathlib import Path

from .parameters import ParameterError, case_description, case_names, docs_table, resolve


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
    ov = _overrides(args.set)
    for name in ("t_end", "dt_output"):
        v = getattr(args, name, None)
        if v is not None:
            ov[name] = v
    return resolve(case=args.case, config_file=args.config, overrides=ov)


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


def cmd_geometry(args):
    from .geometry import build_geometry
    g = build_geometry(_params(args))
    d = g.summary()
    if args.json:
        print(json.dumps(d, indent=2, sort_keys=True))
    else:
        for k in ("z1", "z2", "m_n", "beta_deg", "beta_b_deg", "alpha_wt_deg", "center_distance", "a0",
                  "sum_x", "r_b1", "r_b2", "r_a1", "r_a2", "p_bt", "g_alpha", "eps_alpha", "eps_beta",
                  "eps_gamma"):
            v = d[k]
            print(f"{k:16s} {v:.6g}" if isinstance(v, float) else f"{k:16s} {v}")
    return 0


def _write_result(res, out: Path, contacts: bool) -> None:
    out.parent.mkdir(parents=True, exist_ok=True)
    res.to_csv(out)
    meta = {"params": res.params, "stats": res.stats, "calculated": res.calculated}
    out.with_suffix(".json").write_text(json.dumps(meta, indent=2, default=float))
    if contacts and res.contacts is not None:
        import numpy as np
        np.savez_compressed(out.with_suffix(".contacts.npz"), t=res["t"], contacts=res.contacts)


def cmd_simulate(args):
    from .simulation import SimulationError, simulate
    p = _params(args)
    out = Path(args.out)
    try:
        res = simulate(p, contacts=args.contacts, progress=not args.no_progress)
    except SimulationError as e:  # a stopped run keeps what it computed
        part = getattr(e, "result", None)
        if part is not None and len(part["t"]):
            _write_result(part, out, args.contacts)
            print(f"gearmesh: wrote the {len(part['t'])} rows computed before the stop to {out}",
                  file=sys.stderr)
        raise
    _write_result(res, out, args.contacts)
    d = res.data
    print(f"wrote {out} ({len(d['t'])} rows) and {out.with_suffix('.json')}")
    print(f"mean F_mesh {d['F_mesh'].mean():.6g} N, mean mu {d['mu_mean'].mean():.4g}, "
          f"stick events {int(res.stats['stick_events'])}, step {res.stats['step']:.3g} s")
    return 0


def cmd_drivetrain(args):
    here = Path(__file__).resolve().parent.parent / "drivetrain_examples"
    sys.path.insert(0, str(here))
    try:
        import acceleration_run  # noqa: E402
    finally:
        sys.path.remove(str(here))
    return acceleration_run.main(args.rest)


def cmd_study(args):
    from .studies import load
    try:
        mod = load(args.name)
    except KeyError as e:
        raise ParameterError(str(e.args[0])) from None
    sp = argparse.ArgumentParser(prog=f"gearmesh study {args.name}", description=mod.HELP)
    mod.add_arguments(sp)
    sargs = sp.parse_args(args.rest)
    if getattr(sargs, "out", None) is None:
        sargs.out = f"results/{args.name}"
    summary = mod.run(sargs)
    print(f"wrote {sargs.out}/summary.json")
    for k in ("verdict", "statement"):
        if isinstance(summary, dict) and summary.get(k):
            print(summary[k])
    return 0


def cmd_plot(args):
    from .studies import load
    from .studies.runner import read_summary
    d = Path(args.result_dir)
    if not (d / "summary.json").exists():
        raise ParameterError(f"{d}: no summary.json (not a study result folder)")
    name = read_summary(d).get("study")
    try:
        mod = load(name)
    except KeyError as e:
        raise ParameterError(f"{d}/summary.json: {e.args[0]}") from None
    for f in mod.plot(d):
        print(f"wrote {f}")
    return 0


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    if argv and argv[0] == "drivetrain":  # its options belong to drivetrain_examples/acceleration_run.py
        return _run(cmd_drivetrain, argparse.Namespace(rest=argv[1:]))
    ap = argparse.ArgumentParser(prog="gearmesh", description=__doc__.splitlines()[0])
    sub = ap.add_subparsers(dest="cmd", required=True)
    sub.add_parser("cases", help="list the named parameter sets").set_defaults(fn=cmd_cases)
    sub.add_parser("params", help="print the parameter table (markdown)").set_defaults(fn=cmd_params)
    sp = sub.add_parser("geometry", help="gear geometry (SPEC 2)")
    _add_param_args(sp)
    sp.add_argument("--json", action="store_true", help="print JSON (SI units)")
    sp.set_defaults(fn=cmd_geometry)
    sp = sub.add_parser("simulate", help="a library run with the model's drive and load laws")
    _add_param_args(sp)
    sp.add_argument("--t-end", dest="t_end", type=float, help="simulated time [s]")
    sp.add_argument("--dt-output", dest="dt_output", type=float, help="output interval [s]")
    sp.add_argument("--out", default="results/simulate.csv", help="CSV to write (a .json beside it)")
    sp.add_argument("--contacts", action="store_true", help="also save contact-level data (.npz)")
    sp.add_argument("--no-progress", action="store_true", help="no progress bar")
    sp.set_defaults(fn=cmd_simulate)
    sp = sub.add_parser("drivetrain", help="Motor -> GearMesh -> Load FMU co-simulation (acceleration run)",
                        add_help=False)
    sp.add_argument("rest", nargs=argparse.REMAINDER)
    sp.set_defaults(fn=cmd_drivetrain)
    from .studies import STUDIES
    sp = sub.add_parser("study", help="run one of the seeds' studies: " + ", ".join(STUDIES),
                        add_help=False,
                        description="gearmesh study NAME [options]; 'gearmesh study NAME --help' lists its options")
    sp.add_argument("name", choices=list(STUDIES), help="study name")
    sp.add_argument("rest", nargs=argparse.REMAINDER)
    sp.set_defaults(fn=cmd_study)
    sp = sub.add_parser("plot", help="re-plot a saved study result (dispatch on summary.json 'study')")
    sp.add_argument("result_dir", help="result folder of 'gearmesh study'")
    sp.set_defaults(fn=cmd_plot)
    args = ap.parse_args(argv)
    return _run(args.fn, args)


def _run(fn, args) -> int:
    """Run a command, mapping errors to exit codes: 2 invalid input, 1 simulation failure."""
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("default")
            return int(fn(args) or 0)
    except ParameterError as e:
        print(f"gearmesh: error: {e}", file=sys.stderr)
        return 2
    except RuntimeError as e:
        print(f"gearmesh: simulation failed: {e}", file=sys.stderr)
        return 1

if __name__ == "__main__":
    sys.exit(main())
