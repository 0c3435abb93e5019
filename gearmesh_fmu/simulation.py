"""Simulator: the library's time-stepping API (used by the CLI, the studies and the GearMesh FMU).

    sim = Simulator(resolve("helical_stickslip"))
    sim.initialize(tau_drive=1000.0, tau_load=2380.0)   # static equilibrium start
    sim.advance(0.01, tau_drive, tau_load)              # constant input torques over the call
    sim.outputs()                                       # SPEC 12 output names
    res = simulate(params)                              # a whole run with the drive/load laws

The complete state (ODE state, discrete contact modes, stick timers, statistics, output clock) is
one float64 vector: ``get_state()`` / ``set_state()`` restore a run bit-for-bit.  The ODE state
``y`` has the layout of ``kernel.py`` (reference angle, DOF deviations, velocities, extras);
``model.iy_*`` give positions in it.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from . import kernel as K
from . import limits
from .model import Model, build_model, nominal_step
from .parameters import resolve


STATIC_ITERATIONS = 30  # Newton iterations of the static start (piecewise-linear contacts)
STICK_LOG_ROWS = 4096  # ring log of stick transitions kept in the state (see stick_log())


class SimulationError(RuntimeError):
    """The integration failed (non-finite state or input)."""


class RunawayError(SimulationError):
    """The integration stopped: a speed or displacement ran away, or the work per simulated time
    exploded (limits.py); the simulator holds the state at the stop.  From ``Simulator.run`` the
    rows computed up to the stop are in ``.result`` (as for any SimulationError)."""


FMU_OUTPUTS = ("w_pinion", "w_gear", "phi_pinion", "phi_gear", "F_mesh", "F_friction", "mu_mean", "dte",
               "P_loss", "x_pinion", "y_pinion", "z_pinion", "x_gear", "y_gear", "z_gear", "n_contacts",
               "n_stuck", "stick_events", "W_friction", "W_damping", "W_switch", "E_kinetic", "E_elastic")


def dof_unit(name: str, velocity: bool = False) -> str:
    rot = name.startswith(("theta", "thx", "thy"))
    return ("rad/s" if rot else "m/s") if velocity else ("rad" if rot else "m")


@dataclass
class Result:
    """Output rows of a run: ``data[name]`` arrays (SI units, see ``UNITS``)."""
    data: dict[str, np.ndarray]
    params: dict[str, Any]
    stats: dict[str, float]
    contacts: np.ndarray | None = None  # (rows, contacts, K.N_COUT)
    calculated: dict[str, float] = field(default_factory=dict)

    def __getitem__(self, k):
        return self.data[k]

    def pair_forces(self) -> tuple[np.ndarray, np.ndarray]:
        """Single-tooth-pair forces from the contact-level output (``run(contacts=True)``):
        returns (pair numbers, array rows x pairs) with the summed normal force of each tooth pair's
        slices in mesh (0 where the pair is not in mesh).  A herringbone's two halves are summed."""
        if self.contacts is None:
            raise ValueError("pair_forces needs a run with contacts=True")
        F = self.contacts[:, :, K.COUT_NAMES.index("F")]
        pair = self.contacts[:, :, K.COUT_NAMES.index("pair")]
        inmesh = ~np.isnan(self.contacts[:, :, K.COUT_NAMES.index("s")])
        ids = np.unique(pair[inmesh]).astype(int)
        out = np.zeros((F.shape[0], ids.size))
        for j, pid in enumerate(ids):
            out[:, j] = np.where(inmesh & (pair == pid), F, 0.0).sum(axis=1)
        return ids, out

    def to_csv(self, path) -> None:
        names = list(self.data)
        arr = np.column_stack([self.data[n] for n in names])
        header = ",".join(f"{n} [{unit_of(n)}]" for n in names)
        np.savetxt(path, arr, delimiter=",", header=header, comments="", fmt="%.10g")


