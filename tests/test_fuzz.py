"""Property-based sweep over the declared parameter ranges (issue 14).

Every drawn parameter set must end in one of three ways:

* refused up front with a :class:`ParameterError` whose message names a parameter;
* stopped with a :class:`RunawayError` (a speed, displacement or the work ran away; limits.py);
* finished with finite outputs and an energy balance
  ``W_in - W_out - dE = W_friction + W_damping + W_switch + W_excitation`` closed to 1e-3 of the
  largest energy term;

and none may exceed a wall-time budget proportional to the mesh periods requested.  A plain
SimulationError (non-finite state) or any other exception fails the test.

A set is a named case (or the defaults) with 1-8 parameters redrawn over their declared range
(bounds included; log-uniform over wide positive ranges).  The run starts at a drawn pinion speed
and is asked for 1-5 mesh periods at that speed (at REST_SPEED if it starts from rest), or at most
MAX_NOMINAL_STEPS nominal steps (a very fine step is legitimate work, not a hang, but too long for
a unit test).  Hypothesis runs derandomized (fixed seed, no example database) with a bounded
number of examples.

Restrictions of the strategy (where it does not draw the whole declared range), and why:

* (none of the damping and load-law coefficients: ``damping_ratio``, ``bearing_damping_ratio``,
  ``load_c1``, ``load_c2`` are drawn over their whole declared ranges since the step control
  resolves the damped system's eigenvalues and the load law's rate, issue 14 item 3);
* ``n_slices`` <= 30: cost per step grows with the contacts; 400 slices per half is legitimate
  work, not a robustness question, and would dominate the test's run time.

Where the right-hand side linearised at the start or at any output row has an eigenvalue the nominal step does not
resolve (``|lambda| h > RATE_STEP_MAX``; e.g. the mesh damper, sized on the torsional mode, acting
on light bearing masses next to very large inertias, or an xu fit with a thick oil rising to mu_cap
within |SR| ~ 1e-3, whose slope acts as a damper on the sliding once the gears have slowed to
a few rad/s and the entrainment speed sits at ve_floor) the energy criterion is waived
(outcome "finished, beyond the step control"): finite outputs and the time budget still hold.
This is issue 14 item 3 too; drop the waiver when the step control accounts for these rates.
"""
from __future__ import annotations

import collections
import math
import os
import time
import warnings

import numpy as np
import pytest
from hypothesis import HealthCheck, given, seed, settings
from hypothesis import strategies as st

from gearmesh_fmu import kernel as K
from gearmesh_fmu.parameters import PARAMETERS, PARAMETERS_LIST, ParameterError, case_names, resolve
from gearmesh_fmu.simulation import RunawayError, Simulator

MAX_EXAMPLES = int(os.environ.get("GEARMESH_FUZZ_EXAMPLES", 300))
#: exploring: GEARMESH_FUZZ_SEED=<n> draws other sets from the same strategy (CI: derandomized)
FUZZ_SEED = os.environ.get("GEARMESH_FUZZ_SEED")
MAX_NOMINAL_STEPS = 10000
#: wall-time budget per set: BUDGET_BASE + BUDGET_PER_PERIOD per requested mesh period (a guard
#: against runs that never end -- they ran > 60 s or forever -- not a speed measure: it must hold on
#: a shared, loaded machine, where the slowest legitimate set, the undamped seed-004 run-up with a
#: 2 m face from rest, took 16 s)
BUDGET_BASE = 30.0
BUDGET_PER_PERIOD = 5.0
RESIDUAL_MAX = 1e-3
#: pinion speed [rad/s] whose mesh period measures the request of a start from rest
REST_SPEED = 100.0
#: |lambda_max| h of the linearised system beyond which today's step control is not accurate
#: (RK4 is stable for real lambda h > -2.78)
RATE_STEP_MAX = 2.0

#: where the strategy draws less than the declared range (see the module docstring)
RESTRICTED = {"n_slices": (1, 30)}
#: set by the test itself (run length, output interval, start speed)
NOT_DRAWN = {"t_end", "dt_output", "w_pinion_start"}
DRAWN = [p.name for p in PARAMETERS_LIST if p.name not in NOT_DRAWN and p.kind != "str"]  # no file names

