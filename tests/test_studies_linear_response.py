"""The studies' linear-response probe (``probe.method = "linear_response"``): FIRE relaxation
to a stated force balance, then the moduli of
:func:`graindem.protocols.linear_response.elastic_tensor`.

Small samples (N = 100, W = 3) prepared by the protocol of §5.3.1 with short phases; a few
seconds each.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from graindem.protocols.base import restore
from graindem.protocols.fire import minimize
from graindem.studies import Study, Sweep
from graindem.studies.elastic import prepared_states, probe_state
from graindem.studies.samples import samples


def _phases(steps: int, nu_max: float, nu_low: float) -> list[dict]:
    return [{"name": "compress", "steps": steps, "volume_fraction": 0.5},
            {"name": "relax", "steps": steps},
            {"name": "compress", "steps": steps, "volume_fraction": nu_max},
            {"name": "decompress", "steps": steps, "volume_fraction": nu_low}]


LINEAR = Study(
    name="lr_linear", materials={"glass": "linear_glass"}, packing={"particles": 100},
    contact={"law": "linear", "max_overlap_fraction": 0.8},
    prepare={"phases": _phases(2000, 0.80, 0.65)},
    probe={"method": "linear_response", "ftol": 1e-9, "relaxation": {"max_steps": 200000}},
    sweep={"friction": [0.0], "volume_fraction": [0.76, 0.70], "seeds": [1]})

HERTZ = Study(
    name="lr_hertz", materials={"glass": "glass"}, contact={"law": "hertz"},
    packing={"particles": 100, "mean_radius": 2e-3},
    prepare={"phases": _phases(4000, 0.76, 0.60)},
    probe={"method": "linear_response", "ftol": 1e-9, "relaxation": {"max_steps": 50000}},
    sweep={"friction": [0.0, 0.5], "volume_fraction": [0.72, 0.68], "seeds": [1]})


def test_linear_response_agrees_with_the_dynamic_probe_on_the_same_state():
    """Frictionless linear law, the dynamic probe's reliable case (§5.3.3: its loading and
    unloading moduli agree within 1e-3, asserted). Both probes start from one FIRE-relaxed
    state (ftol = 1e-12), so they see the same contact network: the dynamic probe's central
    difference at a = 1e-6 carries an O(a²) truncation error and the relaxation residual of
    its increments (kinetic ratio 1e-6 of the increment's work, a stress error of order
    sqrt(1e-6) = 1e-3 of the response), so 1e-2 bounds the difference with room to spare,
    while the affine estimate lies 30 % (B) to 5 times (G) above."""
    sample = samples(LINEAR)[0]
    _, states = prepared_states(sample)
    dynamic_settings = dataclasses.replace(sample.probe, method="dynamic")
    for _, snapshot in states:
        sim = restore(snapshot)
        assert minimize(sim, ftol=1e-12, max_steps=100000).converged
        static = {**snapshot, "state": sim._engine.export_state()}
        lr = probe_state(sample.probe, static)
        dyn = probe_state(dynamic_settings, static)
        assert lr["method"] == "linear_response" and dyn["method"] == "dynamic"
        assert lr["relaxed"] and lr["response_converged"] and dyn["relaxed"]
        for m in ("bulk_modulus", "shear_modulus"):
            load, unload = dyn[f"{m}_loading"], dyn[f"{m}_unloading"]
            assert abs(load - unload) < 1e-3 * abs(dyn[m]), (m, load, unload)
            assert lr[m] == pytest.approx(dyn[m], rel=1e-2), m
            assert lr[f"{m}_star"] == pytest.approx(lr[m] / lr["stiffness_scale"], rel=1e-12)
            assert lr[f"{m}_affine"] > 1.2 * lr[m], m


def test_linear_response_sweep_records_relaxation_and_moduli(tmp_path):
    """End to end on the linear law: one row per state, method 'linear_response', FIRE below
    its tolerance, B* and G* from k*, and the affine estimates above the relaxed moduli (the
    non-affine relaxation lowers the energy of a stable frictionless packing: C ≤ C_aff as
    quadratic forms)."""
    t = Sweep(LINEAR, tmp_path).run(workers=0, progress=False).table
    assert t.height == 2 and t["method"].to_list() == ["linear_response"] * 2
    assert t["relaxed"].all() and t["response_converged"].all()
    assert (t["relaxation_residual"] < 1e-9).all() and (t["relaxation_steps"] > 0).all()
    assert t["threshold"].to_list() == [1e-9, 1e-9]
    for m in ("bulk_modulus", "shear_modulus"):
        assert (t[m] > 0).all() and (t[f"{m}_affine"] > t[m]).all(), m
        assert np.allclose(t[f"{m}_star"], t[m] / t["stiffness_scale"], rtol=1e-12)
    assert (t["rattlers"] >= 0).all()
    assert np.allclose(t["rattler_fraction"] * LINEAR.packing.particles, t["rattlers"])


def test_hertz_linear_response_is_finite_and_positive_after_converged_fire(tmp_path):
    """Hertz glass (Table 5.2), frictionless (CG) and μ = 0.5 (sticking tangential springs,
    GMRES): FIRE converges, the six solves converge, B and G are finite and positive; without
    friction the affine estimates bound them from above. No k* for the Hertz law."""
    t = Sweep(HERTZ, tmp_path).run(workers=0, progress=False).table
    assert t.height == 4
    assert t["relaxed"].all() and t["response_converged"].all()
    assert sorted(set(t["solver"].to_list())) == ["cg", "gmres"]
    for m in ("bulk_modulus", "shear_modulus", "shear_modulus_isotropic"):
        assert t[m].is_finite().all() and (t[m] > 0).all(), m
    assert t["bulk_modulus_star"].is_null().all()
    # With friction as without, the table's rattlers are the spheres the response left out.
    assert np.allclose(t["rattler_fraction"] * HERTZ.packing.particles, t["rattlers"])
    frictionless = t.filter(t["friction"] == 0.0)
    for m in ("bulk_modulus", "shear_modulus"):
        assert (frictionless[f"{m}_affine"] > frictionless[m]).all(), m


def test_ftol_is_checked():
    with pytest.raises(ValueError, match=r"^study\.probe\.ftol: = 0 must be > 0"):
        Study.from_dict({**LINEAR.to_dict(), "probe": {"method": "linear_response", "ftol": 0}})
