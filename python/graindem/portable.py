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
  kernels by processor (Haswell, Zen, SkylakeX, …), each summing in its own order; so do
  ``np.linalg.eigh`` and ``np.linalg.solve`` through LAPACK.

The functions here use only what gives the same bits everywhere: elementwise multiplication
and division (IEEE, exactly rounded), the C library's ``pow`` (as numpy's baseline loop),
``np.einsum`` without ``optimize`` (numpy's own loops, not dispatched by processor, never BLAS)
and ``np.sum`` (whose pairwise sums come out the same with numpy's AVX2 loops or without).
Small eigenproblems and linear systems (3 × 3 at most) are solved here in plain Python floats.
``np.linalg.det``, which gives the box volume, is left as it is: it goes through LAPACK's LU and
the C library's ``log`` and ``exp``, and gave the same bits under every BLAS kernel tried.
``tests/test_portable.py`` runs a sample under other BLAS kernels and with numpy's dispatched
loops turned off and asserts the same bits.
"""

from __future__ import annotations

import math

import numpy as np

from graindem import _graindem


def cubes(x) -> np.ndarray:
    """x³ elementwise, by the C library's ``pow`` (in the engine's module, so that a measurement
    of 10⁶ spheres does not loop in Python): the bits ``math.pow`` and numpy's baseline
    ``x**3`` give, on every processor."""
    a = np.asarray(x, dtype=float)
    return _graindem.cubes(np.ascontiguousarray(a.ravel())).reshape(a.shape)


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


def symmetric_eigen(m, *, sweeps: int = 50) -> tuple[np.ndarray, np.ndarray]:
    """Eigenvalues w and orthonormal eigenvectors q (columns) of a small symmetric matrix,
    m = q diag(w) qᵀ, by cyclic Jacobi rotations in Python floats (Golub & Van Loan §8.5).
    Each rotation zeroes one off-diagonal entry; an entry below 1e-30 of its two diagonal
    entries is set to zero instead (its effect on the eigenvalues, ~ entry²/gap, lies far below
    round-off). Convergence is quadratic, so the sweeps end after a handful: the first sweep
    with nothing left to rotate."""
    a = [[float(v) for v in row] for row in np.asarray(m, dtype=float)]
    n = len(a)
    q = [[1.0 if i == j else 0.0 for j in range(n)] for i in range(n)]
    for _ in range(sweeps):
        rotated = False
        for i in range(n - 1):
            for j in range(i + 1, n):
                if abs(a[i][j]) > 1e-30 * (abs(a[i][i]) + abs(a[j][j])):
                    _rotate(a, q, i, j)
                    rotated = True
                a[i][j] = a[j][i] = 0.0
        if not rotated:
            break
    return np.array([a[i][i] for i in range(n)]), np.array(q)


def _rotate(a: list[list[float]], q: list[list[float]], i: int, j: int) -> None:
    """The Jacobi rotation in the (i, j) plane that zeroes a[i][j], applied to a (both sides)
    and accumulated into q."""
    theta = (a[j][j] - a[i][i]) / (2.0 * a[i][j])
    t = math.copysign(1.0, theta) / (abs(theta) + math.sqrt(theta * theta + 1.0))
    c = 1.0 / math.sqrt(t * t + 1.0)
    s = t * c
    n = len(a)
    for k in range(n):
        aki, akj = a[k][i], a[k][j]
        a[k][i], a[k][j] = c * aki - s * akj, s * aki + c * akj
    for k in range(n):
        aik, ajk = a[i][k], a[j][k]
        a[i][k], a[j][k] = c * aik - s * ajk, s * aik + c * ajk
    for k in range(n):
        qki, qkj = q[k][i], q[k][j]
        q[k][i], q[k][j] = c * qki - s * qkj, s * qki + c * qkj


def solve(a, b) -> np.ndarray:
    """x with a x = b for a small square system, by Gaussian elimination with partial
    pivoting in Python floats. Raises ``ValueError`` for a singular matrix."""
    m = [[float(v) for v in row] + [float(r)]
         for row, r in zip(np.asarray(a, dtype=float), np.asarray(b, dtype=float), strict=True)]
    n = len(m)
    for col in range(n):
        pivot = max(range(col, n), key=lambda r: abs(m[r][col]))
        if m[pivot][col] == 0.0:
            raise ValueError("a: is singular")
        m[col], m[pivot] = m[pivot], m[col]
        for r in range(col + 1, n):
            f = m[r][col] / m[col][col]
            for k in range(col, n + 1):
                m[r][k] -= f * m[col][k]
    x = [0.0] * n
    for r in range(n - 1, -1, -1):
        x[r] = (m[r][n] - sum(m[r][k] * x[k] for k in range(r + 1, n))) / m[r][r]
    return np.array(x)
