"""The studies (reproducing the source studies of docs/sources.md), one module each (``gearmesh study NAME``).

Each study module defines::

    NAME = "stickslip"                    # the sub-command
    HELP = "one line for --help"
    def add_arguments(parser): ...        # its options (every study also gets --out, --quick,
                                          # --workers, --scheduler, --no-progress from runner)
    def run(args) -> dict: ...            # writes summary.json, data (CSV/NPZ) and PNGs into
                                          # args.out and returns the summary
    def plot(result_dir) -> list[Path]    # re-plots a saved result (``gearmesh plot DIR``)

Modules are imported lazily so that ``gearmesh --help`` stays fast.
"""
from __future__ import annotations

import importlib

STUDIES = {
    "stickslip": "gearmesh_fmu.studies.stickslip",
    "friction-models": "gearmesh_fmu.studies.friction_models",
    "sweep": "gearmesh_fmu.studies.sweep",
    "mu-map": "gearmesh_fmu.studies.mu_map",
    "hypoid": "gearmesh_fmu.studies.hypoid",
    "tribo-dynamics": "gearmesh_fmu.studies.tribo_dynamics",
}

#: one line per study for ``gearmesh study --help`` (no import needed); docs/study_*.md has the rest
DESCRIPTIONS = {
    "stickslip": "sliding vs stick-slip friction on the helical_stickslip pair; stick events vs speed and "
                 "load (docs/study_stickslip.md)",
    "friction-models": "herringbone acceleration run with friction none / constant 0.02 / xu, profile "
                       "error on and off; time-frequency maps (docs/study_friction_models.md)",
    "sweep": "amplitude-frequency response of the marine herringbone pair, up and down sweeps with and "
             "without friction (docs/study_sweep.md)",
    "mu-map": "friction coefficient along the path of contact, mean mu and efficiency maps over speed and "
              "load, film parameter and regime (docs/study_mu_map.md)",
    "hypoid": "hypoid pair 10/43: mu_mix over a mesh cycle and its mean over speed and load, dynamic response "
              "with the time-varying mu_mix against constant mu = 0.1 (docs/study_hypoid.md)",
    "tribo-dynamics": "coupled dynamics - transient EHL iteration on helical_hshl: mu and film under dynamic vs "
                      "static load, the resonance with and without the coupling (docs/study_tribo_dynamics.md)",
}


def load(name: str):
    if name not in STUDIES:
        raise KeyError(f"unknown study {name!r}: expected one of {', '.join(STUDIES)}")
    return importlib.import_module(STUDIES[name])
