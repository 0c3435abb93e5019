"""Coupled tribo-dynamic iteration (the scheme of "Analysis of Friction Dynamic Characteristics of
High-Speed and Heavy-Load Helical Gear Transmission"): the gear dynamics with a friction
coefficient mu^(k)(t) per contact give the contacts' load and kinematic histories; the transient
line-contact EHL solver (``ehl.solve_transient``) along every contact's passage through the mesh
turns them into mu^(k+1)(t); repeat until the largest change of mu and of the mesh force between
iterations is below ``tol`` (relative).  docs/study_tribo_dynamics.md has the method and the
results; ``gearmesh study tribo-dynamics`` runs it.

    res = coupled_iteration(resolve("helical_hshl"), CouplingSettings(cycles=10))
    res.iterations          # one dict per iteration: d_mu, d_F, times, ...
    res.dynamics            # the last dynamics run (DynamicsRecord: t, F_mesh, dte, contacts)
    res.ehl                 # the EHL along it (EhlRecord: mu, h_min, h_c, p_max, lam per contact)

Scheme (every choice documented in docs/study_tribo_dynamics.md):

* warm-up: ``warmup_cycles`` mesh cycles with the steady-EHL table law (friction_model 'ehl'),
  started from the static equilibrium; its end state S0 starts every iteration, so all iterations
  integrate the same window [t0, t0 + cycles T_mesh] from the same state;
* iteration 0: the window with mu^(0) from the table law at the dynamic load (``initial =
  "table"``) or mu^(0) = 0 (``"zero"``, the source study's guess);
* iteration k >= 1: the window with the prescribed law (kernel law 5): mu_c(t) interpolated
  linearly in time between the samples t_i of the recorded output -- the same times in every
  iteration, so the kernel uses exactly the values the EHL gave at them.  Samples at which a
  contact is out of mesh hold the nearest in-mesh value of that contact (so that a contact keeps
  its entry/exit value up to the instant it enters/leaves);
* EHL pass: per contact and passage (consecutive in-mesh samples) ``solve_transient`` with w =
  |F_c|/dl, u_e from the body velocities, SR = v_s/u_e, R(s) from the geometry; the first sample of
  a passage (and of the window) is the steady solution;
* convergence after iteration k >= 1: d_mu = max |mu^(k+1) - mu^(k)| / max mu^(k+1) over the loaded
  in-mesh samples of all contacts, d_F = max_t |F^(k) - F^(k-1)| / max_t F^(k) (F the total normal
  mesh force); converged when both are below ``tol``.
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Any, Callable

import numpy as np

from . import ehl
from . import ehl_law
from . import kernel as K
from .friction import LAW_EHL, LAW_NONE, LAW_PRESCRIBED
from .parameters import ParameterError, resolve
from .simulation import Simulator


@dataclass
class CouplingSettings:
    cycles: float = 10.0  # mesh cycles of the iterated window
    warmup_cycles: float = 20.0  # discarded mesh cycles before it (table law)
    samples_per_cycle: int = 50  # output samples per mesh cycle (the EHL time steps)
    tol: float = 1e-3  # convergence: relative change of mu and F_mesh
    max_iterations: int = 12
    initial: str = "table"  # mu^(0): "table" (steady EHL at the dynamic load) or "zero"
    substeps: int = 1  # implicit EHL steps per sample interval
    workers: int = 1  # processes for the EHL pass

    def check(self):
        if not (self.cycles > 0 and self.warmup_cycles >= 0 and int(self.samples_per_cycle) >= 4):
            raise ParameterError(f"coupling settings invalid: cycles = {self.cycles!r} (> 0), warmup_cycles = "
                                 f"{self.warmup_cycles!r} (>= 0), samples_per_cycle = {self.samples_per_cycle!r} "
                                 "(an integer >= 4)")
        if self.initial not in ("table", "zero"):
            raise ParameterError(f"coupling setting 'initial' = {self.initial!r} is invalid: expected 'table' or "
                                 "'zero'")
        if not (0 < self.tol < 1) or int(self.max_iterations) < 1 or int(self.workers) < 1 \
                or int(self.substeps) < 1:
            raise ParameterError("coupling settings invalid: expected 0 < tol < 1 and max_iterations, workers, "
                                 "substeps >= 1")


@dataclass
class DynamicsRecord:
    """One dynamics run over the window (output samples; contacts as columns, SI units)."""
    t: np.ndarray
    out: dict  # every output column of the run (Result.data)
    F: np.ndarray  # contact normal force (n, nc)
    mu: np.ndarray  # the kernel's mu (n, nc)
    s: np.ndarray  # position on the path, NaN out of mesh
    vs: np.ndarray
    ue: np.ndarray
    R: np.ndarray
    w: np.ndarray  # |F| / dl
    sr: np.ndarray
    theta: np.ndarray  # reference pinion angle (n,)
    law: int = LAW_EHL
    wall_time: float = 0.0
    dl: float = 0.0  # slice width [m]

    @property
    def in_mesh(self) -> np.ndarray:
        return np.isfinite(self.s)

    @property
    def F_mesh(self) -> np.ndarray:
        return self.out["F_mesh"]

    def energy_residual(self) -> float:
        """(W_in - W_out - dE - W_friction - W_damping - W_switch - W_excitation) / W_in over the run."""
        o = self.out
        d = {k: o[k][-1] - o[k][0] for k in ("W_in", "W_out", "W_friction", "W_damping", "W_switch",
                                              "W_excitation", "E_kinetic", "E_elastic")}
        res = d["W_in"] - d["W_out"] - d["E_kinetic"] - d["E_elastic"] - d["W_friction"] - d["W_damping"] \
            - d["W_switch"] - d["W_excitation"]
        return float(res / d["W_in"]) if d["W_in"] != 0 else float("nan")


@dataclass
class EhlRecord:
    """Transient EHL along every contact's passages of a dynamics run: (n, nc) arrays, NaN films
    where a contact is out of mesh or unloaded."""
    mu: np.ndarray
    h_min: np.ndarray
    h_c: np.ndarray
    p_max: np.ndarray
    lam: np.ndarray
    asperity_share: np.ndarray
    converged: np.ndarray  # bool, True out of mesh
    passages: int = 0
    steps: int = 0
    wall_time: float = 0.0


@dataclass
class CoupledResult:
    iterations: list
    converged: bool
    dynamics: DynamicsRecord  # the last dynamics run (with mu^(k))
    ehl: EhlRecord  # mu^(k+1) and the films from it
    first: DynamicsRecord  # iteration 0's dynamics (mu^(0))
    settings: CouplingSettings
    params: dict
    mesh_period: float
    t0: float
    wall_time: float = 0.0
    warmup_time: float = 0.0
    history: list = field(default_factory=list, repr=False)  # (DynamicsRecord, EhlRecord) if kept

    def summary(self) -> dict:
        return {"converged": bool(self.converged), "iterations": len(self.iterations),
                "tol": self.settings.tol, "history": self.iterations,
                "energy_residual": self.dynamics.energy_residual(), "wall_time": self.wall_time,
                "mesh_period": self.mesh_period}


# ------------------------------------------------------------------------ contact states


def contact_states(model, res) -> dict:
    """Per contact and output sample of a run with contacts=True: F, mu, s (NaN out of mesh), v_s,
    u_e (from the body velocities and the group vectors E: u1 + u2 = E_c . v), R(s), w = |F|/dl,
    SR = v_s/max(u_e, ve_floor) limited to [-2, 2], and the reference angle theta."""
    C = res.contacts
    F = C[:, :, K.COUT_NAMES.index("F")]
    mu = C[:, :, K.COUT_NAMES.index("mu")]
    s = C[:, :, K.COUT_NAMES.index("s")]
    vs = C[:, :, K.COUT_NAMES.index("v_s")]
    V = np.column_stack([res.data["v_" + d] for d in model.dof_names])
    g = model.ci[:, K.CI_GROUP]
    E = model.gtab[model.ginfo[g, K.GI_OFF]]  # (nc, NVEC, n): constant groups (parallel axes)
    par = model.ip[K.IP_MESH] == K.MESH_PARALLEL
    if not par:
        raise ParameterError("the coupled EHL iteration needs a parallel-axis pair (helical or herringbone)")
    b = model.cs[:, K.CS_B]
    a = np.where(np.isfinite(s), s, 0.0)
    E0 = V @ E[:, K.GV_E0].T
    E1 = V @ E[:, K.GV_E1].T
    E2 = V @ E[:, K.GV_E2].T
    ue = 0.5 * (E0 + a * E1 + b[None, :] * E2)
    geo = model.geo
    rho1 = geo.T1A + a
    rho2 = geo.T1T2 - rho1
    cb = math.cos(geo.beta_b)
    with np.errstate(divide="ignore", invalid="ignore"):
        R = np.where((rho1 > 0) & (rho2 > 0), (rho1 / cb) * (rho2 / cb) / ((rho1 + rho2) / cb), 0.0)
    w = np.abs(F) / model.r("dl")
    ve = np.maximum(np.abs(ue), model.params["ve_floor"])
    sr = np.clip(vs / ve, -2.0, 2.0)
    theta = res.data["q_" + model.dof_names[model.structure.iref]]
    return dict(F=F, mu=mu, s=s, vs=vs, ue=ue, R=R, w=w, sr=sr, theta=theta)


def passages(in_mesh: np.ndarray) -> list[tuple[int, int, int]]:
    """(contact, first sample, end sample) of every run of consecutive in-mesh samples."""
    out = []
    n, nc = in_mesh.shape
    for c in range(nc):
        m = in_mesh[:, c].astype(np.int8)
        d = np.diff(np.concatenate([[0], m, [0]]))
        starts = np.flatnonzero(d == 1)
        ends = np.flatnonzero(d == -1)
        out.extend((c, int(i0), int(i1)) for i0, i1 in zip(starts, ends))
    return out


def fill_out_of_mesh(mu: np.ndarray, in_mesh: np.ndarray) -> np.ndarray:
    """mu with every out-of-mesh sample replaced by the value of that contact's nearest in-mesh
    sample (earlier on a tie); 0 for a contact never in mesh."""
    out = np.array(mu, dtype=float)
    n, nc = out.shape
    idx = np.arange(n)
    for c in range(nc):
        m = in_mesh[:, c]
        good = np.flatnonzero(m)
        if good.size == 0:
            out[:, c] = 0.0
            continue
        j = np.searchsorted(good, idx)  # first in-mesh sample >= i
        lo = good[np.clip(j - 1, 0, good.size - 1)]
        hi = good[np.clip(j, 0, good.size - 1)]
        near = np.where(np.abs(idx - lo) <= np.abs(hi - idx), lo, hi)
        out[~m, c] = out[near[~m], c]
    out[~np.isfinite(out)] = 0.0
    return np.maximum(out, 0.0)


# ------------------------------------------------------------------------ EHL pass


def _ehl_passages(job):
    """Worker: transient EHL along a list of passages.  job = (ep, substeps, items), items of
    (c, i0, t, w, ue, sr, R); returns [(c, i0, fields dict)]."""
    ep, substeps, items = job
    out = []
    for c, i0, t, w, ue, sr, R in items:
        r = ehl.solve_transient(t, w, ue, sr, R, ep, substeps=substeps)
        out.append((c, i0, dict(mu=r.mu, h_min=r.h_min, h_c=r.h_c, p_max=r.p_max, lam=r.lam,
                                asperity_share=r.asperity_share, converged=r.converged)))
    return out


def ehl_pass(t: np.ndarray, st: dict, ep: np.ndarray, *, substeps: int = 1, workers: int = 1,
             progress: Callable | None = None) -> EhlRecord:
    """Transient EHL along every passage of the contact states ``st`` (``contact_states``)."""
    t0 = time.perf_counter()
    in_mesh = np.isfinite(st["s"])
    n, nc = in_mesh.shape
    rec = {k: np.full((n, nc), np.nan) for k in ("mu", "h_min", "h_c", "p_max", "lam", "asperity_share")}
    conv = np.ones((n, nc), dtype=bool)
    items = []
    for c, i0, i1 in passages(in_mesh):
        sl = slice(i0, i1)
        R = st["R"][sl, c]
        items.append((c, i0, t[sl], st["w"][sl, c], np.abs(st["ue"][sl, c]), st["sr"][sl, c], R))
    steps = sum(it[2].size for it in items)
    results = []
    if workers <= 1 or len(items) < 2:
        done = 0
        for it in items:
            results.extend(_ehl_passages((ep, substeps, [it])))
            done += it[2].size
            if progress is not None:
                progress(done, steps)
    else:
        from concurrent.futures import ProcessPoolExecutor
        # balanced chunks by sample count, several per worker
        nchunk = min(len(items), 4 * workers)
        order = sorted(range(len(items)), key=lambda i: -items[i][2].size)
        chunks = [[] for _ in range(nchunk)]
        load = [0] * nchunk
        for i in order:
            j = int(np.argmin(load))
            chunks[j].append(items[i])
            load[j] += items[i][2].size
        done = 0
        with ProcessPoolExecutor(max_workers=workers) as ex:
            for ch, res in zip(chunks, ex.map(_ehl_passages, [(ep, substeps, ch) for ch in chunks])):
                results.extend(res)
                done += sum(it[2].size for it in ch)
                if progress is not None:
                    progress(done, steps)
    for c, i0, f in results:
        m = f["mu"].size
        for k in rec:
            rec[k][i0:i0 + m, c] = f[k]
        conv[i0:i0 + m, c] = f["converged"]
    return EhlRecord(converged=conv, passages=len(items), steps=steps, wall_time=time.perf_counter() - t0, **rec)


# ------------------------------------------------------------------------ dynamics


def nominal_speed(p) -> float:
    """Pinion speed the window is measured at [rad/s] (w_end for the speed PI, else w_pinion_start)."""
    w = p["w_end"] if p["drive_mode"] == "speed_pi" else p["w_pinion_start"]
    if not (abs(w) > 0):
        raise ParameterError("the coupled iteration needs a running pinion: w_pinion_start (or w_end with "
                             f"drive_mode 'speed_pi') = {w!r} rad/s, expected != 0")
    return abs(float(w))


def _record(sim, res, law, wall) -> DynamicsRecord:
    st = contact_states(sim.model, res)
    return DynamicsRecord(t=res.data["t"].copy(), out=res.data, F=st["F"], mu=st["mu"], s=st["s"], vs=st["vs"],
                          ue=st["ue"], R=st["R"], w=st["w"], sr=st["sr"], theta=st["theta"], law=law,
                          wall_time=wall, dl=sim.model.r("dl"))


class CoupledDynamics:
    """The window's dynamics with a chosen friction law, always from the same warm-up state."""

    def __init__(self, params: dict, settings: CouplingSettings):
        p = dict(params)
        p["friction_model"] = "ehl"  # the warm-up and the table initial guess use the table law
        self.params = resolve(overrides=p)
        self.settings = settings
        w = nominal_speed(self.params)  # (before the model and its table are built)
        self.sim = Simulator(self.params)
        m = self.sim.model
        self.fp_table = m.fp.copy()
        self.mesh_period = 2.0 * math.pi / (w * m.geo.z1)
        t0 = time.perf_counter()
        p0 = self.params
        self.sim.initialize(p0["T_drive"] if p0["drive_mode"] == "torque" else 0.0, 0.0)
        t_w = settings.warmup_cycles * self.mesh_period
        if t_w > 0:
            self.sim.run(t_w, dt_output=t_w)
        self.warmup_time = time.perf_counter() - t0
        self.t0 = self.sim.t
        self.state0 = self.sim.get_state()
        self.dt = self.mesh_period / int(settings.samples_per_cycle)
        self.t_end = self.t0 + settings.cycles * self.mesh_period
        self.times = None  # the recorded sample times (the prescribed table's nodes)

    def _set_law(self, law, mu=None):
        m = self.sim.model
        if law == LAW_PRESCRIBED:
            mu = np.asarray(mu, dtype=float)
            if mu.shape != (self.times.size, m.n_contacts):
                raise ParameterError(f"prescribed mu of shape {mu.shape}, expected {(self.times.size, m.n_contacts)}")
            if int(m.fp[ehl_law.FP_PRE]) > 0:
                ehl_law.set_prescribed_values(m.fp, mu)
            else:
                m.fp = ehl_law.attach_prescribed(self.fp_table, self.times, mu)
        m.ip[K.IP_LAW] = law
        m.ip[K.IP_FREEZE] = 1  # every law here may have mu > 0 at v_s = 0: located reversals
        self.sim.M = m.M

    def run(self, law, mu=None) -> DynamicsRecord:
        """The window with the table law (LAW_EHL), no friction (LAW_NONE) or the prescribed mu
        (LAW_PRESCRIBED, values (samples, contacts) at ``self.times``)."""
        self._set_law(law, mu)
        self.sim.set_state(self.state0)
        t0 = time.perf_counter()
        res = self.sim.run(self.t_end, dt_output=self.dt, contacts=True)
        wall = time.perf_counter() - t0
        if self.times is None:
            self.times = res.data["t"].copy()
        elif not np.array_equal(self.times, res.data["t"]):
            raise RuntimeError("the window's sample times changed between iterations")
        return _record(self.sim, res, law, wall)


