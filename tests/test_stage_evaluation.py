"""An RK4 stage's evaluation (kernel.AX_STAGE, issue 12): the same derivative as a full evaluation,
writing of the contact work array only what the evaluation reads back itself (the stick solve's
F, f, v_s, a, b) and no event values -- everything read after a step comes from the step's end
evaluation, which is a full one."""
from __future__ import annotations

import warnings

import numpy as np
import pytest

from gearmesh_fmu import kernel as K
from gearmesh_fmu.parameters import resolve
from gearmesh_fmu.simulation import Simulator

warnings.filterwarnings("ignore", message="profile shifts")

WRITTEN = [K.CW_F, K.CW_F1, K.CW_VS, K.CW_A, K.CW_B]

# the reference run's friction modes (law from the nodes, the law at every stage), stick-slip in
# each stick model, a herringbone and the hypoid (its own mesh branch)
CONFIGS = [
    ("reference_run", dict(t_end=0.06)),
    ("reference_run", dict(t_end=0.06, mu_update="stage")),
    ("reference_run", dict(t_end=0.06, stick_model="elastic")),
    ("reference_run", dict(t_end=0.06, stick_model="pair_crossing")),
    ("herringbone_marine", dict(t_end=0.01)),
    ("hypoid", dict(t_end=0.01)),
]


@pytest.mark.parametrize("case,ov", CONFIGS)
def test_a_stage_evaluation_has_the_full_derivative_and_leaves_the_rest_of_cw(case, ov):
    sim = Simulator(resolve(case, overrides=ov))
    sim.initialize()
    sim.run()  # a state in the run, with the node history of mu_update = "step" filled
    m = sim.model
    rng = np.random.default_rng(7)
    for _ in range(4):
        # a stage's state: the state nudged (as y + h/2 k1 would), the step start's full
        # evaluation in W before it, as inside _rk4
        W = m.W()
        dy0 = np.zeros(m.ny)
        K.evaluate(sim.t, sim.y, dy0, *sim.M, sim.mi, sim.mf, sim.ext, *W)
        y = sim.y + 1e-6 * rng.standard_normal(m.ny) * np.maximum(np.abs(sim.y), 1e-6)
        t = sim.t + 1e-5
        mux = K.MUX_NODES if sim.p["mu_update"] == "step" else K.MUX_LAW
        full = [a.copy() for a in W]
        full[1][K.AX_MUX] = mux
        dy_full = np.zeros(m.ny)
        K.evaluate(t, y, dy_full, *sim.M, sim.mi.copy(), sim.mf.copy(), sim.ext, *full)
        stage = [a.copy() for a in W]
        stage[1][K.AX_MUX] = mux
        stage[1][K.AX_STAGE] = 1.0
        dy_stage = np.zeros(m.ny)
        K.evaluate(t, y, dy_stage, *sim.M, sim.mi.copy(), sim.mf.copy(), sim.ext, *stage)
        assert np.array_equal(dy_stage, dy_full), np.flatnonzero(dy_stage != dy_full)
        cw0, cwf, cws = W[0], full[0], stage[0]
        active = sim.mi[:, K.MI_ACTIVE] != 0
        assert active.sum() > 0
        # what the stage writes: as the full evaluation
        assert np.array_equal(cws[:, WRITTEN], cwf[:, WRITTEN])
        # the rest (event values, mu, deflections, ...) keep the step start's evaluation -- they
        # changed in the full one, so the check can fail
        rest = [c for c in range(K.N_CW) if c not in WRITTEN and c not in (K.CW_EB,)]
        stuck = sim.mi[:, K.MI_STUCK] != 0
        keep = active & ~stuck  # (the stick solve also sets a stuck contact's G2 and f)
        assert np.array_equal(cws[keep][:, rest], cw0[keep][:, rest])
        assert not np.array_equal(cwf[keep][:, [K.CW_G0, K.CW_DEL]], cw0[keep][:, [K.CW_G0, K.CW_DEL]])
        # the sums the step's energy rates come from
        for ax in (K.AX_SF, K.AX_PF, K.AX_PDM, K.AX_PEX, K.AX_NST, K.AX_TD, K.AX_TL):
            assert stage[1][ax] == full[1][ax]
