"""The physics does not depend on the engine's unit system.

A damped Hertz collision of two glass beads (Table 5.2, with its Kuwabara–Kono viscosity) run in the
thesis's mm/µg/µs units and in plain SI must give the same restitution: the unit system only
rescales every number by a power of its base units, and f64 round-off (≈1e-16 per operation, a few
thousand steps) bounds the difference far below the 1e-9 asserted. This guards the dimension of
η_H: with η_H in kg/(√m·s), as the thesis's table prints it, the two runs differ by 20 %.
"""

import numpy as np
import pytest

from graindem import GLASS, SI, THESIS, Simulation
from graindem import units as U


def _restitution(units) -> float:
    r = 1e-3
    sim = Simulation(radius=[r, r], position=[[0, 0, 0], [2 * r, 0, 0]],
                     velocity=[[0.5, 0, 0], [-0.5, 0, 0]], materials=[GLASS], law="hertz",
                     dt=5e-10, units=units)
    sim.run(20000)
    v = sim.velocity
    return float((v[1, 0] - v[0, 0]) / 1.0)


def test_hertz_restitution_is_the_same_in_thesis_and_si_units():
    e_thesis = _restitution(THESIS)
    e_si = _restitution(SI)
    assert 0.5 < e_thesis < 1.0
    assert e_si == pytest.approx(e_thesis, rel=1e-9)


def test_thesis_viscosity_conversion_gives_the_code_values():
    # Table 5.2 and 6.2 print η_H in kg/(√m·s); the code column is the value in kg/(m·s).
    for printed, code in ((221.35, 7000), (28.46, 900), (44.27, 1400), (53.76, 1700)):
        assert U.hertz_viscosity_from_thesis(printed) == pytest.approx(code, rel=2e-3)
        assert THESIS.to_engine(printed, U.THESIS_HERTZ_VISCOSITY) == pytest.approx(code, rel=2e-3)
    assert np.isclose(THESIS.scale(U.HERTZ_VISCOSITY), 1.0)


def test_conversion_in_place_gives_the_same_bits_over_the_array():
    rng = np.random.default_rng(4)
    a = rng.normal(size=(1000, 3)) * 10.0 ** rng.integers(-20, 20, size=(1000, 3))
    expected = THESIS.to_si(a, U.FORCE)
    b = a.copy()
    out = THESIS.to_si_in_place(b, U.FORCE)
    assert out is b and np.array_equal(b, expected) and not np.array_equal(a, b)
