"""Reading LAMMPS data files: graindem's own export comes back exactly, a file LAMMPS wrote after
running a packing gives LAMMPS's pressure and contacts, and bad files are refused by name.

Tolerances. A written double is read back as the same double (17 significant digits), so
positions, radii, velocities and the box are compared for equality; a mass is ρ·V with
ρ = m/V as written, two roundings, hence within 2⁻⁵² relative. The forces do not depend on
the masses (graindem's dashpots are per material pair), so the scene read back has the stress,
to the bit, of a scene built from the original's arrays. (Not of the original itself: a
Simulation maps the positions it is given into its box through fractional coordinates, which
moves a position of a triclinic box by up to an ulp, ~1e-18 m here.) Against LAMMPS the
tolerance is that of ``tests/test_lammps_agreement.py`` (1e-10 relative, from the overlaps'
cancellation).
"""

from __future__ import annotations

import os
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest
from _packings import packing
from hypothesis import given, settings
from hypothesis import strategies as st

import graindem as g
from graindem.io import lammps_deck
from graindem.io.lammps_data import LammpsData, from_dump, read_data, read_scene
from graindem.io.lammps_dump import DumpFrame, read_dump, write_dump

MATERIALS = [g.LINEAR_GLASS, g.LINEAR_GLASS.replace(stiffness=2 * g.LINEAR_GLASS.stiffness)]


def _scene(seed: int = 0) -> g.Simulation:
    """Two materials in a triclinic periodic box, moving and spinning, some spheres touching."""
    rng = np.random.default_rng(seed)
    n = 60
    box = np.array([[0.02, 0.003, -0.002], [0.0, 0.021, 0.004], [0.0, 0.0, 0.019]])
    return g.Simulation(radius=rng.uniform(1e-3, 2e-3, n),
                        position=rng.uniform(0, 1, (n, 3)) @ box.T, materials=MATERIALS,
                        material=rng.integers(0, 2, n), law="linear", tangential="linear",
                        dt=1e-8, box=box, velocity=rng.normal(0, 0.01, (n, 3)),
                        angular_velocity=rng.normal(0, 5.0, (n, 3)), units=g.SI,
                        max_overlap_fraction=10.0)


@pytest.fixture
def written(tmp_path) -> tuple[g.Simulation, str]:
    sim = _scene()
    return sim, lammps_deck.data_file(sim)


def _read(tmp_path, text: str, **kw) -> LammpsData:
    path = tmp_path / "scene.data"
    path.write_text(text)
    return read_data(path, **kw)


def test_an_exported_scene_comes_back_exactly(tmp_path, written):
    sim, text = written
    data = _read(tmp_path, text)
    assert np.array_equal(data.box, sim.box)
    for name in ("radius", "position", "velocity", "angular_velocity"):
        assert np.array_equal(getattr(data, name), getattr(sim, name)), name
    assert np.array_equal(data.type, sim.material)
    assert data.types == 2
    assert np.all(np.abs(data.mass / sim.mass - 1) <= 2.0**-52)
    options = {"law": "linear", "tangential": "linear", "dt": 1e-8, "units": g.SI,
               "max_overlap_fraction": 10.0}
    back = data.simulation(MATERIALS, **options)
    same = g.Simulation(radius=sim.radius, position=sim.position, velocity=sim.velocity,
                        angular_velocity=sim.angular_velocity, material=sim.material,
                        box=sim.box, materials=MATERIALS, **options)
    assert len(back.contacts()["overlap"]) == len(sim.contacts()["overlap"]) > 0
    assert np.array_equal(back.stress(), same.stress())


def test_row_order_image_flags_comments_and_coefficients_change_nothing(tmp_path, written):
    """LAMMPS's write_data keeps its own order of ids and adds image flags; a hand-edited file
    may carry comments and coefficient sections."""
    sim, text = written
    lines = text.splitlines()
    start = lines.index("Atoms # sphere") + 2
    atoms = lines[start:start + sim.n]
    lines[start:start + sim.n] = [f"{a} 0 -1 2  # image flags" for a in atoms[::-1]]
    edited = "\n".join(lines[:2] + ["# a comment", ""] + lines[2:]) \
        + "\nPair Coeffs # gran/hooke\n\n1\n2\n"
    a, b = _read(tmp_path, text), _read(tmp_path, edited)
    for name in ("box", "radius", "density", "type", "position", "velocity",
                 "angular_velocity"):
        assert np.array_equal(getattr(a, name), getattr(b, name)), name