UNITS = {"t": "s", "phi_pinion": "rad", "phi_gear": "rad", "w_pinion": "rad/s", "w_gear": "rad/s",
         "x_pinion": "m", "y_pinion": "m", "z_pinion": "m", "x_gear": "m", "y_gear": "m", "z_gear": "m",
         "dte": "m", "F_mesh": "N", "F_friction": "N", "M_friction_pinion": "N.m", "M_friction_gear": "N.m",
         "mu_mean": "1", "lambda_mean": "1", "P_loss": "W", "tau_drive": "N.m", "tau_load": "N.m",
         "W_in": "J", "W_out": "J", "W_friction": "J", "W_damping": "J", "W_switch": "J",
         "W_excitation": "J", "E_kinetic": "J", "E_elastic": "J", "F_axial_net": "N", "F_mesh_x": "N",
         "F_mesh_y": "N", "F_mesh_z": "N"}


def unit_of(name: str) -> str:
    """SI unit of an output column (per-DOF columns q_<dof> / v_<dof> by the DOF's kind)."""
    if name in UNITS:
        return UNITS[name]
    if name.startswith("q_"):
        return dof_unit(name[2:])
    if name.startswith("v_"):
        return dof_unit(name[2:], velocity=True)
    return "1"


def _write_rows(fh, arr: np.ndarray) -> None:
    """CSV rows of arr with %.9g (what np.savetxt(fmt="%.9g", delimiter=",") writes, in one
    formatting call for the block: 25 % less time for the 20 kHz detail log)."""
    n, m = arr.shape
    if n:
        fh.write((",".join(("%.9g",) * m) + "\n") * n % tuple(arr.ravel().tolist()))


