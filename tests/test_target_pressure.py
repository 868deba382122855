"""Static states at a target pressure (:mod:`graindem.protocols.target_pressure`).

The protocol's promise is checked on the state it leaves in the simulation, measured anew: the
pressure lies within the stated tolerance of P*, FIRE's criterion is below its ftol (a further
FIRE call does nothing), and an unreachable target is reported unconverged, never returned as
if met. Packings: frictionless linear-law glass (Table 5.1, N = 64, prepared quasi-statically
by ``_packings.packing``), and frictional Hertz glass and glass–rubber (Tables 5.2, 6.2,
μ = 0.5, N = 100) prepared by the study protocol of §5.3.1 with 4000-step phases to ν = 0.72.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from _packings import packing

from graindem.protocols import target_pressure
from graindem.protocols.base import restore
from graindem.protocols.fire import minimize, residual
from graindem.protocols.target_pressure import (
    STALL_FRACTION,
    UNRELAXED_RUN,
    _Log,
    _Search,
    _Settings,
    _Trial,
    reach_pressure,
)
from graindem.studies import ConfigError, Study
from graindem.studies.config import Relaxation
from graindem.studies.elastic import run_preparation
from graindem.studies.samples import samples

TOLERANCE = 0.01
FTOL = 1e-9


def _mixture_study(rubber_fraction: tuple[float, ...], pressure: tuple[float, ...],
                   particles: int = 100) -> Study:
    phases = [{"name": "randomize", "steps": 4000},
              {"name": "compress", "steps": 4000, "volume_fraction": 0.5},
              {"name": "relax", "steps": 4000},
              {"name": "compress", "steps": 4000, "volume_fraction": 0.72},
              {"name": "decompress", "steps": 4000, "volume_fraction": 0.5}]
    return Study(
        name="target_pressure", materials={"glass": "glass", "rubber": "rubber_1"},
        composition={"fractions": {"glass": 1.0}, "rubber": "rubber"},
        contact={"law": "hertz", "tangential": "linear", "max_overlap_fraction": 1.0},
        packing={"particles": particles, "mean_radius": 2e-3}, prepare={"phases": phases},
        probe={"method": "linear_response", "ftol": FTOL,
               "relaxation": {"max_steps": 40000, "pressure_tolerance": TOLERANCE}},
        sweep={"friction": [0.5], "rubber_fraction": list(rubber_fraction),
               "pressure": list(pressure), "seeds": [0]})


def _top_of_branch(rubber_fraction: float):
    """The frictional packing at ν_max = 0.72, as the study leaves it before its states."""
    sample = samples(_mixture_study((rubber_fraction,), (1e5,)))[0]
    return restore(run_preparation(sample, (0.72,)).snapshots[0])


def _assert_static_at(sim, result, target: float) -> None:
    """The state in ``sim`` is the one reported, static, and within the tolerance of P*."""
    assert result.converged, result.reason
    p = sim.pressure()
    assert p == pytest.approx(result.pressure, rel=1e-12)
    assert abs(p - target) / target <= TOLERANCE
    assert result.error <= result.tolerance == TOLERANCE
    assert residual(sim)["criterion"] < FTOL
    assert minimize(sim, ftol=FTOL).steps == 0        # nothing left to relax
    assert sim.volume_fraction() == pytest.approx(result.volume_fraction, rel=1e-12)
    assert result.history["outcome"][-1] == "accepted"
    assert result.trials == result.history.height


@pytest.mark.parametrize("path", ["loading", "unloading"])
def test_frictionless_packing_reaches_the_target_along_either_path(path):
    """Linear springs without friction (P ∝ ν − ν_J above jamming): a target 20 times below
    the packing's pressure is reached by unloading, and by loading after an approach from
    above; the approach rows come first."""
    sim = packing(64, 3, fraction_max=0.75, ftol=FTOL)
    target = sim.pressure() / 20
    result = reach_pressure(sim, target, path=path, ftol=FTOL, max_steps=100_000)
    _assert_static_at(sim, result, target)
    stages = result.history["stage"].to_list()
    if path == "loading":
        assert "approach" in stages and stages.index("approach") < len(stages) - 1
        assert result.history["kind"][-1] == "compress"
    else:
        assert "approach" not in stages
        assert result.history["kind"][-1] == "decompress"


@pytest.mark.parametrize(("rubber_fraction", "target"), [(0.0, 2e6), (0.4, 6e5)])
def test_frictional_glass_and_mixture_reach_the_target_by_loading(rubber_fraction, target):
    """Frictional Hertz glass and a 40 % glass–rubber mixture (μ = 0.5): from ν_max = 0.72
    (P ≈ 5e8 and 7e6 Pa) down to 2 and 0.6 MPa. Tangential springs are part of the state: the
    state left is static for forces and torques, with springs loaded."""
    sim = _top_of_branch(rubber_fraction)
    result = reach_pressure(sim, target, ftol=FTOL, max_steps=40000, max_volume_fraction=0.72)
    _assert_static_at(sim, result, target)
    assert np.abs(sim.contacts()["spring"]).max() > 0


def test_an_unreachable_target_is_reported_not_returned():
    """Compression stops at ``max_volume_fraction``: the search ends unconverged, says why,
    and leaves the relaxed trial nearest to the target, whose pressure it reports."""
    sim = packing(64, 3, fraction_max=0.75, ftol=FTOL)
    target = 100 * sim.pressure()
    result = reach_pressure(sim, target, ftol=FTOL, max_volume_fraction=0.78)
    assert not result.converged
    assert "max_volume_fraction = 0.78" in result.reason
    assert sim.pressure() == pytest.approx(result.pressure, rel=1e-12)
    assert result.pressure < target
    assert result.error == pytest.approx(abs(result.pressure - target) / target)
    assert result.error > TOLERANCE and result.relaxed
    assert sim.volume_fraction() <= 0.78


def test_stalls_count_parents_in_a_row_found_inside_a_bracket():
    """The approach's stall count (module doc): a parent found inside a bracket that keeps more
    than STALL_FRACTION of the last parent's |g| adds one; one that gets nearer, or a parent
    found by a free step (no bracket), resets the count. Linear law, g = P/P* − 1."""
    sim = packing(64, 3, fraction_max=0.7)
    cfg = _Settings(ftol=FTOL, max_steps=1, max_trials=60, max_strain=0.02, first_strain=1e-3,
                    max_volume_fraction=0.9, unjammed_pressure=1e3)
    search = _Search(sim, _Log(rows=[]), "approach", 1e5, "loading", (9e4, 1e5), 1e-4, cfg,
                     stall_limit=2)
    x = iter(np.linspace(-0.6, -0.5, 20))

    def trial(pressure: float) -> None:
        search.take(_Trial(x=next(x), pressure=pressure, relaxed=True, unjammed=False,
                           state={}))

    ratio = 0.84           # measured on an approach that then converged (STALL_FRACTION doc)
    assert ratio < STALL_FRACTION
    trial(5e4)                                   # first parent: g = −0.5
    trial(2e5)                                   # beyond: a bracket
    trial(1e5 * (1 - ratio * 0.5))               # inside it, 16 % nearer: not slow
    assert search.stalls == 0
    for _ in range(2):                           # inside a bracket, 5 % nearer: slow
        trial(2e5)
        g = search.g(search.parents[-1])
        trial(1e5 * (1 + 0.95 * g))
    assert search.stalls == 2
    trial(1e5 * (1 + 0.95 * search.g(search.parents[-1])))   # a free step breaks the row
    assert search.stalls == 0


def test_bad_input_names_the_field():
    sim = packing(64, 3, fraction_max=0.7)
    for kwargs, field in [({"pressure": -1.0}, "pressure"), ({"pressure": math.nan}, "pressure"),
                          ({"pressure": 0}, "pressure"), ({"pressure": "1e5"}, "pressure"),
                          ({"path": "down"}, "path"), ({"tolerance": 0.0}, "tolerance"),
                          ({"tolerance": 1.0}, "tolerance"), ({"ftol": -1e-9}, "ftol"),
                          ({"max_steps": 0}, "max_steps"), ({"max_trials": 2.5}, "max_trials"),
                          ({"max_strain": 0.5}, "max_strain"),
                          ({"first_strain": 0.05}, "first_strain"),
                          ({"max_volume_fraction": 1.0}, "max_volume_fraction")]:
        args = {"pressure": 1e5, **kwargs}
        with pytest.raises(ValueError, match=rf"^{field}: "):
            reach_pressure(sim, args.pop("pressure"), **args)
    with pytest.raises(ValueError, match=r"^sim: "):
        reach_pressure("not a simulation", 1e5)
    with pytest.raises(ConfigError, match=r"^Relaxation.pressure_tolerance: "):
        Relaxation(pressure_tolerance=-0.1)
    with pytest.raises(ConfigError, match=r"^Relaxation.pressure_path: "):
        Relaxation(pressure_path="sideways")


def test_unrelaxed_trials_in_a_row_are_counted():
    """The count behind a restart (module doc, "Restarts"): a jammed trial FIRE left unrelaxed
    adds one, on either side of P_c; a relaxed trial, or an unjammed one, resets it."""
    sim = packing(64, 3, fraction_max=0.7)
    cfg = _Settings(ftol=FTOL, max_steps=1, max_trials=60, max_strain=0.02, first_strain=1e-3,
                    max_volume_fraction=0.9, unjammed_pressure=1e3)
    search = _Search(sim, _Log(rows=[]), "search", 1e5, "loading", (9.9e4, 1.01e5), 1e-9, cfg,
                     unrelaxed_limit=UNRELAXED_RUN)
    x = iter(np.linspace(-0.6, -0.5, 20))

    def trial(pressure: float, relaxed: bool) -> int:
        search.take(_Trial(x=next(x), pressure=pressure, relaxed=relaxed,
                           unjammed=pressure < 1e3, state={}))
        return search.unrelaxed

    assert trial(5e4, True) == 0
    assert [trial(8e4, False), trial(2e5, False), trial(7e4, False)] == [1, 2, 3]
    assert trial(6e4, True) == 0
    assert trial(8e4, False) == 1
    assert trial(1e2, False) == 0                # unjammed: a parent, not a stuck trial


def _unrelaxable_range(monkeypatch, sim, lo: float, hi: float) -> None:
    """Makes every relaxation of ``sim`` that ends at lo < ln(ν/ν₀) < hi, with ν₀ its current
    volume fraction, report itself unconverged."""
    x0 = math.log(sim.volume_fraction())
    real = target_pressure.settle

    def settle_outside_the_range(sim, *args, **kwargs):
        fire, cap, steps = real(sim, *args, **kwargs)
        if lo < math.log(sim.volume_fraction()) - x0 < hi:
            fire = dataclasses.replace(fire, converged=False)
        return fire, cap, steps

    monkeypatch.setattr(target_pressure, "settle", settle_outside_the_range)


def _pressure_after_compression(sim, strain: float) -> float:
    """P of ``sim`` compressed by ``strain`` in ln ν (decompressed if negative) and relaxed;
    ``sim`` is left as it was."""
    start = sim._engine.export_state()
    sim.deform_box_to(np.asarray(sim.box) * math.exp(-strain / 3))
    minimize(sim, ftol=FTOL, max_steps=100_000)
    p = sim.pressure()
    sim._engine.import_state(start)
    return p


@pytest.mark.parametrize(("path", "d"), [("loading", 1.0), ("unloading", -1.0)])
def test_a_search_stuck_in_unrelaxed_states_starts_over_past_them(monkeypatch, path, d):
    """A range of ν in which FIRE relaxes nothing (made here by reporting every relaxation in
    0.0001 < d ln(ν/ν₀) < 0.017 of a frictionless packing as unconverged; d = +1 loading, −1
    unloading) stops a search from ν₀ after UNRELAXED_RUN trials in it (its first trial, a
    Newton step, lands at about 0.016); it starts over with a jump of max_strain = 0.02 past
    the range and meets the target beyond it, at d ln(ν*/ν₀) = 0.022."""
    sim = packing(64, 3, fraction_max=0.7, ftol=FTOL)
    x0 = math.log(sim.volume_fraction())
    target = _pressure_after_compression(sim, 0.022 * d)
    _unrelaxable_range(monkeypatch, sim, *sorted((1e-4 * d, 0.017 * d)))
    result = reach_pressure(sim, target, path=path, ftol=FTOL, max_steps=100_000)
    _assert_static_at(sim, result, target)
    kinds = result.history["kind"].to_list()
    assert result.restarts == 1 and kinds.count("restart") == 1
    assert result.history["outcome"][:kinds.index("restart")].to_list()[-UNRELAXED_RUN:] == \
        ["unrelaxed"] * UNRELAXED_RUN
    restart = result.history.row(kinds.index("restart"), named=True)
    assert restart["volume_fraction"] == pytest.approx(math.exp(x0 + 0.02 * d), rel=1e-9)
    assert restart["outcome"] == "parent"


def test_a_stuck_search_that_cannot_restart_reports_it(monkeypatch):
    """The same search with max_volume_fraction below the restart's jump: unconverged, the
    reason names both causes, no restart is counted, and the state left is the relaxed start,
    the nearest relaxed trial to P*."""
    sim = packing(64, 3, fraction_max=0.7, ftol=FTOL)
    start = sim.pressure()
    target = _pressure_after_compression(sim, 0.022)
    _unrelaxable_range(monkeypatch, sim, 1e-4, 0.017)
    nu_max = sim.volume_fraction() * math.exp(0.018)
    result = reach_pressure(sim, target, ftol=FTOL, max_steps=100_000,
                            max_volume_fraction=nu_max)
    assert not result.converged and result.restarts == 0
    assert result.reason.startswith(f"{UNRELAXED_RUN} trials in a row were jammed states")
    assert "no restart: a compression to" in result.reason
    assert sim.pressure() == pytest.approx(start, rel=1e-12) == result.pressure
    assert result.relaxed and residual(sim)["criterion"] < FTOL