def test_cgs_files_are_converted_to_si(tmp_path):
    text = ("title\n\n2 atoms\n1 atom types\n0 1 xlo xhi\n0 2 ylo yhi\n-1 1 zlo zhi\n\n"
            "Atoms # sphere\n\n1 1 0.2 2.5 0.5 0.5 0\n2 1 0.3 2.5 0.5 1.0 0.2\n\n"
            "Velocities\n\n1 1 0 0 3 0 0\n2 0 0 0 0 0 0\n")
    data = _read(tmp_path, text, units="cgs")
    assert data.box == pytest.approx(np.diag([0.01, 0.02, 0.02]), rel=1e-15)
    assert data.radius == pytest.approx([1e-3, 1.5e-3], rel=1e-15)
    assert data.density == pytest.approx([2500, 2500], rel=1e-15)
    assert data.position[1] == pytest.approx([0.005, 0.01, 0.012], rel=1e-15)  # from zlo = -1
    assert data.velocity[0] == pytest.approx([0.01, 0, 0], rel=1e-15)
    assert data.angular_velocity[0] == pytest.approx([3, 0, 0], rel=1e-15)  # rad/s either way


def test_a_dump_frame_is_a_scene_with_the_materials_masses(tmp_path):
    """graindem's own dump (no densities) of an orthogonal moving scene: positions, radii,
    velocities and types come back exactly, the masses are the materials', and the stress is
    that of a scene built from the same arrays (not the running scene's own: its dashpots saw
    the mid-step velocities, ``docs/architecture.md``)."""
    rng = np.random.default_rng(3)
    n = 40
    sim = g.Simulation(radius=rng.uniform(1e-3, 2e-3, n), position=rng.uniform(0, 0.02, (n, 3)),
                       materials=MATERIALS, material=rng.integers(0, 2, n), law="linear",
                       dt=1e-8, box=[0.02, 0.021, 0.019], velocity=rng.normal(0, 0.01, (n, 3)),
                       units=g.SI, max_overlap_fraction=10.0)
    write_dump(sim, tmp_path / "scene.dump")
    sim.run(3)
    write_dump(sim, tmp_path / "scene.dump", append=True)
    frames = read_dump(tmp_path / "scene.dump")
    data = from_dump(frames[-1])
    assert data.density is None and data.mass is None and data.types == 2
    for name in ("radius", "position", "velocity"):
        assert np.array_equal(getattr(data, name), getattr(sim, name)), name
    assert np.array_equal(data.type, sim.material)
    assert np.array_equal(data.box, sim.box)
    options = {"law": "linear", "dt": 1e-8, "units": g.SI, "max_overlap_fraction": 10.0}
    back = data.simulation(MATERIALS, **options)
    same = g.Simulation(radius=sim.radius, position=sim.position, velocity=sim.velocity,
                        material=sim.material, box=sim.box, materials=MATERIALS, **options)
    assert np.array_equal(back.mass, sim.mass)
    assert np.array_equal(back.stress(), same.stress())
    assert not np.array_equal(from_dump(frames[0]).position, data.position)