class Simulator:
    def __init__(self, params: dict[str, Any] | None = None, model: Model | None = None):
        if model is None:
            params = resolve(overrides=params) if params is not None else resolve()
            model = build_model(params)
        self.model = model
        self.p = model.params
        limits.check_model(model)
        self.h = nominal_step(model)
        # state events are located to 1e-4 of the nominal step
        model.rp[K.RP_NAMES.index("t_tol")] = 1e-4 * self.h
        limits.check_step(model, self.h)
        limits.set_runaway_limits(model)
        model.rp[K.RP_LOAD_HK] = limits.load_step_constant(model)
        self._inputs = False  # torques from the model's laws (library) or inputs (FMU)
        self._before = (0.0, 0.0, 0.0)  # t, steps, slice events at the start of the last advance call
        nc = model.n_contacts
        self.M = model.M
        self._out_names = model.out_names
        self.n_out = len(self._out_names)
        self.y = np.zeros(model.ny)
        self.mi = np.zeros((nc, 3), dtype=np.int64)
        self.mf = np.zeros((nc, K.N_MF))
        self.st = np.zeros(K.N_ST + K.N_LOGCOL * STICK_LOG_ROWS)
        self.ext = np.zeros(2)
        self.t = 0.0
        self._row = np.zeros((1, self.n_out))
        self._crow = np.zeros((1, nc, K.N_COUT))
        # advance's empty row buffers, made once: the compiled code recognises the arrays of its
        # last call by identity (4.6 us instead of ~15 us to check 29 arguments; a fresh slice per
        # call is a new array)
        self._no_rows = (self._row[:0], self._crow[:0])
        wdr = model.wdr.tolist()  # drive_motion: the drive DOF if a single one has weight 1
        self._drive_dof = wdr.index(1.0) if wdr.count(1.0) == 1 and wdr.count(0.0) == len(wdr) - 1 else None
        self._detail = None
        self._detail_t0 = None  # the detail file's first row time (its grid t0 + k dt)
        self._ev = None  # (dy, work arrays) of _evaluate, made on first use
        self._bound = None  # (the array objects..., the compiled advance resolved for them), see _call

    # ----------------------------------------------------------------- set-up
    def _call(self, t_stop, out, cout, t_out_next, dt_out, want_contacts):
        self._before = (self.t, self.st[K.ST_NSTEPS] + self.st[K.ST_NRETRY], self.st[K.ST_NKIN])
        # the compiled advance resolved once per set of array objects (K.advance.resolve): an FMU
        # calls this every communication step with the same arrays, where checking all 29
        # arguments again would cost 3.5 us; scalars are made Python floats/bools here, arrays
        # are recognised by identity (a replaced array -- a new ext, M or row buffer -- resolves
        # again)
        y, M, st, ext = self.y, self.M, self.st, self.ext
        b = self._bound
        if (b is None or b[0] is not y or b[1] is not M or b[2] is not self.mi or b[3] is not self.mf
                or b[4] is not st or b[5] is not ext or b[6] is not out or b[7] is not cout):
            fn = K.advance.resolve(float(self.t), float(t_stop), float(self.h), y, *M, self.mi, self.mf, st,
                                   ext, out, cout, float(t_out_next), float(dt_out), bool(want_contacts))
            self._bound = b = (y, M, self.mi, self.mf, st, ext, out, cout, fn)
        return b[8](float(self.t), float(t_stop), float(self.h), y, *M, self.mi, self.mf, st, ext, out, cout,
                    float(t_out_next), float(dt_out), bool(want_contacts))

    def _evaluate(self):
        """Evaluate the right-hand side at the current state and mode; returns (dy, cw, aux) (copies)."""
        dy, W = self._evaluate_in_place()
        return dy.copy(), W[0].copy(), W[1].copy()

    def _evaluate_in_place(self):
        """The evaluation of _evaluate into the simulator's own arrays (dy, work arrays), kept for the
        next call: the compiled functions check arrays they have just seen in a fraction of the
        time (~15 us per call for new ones)."""
        if self._ev is None:
            self._ev = (np.zeros(self.model.ny), self.model.W())
        dy, W = self._ev
        K.evaluate(self.t, self.y, dy, *self.M, self.mi, self.mf, self.ext, *W)
        K.output_aggregates(self.y, *self.M, *W)
        self._W = W
        return dy, W

    def _set_modes(self, direction: float):
        """Kinematic mode at the current angle (a hair ahead in the direction of motion), flanks from
        the deflection, sliding directions from the sliding speeds."""
        m = self.model
        th = self.y[0] + 1e-9 * direction / m.r("r_b1") * m.r("p_bt")
        dy = np.zeros(m.ny)
        self.mi[:] = 0
        self.mi[:, K.MI_FLANK] = 1
        K.apply_kinematic_mode(self.t, self.y, th, *self.M, self.mi, self.mf, self.ext, *m.W(), dy, self.st, False)

    def initialize(self, tau_drive: float = 0.0, tau_load: float = 0.0, t0: float = 0.0) -> None:
        """State at t0: speeds from w_pinion_start, static-equilibrium deflection if start_static."""
        self._check_inputs(tau_drive, tau_load)
        p, m = self.p, self.model
        self.t = t0
        self.y[:] = 0.0
        self.st[:] = 0.0
        self.mf[:] = 0.0
        w0 = p["w_pinion_start"]
        self.y[m.iy_v(0):m.iy_v(0) + m.n_dof] = w0 * m.ratio  # the rigid rotation at the start speed
        self.ext[:] = (tau_drive, tau_load)
        if m.ip[K.IP_DRIVE] == 1 and p["ki"] > 0:
            from .drives import load_torque
            wl = float(m.wld @ (w0 * m.ratio))
            Tl = load_torque(t0, wl, p["load_tau0"], p["load_c1"], p["load_c2"], p["load_ramp_time"])
            # PI integral holding the load torque, referred to the drive: T_d (w_d . r) = T_l (w_l . r)
            self.y[m.iy_extra(K.X_INT)] = Tl * float(m.wld @ m.ratio) / float(m.wdr @ m.ratio) / p["ki"]
        if m.ip[K.IP_DRIVE] == 1 and m.rp[K.RP_TS] > 0:
            # the sampled speed controller takes its first sample now (samples at t0 + k Ts)
            self.y[m.iy_extra(K.X_TS0)] = t0
            self.y[m.iy_extra(K.X_KS)] = 0.0
            K.drive_sample(t0, self.y, m.ip, m.rp, self.M[K.MODEL_ARRAYS.index("dofv")])
        self._set_modes(1.0 if w0 >= 0 else -1.0)
        if p["start_static"]:
            self._static_equilibrium()
            self._set_modes(1.0 if w0 >= 0 else -1.0)
        K.initial_stick(self.t, self.y, *self.M, self.mi, self.mf, self.ext, *m.W(), np.zeros(m.ny), self.st)
        dy, _, _ = self._evaluate()
        self.st[K.ST_ALPHA] = dy[m.iy_v(m.structure.iref)]
        self.st[K.ST_WSWITCH] = 0.0
        self.st[K.ST_NKIN] = 0.0
        limits.check_initial_state(self, self._torque_names())

    def _torque_names(self) -> tuple[str, str]:
        """How the drive and load torques are given (for messages)."""
        if self._inputs:
            return "input 'tau_drive'", "input 'tau_load'"
        drive = {0: "parameter 'T_drive'", 1: "the speed-PI drive torque (kp, ki, tau_max)",
                 2: "parameter 'T_drive_start'"}.get(int(self.model.ip[K.IP_DRIVE]), "the drive torque")
        return drive, "the load torque of load_tau0, load_c1, load_c2"

    def _check_status(self, status: int, rows: int = 0) -> None:
        """Raise for a failed kernel call: 2 non-finite state, 3 runaway (limits.py)."""
        if status == 2:
            raise SimulationError(f"non-finite state at t = {self.t:.9g} s (step {self.h:.3g} s)")
        if status == 3:
            t0, steps0, kin0 = self._before
            raise RunawayError(limits.describe_runaway(
                self, self.st[K.ST_NSTEPS] + self.st[K.ST_NRETRY] - steps0, self.st[K.ST_NKIN] - kin0, rows,
                self.t - t0))

    def _static_equilibrium(self):
        """Quasi-static deflection: every acceleration relative to the rigid rotation of the train
        zero, a_j - ratio_j a_ref = 0 for all DOFs but the reference (Newton, FD Jacobian)."""
        m = self.model
        n = m.n_dof
        iref = m.structure.iref
        dofs = [j for j in range(n) if j != iref]
        if m.ip[K.IP_LAW] == 0:
            # without friction only the normal mesh force loads the structure: DOFs it cannot reach
            # (the x motions of parallel axes) stay exactly 0 (not a round-off solution)
            free = _unloaded_dofs(m)
            dofs = [j for j in dofs if j not in free]
        ids = [m.iy_phi(j) for j in dofs]
        acc = [m.iy_v(j) for j in dofs]
        ratio = m.ratio[dofs]
        rot = np.array([m.dof_names[j].startswith(("theta", "thx", "thy")) for j in dofs])

        def resid(u):
            self.y[ids] = u
            dy, _, _ = self._evaluate()
            return dy[acc] - ratio * dy[m.iy_v(iref)]

        def _mesh_loaded(u):
            self.y[ids] = u
            _, cw, _ = self._evaluate()
            return bool(np.any(cw[:, K.CW_F] != 0.0))

        # solve with every contact in mesh on the flank the drive torque loads (the modes are set
        # again from the solved deflection afterwards); with backlash the contacts would otherwise
        # start in free flight at delta = 0 and carry no stiffness
        T = self.ext[0] if m.ip[K.IP_DRIVE] == 0 else 1.0
        act = self.mi[:, K.MI_ACTIVE] != 0
        self.mi[act, K.MI_FLANK] = 1 if T >= 0 else -1
        u = np.zeros(len(ids))
        cb = m.r("cb")
        if T < 0:  # start just inside the back-flank contact (the clipped force has no slope at 0):
            # the gear-side spins turned ahead so that the deflection is -(2B + 1e-9)
            gear_side = np.array([m.dof_names[j].startswith("theta_") and _side(m, j) in ("gear", "output")
                                  for j in dofs])
            u[gear_side] = (m.params["backlash"] + 1e-9) / (cb * m.r("dte_r2"))
        # finite-difference steps: 1e-6 m, or the rotation moving the base circle by 1e-6 m, in
        # the sense that loads the flank (a step into the backlash would see no stiffness)
        h0 = m.gtab[0, K.GV_H0, dofs]
        scale = np.where(rot, 1e-6 / m.r("dte_r1"), 1e-6) * np.where(h0 < 0, -1.0, 1.0) * (1.0 if T >= 0 else -1.0)
        u0 = u.copy()
        u, step = self._newton(resid, _mesh_loaded, u0, scale, len(ids), T)
        if T != 0.0 and not _mesh_loaded(u):
            # the plain Newton ended with the mesh unloaded (measured: helical_hshl with input and
            # output shafts: at the undeflected start the sine TE's rate times the mesh damping
            # (27 N per slice) outweighs the probe's k x 1e-6 m (36 N), so the first Jacobian has a
            # quarter of the mesh stiffness, the step overshoots into separation and the next
            # Jacobian is singular): again with probes 30x larger while the mesh carries nothing
            u, step = self._newton(resid, _mesh_loaded, u0, scale, len(ids), T, unloaded_probe=30.0)
        if step is None:
            from .log import warn_once
            warn_once(f"the static start did not converge in {STATIC_ITERATIONS} Newton iterations: the run "
                      f"starts from the last iterate")
        self.y[ids] = u

    @staticmethod
    def _newton(resid, loaded, u, scale, n, T, unloaded_probe=1.0):
        """Newton with a finite-difference Jacobian (probes ``scale``; ``unloaded_probe`` times
        larger at an iterate where the mesh carries nothing, ``loaded``) from u; returns (u, last
        step) or (u, None) if not converged in STATIC_ITERATIONS."""
        for _ in range(STATIC_ITERATIONS):
            r0 = resid(u)
            sc = scale if unloaded_probe == 1.0 or loaded(u) else scale * unloaded_probe
            J = np.empty((n, n))
            for i in range(n):
                du = np.zeros(n); du[i] = sc[i]
                J[:, i] = (resid(u + du) - r0) / sc[i]
            if not (np.all(np.isfinite(J)) and np.all(np.isfinite(r0))):
                return u, None  # diverged (the caller retries from the start if the mesh is unloaded)
            step = np.linalg.lstsq(J, -r0, rcond=None)[0]
            u = u + step
            if np.max(np.abs(step) / np.abs(scale)) < 1e-8:
                return u, step
        return u, None

    def _check_inputs(self, tau_drive, tau_load):
        for name, v in (("tau_drive", tau_drive), ("tau_load", tau_load)):
            if not math.isfinite(v):
                raise SimulationError(f"input {name!r} = {v!r} is invalid: expected a finite torque [N.m]")

    # ----------------------------------------------------------------- stepping
    def advance(self, t_stop: float, tau_drive: float | None = None, tau_load: float | None = None,
                end_row: bool = False) -> np.ndarray | None:
        """Integrate to t_stop with the input torques held constant (FMU use).  If the model's drive
        or load law is active (library runs) the given torques are ignored for that side.

        With ``end_row`` the output row at t_stop is returned (``model.out_names``; convert with
        :meth:`row_outputs`): the row :meth:`run` writes at that time, from the step's own
        evaluation and with the slices in mesh at t_stop -- with the detail file open, its row at
        t_stop (None when t_stop is not on the file's time grid).  The array is overwritten by the
        next call.  The state is the same with and without it."""
        if tau_drive is not None:
            self._check_inputs(tau_drive, 0.0 if tau_load is None else tau_load)
            self.ext[0] = tau_drive
        if tau_load is not None:
            self.ext[1] = tau_load
        if self._detail is not None:
            row = self._advance_detail(t_stop)
            return row if end_row else None
        if end_row:  # one row, due at t_stop (no step lands elsewhere for it: every call ends there)
            t, n, _, status = self._call(t_stop, self._row, self._crow, t_stop, math.inf, False)
        else:
            t, n, _, status = self._call(t_stop, *self._no_rows, math.inf, 0.0, False)
        self.t = t
        self._check_status(status)
        return self._row[0] if end_row and n == 1 else None

    def row_outputs(self, row) -> dict[str, float]:
        """An output row (of :meth:`advance` or :meth:`run`) as :meth:`outputs` gives it: every
        model output by name, the counts as int, and the drive DOFs' angle and speed at the
        current state (``phi_input``, ``w_input``)."""
        d = dict(zip(self._out_names, row.tolist() if isinstance(row, np.ndarray) else row))
        # the speed of the drive DOFs (the input inertia -- a motor rotor -- if there is one, else
        # the pinion): what a speed controller driving this model measures, and its angle
        d["phi_input"], d["w_input"] = self.drive_motion()
        d["n_contacts"] = int(d["n_contacts"])
        d["n_stuck"] = int(d["n_stuck"])
        d["stick_events"] = int(d["stick_events"])
        return d

    def drive_motion(self) -> tuple[float, float]:
        """Angle and speed of the drive DOFs (the weighted DOFs the drive torque acts on)."""
        j = self._drive_dof
        if j is not None:  # one DOF with weight 1 (the weighted sum below, without numpy's overhead)
            m = self.model
            return float(m.ratio[j] * self.y[0] + self.y[m.iy_phi(0) + j]), float(self.y[m.iy_v(0) + j])
        return self._weighted_motion(self.model.wdr)

    def load_motion(self) -> tuple[float, float]:
        """Angle and speed of the load DOFs, in their forward sense."""
        return self._weighted_motion(self.model.wld)

    def _weighted_motion(self, w) -> tuple[float, float]:
        m = self.model
        u = m.ratio * self.y[0] + self.y[m.iy_phi(0):m.iy_phi(0) + m.n_dof]
        v = self.y[m.iy_v(0):m.iy_v(0) + m.n_dof]
        return float(w @ u), float(w @ v)

    def set_rigid_speed(self, w_pinion: float) -> None:
        """Change the speed of the whole train by a rigid rotation so that the reference pinion
        turns at w_pinion; deflections and their rates are kept."""
        m = self.model
        i0 = m.iy_v(0)
        dw = w_pinion - self.y[m.iy_v(m.structure.iref)]
        self.y[i0:i0 + m.n_dof] += dw * m.ratio

    def use_input_torques(self):
        """FMU mode: the drive and load torques are inputs (ext), not the model's laws."""
        self.model.ip[K.IP_DRIVE] = 0
        self.model.ip[K.IP_LOAD] = 0
        self._inputs = True

    def outputs(self) -> dict[str, float]:
        """Every output at the current state, by name: the row :meth:`run` writes at this time
        (the kernel's output row, with the slices in mesh at the current angle), see
        :meth:`row_outputs`."""
        K.advance(self.t, self.t, self.h, self.y, *self.M, self.mi, self.mf, self.st, self.ext, self._row, self._crow,
                  self.t, math.inf, False)  # (to t itself: only the row, the state untouched)
        return self.row_outputs(self._row[0])

    def stick_log(self) -> dict[str, np.ndarray]:
        """The most recent stick transitions (up to STICK_LOG_ROWS): arrays t, contact, kind
        (1 onset, 2 release, 3 onset refused at once, 4 left the mesh or unloaded while stuck),
        ratio |f| / (mu_s |F|) and s, in time order."""
        n = int(self.st[K.ST_NLOG])
        cap = STICK_LOG_ROWS
        rows = self.st[K.N_ST:].reshape(cap, K.N_LOGCOL)
        if n > cap:
            rows = np.concatenate([rows[n % cap:], rows[:n % cap]])
        else:
            rows = rows[:n]
        return {"t": rows[:, 0].copy(), "contact": rows[:, 1].astype(int), "kind": rows[:, 2].astype(int),
                "ratio": rows[:, 3].copy(), "s": rows[:, 4].copy()}

    def calculated(self) -> dict[str, float]:
        g = self.model.geo
        return {"eps_alpha": g.eps_alpha, "eps_beta": g.eps_beta, "center_distance": g.center_distance,
                "k_mesh_mean": self.model.k_mean, "step": self.h}

    # ----------------------------------------------------------------- state
    def get_state(self) -> np.ndarray:
        return np.concatenate([[self.t], self.y, self.mi.ravel().astype(float), self.mf.ravel(), self.st,
                               self.ext])

    def set_state(self, s) -> None:
        s = np.asarray(s, dtype=float)
        nc = self.model.n_contacts
        nst = self.st.size
        ny = self.model.ny
        n_expected = 1 + ny + 3 * nc + K.N_MF * nc + nst + 2
        if s.shape != (n_expected,):
            raise ValueError(f"state vector has {s.size} values, expected {n_expected}")
        i = 0
        self.t = float(s[0]); i = 1
        self.y[:] = s[i:i + ny]; i += ny
        self.mi[:] = s[i:i + 3 * nc].reshape(nc, 3).astype(np.int64); i += 3 * nc
        self.mf[:] = s[i:i + K.N_MF * nc].reshape(nc, K.N_MF); i += K.N_MF * nc
        self.st[:] = s[i:i + nst]; i += nst
        self.ext[:] = s[i:i + 2]

    # ----------------------------------------------------------------- detail file
    def open_detail(self, path, dt: float, contacts: bool = True) -> None:
        """Write every output and (``contacts``) contact-level quantity at interval dt to a CSV
        while advancing."""
        nc = self.model.n_contacts if contacts else 0
        self._detail_contacts = bool(contacts)
        fh = open(path, "w")
        cols = list(self.model.out_names) + [f"{n}_{c}" for c in range(nc) for n in K.COUT_NAMES]
        fh.write(",".join(cols) + "\n")
        self._detail = (fh, float(dt), self.t)
        self._detail_t0 = self.t
        self._detail_buf = (np.zeros((256, self.n_out)), np.zeros((256, self.model.n_contacts, K.N_COUT)))

    def close_detail(self) -> None:
        if self._detail is not None:
            self._detail[0].close()
            self._detail = None

    def _advance_detail(self, t_stop):
        """Advance writing the detail file's rows; returns the row at t_stop if one was written
        there (a view of the buffer), else None."""
        fh, dt, t_next = self._detail
        want = getattr(self, "_detail_contacts", True)
        out, cout = self._detail_buf  # made once (fresh arrays per call cost the argument check)
        last = None
        while True:
            t, n, t_next, status = self._call(t_stop, out, cout, t_next, dt, want)
            self.t = t
            if n:
                arr = np.concatenate([out[:n], cout[:n].reshape(n, -1)], axis=1) if want else out[:n]
                _write_rows(fh, arr)
                last = out[n - 1]
            self._check_status(status, n)
            if status == 0:
                break
        # the next row time back on the file's grid t0 + k dt: summed over a run, dt's rounding
        # drifts by 1e-13 s in 20 000 rows, enough to make a row due at a communication point an
        # interpolated one just before the step's end instead of the step's own
        t0 = self._detail_t0
        t_next = t0 + round((t_next - t0) / dt) * dt
        self._detail = (fh, dt, t_next)
        if last is not None and abs(last[0] - t_stop) <= 1e-13 * max(1.0, abs(t_stop)):
            return last
        return None

    # ----------------------------------------------------------------- whole runs
    def run(self, t_end: float | None = None, dt_output: float | None = None, contacts: bool = False,
            progress: bool = False, sink=None) -> Result:
        """Integrate from the current state to t_end with the model's drive/load laws, sampling
        every dt_output.

        ``sink``: optional callable ``sink(rows, contact_rows)`` that receives the output rows chunk
        by chunk (``rows``: n x len(model.out_names); ``contact_rows``: n x contacts x
        kernel.N_COUT with ``contacts``, else None) instead of collecting them, so that memory does
        not grow with the run's length; the returned Result then holds no rows.  An exception
        raised by the sink (e.g. KeyboardInterrupt) stops the run after that chunk."""
        p = self.p
        if not self._inputs:
            limits.check_law_torques(self.model)
        t_end = p["t_end"] if t_end is None else t_end
        dt = p["dt_output"] if dt_output is None else dt_output
        n_rows = int(math.floor((t_end - self.t) / dt + 1e-9)) + 1
        nc = self.model.n_contacts
        per_row = self.n_out + (nc * K.N_COUT if contacts else 0)
        if sink is None:
            from .output import check_memory
            check_memory(n_rows, per_row, t_end, dt)
            n_buf = n_rows
            chunk = max(1, n_rows // 100)
        else:  # a fixed buffer of at most ~32 MB, reused for every chunk
            chunk = max(1, min(n_rows // 100, 4_000_000 // per_row))
            n_buf = chunk
        out = np.zeros((n_buf, self.n_out))
        cout = np.zeros((n_buf if contacts else 1, nc, K.N_COUT))
        bar = None
        if progress:
            from tqdm import tqdm
            bar = tqdm(total=n_rows, unit="row", desc="simulate")
        t_next = self.t
        written = 0
        try:
            while written < n_rows:
                n_take = min(chunk, n_rows - written)
                i0 = written if sink is None else 0
                t, n, t_next, status = self._call(t_end, out[i0:i0 + n_take],
                                                  cout[i0:i0 + n_take] if contacts else cout[:0],
                                                  t_next, dt, contacts)
                self.t = t
                written += n
                if bar:
                    bar.update(n)
                if sink is not None:
                    sink(out[:n], cout[:n] if contacts else None)
                self._check_status(status, n)
                if status == 0:
                    break
            if self.t < t_end:  # t_end off the output grid: integrate the rest without rows
                t, _, _, status = self._call(t_end, out[:0], cout[:0], math.inf, 0.0, False)
                self.t = t
                self._check_status(status)
        except SimulationError as e:  # a stopped run keeps what it computed: e.result
            e.result = self._result(out, cout, written if sink is None else 0, contacts)
            raise
        finally:
            if bar:
                bar.close()
        return self._result(out, cout, written if sink is None else 0, contacts)

    def _result(self, out, cout, kept, contacts) -> Result:
        data = {name: out[:kept, i].copy() for i, name in enumerate(self.model.out_names)}
        return Result(data=data, params=dict(self.p), stats=self.stats(),
                      contacts=cout[:kept].copy() if contacts else None, calculated=self.calculated())

    def stats(self) -> dict[str, float]:
        """Run statistics accumulated in the state (stick events, steps, located events, ...)."""
        stats = dict(zip(("stick_events", "stick_time", "stick_ends", "W_switch", "steps", "state_events",
                          "kinematic_events", "retries"), self.st[:8].tolist()))
        stats = {k: float(v) for k, v in stats.items()}
        stats.update(located_flank=self.st[K.ST_EV_FLANK], located_reversal=self.st[K.ST_EV_REV],
                     located_release=self.st[K.ST_EV_REL])
        stats["step"] = self.h
        return stats


def _unloaded_dofs(model) -> set[int]:
    """DOFs that no mesh normal vector touches and that are coupled (K, C) only to such DOFs."""
    H = model.gtab[:, K.GV_H0:K.GV_H2 + 1]
    free = {j for j in range(model.n_dof) if not np.any(H[:, :, j])}
    changed = True
    while changed:
        changed = False
        for (i, j) in model.sij:
            if (i in free) != (j in free):
                free.discard(int(i)); free.discard(int(j))
                changed = True
    return free


def _side(model, j: int) -> str:
    name = model.dof_names[j]
    return next(b.side for b in model.structure.bodies if name.endswith("_" + b.name))


def simulate(params: dict[str, Any] | None = None, contacts: bool = False, progress: bool = False,
             **kw) -> Result:
    """A whole library run: resolve parameters, start (static equilibrium), integrate to t_end."""
    sim = Simulator(params, **kw)
    p = sim.p
    sim.initialize(p["T_drive"] if p["drive_mode"] == "torque" else 0.0, 0.0)
    return sim.run(contacts=contacts, progress=progress)