def _rel_max(a, b, mask=None):
    """max |a - b| / max |a| over mask (all if None)."""
    d = np.abs(a - b)
    ref = np.abs(a)
    if mask is not None:
        d, ref = d[mask], ref[mask]
    if d.size == 0:
        return 0.0
    top = float(np.nanmax(ref))
    return float(np.nanmax(d) / top) if top > 0 else float(np.nanmax(d))


def coupled_iteration(params: dict, settings: CouplingSettings | None = None, *,
                      progress: Callable | None = None, keep_history: bool = False,
                      ehl_progress: Callable | None = None) -> CoupledResult:
    """The coupled tribo-dynamic iteration (module docstring) for a resolved parameter set.

    ``progress(line)`` receives one line per iteration; ``ehl_progress(done, total)`` the EHL
    samples done within a pass.  Returns a :class:`CoupledResult`; ``converged`` is False if
    ``max_iterations`` were reached first (the last iterate is returned)."""
    settings = settings or CouplingSettings()
    settings.check()
    t_start = time.perf_counter()
    dyn = CoupledDynamics(params, settings)
    ep = ehl.ehl_params(dyn.params)
    iters = []
    hist = []
    law0 = LAW_EHL if settings.initial == "table" else LAW_NONE
    rec = dyn.run(law0)
    first = rec
    prev_F = None
    converged = False
    e = None
    for k in range(int(settings.max_iterations)):
        e = ehl_pass(rec.t, dict(s=rec.s, w=rec.w, ue=rec.ue, sr=rec.sr, R=rec.R), ep, substeps=settings.substeps,
                     workers=settings.workers, progress=ehl_progress)
        loaded = rec.in_mesh & (rec.F > 0)
        mu_new = np.where(rec.in_mesh, e.mu, np.nan)
        d_mu = _rel_max(np.where(loaded, mu_new, np.nan), rec.mu, loaded)
        d_F = _rel_max(rec.F_mesh, prev_F) if prev_F is not None else float("nan")
        fm = rec.F_mesh
        w_mu = np.where(loaded, np.abs(rec.F), 0.0)
        info = dict(iteration=k, law={LAW_EHL: "table", LAW_NONE: "zero", LAW_PRESCRIBED: "prescribed"}[rec.law],
                    d_mu=d_mu, d_F=d_F, dynamics_time=rec.wall_time, ehl_time=e.wall_time,
                    ehl_passages=e.passages, ehl_steps=e.steps,
                    ehl_not_converged=int(np.count_nonzero(~e.converged & loaded)),
                    mu_mean_in=float((w_mu * rec.mu).sum() / w_mu.sum()),
                    mu_mean_out=float((w_mu * np.nan_to_num(e.mu)).sum() / w_mu.sum()),
                    F_mesh_mean=float(fm.mean()), F_mesh_range=float(fm.max() - fm.min()),
                    dte_range=float(rec.out["dte"].max() - rec.out["dte"].min()),
                    energy_residual=rec.energy_residual())
        iters.append(info)
        if keep_history:
            hist.append((rec, e))
        if progress is not None:
            progress(f"iteration {k} ({info['law']} mu): dynamics {rec.wall_time:.2f} s, EHL {e.wall_time:.1f} s "
                     f"({e.passages} passages, {e.steps} steps), d_mu = {d_mu:.3g}, d_F = "
                     f"{'-' if prev_F is None else f'{d_F:.3g}'}")
        if prev_F is not None and d_mu < settings.tol and d_F < settings.tol:
            converged = True
            break
        if k == int(settings.max_iterations) - 1:
            break
        prev_F = rec.F_mesh.copy()
        rec = dyn.run(LAW_PRESCRIBED, fill_out_of_mesh(mu_new, rec.in_mesh))
    return CoupledResult(iterations=iters, converged=converged, dynamics=rec, ehl=e, first=first, settings=settings,
                         params=dyn.params, mesh_period=dyn.mesh_period, t0=dyn.t0,
                         wall_time=time.perf_counter() - t_start, warmup_time=dyn.warmup_time, history=hist)