def test_read_scene_takes_a_data_file_or_a_dump_frame(tmp_path, written):
    sim, text = written
    (tmp_path / "scene.data").write_text(text)
    assert np.array_equal(read_scene(tmp_path / "scene.data").position, sim.position)
    write_dump(sim, tmp_path / "scene.dump")
    first = read_scene(tmp_path / "scene.dump")  # a triclinic box, written and read exactly
    assert np.array_equal(first.box, sim.box) and np.array_equal(first.position, sim.position)
    sim.run(2)
    write_dump(sim, tmp_path / "scene.dump", append=True)
    frames = read_dump(tmp_path / "scene.dump")
    for k in (0, 1, -1):
        assert np.array_equal(read_scene(tmp_path / "scene.dump", frame=k).velocity,
                              from_dump(frames[k]).velocity)
    assert np.array_equal(read_scene(tmp_path / "scene.dump").radius, sim.radius)
    for path, frame, message in ((tmp_path / "scene.data", 0, "is a data file, not a dump"),
                                 (tmp_path / "scene.dump", 2, "= 2 is not one of the 2 frames"),
                                 (tmp_path / "scene.dump", True, "= True is not one of"),
                                 (tmp_path / "none.data", None, "none.data: cannot be read")):
        with pytest.raises(ValueError, match=message):
            read_scene(path, frame=frame)


def _dump(tmp_path, columns: str, rows: list[str], bounds: str = "pp pp pp"):
    text = ("ITEM: TIMESTEP\n7\nITEM: NUMBER OF ATOMS\n" + f"{len(rows)}\n"
            + f"ITEM: BOX BOUNDS {bounds}\n0 1\n0 1\n0 1\nITEM: ATOMS {columns}\n"
            + "\n".join(rows) + "\n")
    (tmp_path / "d.dump").write_text(text)
    return read_dump(tmp_path / "d.dump")[0]


def test_dump_columns_lammps_writes_are_read_in_cgs_and_si(tmp_path):
    """Unwrapped positions, diameters, masses and spins, rows out of id order."""
    frame = _dump(tmp_path, "id type diameter mass xu yu zu omegax omegay omegaz",
                  ["2 1 0.2 0.01 0.5 0.5 0.5 1 2 3", "1 2 0.4 0.02 1.5 0.2 0.1 0 0 0"])
    data = from_dump(frame, units="cgs")
    assert data.radius == pytest.approx([2e-3, 1e-3], rel=1e-15)
    assert data.type.tolist() == [1, 0] and data.types == 2
    assert data.position[0] == pytest.approx([0.015, 0.002, 0.001], rel=1e-15)
    assert data.angular_velocity[1].tolist() == [1.0, 2.0, 3.0]
    v = 4 / 3 * np.pi * np.array([2e-3, 1e-3]) ** 3
    assert data.density == pytest.approx(np.array([0.02e-3, 0.01e-3]) / v, rel=1e-14)
    assert np.array_equal(data.velocity, np.zeros((2, 3)))


@pytest.mark.parametrize(("columns", "rows", "bounds", "message"), [
    ("id type radius x y z", ["1 1 0.1 0 0 0"], "ff ff ff", "boundary ff ff ff"),
    ("id type x y z", ["1 1 0 0 0"], "pp pp pp", "needs the column radius"),
    ("id type radius x y", ["1 1 0.1 0 0"], "pp pp pp", "needs the columns x y z"),
    ("id type radius x y z", ["1 1 0.1 0 0 0", "1 1 0.1 0.5 0 0"], "pp pp pp",
     "an atom id appears twice"),
    ("id type radius x y z", ["1 1 -0.1 0 0 0"], "pp pp pp", "radius of row 1 is -0.1"),
    ("id type radius x y z", ["1 0 0.1 0 0 0"], "pp pp pp", "atom types count from 1"),
    ("id type radius x y z", ["1 1 0.1 nan 0 0"], "pp pp pp", "x y z of row 1 is not finite"),
])
def test_bad_dumps_are_refused_naming_what_is_wrong(tmp_path, columns, rows, bounds, message):
    with pytest.raises(ValueError, match=f"dump frame at step 7: .*{message}"):
        from_dump(_dump(tmp_path, columns, rows, bounds))


HEAD = "title\n\n1 atoms\n1 atom types\n0 1 xlo xhi\n0 1 ylo yhi\n0 1 zlo zhi\n"
ATOM = "\nAtoms # sphere\n\n1 1 0.1 1000 0.5 0.5 0.5\n"


