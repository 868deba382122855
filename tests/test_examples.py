"""The scene scripts of chapters 2-4 (``examples/s*.py``) and the closed forms they check
against (:mod:`graindem.analytic`).

Every script compares a run with its analytic solution (and, for §4.2, rebuilds the thesis's
reported errors) within tolerances derived from the order of velocity Verlet; here each one
runs into a temporary directory and every one of its checks must pass and its figure exist.
The closed forms themselves are checked against their differential equations and conservation
laws, independently of the engine.
"""

from __future__ import annotations

import importlib
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from graindem import analytic

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"
SCRIPTS = sorted(p.stem for p in EXAMPLES.glob("s[0-9]*_*.py"))
SECTIONS = ("2_7_1", "2_7_2", "2_7_3", "2_11_1", "3_3_1", "3_3_2", "3_3_3", "3_3_4", "3_3_5",
            "4_2_1", "4_2_2", "4_2_3", "4_2_4")


def test_every_section_has_a_script():
    for section in SECTIONS:
        assert any(s.startswith(f"s{section}_") for s in SCRIPTS), section


@pytest.mark.parametrize("name", SCRIPTS)
def test_example_checks_pass(name, tmp_path, monkeypatch):
    monkeypatch.syspath_prepend(str(EXAMPLES))
    module = importlib.import_module(name)
    checks = module.main(tmp_path)
    assert checks
    failed = {k: c for k, c in checks.items() if not c[3]}
    assert not failed, failed
    for value, reference, tolerance, passed in checks.values():
        assert math.isfinite(value) and math.isfinite(reference) and tolerance >= 0
        assert passed == (abs(value - reference) <= tolerance)
    assert (tmp_path / f"{name}.png").stat().st_size > 0
    sys.modules.pop(name, None)


# ---- the closed forms ----------------------------------------------------------------------------


@pytest.mark.parametrize("eta", [0.0, 0.3, 2.0, 5.0])  # undamped, under-, critically, over-damped
def test_damped_oscillator_solves_its_equation(eta):
    w0 = 2.0
    t = np.linspace(0.0, 3.0, 60001)
    h = t[1] - t[0]
    u, du = analytic.damped_oscillator(0.7, -1.1, w0, eta, t)
    assert u[0] == pytest.approx(0.7) and du[0] == pytest.approx(-1.1)
    # Central differences: truncation h² |u''''|/12 ≲ 2e-6 and rounding 4ε|u|/h² ≲ 4e-7.
    ddu = (u[2:] - 2 * u[1:-1] + u[:-2]) / h**2
    np.testing.assert_allclose((u[2:] - u[:-2]) / (2 * h), du[1:-1], atol=1e-6)
    np.testing.assert_allclose(ddu + 2 * eta * du[1:-1] + w0**2 * u[1:-1], 0.0, atol=1e-5)


def test_linear_collision_is_continuous_and_obeys_eqs_3_4_and_3_5():
    m, k, gamma, r = 1.0, 100.0, 1.0, 10.0
    t = np.linspace(0.0, 5.0, 500001)
    c = analytic.linear_collision([[0, 0, 0], [30, 0, 0]], [[2, 0, 0], [-2, 0, 0]], [m, m],
                                  [r, r], k, gamma, t)
    mu = m / 2
    assert c.contact_start == pytest.approx(2.5, rel=1e-15)
    assert c.contact_end - c.contact_start == pytest.approx(
        math.pi / math.sqrt(k / mu - (gamma / (2 * mu)) ** 2), rel=1e-15)
    assert -c.velocity[-1, 0, 0] / 2 == pytest.approx(c.restitution, rel=1e-12)
    # Continuous position and velocity across the contact ends (steps of 1e-5, speed ≤ 2).
    assert np.max(np.abs(np.diff(c.position[:, 0, 0]))) < 2.1e-5
    assert np.max(np.abs(np.diff(c.velocity[:, 0, 0]))) < 1e-2
    # Momentum is conserved; the force is m a.
    np.testing.assert_allclose(c.velocity[:, 0] + c.velocity[:, 1], 0.0, atol=1e-12)
    a = np.gradient(c.velocity[:, 0, 0], t)
    inside = (t > c.contact_start + 1e-3) & (t < c.contact_end - 1e-3)
    np.testing.assert_allclose(m * a[inside], c.force[inside, 0, 0], atol=1e-3)


def test_undamped_collision_conserves_energy_along_a_diagonal():
    d = np.array([1.0, 1.0, 0.0])
    t = np.linspace(0.0, 1e-5, 10001)
    c = analytic.linear_collision([0.049288 * d, 0.050712 * d], [d, -d], [8.4e-6, 8.4e-6],
                                  [1e-3, 1e-3], 1e8, 0.0, t)
    np.testing.assert_allclose(c.total, c.total[0], rtol=1e-12)
    assert c.potential.max() == pytest.approx(c.total[0], rel=1e-5)


