"""Array arithmetic whose bits do not depend on the processor the package runs on.

A study's table is meant to be the same wherever its samples ran (``graindem.studies.sweep``),
and every engine step is bit-reproducible, so what Python computes on the way in (the box of a
random gas, the materials' shares) and on the way out (stress, fabric) must be too. Two parts
of numpy are not:

- numpy dispatches some ufuncs to loops written for the processor at hand. Float64 ``power``
  has an AVX-512 loop (SVML) beside the baseline one, which calls the C library's ``pow``; the
  two differ in the last bit for some inputs, so ``r**3`` of the same radii differs between an
  AVX-512 host and an AVX2 one: the masses, the box of a gas and the compression steps did,
  hence the samples (``docs/decisions.md``).
- ``@``, ``np.dot`` and ``np.linalg.norm`` of a flat array call BLAS, and OpenBLAS picks its
  kernels by processor (Haswell, Zen, SkylakeX, …), each summing in its own order.

The functions here use only what gives the same bits everywhere: elementwise multiplication
and division (IEEE, exactly rounded), ``math.pow`` (the C library's, as numpy's baseline loop),
``np.einsum`` without ``optimize`` (numpy's own loops, not dispatched by processor, never BLAS)
and ``np.sum`` (whose pairwise sums come out the same with numpy's AVX2 loops or without).
``tests/test_portable.py`` runs a sample under other BLAS kernels and with numpy's dispatched
loops turned off and asserts the same bits.
"""

from __future__ import annotations

import math

import numpy as np


def cubes(x) -> np.ndarray:
    """x³ elementwise, by the C library's ``pow``: the bits numpy's baseline ``x**3`` gives, on
    every processor."""
    a = np.asarray(x, dtype=float)
    return np.fromiter((math.pow(v, 3.0) for v in a.ravel()), dtype=float,
                       count=a.size).reshape(a.shape)


def sphere_volumes(radius) -> np.ndarray:
    """(4/3) π r³ [m³] of each radius [m]."""
    return 4.0 / 3.0 * np.pi * cubes(radius)


def outer_sum(a, b) -> np.ndarray:
    """Σ_k a_k ⊗ b_k of two (n, 3) arrays: the (3, 3) matrix ``a.T @ b`` without BLAS."""
    return np.einsum("ka,kb->ab", np.asarray(a, dtype=float), np.asarray(b, dtype=float))


def frobenius(m) -> float:
    """|m| = sqrt(Σ m_ij²), the norm ``np.linalg.norm(m)`` gives, without BLAS."""
    a = np.asarray(m, dtype=float).ravel()
    return math.sqrt(float(np.einsum("i,i->", a, a)))


def dot(a, b) -> float:
    """Σ_i a_i b_i of two flat arrays, without BLAS."""
    return float(np.einsum("i,i->", np.asarray(a, dtype=float), np.asarray(b, dtype=float)))