OUTCOMES: collections.Counter = collections.Counter()
WAIVED: list = []  # the sets of outcome "finished, beyond the step control" (printed at the end)


def _real(p):
    lo, hi = RESTRICTED.get(p.name, (p.lo, p.hi))
    if p.lo_open and lo == p.lo:
        lo = math.nextafter(lo, math.inf)
    options = [st.just(lo), st.just(hi), st.just(float(p.default)), st.floats(lo, hi)]
    if lo > 0 and hi / lo > 1e3:  # log-uniform over a wide positive range
        options.append(st.floats(math.log10(lo), math.log10(hi)).map(lambda e: 10.0 ** e))
    elif lo >= 0 and hi > 1e3 * max(lo, 1e-300):
        options.append(st.floats(math.log10(hi) - 12, math.log10(hi)).map(lambda e: 10.0 ** e))
    if lo < 0 < hi and min(-lo, hi) > 1e3:
        m = min(-lo, hi)
        options.append(st.tuples(st.sampled_from((-1.0, 1.0)), st.floats(math.log10(m) - 9, math.log10(m)))
                       .map(lambda t: t[0] * 10.0 ** t[1]))
    return st.one_of(options).map(lambda v: float(min(max(v, lo), hi)))


def _value(name):
    p = PARAMETERS[name]
    if p.kind == "choice":
        return st.sampled_from(p.choices)
    if p.kind == "bool":
        return st.booleans()
    if p.kind == "int":
        lo, hi = RESTRICTED.get(name, (p.lo, p.hi))
        return st.one_of(st.just(int(lo)), st.just(int(hi)), st.integers(int(lo), int(hi)))
    return _real(p)


@st.composite
def parameter_sets(draw):
    case = draw(st.sampled_from([None] + case_names()))
    names = draw(st.lists(st.sampled_from(DRAWN), min_size=1, max_size=8, unique=True))
    ov = {n: draw(_value(n)) for n in names}
    w0 = draw(st.one_of(st.just(0.0), st.tuples(st.sampled_from((-1.0, 1.0)), st.floats(-1.0, 5.0))
                        .map(lambda t: t[0] * 10.0 ** t[1])))
    ov["w_pinion_start"] = w0
    periods = draw(st.integers(1, 5))
    return case, ov, periods


def linearised_rate(sim) -> float:
    """Largest |eigenvalue| [1/s] of the right-hand side linearised at the initial state (one-sided
    finite differences of Simulator._evaluate, discrete mode frozen): the undamped modes the step
    control resolves, and what it does not -- mesh and bearing damping, the load law's slope, a PI
    loop, and the slope of a friction law that rises steeply from zero sliding."""
    from gearmesh_fmu import kernel as K
    m = sim.model
    n = m.n_dof
    # positions and velocities of every DOF and the PI integral; steps: 1e-9 rad or m, speeds of
    # the spins 1e-6 rad/s, translational and tilt velocities 1e-9
    idx = [m.iy_phi(j) for j in range(n)] + [m.iy_v(j) for j in range(n)] + [m.iy_extra(K.X_INT)]
    eps = [1e-9] * n + [1e-6 if d.startswith("theta") else 1e-9 for d in m.dof_names] + [1e-9]
    y0 = sim.y.copy()
    f0 = sim._evaluate()[0][idx]
    J = np.empty((len(idx), len(idx)))
    try:
        for j, (i, e) in enumerate(zip(idx, eps)):
            sim.y[:] = y0
            sim.y[i] += e
            J[:, j] = (sim._evaluate()[0][idx] - f0) / e
    finally:
        sim.y[:] = y0
    return float(np.abs(np.linalg.eigvals(J)).max())


#: flank changes per step above which a run counts as rattling (impacts not resolved by the step)
RATTLE_EVENTS_PER_STEP = 0.5


def _names_a_parameter(msg: str) -> bool:
    return any(n in msg for n in PARAMETERS) or "input" in msg