@pytest.mark.parametrize(("text", "message"), [
    (HEAD, "has no Atoms section"),
    (HEAD + ATOM.replace("sphere", "atomic"), "atom style 'atomic'; graindem reads 'sphere'"),
    (HEAD + ATOM.replace("0.5 0.5 0.5", "0.5 0.5"), "row 1 has 6 values"),
    (HEAD + ATOM.replace("1 1 0.1", "1 2 0.1"), "atom 1 has type 2, not one of 1..1"),
    (HEAD + ATOM.replace("0.1 1000", "-0.1 1000"), "atom 1 has diameter -0.1"),
    (HEAD + ATOM.replace("0.1 1000", "0.1 0"), "atom 1 has density 0"),
    (HEAD + ATOM.replace("0.1 1000", "0.1 nan"), "Atoms row 1: 'nan' is not finite"),
    (HEAD + ATOM.replace("0.5 0.5 0.5", "0.5 x 0.5"), "'x' is not a number"),
    (HEAD.replace("1 atoms", "2 atoms") + ATOM, "1 rows for the header's 2 atoms"),
    (HEAD.replace("1 atoms", "2 atoms") + ATOM + "1 1 0.1 1000 0 0 0\n", "appears twice"),
    (HEAD.replace("0 1 ylo", "1 1 ylo") + ATOM, "the box must have hi > lo"),
    (HEAD.replace("0 1 zlo zhi\n", "") + ATOM, "no 'zlo zhi' line"),
    (HEAD + "3 bonds\n" + ATOM, "'3 bonds': topology is not read"),
    (HEAD + "1 crystals\n" + ATOM, "header line '1 crystals' is not read"),
    (HEAD + ATOM + "\nBonds\n\n1 1 1 1\n", "the section 'Bonds' is not read"),
    (HEAD + ATOM + "\nVelocities\n\n2 0 0 0 0 0 0\n", "Velocities: its atom ids are not"),
    (HEAD + ATOM + ATOM, "the section 'Atoms' appears twice"),
])
def test_bad_files_are_refused_naming_what_is_wrong(tmp_path, text, message):
    with pytest.raises(ValueError, match=message.replace("(", r"\(").replace(".", r"\.")):
        _read(tmp_path, text)


def test_bad_arguments_name_the_argument(tmp_path, written):
    with pytest.raises(ValueError, match="units: = 'lj'"):
        _read(tmp_path, HEAD + ATOM, units="lj")
    with pytest.raises(ValueError, match="cannot be read"):
        read_data(tmp_path / "missing.data")
    data = _read(tmp_path, written[1])
    with pytest.raises(ValueError, match="materials: the data file has 2 atom types"):
        data.simulation(MATERIALS[:1], law="linear", dt=1e-8)
    with pytest.raises(ValueError, match="mass: comes from the data file"):
        data.simulation(MATERIALS, law="linear", dt=1e-8, mass=data.mass)


@pytest.mark.skipif(lammps_deck.lammps_executable() is None,
                    reason="LAMMPS (lmp) is not installed")
def test_a_packing_lammps_ran_and_wrote_is_lammps_state_in_graindem(tmp_path):
    """A frictionless packing, set moving, runs 200 steps in LAMMPS (``gran/hooke``), which
    writes its state with ``write_data`` and ``write_dump``. Read back, it has LAMMPS's
    pressure and contact count (and the dump the data file's scene, to the bit), and
    graindem's own 200 steps from the same start end at the same positions (to the round-off
    the two codes' trajectories share, ``tests/test_lammps_agreement.py``)."""
    base = packing(200, 5, fraction_max=0.72)
    rng = np.random.default_rng(1)
    undamped = g.LINEAR_GLASS.replace(damping=0.0, tangential_stiffness=0.0,
                                      tangential_damping=0.0)
    options = {"law": "linear", "dt": 2e-8, "units": g.SI}
    sim = g.Simulation(radius=base.radius, position=base.position, box=base.box,
                       velocity=rng.normal(0, 1e-3, (base.n, 3)), materials=[undamped],
                       **options)
    deck = lammps_deck.write_deck(sim, tmp_path, steps=200)
    deck.input.write_text(deck.input.read_text() + "write_data final.data\n"
                          "write_dump all custom final.dump id type radius x y z vx vy vz "
                          "modify format float %.17g\n")
    last = lammps_deck.run(deck, timeout=120).timed.rows[-1]
    assert last.step == 200
    read = read_data(tmp_path / "final.data").simulation([undamped], **options)
    assert abs(read.pressure() - last.pressure) <= 1e-10 * last.pressure
    assert len(read.contacts()["overlap"]) == last.contacts
    dumped = from_dump(read_dump(tmp_path / "final.dump")[-1]).simulation([undamped], **options)
    for name in ("radius", "position", "velocity"):
        assert np.array_equal(getattr(dumped, name), getattr(read, name)), name
    assert np.array_equal(dumped.stress(), read.stress())
    sim.run(200)
    wrapped = (read.position - sim.position) @ np.linalg.inv(sim.box).T
    wrapped = (wrapped - np.round(wrapped)) @ sim.box.T  # LAMMPS wraps into its box
    assert np.max(np.abs(wrapped)) <= 1e-10 * float(np.mean(sim.radius))


