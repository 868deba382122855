"""The memory estimate of `graindem.limits` and the refusal of scenes far beyond the memory."""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np
import pytest

from graindem import LINEAR_GLASS, Simulation, limits

GIB = 2**30


def rss() -> int:
    for line in Path("/proc/self/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1]) * 1024
    raise RuntimeError("no VmRSS")


def test_the_estimate_is_linear_in_n_and_friction_costs_more():
    base = limits.estimate_memory(0, True)
    assert base == limits.BASE_BYTES
    one = limits.estimate_memory(1_000_000, True) - base
    assert limits.estimate_memory(2_000_000, True) - base == 2 * one
    assert one == 1_000_000 * limits.BYTES_PER_SPHERE_FRICTIONAL
    assert limits.estimate_memory(10**6, False) < limits.estimate_memory(10**6, True)


@pytest.mark.parametrize("bad", [-1, 1.5, "10", None, True])
def test_the_particle_count_is_validated_by_name(bad):
    with pytest.raises(ValueError, match="n_particles"):
        limits.estimate_memory(bad, True)


def test_a_request_beyond_the_margin_is_refused_with_both_figures():
    available = 24 * GIB
    fits = limits.largest_scene(available, True)
    # 24 GiB hold about 1.9e7 dense frictional spheres (docs/reliability.md).
    assert 1.5e7 < fits < 2.5e7
    limits.check_fits(fits, True, available=available)
    # Up to MARGIN × the available memory the estimate is too uncertain to refuse.
    limits.check_fits(int(1.4 * fits), True, available=available)
    with pytest.raises(ValueError) as e:
        limits.check_fits(10**10, True, available=available)
    msg = str(e.value)
    assert msg.startswith("radius: 10,000,000,000 frictional spheres")
    assert "1.24e+04 GiB" in msg and "24 GiB is available" in msg


def test_scenes_held_at_once_are_counted_together():
    available = 24 * GIB
    each = limits.largest_scene(available, True) // 2
    limits.check_fits(each, True, available=available, at_once=2)
    with pytest.raises(ValueError) as e:
        limits.check_fits(2 * each, True, available=available, field="packing.particles",
                          at_once=2)
    assert str(e.value).startswith(f"packing.particles: 2 scenes at once of {2 * each:,} "
                                   "frictional spheres need")
    # each scene its share of the memory (the fixed cost counted in each)
    assert str(e.value).endswith(
        f"at most about {limits.largest_scene(available // 2, True):,} fit in each")


def test_a_random_gas_far_beyond_the_memory_is_refused_before_its_placement():
    from graindem.packing import random_sample

    t = time.perf_counter()
    with pytest.raises(ValueError, match=r"^n: 1,000,000,000 frictionless spheres need"):
        random_sample(10**9, mean_radius=1e-3, polydispersity=3, materials=[LINEAR_GLASS])
    with pytest.raises(ValueError, match=r"^counts: 1,000,000,000 frictional spheres need"):
        random_sample(mean_radius=1e-3, polydispersity=1,
                      materials=[LINEAR_GLASS, LINEAR_GLASS.replace(friction=0.5)],
                      counts=[5 * 10**8, 5 * 10**8])
    assert time.perf_counter() - t < 1.0


def test_available_memory_is_read_from_meminfo():
    if not limits.MEMINFO.exists():
        pytest.skip("no /proc/meminfo")
    available = limits.available_memory()
    assert available is not None and available > 0


def test_ten_billion_spheres_are_refused_quickly_without_allocating():
    # Broadcast arrays: 10^10 radii and centres that occupy no memory until copied. The
    # check must come before any copy (the copy alone would be 320 GB).
    n = 10**10
    radius = np.broadcast_to(np.float64(1e-3), (n,))
    position = np.broadcast_to(np.zeros(3), (n, 3))
    before = rss()
    t = time.perf_counter()
    with pytest.raises(ValueError, match=r"radius: 10,000,000,000 frictional spheres need"):
        Simulation(radius=radius, position=position,
                   materials=[LINEAR_GLASS.replace(friction=0.5)], dt=1e-8)
    assert time.perf_counter() - t < 1.0
    assert rss() - before < 50 * 2**20


def test_ordinary_scenes_pass_the_check():
    sim = Simulation(radius=[1e-3, 1e-3], position=[[0, 0, 0], [3e-3, 0, 0]],
                     materials=[LINEAR_GLASS], dt=1e-8)
    assert sim.n == 2
    # An iterator of materials is not consumed by the check.
    sim = Simulation(radius=[1e-3], position=[[0, 0, 0]], materials=iter([LINEAR_GLASS]),
                     dt=1e-8)
    assert sim.n == 1
