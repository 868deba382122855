"""The LAMMPS export without LAMMPS: what the written deck holds and what it cannot.

(`test_lammps_agreement.py` runs the decks where ``lmp`` is installed.)"""

from __future__ import annotations

import warnings

import numpy as np
import pytest

import graindem as g
from graindem.io import lammps_deck

R = 1e-3


def sliding_pair() -> g.Simulation:
    """Two pressed spheres in a periodic box, one moving past the other: after a few steps
    their contact carries a tangential spring."""
    return g.Simulation(radius=[R, R], position=[[0.0, 0.0, 0.0], [2 * R - 1e-5, 0.0, 0.0]],
                        velocity=[[0.0, 0.01, 0.0], [0.0, -0.01, 0.0]],
                        materials=[g.LINEAR_GLASS.replace(friction=0.5)], dt=1e-8,
                        box=[0.01] * 3, units=g.SI)


def test_loaded_springs_are_exported_with_a_warning(tmp_path):
    """The data file has no place for the springs: a loaded scene says how many LAMMPS will
    start at zero, and once they are cleared nothing is lost and nothing is said."""
    sim = sliding_pair()
    sim.run(10)
    assert np.any(sim.contacts()["spring"] != 0)
    with pytest.warns(UserWarning, match="springs: 1 contacts carry a tangential spring"):
        lammps_deck.write_deck(sim, tmp_path / "loaded")
    sim.clear_springs()
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        deck = lammps_deck.write_deck(sim, tmp_path / "cleared")
    assert deck.pair_style.style == "gran/hooke/history"
