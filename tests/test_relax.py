"""The relaxation's stall test (:mod:`graindem.protocols.relax`): a relaxation whose criterion
did not halve in a window of 50 e-folds of the damping stops, and one that progresses does
not.

The window's rule is checked on exact sequences (a decay at the damping's own rate, a creep, a
plateau that ends within the window, a frozen value), then on a real case: below jamming, a gas
whose energies have frozen at round-off, where waiting for ``max_steps`` gains nothing."""

from __future__ import annotations

import math

import numpy as np
import pytest
from _packings import sub_jamming_gas

from graindem import LINEAR_GLASS
from graindem.packing import random_sample
from graindem.protocols.relax import (
    STALL_EFOLDS,
    _Progress,
    relax,
    relaxation_damping,
    stall_window,
)

WINDOW = 10_000
CHECK = 500


def _first_stall(values, window: int = WINDOW) -> int | None:
    """The step at which :class:`_Progress` reports a stall of ``values`` (checked every
    ``CHECK`` steps from step ``CHECK`` on), or None."""
    progress = _Progress(window)
    for k, v in enumerate(values, start=1):
        if progress.stalled(k * CHECK, float(v)):
            return k * CHECK
    return None


def test_a_decay_at_the_dampings_rate_never_stalls():
    """An underdamped vibration's energy falls by e^-50 per window: never a stall."""
    steps = np.arange(1, 200) * CHECK
    assert _first_stall(np.exp(-STALL_EFOLDS * steps / WINDOW)) is None


def test_a_frozen_value_stalls_one_window_after_the_first_check():
    assert _first_stall([2.0] * 100) == CHECK + WINDOW


def test_a_creep_slower_than_twofold_per_window_stalls():
    """A decay of 1.5x per window (0.4 e-folds where the drag allows 50) is a creep; one of
    2.5x per window is slow but goes on."""
    steps = np.arange(1, 200) * CHECK
    assert _first_stall(1.5 ** (-steps / WINDOW)) == CHECK + WINDOW
    assert _first_stall(2.5 ** (-steps / WINDOW)) is None


def test_a_plateau_that_ends_within_the_window_is_progress():
    """Fluctuations above 2e-3 for most of a window, then a fall below half of the least
    value before: not a stall. The same plateau a little longer than the window: a stall."""
    rng = np.random.default_rng(0)
    plateau = 2e-3 * (1 + 4 * rng.random(WINDOW // CHECK - 2))
    values = [1.0, 0.1, 2e-3, *plateau, 1e-4, 1e-8]
    assert _first_stall(values) is None
    longer = [1.0, 0.1, 2e-3, *plateau, *plateau[:4], 1e-4, 1e-8]
    assert _first_stall(longer) == 3 * CHECK + WINDOW


def test_no_window_never_stalls():
    assert _first_stall([1.0] * 100, window=0) is None


def test_the_window_is_fifty_efolds_of_the_damping():
    """efolds m̄/(γ_b Δt): the steps in which the drag γ_b takes an underdamped vibration of a
    mean sphere's kinetic energy down by e^-50 (its amplitude decays at γ_b/(2m̄))."""
    s = random_sample(50, mean_radius=1e-3, polydispersity=3, materials=[LINEAR_GLASS], seed=1)
    sim = s.simulation(law="linear", dt=1e-8)
    gamma = 0.5
    expected = STALL_EFOLDS * float(np.mean(sim.mass)) / (gamma * 1e-8)
    assert stall_window(sim, gamma) == math.ceil(expected)
    assert stall_window(sim, 0.0) == 0


def test_a_relaxation_that_no_longer_progresses_stops():
    """N = 100 compressed to ν = 0.60, below its jamming point, comes to rest as a gas whose
    energies freeze at round-off. Without the stall test its relaxation runs to the cap of
    1e5 steps, unrelaxed; with the window it stops unrelaxed one window after its criterion
    last made progress, with no load-bearing network (C* = 0)."""
    sim = sub_jamming_gas()
    gamma = relaxation_damping(sim)
    window = stall_window(sim, gamma)
    start = sim._engine.export_state()
    capped = relax(sim, damping=gamma, max_steps=100_000)
    assert not capped.converged and not capped.stalled and capped.steps == 100_000
    sim._engine.import_state(start)
    stopped = relax(sim, damping=gamma, max_steps=100_000, stall_steps=window)
    assert not stopped.converged and stopped.stalled
    assert window < stopped.steps < 100_000
    assert stopped.measurement.coordination_nonrattler == 0


def test_bad_stall_steps_is_named():
    s = random_sample(20, mean_radius=1e-3, polydispersity=3, materials=[LINEAR_GLASS], seed=1)
    sim = s.simulation(law="linear", dt=1e-8)
    with pytest.raises(ValueError, match="stall_steps"):
        relax(sim, stall_steps=-1)