@pytest.mark.skipif(lammps_deck.lammps_executable() is None,
                    reason="LAMMPS (lmp) is not installed")
def test_the_example_measures_a_packing_lammps_prepared(tmp_path, monkeypatch, capsys):
    """``examples/lammps_packing.py``: LAMMPS compresses 125 spheres and stops them; read into
    graindem the state has LAMMPS's pressure and contacts, and once relaxed its moduli lie
    below their affine estimates, as they must at a stable minimum: the non-affine relaxation
    (H q = g, H ≥ 0) can only lower the energy of a strain below that of q = 0
    (``docs/linear_response.md``)."""
    monkeypatch.syspath_prepend(str(Path(__file__).resolve().parents[1] / "examples"))
    from lammps_packing import main

    row = main(["--cells", "5", "--out", str(tmp_path)])
    assert abs(row["read_pressure"] / row["lammps_pressure"] - 1) <= 1e-10
    assert row["read_contacts"] == row["lammps_contacts"] > 0
    assert row["relaxed"]
    assert 0 < row["shear_modulus"] <= row["shear_modulus_affine"]
    assert 0 < row["bulk_modulus"] <= row["bulk_modulus_affine"]
    assert (tmp_path / "moduli.csv").stat().st_size > 0
    assert "relative difference" in capsys.readouterr().out


EXAMPLE = lammps_deck.data_file(_scene(1))
"""A valid file, from which the property test below makes damaged ones."""

_TOKENS = ["", "0", "-1", "1e400", "nan", "inf", "x", "2.5", "# c", "Atoms", "Velocities",
           "Bonds", "3 bonds", "xy xz yz", "1 1 1 xy xz yz", "0 0 xlo xhi", "1 atom types",
           "atoms", "1 1 0.002 2500 0 0 0", "\t", "é"]


@settings(max_examples=int(os.environ.get("GRAINDEM_FUZZ_EXAMPLES", "200")), deadline=None,
          database=None, derandomize=os.environ.get("GRAINDEM_FUZZ_RANDOM") is None)
@given(edits=st.lists(st.tuples(st.integers(0, 10**6), st.sampled_from(["drop", "swap", "put"]),
                                st.sampled_from(_TOKENS)), min_size=1, max_size=6))
def test_a_damaged_file_is_read_or_refused_by_name_never_otherwise(tmp_path_factory, edits):
    """Lines dropped, duplicated or replaced, words replaced: ``read_data`` returns a scene of
    positive radii and densities, types in range and finite values, or raises ``ValueError``
    naming the file; nothing else escapes."""
    lines = EXAMPLE.splitlines()
    for position, edit, token in edits:
        k = position % len(lines)
        if edit == "drop":
            del lines[k]
        elif edit == "swap":
            lines.insert(k, lines[(k * 7 + 3) % len(lines)])
        else:
            words = lines[k].split() or [""]
            words[position % len(words)] = token
            lines[k] = " ".join(words)
        if not lines:
            lines = [""]
    path = tmp_path_factory.mktemp("fuzz") / "damaged.data"
    path.write_text("\n".join(lines) + "\n")
    try:
        data = read_data(path)
    except ValueError as e:
        assert str(path) in str(e)
        return
    assert np.all(data.radius > 0) and np.all(data.density > 0)
    assert np.all((data.type >= 0) & (data.type < data.types))
    for name in ("box", "position", "velocity", "angular_velocity"):
        assert np.all(np.isfinite(getattr(data, name))), name