def test_spring_pair_and_chain_solve_their_equations():
    t = np.linspace(0.0, 2.0, 200001)
    h = t[1] - t[0]
    p = analytic.spring_pair([[0, 0, 0], [10, 10, 0]], [[0, 0, 0], [1, 1, 0]], [1.0, 2.0], 1.0,
                             10.0, 0.5, t)
    acc = (p.velocity[2:] - p.velocity[:-2]) / (2 * h)
    np.testing.assert_allclose(acc[:, 0] * 1.0, p.force[1:-1, 0], atol=1e-6)
    np.testing.assert_allclose(acc[:, 1] * 2.0, p.force[1:-1, 1], atol=1e-6)
    # A coarser grid for the second difference: rounding 4ε|x|/h² must stay small.
    t = np.linspace(0.0, 2.0, 2001)
    h = t[1] - t[0]
    ch = analytic.spring_chain([2.0, 4.0, 6.0], [0.0, 0.3, 0.0], (0.0, 10.0), 1.0, 1.0, 2.0, t)
    full = np.hstack([np.full((len(t), 1), 0.0), ch.position, np.full((len(t), 1), 10.0)])
    force = np.diff(np.diff(full, axis=1), axis=1)  # k (x_{j+1} − 2x_j + x_{j−1})
    ddx = (ch.position[2:] - 2 * ch.position[1:-1] + ch.position[:-2]) / h**2
    np.testing.assert_allclose(ddx, force[1:-1], atol=1e-5)
    np.testing.assert_allclose(ch.total, ch.total[0], rtol=1e-12)


def test_hertz_constant_matches_its_integral():
    # C = 2 (5/4)^{2/5} ∫₀¹ dx/sqrt(1 − x^{5/2}); x = 1 − u² removes the end-point singularity.
    u = np.linspace(0.0, 1.0, 200001)
    x = 1.0 - u**2
    f = np.empty_like(u)
    f[1:] = 2 * u[1:] / np.sqrt(1 - x[1:] ** 2.5)
    f[0] = 2 / math.sqrt(2.5)
    integral = float(np.sum((f[1:] + f[:-1]) / 2 * np.diff(u)))
    assert 2 * 1.25**0.4 * integral == pytest.approx(analytic.HERTZ_DURATION_CONSTANT, rel=1e-8)
    assert analytic.HERTZ_DURATION_CONSTANT == pytest.approx(3.2181, abs=5e-5)


def test_chain_frequencies_of_section_2_7_2():
    np.testing.assert_allclose(analytic.chain_frequencies(3, 1.0, 1.0),
                               [2 * math.sin(k * math.pi / 8) for k in (1, 2, 3)])


def test_oblique_relative_velocity_is_rejected():
    with pytest.raises(ValueError, match="velocity"):
        analytic.linear_collision([[0, 0, 0], [30, 0, 0]], [[2, 1, 0], [-2, 0, 0]], [1, 1],
                                  [10, 10], 1.0, 0.0, [0.0])
    with pytest.raises(ValueError, match="damping"):
        analytic.linear_contact_time(1.0, 10.0, 0.5)


# ---- the compression diagnostic of docs/results.md, section (b) -----------------------------


@pytest.mark.parametrize(("extra", "nu_max"), [((), 0.82),
                                            (("--rubber-fraction", "0.35", "--max-fraction",
                                              "0.72"), 0.72)], ids=["glass", "mixture"])
def test_the_compression_diagnostic_reads_overlaps_up_to_nu_max(extra, nu_max):
    """``examples/compression_overlaps.py`` on a small sample: one row per reading, ν rising to
    ν_max, in every row largest ≥ 99th percentile ≥ mean > 0, and the worst pair's materials
    named (both glass without rubber)."""
    out = subprocess.run(
        [sys.executable, str(EXAMPLES / "compression_overlaps.py"), "--particles", "64",
         "--steps", "400", "--threads", "1", *extra],
        capture_output=True, text=True, check=True).stdout
    rows = [[c.strip() for c in line.strip("|").split("|")]
            for line in out.splitlines() if line.startswith("| 0.")]
    assert len(rows) == 40
    nu = [float(r[0]) for r in rows]
    assert np.all(np.diff(nu) > 0) and nu[-1] == pytest.approx(nu_max, abs=1e-4)
    for r in rows:
        largest, mean, p99 = float(r[1]), float(r[2]), float(r[3])
        assert largest >= p99 >= mean > 0
        if not extra:
            assert r[4].count("(glass)") == 2
