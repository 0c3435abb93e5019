"""Steady library runs at constant speed, shared by the stickslip and mu-map studies.

A steady run: drive_mode 'torque', the pinion starts at the given speed with the gear at the
matching speed and the mesh at its static deflection, the load torque balances the drive
(load_tau0 = T_drive r_b2 / r_b1), so the speed stays (nearly) constant. A warm-up of a few mesh
cycles is integrated first and discarded; statistics are differences over the measured window.
"""
from __future__ import annotations

import hashlib
import json
import math
import warnings


from ..parameters import resolve
from ..simulation import Simulator

CASE = "helical_stickslip"


def rpm_to_rad(rpm: float) -> float:
    return rpm * 2.0 * math.pi / 60.0


def overrides_tag(ov: dict) -> str:
    """Short stable hash of parameter overrides (part of point keys)."""
    if not ov:
        return "base"
    return hashlib.sha1(json.dumps(ov, sort_keys=True, default=str).encode()).hexdigest()[:8]


def steady_simulator(case: str, rpm: float, torque: float, overrides: dict | None = None,
                     drive: str = "pi") -> Simulator:
    """Simulator at the start of a steady run at ``rpm`` carrying ``torque`` on the pinion.

    drive 'torque': constant drive torque T, load torque T r_b2/r_b1 -- the friction loss is not
    balanced, so the speed drifts down slowly (about 10 % over 0.15 s at 30 rpm, 1000 N.m).
    drive 'pi' (default): the same constant load, the pinion held at its speed by a speed-PI drive
    (kp = J_eff wc, ki = J_eff wc^2/4 with wc = 2 pi max(10 Hz, min(f_mesh/5, 50 Hz)), far below
    the mesh modes at kHz; integrator started at the load torque), which supplies T plus the
    mean friction loss (the drive torque stays within ~0.1 % of T).
    """
    w = rpm_to_rad(rpm)
    ov = dict(overrides or {})
    ov.update(w_pinion_start=w, T_drive=float(torque))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        p = resolve(case, overrides=dict(ov, drive_mode="torque"))
        sim = Simulator(p)
        g = sim.model.geo
        ov["load_tau0"] = float(torque) * g.r_b2 / g.r_b1
        if drive == "pi":
            J1 = sim.model.J_pinion + sim.model.J_gear * (g.r_b1 / g.r_b2) ** 2
            f_mesh = abs(w) * g.z1 / (2 * math.pi)
            wc = 2 * math.pi * min(max(f_mesh / 5.0, 10.0), 50.0)  # rad/s: 10..50 Hz
            ov.update(drive_mode="speed_pi", w_start=w, w_end=w, t_ramp_start=0.0, t_ramp_end=0.0,
                      kp=J1 * wc, ki=J1 * wc * wc / 4.0, tau_max=1e7, w_base=0.0,
                      drive_sample_time=0.0)  # an ideal speed hold (continuous PI), not a drive model
        else:
            ov.update(drive_mode="torque")
        p = resolve(case, overrides=ov)
        sim = Simulator(p)
        sim.initialize(float(torque))
    return sim


def mesh_period(sim: Simulator, rpm: float) -> float:
    return 2.0 * math.pi / (rpm_to_rad(rpm) * sim.model.geo.z1)


STAT_KEYS = ("stick_events", "stick_time", "stick_ends", "steps")


def stats_diff(a: dict, b: dict) -> dict:
    return {k: float(b[k]) - float(a[k]) for k in STAT_KEYS}