# ------------------------------------------------------------------------ static-load reference


def static_contact_loads(params: dict, t: np.ndarray, theta: np.ndarray) -> np.ndarray:
    """Contact normal forces (samples, contacts) of the static equilibrium at each reference pinion
    angle ``theta[i]`` (time ``t[i]``): every DOF's acceleration relative to the rigid rotation of
    the train zero (``Simulator._static_equilibrium``), without friction, at the drive torque of the
    case -- the load sharing between the tooth pairs and slices that a static analysis gives, with
    the same stiffness and transmission error as the dynamics.  Out-of-mesh contacts hold 0."""
    p = dict(params)
    p["friction_model"] = "none"
    p = resolve(overrides=p)
    sim = Simulator(p)
    m = sim.model
    T = p["T_drive"] if p["drive_mode"] == "torque" else 0.0
    sim.initialize(T, 0.0, t0=float(t[0]))
    y0 = sim.y.copy()
    from .simulation import _unloaded_dofs
    iref = m.structure.iref
    free = _unloaded_dofs(m)
    dofs = [j for j in range(m.n_dof) if j != iref and j not in free]
    ids = [m.iy_phi(j) for j in dofs]
    acc = [m.iy_v(j) for j in dofs]
    ratio = m.ratio[dofs]
    rot = np.array([m.dof_names[j].startswith(("theta", "thx", "thy")) for j in dofs])
    scale = np.where(rot, 1e-7 / m.r("dte_r1"), 1e-7)
    from .simulation import _side
    # the gear-side spins: turning them by -d/(cos(beta_b) r_b2) closes the mesh by d (loads the drive flank)
    close = np.array([m.dof_names[j].startswith("theta_") and _side(m, j) in ("gear", "output") for j in dofs])
    close_step = 1e-6 / (m.r("cb") * m.r("dte_r2")) * (1.0 if T >= 0 else -1.0)

    def resid(u):
        sim.y[ids] = u
        dy, _, _ = sim._evaluate()
        return dy[acc] - ratio * dy[m.iy_v(iref)]

    n = theta.size
    F = np.zeros((n, m.n_contacts))
    u = y0[ids].copy()  # Newton starts from the previous angle's solution (the first from the static start)
    for i in range(n):
        sim.t = float(t[i])
        sim.y[:] = y0
        sim.y[0] = float(theta[i])
        sim._set_modes(1.0)
        act = sim.mi[:, K.MI_ACTIVE] != 0
        sim.mi[act, K.MI_FLANK] = 1 if T >= 0 else -1
        for _ in range(1000):  # a start where the transmission error opens the mesh: close it first
            resid(u)
            if np.any(sim._W[0][:, K.CW_F] != 0.0):
                break
            u = u - close_step * close
        for _ in range(30):  # piecewise-linear contacts: a few iterations once the loaded set is right
            r0 = resid(u)
            J = np.empty((len(ids), len(ids)))
            for k in range(len(ids)):
                du = np.zeros(len(ids)); du[k] = scale[k]
                J[:, k] = (resid(u + du) - r0) / scale[k]
            step = np.linalg.solve(J, -r0)
            u = u + step
            if np.max(np.abs(step) / scale) < 1e-6:
                break
        else:
            raise RuntimeError(f"static contact loads: no equilibrium at theta = {theta[i]!r} rad")
        sim.y[ids] = u
        _, cw, _ = sim._evaluate()
        F[i] = cw[:, K.CW_F]
    return F


