"""The LIGGGHTS and Yade sides of the peers benchmark (`benchmarks/liggghts.py`,
`benchmarks/yade_peer.py`).

Their scripts map the scenes' materials onto each code's models, and their output is read back
as a `lammps_deck.LammpsResult`. Where a code is installed, the contact pressure and contact
count of a dense packing at rest must equal graindem's: all evaluate k_n δ (linear) or
4/3 E* sqrt(R* δ) δ (Hertz) on the same doubles, so they differ by the order of a few additions
(and Yade's Love–Weber sum, the same terms in another order); the 1e-10 relative of
`test_lammps_agreement.py` holds, with its reasoning.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))

import liggghts  # noqa: E402
import packings  # noqa: E402
import yade_peer  # noqa: E402
from _packings import packing  # noqa: E402

import graindem as g  # noqa: E402
from graindem.io import lammps_deck  # noqa: E402

RTOL = 1e-10

LOG = """\
LIGGGHTS (Version LIGGGHTS-PUBLIC 3.8.0, compiled 2022-01-26-19:42:32 by buildd, git commit unknown)
    Step             pr          pr[1]          pr[2]          pr[3]          pr[4]          pr[5]          pr[6]       contacts         KinEng
       0 198101895.52737325 199750603.2289032 198721227.59818554 195833855.75503093 -4490853.9291437715 532486.96369403554 -1096553.270778015 12759 0
Loop time of 6e-07 on 1 procs for 0 steps with 4096 atoms, finish time Thu Dec 24 12:40:45 2026
    Step             pr          pr[1]          pr[2]          pr[3]          pr[4]          pr[5]          pr[6]       contacts         KinEng
       0 198101895.52737325 199750603.2289032 198721227.59818554 195833855.75503093 -4490853.9291437715 532486.96369403554 -1096553.270778015 12759 0
    2000 198027611.26408875 199658851.79757944 198669942.17843887 195754039.81624794 -4573035.5800610306 645039.01211721601 -1125639.3782375171 12577 0.0063555151677470332
Loop time of 1.33097 on 2 procs for 2000 steps with 4096 atoms, finish time Thu Dec 24 12:40:46 2026
"""  # noqa: E501


def test_a_liggghts_log_is_read_as_a_lammps_one() -> None:
    res = lammps_deck.parse_log(LOG)
    assert len(res.loops) == 2
    assert res.initial.pressure == 198101895.52737325
    assert res.initial.contacts == 12759
    assert res.initial.stress[3] == -4490853.9291437715
    assert (res.timed.seconds, res.timed.ranks, res.timed.steps, res.timed.atoms) == (
        1.33097, 2, 2000, 4096)
    assert res.timed.rows[-1].contacts == 12577
    assert res.timed.rows[-1].kinetic_energy == 0.0063555151677470332


@pytest.fixture(scope="module")
def base() -> g.Simulation:
    """A dense frictionless packing of 200 spheres of radii in [0.5, 1.5] mm, as the scenes'."""
    return packing(200, 7, fraction_max=0.7)


def _sim(base: g.Simulation, spec: packings.SceneSpec) -> g.Simulation:
    return g.Simulation(radius=base.radius, position=base.position, materials=[spec.material],
                        law=spec.law, tangential=spec.tangential, dt=spec.dt, box=base.box,
                        skin=packings.SKIN, units=g.SI)


def _scene(base: g.Simulation, spec: packings.SceneSpec, tmp_path: Path, steps: int = 0):
    """The scene ``spec`` on ``base``'s packing and its LIGGGHTS deck."""
    sim = _sim(base, spec)
    deck = lammps_deck.write_deck(sim, tmp_path)
    return sim, liggghts.write(spec.name, spec, deck, dt=sim.dt, skin=sim.skin, steps=steps)


def test_the_script_carries_the_scene_materials(base, tmp_path: Path) -> None:
    _, hertz = _scene(base, packings.S_HERTZ, tmp_path / "hertz")
    text = hertz.input.read_text()
    mat = packings.S_HERTZ.material
    young = float(text.split("youngsModulus peratomtype ")[1].split()[0])
    assert young == pytest.approx(69.6e9, rel=1e-15)
    assert young == 2.0 * mat.shear_modulus * (1.0 + mat.poisson)
    assert "coefficientFriction peratomtypepair 1 0.3\n" in text
    assert "pair_style gran model hertz tangential history" in text
    _, linear = _scene(base, packings.S_LINEAR, tmp_path / "linear")
    text = linear.input.read_text()
    style = linear.pair_style
    assert style.style == "gran/hooke" and style.mu == 0.0
    assert f"kn peratomtypepair 1 {style.kn!r}\n" in text
    assert f"gamman peratomtypepair 1 {style.gamma_n!r}\n" in text
    assert "pair_style gran model hooke/stiffness tangential no_history" in text