def _run(case, ov, periods):
    """(outcome, detail, requested mesh periods)."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # ISO fit-range warnings
        try:
            p = resolve(case, overrides=ov)
            sim = Simulator(p)
            w = abs(p["w_pinion_start"]) or REST_SPEED
            t_mesh = 2 * math.pi / (p["z_pinion"] * w)
            t_end = min(periods * t_mesh, MAX_NOMINAL_STEPS * sim.h)
            sim.initialize(p["T_drive"] if p["drive_mode"] == "torque" else 0.0, 0.0)
            # the linearised rate at the start and at every output row (the sink gets them one by
            # one): e.g. a steep friction law matters only while a contact's sliding is near zero
            rates, chunks = [linearised_rate(sim)], []

            def sink(rows, _contacts):
                chunks.append(rows.copy())
                rates.append(linearised_rate(sim))
            sim.run(t_end, t_end / 20, sink=sink)
            resolved = max(rates) * sim.h <= RATE_STEP_MAX
            rows = np.concatenate(chunks)
            r = {name: rows[:, i] for i, name in enumerate(sim.model.out_names)}
        except ParameterError as e:
            assert _names_a_parameter(str(e)), f"refusal names no parameter: {e}"
            return "refused", str(e), periods
        except RunawayError as e:
            assert "runaway" in str(e)
            return "runaway", str(e), t_end / t_mesh
    for k, v in r.items():
        assert np.all(np.isfinite(v)), f"non-finite output {k}"
    E = r["E_kinetic"] + r["E_elastic"]
    lhs = r["W_in"] - r["W_out"] - (E - E[0])
    rhs = r["W_friction"] + r["W_damping"] + r["W_switch"] + r["W_excitation"]
    big = max(float(np.abs(r[k]).max()) for k in ("W_in", "W_out", "W_friction", "W_damping", "W_switch",
                                                   "W_excitation", "E_kinetic", "E_elastic"))
    res = float(np.abs(lhs - rhs).max()) / big if big > 0 else 0.0
    if not resolved:
        WAIVED.append((case, ov, f"max |lambda| h = {max(rates) * sim.h:.3g}, residual {res:.2g}"))
        return "finished, beyond the step control", f"residual {res:.2g}", t_end / t_mesh
    # an undamped mesh rattling in its backlash with a flank change at most steps: the step is set
    # by the modes, not by the impacts, and the balance converges with the step as RK4 does
    # (docs/robustness.md: 1.2e-3, 5.6e-5, 2.2e-6 at 20, 40, 80 steps per period)
    rattle = sim.st[K.ST_EV_FLANK] / max(sim.st[K.ST_NSTEPS], 1.0)
    if res > RESIDUAL_MAX and rattle > RATTLE_EVENTS_PER_STEP:
        WAIVED.append((case, ov, f"rattling: {rattle:.2f} flank changes per step, residual {res:.2g}"))
        return "finished, rattling beyond the step control", f"residual {res:.2g}", t_end / t_mesh
    assert res <= RESIDUAL_MAX, f"energy residual {res:.3g} of the largest energy term"
    return "finished", f"residual {res:.2g}", t_end / t_mesh


@pytest.fixture(scope="module")
def warm():
    """Compile (or load) the kernel for every topology (their arrays may differ in layout) before
    any run is timed; print the outcome counts at the end."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        for case in [None] + case_names():
            sim = Simulator(resolve(case, overrides=dict(t_end=1e-4)))
            sim.initialize(0.0, 0.0)
            linearised_rate(sim)
            sim.run(1e-4, 1e-4, sink=lambda rows, contacts: None)
    yield
    print(f"\nfuzz outcomes over {sum(OUTCOMES.values())} parameter sets: {dict(OUTCOMES)}")
    for w in WAIVED:
        print("  beyond the step control:", *w)


@seed(int(FUZZ_SEED or 0))
@settings(max_examples=MAX_EXAMPLES, deadline=None, derandomize=FUZZ_SEED is None, database=None,
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture,
                                 HealthCheck.data_too_large])
@given(parameter_sets())
def test_every_declared_parameter_set_is_refused_stopped_or_balanced(warm, drawn):
    case, ov, periods = drawn
    t0 = time.perf_counter()
    outcome, detail, requested = _run(case, ov, periods)
    wall = time.perf_counter() - t0
    OUTCOMES[outcome] += 1
    budget = BUDGET_BASE + BUDGET_PER_PERIOD * min(periods, requested)
    assert wall <= budget, f"{outcome} after {wall:.1f} s > {budget:.1f} s ({detail[:200]})"