@dataclass
class StaticReference:
    """The static-load reference of a dynamics run: the static contact loads and the EHL along
    them with the dynamics' kinematics."""
    F: np.ndarray
    ehl: EhlRecord


def static_reference(res: CoupledResult, *, workers: int = 1) -> StaticReference:
    """Transient EHL along the static contact loads (``static_contact_loads``) at the angles,
    times and kinematics (u_e, SR, R) of the last dynamics run of ``res``."""
    d = res.dynamics
    F = static_contact_loads(res.params, d.t, d.theta)
    st = dict(s=np.where(np.abs(F) > 0, d.s, np.nan), w=np.abs(F) / d.dl, ue=d.ue, sr=d.sr, R=d.R)
    e = ehl_pass(d.t, st, ehl.ehl_params(res.params), substeps=res.settings.substeps, workers=workers)
    return StaticReference(F=F, ehl=e)


# ------------------------------------------------------------------------ findings


def _weighted_mean_t(mu, F, on):
    """Per sample: the load-weighted mean of mu over the loaded contacts (NaN with none loaded)."""
    wgt = np.where(on, np.abs(F), 0.0)
    tot = wgt.sum(axis=1)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(tot > 0, (wgt * np.nan_to_num(mu)).sum(axis=1) / np.where(tot > 0, tot, 1.0), np.nan)