def test_an_unknown_scene_is_refused(base, tmp_path: Path) -> None:
    _, deck = _scene(base, packings.S_LINEAR, tmp_path)
    with pytest.raises(ValueError, match="scene"):
        liggghts.input_script("S-other", packings.S_LINEAR, deck, dt=1e-9, skin=1e-4, steps=0)


@pytest.mark.skipif(liggghts.executable() is None, reason="LIGGGHTS is not installed")
@pytest.mark.parametrize("spec", [packings.S_HERTZ, packings.S_LINEAR], ids=lambda s: s.name)
def test_liggghts_finds_the_same_contacts_at_rest(base, spec, tmp_path: Path) -> None:
    sim, deck = _scene(base, spec, tmp_path, steps=10)
    res = liggghts.run(deck, 1, timeout=120)
    p = sim.pressure()
    assert p > 0
    assert abs(res.initial.pressure - p) <= RTOL * p, (res.initial.pressure, p)
    assert res.initial.contacts == len(sim.contacts()["i"])
    assert res.timed.steps == 10 and res.timed.atoms == 200


def test_a_yade_result_line_is_read_as_a_lammps_log() -> None:
    row = {"step": 0, "pressure": 2.0, "stress": [1.0, 2.0, 3.0, 0.1, 0.2, 0.3], "contacts": 7,
           "kinetic_energy": 0.0}
    last = {**row, "step": 50, "contacts": 6, "kinetic_energy": 1e-9}
    text = ("Welcome to Yade\n" + yade_peer.MARK
            + json.dumps({"initial": row, "final": last, "seconds": 1.5, "atoms": 9}) + "\n")
    res = yade_peer.parse_output(text, threads=2, steps=50)
    assert res.initial.pressure == 2.0 and res.initial.stress[5] == 0.3
    assert (res.timed.seconds, res.timed.ranks, res.timed.steps, res.timed.atoms) == (
        1.5, 2, 50, 9)
    assert res.timed.rows[-1].contacts == 6
    with pytest.raises(ValueError, match="output"):
        yade_peer.parse_output("Welcome to Yade\n", threads=1, steps=50)


def test_yade_gets_twice_the_pair_values_of_the_linear_scene() -> None:
    mat = packings.S_LINEAR.material
    p = yade_peer.parameters("S-linear", packings.S_LINEAR, dt=1e-9, skin=1e-4, steps=10)
    # Yade puts the two materials' k_n (and c_n) in series: 2k · 2k / (2k + 2k) = k.
    assert (p["kn"], p["cn"]) == (2.0 * mat.stiffness, 2.0 * mat.damping)
    h = yade_peer.parameters("S-Hertz", packings.S_HERTZ, dt=1e-9, skin=1e-4, steps=10)
    assert h["young"] == pytest.approx(69.6e9, rel=1e-15) and h["friction"] == 0.3
    with pytest.raises(ValueError, match="scene"):
        yade_peer.parameters("S-linear", packings.S_HERTZ, dt=1e-9, skin=1e-4, steps=10)


@pytest.mark.skipif(yade_peer.executable() is None, reason="Yade is not installed")
@pytest.mark.parametrize("spec", [packings.S_HERTZ, packings.S_LINEAR], ids=lambda s: s.name)
def test_yade_finds_the_same_contacts_at_rest(base, spec, tmp_path: Path) -> None:
    sim = _sim(base, spec)
    res = yade_peer.run(yade_peer.write(spec.name, spec, sim, tmp_path, steps=10), 1,
                        timeout=300)
    p = sim.pressure()
    assert abs(res.initial.pressure - p) <= RTOL * p, (res.initial.pressure, p)
    mine = sim.stress()
    expected = [mine[0, 0], mine[1, 1], mine[2, 2], mine[0, 1], mine[0, 2], mine[1, 2]]
    np.testing.assert_allclose(res.initial.stress, expected, rtol=0, atol=RTOL * p)
    assert res.initial.contacts == len(sim.contacts()["i"])
    assert res.timed.steps == 10 and res.timed.atoms == 200
