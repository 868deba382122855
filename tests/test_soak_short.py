"""A short soak (`benchmarks/soak.py` in miniature): a dense frictional packing boosted through
the periodic faces and kicked, stepped 2·10^4 steps without background damping.

Checks: the particle count is constant; every centre stays in the cell up to half a skin (the
list wraps them at each rebuild and rebuilds before anyone moves half a skin); spheres do cross
the faces; the total momentum is conserved to round-off; the kick's kinetic energy decays.
"""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

import numpy as np
import pytest

SOAK_PATH = Path(__file__).resolve().parents[1] / "benchmarks" / "soak.py"


@pytest.fixture(scope="module")
def soak():
    spec = importlib.util.spec_from_file_location("soak_benchmark", SOAK_PATH)
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module  # its dataclasses look their module up there
    spec.loader.exec_module(module)
    return module


@pytest.fixture(scope="module")
def run(soak):
    sim = soak.prepare(100, compress_steps=100, steps_per_increment=50, relax_steps=5000)
    s_before = np.linalg.solve(sim.box, sim.position.T).T
    records = soak.soak(sim, steps=20_000, episodes=2, record_every=2000)
    s_after = np.linalg.solve(sim.box, sim.position.T).T
    return sim, records, s_before, s_after


def test_the_packing_is_dense_and_frictional(run):
    sim, records, _, _ = run
    assert sim.volume_fraction() == pytest.approx(0.59)
    # Jammed: a contact network carries a pressure (≈ 3e8 Pa here; ≈ 1e4 Pa below jamming).
    assert records[0].contacts >= sim.n
    assert sim.pressure() > 1e6


def test_momentum_is_conserved_to_round_off(run):
    # Contact forces come in equal and opposite pairs and there is no body force, so
    # dP/dt = 0; each step rounds each velocity by at most ε|v|, so after n steps
    # |P(n) − P(0)| ≤ n ε Σ|m v| (soak.py's bound, accumulated over the records).
    _, records, _, _ = run
    for r in records:
        assert r.momentum_drift <= r.momentum_bound, r
    # The bound is not vacuous: the boost alone makes |P| = M |U| ~ 1e11 times the bound.
    assert np.linalg.norm(records[-1].momentum) > 1e6 * records[-1].momentum_bound


def test_particles_stay_in_the_cell_and_cross_its_faces(run):
    sim, records, s_before, s_after = run
    assert all(r.n == sim.n == 100 for r in records)
    assert max(r.excursion for r in records) <= 1.0
    # The boost U = (3, 2, 1) m/s moves every sphere 0.6 mm along x in 2e-4 s: those within
    # 0.6 mm of the face have been wrapped back, their fractional x jumping down by about 1.
    wrapped = (s_before[:, 0] - s_after[:, 0]) > 0.5
    assert wrapped.any()
    assert records[-1].neighbor_builds > records[0].neighbor_builds


def test_the_kick_energy_is_dissipated(run):
    # Without background damping only the contact dashpots (γ = 1 kg/s, decay time
    # 2 m_ij/γ ≈ 1e-5 s = 1000 steps) and sliding friction take energy out; 10^4 steps later
    # the fluctuating kinetic energy of each kick is far below its initial value.
    _, records, _, _ = run
    starts = [k for k in range(len(records)) if k == 0 or records[k].step == records[k - 1].step]
    for k in starts:
        end = records[k + 5]
        assert end.kinetic_fluct < 0.1 * records[k].kinetic_fluct
        assert end.dissipated > 0