@pytest.mark.skipif(shutil.which("liggghts") is None, reason="LIGGGHTS is not installed")
def test_a_liggghts_data_file_is_read(tmp_path):
    """LIGGGHTS 3.8 writes ``Atoms`` without a style comment (``atom_style granular``, the
    columns of LAMMPS's ``sphere``) and every number to 17 digits."""
    (tmp_path / "in.make").write_text(
        "atom_style granular\natom_modify map array\nboundary p p p\nnewton off\n"
        "communicate single vel yes\nunits si\n"
        "region box block 0 0.01 0 0.012 0 0.011 units box\ncreate_box 2 box\n"
        "create_atoms 1 single 0.005 0.005 0.005 units box\n"
        "create_atoms 2 single 0.002 0.003 0.004 units box\n"
        "set atom 1 diameter 0.002 density 2500\nset atom 2 diameter 0.0014 density 1200\n"
        "velocity all set 0.1 0 -0.2 units box\nwrite_data made.data\n")
    subprocess.run(["liggghts", "-in", "in.make", "-log", "none"], cwd=tmp_path, check=True,
                   capture_output=True, timeout=60)
    data = read_data(tmp_path / "made.data")
    assert np.array_equal(data.box, np.diag([0.01, 0.012, 0.011]))
    assert np.array_equal(data.radius, [0.001, 0.0007])
    assert np.array_equal(data.density, [2500.0, 1200.0])
    assert np.array_equal(data.type, [0, 1]) and data.types == 2
    assert np.array_equal(data.position, [[0.005, 0.005, 0.005], [0.002, 0.003, 0.004]])
    assert np.array_equal(data.velocity, [[0.1, 0.0, -0.2]] * 2)


_DUMP_COLUMNS = ("id", "type", "radius", "diameter", "x", "y", "z", "xu", "yu", "zu", "vx", "vy",
                 "vz", "omegax", "omegay", "omegaz", "density", "mass")


@settings(max_examples=int(os.environ.get("GRAINDEM_FUZZ_EXAMPLES", "200")), deadline=None,
          database=None, derandomize=os.environ.get("GRAINDEM_FUZZ_RANDOM") is None)
@given(columns=st.sets(st.sampled_from(_DUMP_COLUMNS), min_size=1),
       values=st.lists(st.sampled_from([0.0, -1.0, 1.0, 2.5, 1e-3, 1e300, float("nan"),
                                        float("inf"), 3.0]), min_size=1, max_size=40),
       boundary=st.sampled_from([("pp", "pp", "pp"), ("pp", "ff", "pp")]))
def test_any_dump_frame_is_read_or_refused_by_name_never_otherwise(columns, values, boundary):
    """Any set of columns with any values: ``from_dump`` returns a scene of positive radii,
    types in range and finite values, or raises ``ValueError`` naming the frame."""
    n = 3
    atoms = {c: np.array([values[(k * 7 + j) % len(values)] for j in range(n)])
             for k, c in enumerate(sorted(columns))}
    for c in ("id", "type"):
        if c in atoms:
            atoms[c] = np.clip(np.nan_to_num(atoms[c]), -9, 9).astype(np.int64)
    frame = DumpFrame(timestep=5, boundary=boundary, box=np.diag([1.0, 2.0, 3.0]),
                      origin=np.zeros(3), triclinic=False, atoms=atoms)
    try:
        data = from_dump(frame)
    except ValueError as e:
        assert str(e).startswith("dump frame at step 5: ")
        return
    assert np.all(data.radius > 0) and np.all(np.isfinite(data.radius))
    assert np.all((data.type >= 0) & (data.type < data.types))
    assert data.density is None or np.all(data.density > 0)
    for name in ("position", "velocity", "angular_velocity"):
        assert np.all(np.isfinite(getattr(data, name))), name