def findings(res: CoupledResult, sref: StaticReference) -> dict:
    """The comparisons of the source study, from a converged coupled iteration and its static-load
    reference (same angles, times and kinematics):

    * mu under dynamic vs static load: the load-weighted mean mu over the contacts per instant
      (``mu_t``; its fluctuation (max - min)/mean over the window), the mean over all loaded contact
      samples (``mu_mean``: every instant of every contact counts the same), the load-weighted mean
      over the window (``mu_eff`` = friction force / normal force, what the friction loss sees) and
      the share of loaded contact samples where mu_dynamic < mu_static;
    * the film: h_min over the loaded contact samples (min, mean, coefficient of variation) and the
      ratio h_min,dynamic / h_min,static per sample (its min and max);
    * the mesh force: static (the sum of the static contact loads) and dynamic (mean, min, max)."""
    d, e, s = res.dynamics, res.ehl, sref.ehl
    on_d = d.in_mesh & (d.F > 0)
    on_s = np.isfinite(s.mu) & (sref.F > 0)
    both = on_d & on_s
    out = {}
    for tag, mu, F, on, h in (("dynamic", e.mu, d.F, on_d, e.h_min), ("static", s.mu, sref.F, on_s, s.h_min)):
        mt = _weighted_mean_t(mu, F, on)
        hm = h[on & np.isfinite(h)]
        out[tag] = dict(mu_mean=float(np.mean(mu[on])), mu_eff=float((np.abs(F) * np.nan_to_num(mu))[on].sum()
                                                                    / np.abs(F)[on].sum()),
                        mu_t_min=float(np.nanmin(mt)), mu_t_max=float(np.nanmax(mt)),
                        mu_t_fluctuation=float((np.nanmax(mt) - np.nanmin(mt)) / np.nanmean(mt)),
                        h_min_min=float(hm.min()), h_min_mean=float(hm.mean()), h_min_cv=float(hm.std() / hm.mean()),
                        F_mesh_mean=float(np.abs(F).sum(axis=1).mean()), F_mesh_min=float(F.sum(axis=1).min()),
                        F_mesh_max=float(F.sum(axis=1).max()))
    ok = both & np.isfinite(e.h_min) & np.isfinite(s.h_min)
    r = e.h_min[ok] / s.h_min[ok]
    out["h_ratio_min"] = float(r.min())
    out["h_ratio_max"] = float(r.max())
    out["share_mu_lower"] = float(np.mean(e.mu[both] < s.mu[both]))
    out["mu_mean_ratio"] = out["dynamic"]["mu_mean"] / out["static"]["mu_mean"]
    out["mu_eff_ratio"] = out["dynamic"]["mu_eff"] / out["static"]["mu_eff"]
    out["h_min_min_ratio"] = out["dynamic"]["h_min_min"] / out["static"]["h_min_min"]
    return out


