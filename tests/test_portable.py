"""A sample's numbers do not depend on the processor's BLAS kernels or on numpy's loops for it
(:mod:`graindem.portable`): the same gas, masses, preparation and measurements, bit for bit,
with OpenBLAS's kernels for another processor and with numpy's processor-specific loops off.

On this kind of host the second switch changes little (numpy's float64 ``power`` has only a
baseline loop below AVX-512), but on an AVX-512 host it compares the AVX-512 loops with the
baseline ones, which is where ``r**3`` used to differ.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
import platform
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from graindem.portable import (
    cubes,
    dot,
    frobenius,
    outer_sum,
    solve,
    sphere_volumes,
    symmetric_eigen,
)

HERE = Path(__file__).resolve().parent

OTHER_PROCESSORS = {
    "BLAS kernels of a Pentium 4": {"OPENBLAS_CORETYPE": "Prescott"},
    "numpy's baseline loops": {"NPY_DISABLE_CPU_FEATURES": "X86_V3 X86_V4"},
}
"""Environments that make this process compute as another x86-64 processor would."""


def _digest(a) -> str:
    return hashlib.sha256(np.ascontiguousarray(a, dtype=float).tobytes()).hexdigest()


def record() -> None:
    """Prints, as JSON of exact values, what a short sample computes: a two-material gas and
    its masses, a Hertz compression with records, the end state and its measurements."""
    from graindem import GLASS, RUBBER_2
    from graindem.measure import measure
    from graindem.mixture import mixture_measurements
    from graindem.packing import random_sample
    from graindem.protocols.base import Phase, velocity_gradient_for
    from graindem.protocols.prepare import prepare
    from graindem.protocols.servo import affine_stiffness

    gas = random_sample(n=150, mean_radius=2e-3, polydispersity=3.0,
                        materials=[GLASS, RUBBER_2.replace(name="rubber")],
                        volume_fractions=[0.6, 0.4], volume_fraction=0.3, velocity=0.1, seed=3)
    settings = {"tangential": "linear", "max_overlap_fraction": 1.0}
    first = gas.simulation(law="hertz", dt=1e-8, **settings)
    phases = (Phase("compress", 1500, volume_fraction=0.6),
              Phase("decompress", 500, volume_fraction=0.58))
    prep = prepare(gas, law="hertz", phases=phases, record_every=250, dt=1e-8, **settings)
    sim = prep.simulation
    floats = [c for c, t in prep.series.schema.items() if t.is_float()]
    mixture = mixture_measurements(sim.contacts(), sim.radius, sim.material, sim.volume,
                                   names=["glass", "rubber"], densities=[2540.0, 1270.0])
    out = {
        "box": _digest(first.box), "mass": _digest(first.mass),
        "position": _digest(sim.position), "velocity": _digest(sim.velocity),
        "series": _digest(prep.series.select(floats).to_numpy()),
        "measure": {k: v.hex() for k, v in measure(sim).as_row().items()
                    if isinstance(v, float)},
        "mixture": {k: v.hex() for k, v in mixture.items() if isinstance(v, float)},
        "affine_stiffness": _digest(affine_stiffness(sim)),
        "gradient": _digest(velocity_gradient_for(np.diag([1.01, 0.99, 1.0]), 7, 1e-8)),
        "sheared_gradient": _digest(velocity_gradient_for(
            np.array([[1.0, 0.01, 0.0], [0.01, 1.0, 0.0], [0.0, 0.0, 1.0]]), 7, 1e-8)),
    }
    json.dump(out, sys.stdout, sort_keys=True)


def _recorded(extra_env: dict[str, str]) -> dict:
    env = {**os.environ, **extra_env,
           "PYTHONPATH": os.pathsep.join([str(HERE), os.environ.get("PYTHONPATH", "")])}
    run = subprocess.run([sys.executable, "-c", "import test_portable; test_portable.record()"],
                         env=env, capture_output=True, text=True, timeout=300, check=False)
    assert run.returncode == 0, run.stderr
    return json.loads(run.stdout)


@pytest.mark.skipif(platform.machine() not in ("x86_64", "AMD64"),
                    reason="the switches name x86-64 kernels and loops")
def test_a_sample_is_the_same_on_another_processor():
    here = _recorded({})
    for name, env in OTHER_PROCESSORS.items():
        there = _recorded(env)
        differ = sorted(k for k in here if here[k] != there[k])
        assert not differ, f"{name}: {differ} differ"


def test_cubes_are_the_c_library_pow_bit_for_bit():
    r = np.random.default_rng(0).uniform(1e-4, 3e-3, (50, 2))
    c = cubes(r)
    assert c.shape == r.shape
    assert all(c.flat[k] == math.pow(r.flat[k], 3.0) for k in range(r.size))
    assert np.array_equal(sphere_volumes(r), 4.0 / 3.0 * np.pi * c)


def test_sums_without_blas_agree_with_numpy_to_round_off():
    """The same sums as ``a.T @ b``, ``np.dot`` and ``np.linalg.norm``, in another order: two
    orders of summing n products each err by at most n ε Σ|a_k b_k| (Higham, §3.1), so they
    differ by at most twice that."""
    rng = np.random.default_rng(1)
    n, eps = 1000, np.finfo(float).eps
    a, b = rng.normal(size=(n, 3)), rng.normal(size=(n, 3))
    bound = 2 * n * eps * (np.abs(a).T @ np.abs(b))
    assert np.all(np.abs(outer_sum(a, b) - a.T @ b) <= bound)
    x, y = a[:, 0], b[:, 0]
    assert abs(dot(x, y) - float(x @ y)) <= 2 * n * eps * float(np.abs(x) @ np.abs(y))
    m = rng.normal(size=(3, 3))
    assert frobenius(m) == pytest.approx(float(np.linalg.norm(m)), rel=2 * 9 * eps)


@pytest.mark.parametrize("seed", range(20))
def test_jacobi_diagonalises_a_symmetric_matrix_to_round_off(seed):
    """q is orthonormal and q diag(w) qᵀ rebuilds m, both to a few ε (backward stable:
    Golub & Van Loan §8.5); the eigenvalues are LAPACK's to a few ε of the largest."""
    rng = np.random.default_rng(seed)
    a = rng.normal(size=(3, 3))
    m = np.eye(3) + 0.1 * (a + a.T) if seed % 2 else a + a.T
    w, q = symmetric_eigen(m)
    eps, big = np.finfo(float).eps, np.abs(m).max()
    assert np.abs(q.T @ q - np.eye(3)).max() < 20 * eps
    assert np.abs(q @ np.diag(w) @ q.T - m).max() < 20 * eps * big
    assert np.abs(np.sort(w) - np.linalg.eigvalsh(m)).max() < 20 * eps * big


def test_jacobi_of_a_diagonal_matrix_is_exact():
    w, q = symmetric_eigen(np.diag([3.0, 1.0, 2.0]))
    assert w.tolist() == [3.0, 1.0, 2.0] and np.array_equal(q, np.eye(3))


def test_solve_matches_lapack_within_its_condition_and_refuses_a_singular_matrix():
    """Partial pivoting is backward stable: |x − x_lapack| ≤ a few ε κ |x|."""
    rng = np.random.default_rng(3)
    for n in (1, 2, 3):
        a, b = rng.normal(size=(n, n)) + 3 * np.eye(n), rng.normal(size=n)
        x = solve(a, b)
        bound = 20 * np.finfo(float).eps * np.linalg.cond(a) * np.abs(x).max()
        assert np.abs(x - np.linalg.solve(a, b)).max() <= bound
    with pytest.raises(ValueError, match="singular"):
        solve(np.ones((2, 2)), np.ones(2))