# ------------------------------------------------------------------------ speed sweep


def dynamic_amplitudes(rec: DynamicsRecord) -> dict:
    """Standard deviation of the DTE and of the mesh force over the window, and the mesh force's
    range (the response measures of the sweep)."""
    F = rec.F_mesh
    return dict(dte_std=float(np.std(rec.out["dte"])), F_std=float(np.std(F)), F_min=float(F.min()),
                F_max=float(F.max()))


def peak(speeds, values) -> dict:
    """Largest value of a sampled response and its speed, refined by the parabola through the
    largest sample and its neighbours (the sample itself at an end of the sweep)."""
    x = np.asarray(speeds, dtype=float)
    y = np.asarray(values, dtype=float)
    i = int(np.argmax(y))
    if 0 < i < x.size - 1:
        A = np.vander(x[i - 1:i + 2], 3)
        a, b, c = np.linalg.solve(A, y[i - 1:i + 2])
        if a < 0:
            xp = -b / (2 * a)
            return dict(speed=float(xp), value=float(c - b * b / (4 * a)), index=i)
    return dict(speed=float(x[i]), value=float(y[i]), index=i)


def speed_sweep(params: dict, speeds, *, modes=("none", "table", "coupled"), settings: CouplingSettings | None = None,
                progress: Callable | None = None) -> dict:
    """Response of the window at each pinion speed with friction ``none`` (mu = 0, the uncoupled
    dynamics), ``table`` (the steady-EHL table law at the dynamic load, the fast path) and
    ``coupled`` (the converged coupled iteration); the same warm-up state per speed for all modes.
    Returns {mode: [dynamic_amplitudes per speed]}, the iterations of the coupled points and the
    peaks of the DTE and mesh-force amplitudes."""
    settings = settings or CouplingSettings()
    out = {m: [] for m in modes}
    iters = []
    for w in speeds:
        p = dict(params, w_pinion_start=float(w))
        if p["drive_mode"] == "speed_pi":
            p.update(w_start=float(w), w_end=float(w))
        t0 = time.perf_counter()
        if "coupled" in modes:
            r = coupled_iteration(p, settings)
            out["coupled"].append(dict(dynamic_amplitudes(r.dynamics), iterations=len(r.iterations),
                                       converged=r.converged))
            iters.append(len(r.iterations))
            dyn = None
        dyn = CoupledDynamics(p, settings) if ("none" in modes or "table" in modes) else None
        for m, law in (("none", LAW_NONE), ("table", LAW_EHL)):
            if m in modes:
                out[m].append(dynamic_amplitudes(dyn.run(law)))
        if progress is not None:
            progress(f"speed {w:g} rad/s: " + ", ".join(f"{m} DTE std {out[m][-1]['dte_std'] * 1e6:.3f} um"
                                                       for m in modes) + f" ({time.perf_counter() - t0:.1f} s)")
    peaks = {m: {k: peak(speeds, [a[k] for a in out[m]]) for k in ("dte_std", "F_std")} for m in modes}
    return dict(speeds=[float(w) for w in speeds], response=out, peaks=peaks, coupled_iterations=iters)
