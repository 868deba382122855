"""LAMMPS dump snapshots: the layout and the triclinic bounding box follow the LAMMPS manual
("dump" command; "Triclinic (non-orthogonal) simulation boxes"), and a frame read back gives the
scene again, rotated into LAMMPS's restricted box.

Values are written with 17 significant digits, which round-trip doubles exactly, so the
comparisons with what the writer computed are exact; the geometric invariants (volume,
fractional coordinates, distances) of a rotation hold to round-off, 1e-12 relative.
"""

from __future__ import annotations

import numpy as np
import pytest

from graindem import LINEAR_GLASS, THESIS, Simulation
from graindem import units as U
from graindem.io import format_frame, read_dump, write_dump
from graindem.io.lammps_dump import COLUMNS, bounds_line_values, lammps_box

TIGHT = 1e-12  # relative round-off of a rotation of O(1) numbers


SOFT = LINEAR_GLASS.replace(name="soft", stiffness=1e6)


def scene(box, n=40, seed=4):
    """n spheres of radius 0.2-0.3 mm at jittered cells of a 4×4×3 grid of the box, two
    materials, random velocities."""
    rng = np.random.default_rng(seed)
    h = np.diag(box) if np.ndim(box) == 1 else np.asarray(box, dtype=float)
    cells = np.stack(np.meshgrid(np.arange(4), np.arange(4), np.arange(3), indexing="ij"),
                     -1).reshape(-1, 3)[rng.permutation(48)[:n]]
    s = (cells + rng.uniform(0.3, 0.7, (n, 3))) / [4, 4, 3]
    return Simulation(radius=rng.uniform(2e-4, 3e-4, n), position=s @ h.T,
                      velocity=rng.normal(0, 0.1, (n, 3)), materials=[LINEAR_GLASS, SOFT],
                      material=rng.integers(0, 2, n), law="linear", dt=1e-9, box=box,
                      skin=1e-5)


def general_box():
    # Columns are the box vectors; not upper triangular, so the writer must rotate.
    return np.array([[10e-3, 1.5e-3, -0.8e-3], [0.7e-3, 9e-3, 1.1e-3], [-0.4e-3, 0.6e-3, 11e-3]])


def test_the_lammps_manual_examples_of_tilted_boxes():
    """Bounding boxes of the two tilted boxes discussed with the manual's formulas: a box of
    lx = 9.838049, ly = 8.52, lz = 15 with xy = 4.91902 has x bounds 0 .. 14.757069; one with
    xy = −5.9141 has x bounds −5.9141 .. lx."""
    r = np.array([[9.838049, 4.91902, 0.0], [0.0, 8.52, 0.0], [0.0, 0.0, 15.0]])
    assert np.allclose(bounds_line_values(r),
                       [[0.0, 14.757069, 4.91902], [0.0, 8.52, 0.0], [0.0, 15.0, 0.0]],
                       rtol=0, atol=1e-12)
    r = np.array([[11.8282, -5.9141, 0.0], [0.0, 10.2435, 0.0], [0.0, 0.0, 28.9731]])
    assert np.allclose(bounds_line_values(r)[0], [-5.9141, 11.8282, -5.9141], rtol=0,
                       atol=1e-12)
    # xz and yz enter x and y bounds: min/max over 0, xy, xz, xy + xz and over 0, yz.
    r = np.array([[4.0, 1.0, -3.0], [0.0, 5.0, -2.0], [0.0, 0.0, 6.0]])
    assert np.allclose(bounds_line_values(r, origin=(1.0, 2.0, 3.0)),
                       [[1.0 - 3.0, 1.0 + 4.0 + 1.0, 1.0], [2.0 - 2.0, 2.0 + 5.0, -3.0],
                        [3.0, 9.0, -2.0]], rtol=0, atol=1e-12)


def test_the_qr_rotation_gives_a_restricted_box():
    h = general_box()
    q, r = lammps_box(h)
    assert np.allclose(q @ r, h, rtol=0, atol=TIGHT * 1e-2)
    assert np.allclose(q.T @ q, np.eye(3), rtol=0, atol=TIGHT)
    assert np.linalg.det(q) == pytest.approx(1.0, abs=TIGHT)
    assert r[1, 0] == r[2, 0] == r[2, 1] == 0.0 and np.all(np.diag(r) > 0)


def test_a_triclinic_frame_has_the_dump_custom_layout(tmp_path):
    sim = scene(general_box())
    sim.run(3)
    lines = format_frame(sim).splitlines()
    assert lines[0] == "ITEM: TIMESTEP" and lines[1] == "3"
    assert lines[2] == "ITEM: NUMBER OF ATOMS" and lines[3] == str(sim.n)
    assert lines[4] == "ITEM: BOX BOUNDS xy xz yz pp pp pp"
    assert all(len(line.split()) == 3 for line in lines[5:8])
    assert lines[8] == "ITEM: ATOMS id type radius x y z vx vy vz fx fy fz"
    assert len(lines) == 9 + sim.n
    assert [int(line.split()[0]) for line in lines[9:]] == list(range(1, sim.n + 1))


def test_a_triclinic_frame_reads_back_as_the_rotated_scene(tmp_path):
    sim = scene(general_box())
    sim.velocity_gradient = [[0.0, 50.0, 0.0], [0.0, -20.0, 0.0], [10.0, 0.0, 20.0]]
    sim.run(5)
    path = write_dump(sim, tmp_path / "snap.dump")
    (frame,) = read_dump(path)
    h, x, r_part = sim.box, sim.position, sim.radius
    assert frame.timestep == 5 and frame.triclinic and frame.boundary == ("pp", "pp", "pp")
    assert np.array_equal(frame.origin, np.zeros(3))
    box = frame.box
    assert box[1, 0] == box[2, 0] == box[2, 1] == 0.0
    assert np.linalg.det(box) == pytest.approx(np.linalg.det(h), rel=TIGHT)
    a = frame.atoms
    assert list(a) == list(COLUMNS)
    assert np.array_equal(a["id"], np.arange(1, sim.n + 1))
    assert np.array_equal(a["type"], sim.material + 1)
    assert np.array_equal(a["radius"], r_part)
    xd = np.column_stack([a["x"], a["y"], a["z"]])
    # Fractional coordinates and all distances are those of the scene.
    assert np.allclose(np.linalg.solve(box, xd.T), np.linalg.solve(h, x.T), rtol=0, atol=TIGHT)
    d_scene = np.linalg.norm(x[:, None] - x[None], axis=-1)
    d_dump = np.linalg.norm(xd[:, None] - xd[None], axis=-1)
    assert np.allclose(d_dump, d_scene, rtol=TIGHT, atol=TIGHT * h.max())
    # Velocities are the lab-frame ones, v + L x, rotated like the positions.
    v_lab = sim.velocity + x @ sim.velocity_gradient.T
    vd = np.column_stack([a["vx"], a["vy"], a["vz"]])
    assert np.allclose(np.linalg.norm(vd, axis=1), np.linalg.norm(v_lab, axis=1), rtol=TIGHT)
    assert np.allclose(vd @ xd.T, v_lab @ x.T, rtol=1e-10, atol=1e-20)
    fd = np.column_stack([a["fx"], a["fy"], a["fz"]])
    assert np.allclose(np.linalg.norm(fd, axis=1), np.linalg.norm(sim.force, axis=1), rtol=TIGHT,
                       atol=1e-30)


def test_an_orthogonal_box_and_an_open_scene(tmp_path):
    sim = scene([6e-3, 7e-3, 8e-3])
    lines = format_frame(sim).splitlines()
    assert lines[4] == "ITEM: BOX BOUNDS pp pp pp"
    assert [line.split() for line in lines[5:8]] == [["0", "0.0060000000000000001"],
                                                     ["0", "0.0070000000000000001"],
                                                     ["0", "0.0080000000000000002"]]
    (frame,) = read_dump(write_dump(sim, tmp_path / "o.dump"))
    assert not frame.triclinic
    assert np.array_equal(frame.box, np.diag([6e-3, 7e-3, 8e-3]))
    assert np.array_equal(frame.atoms["x"], sim.position[:, 0])

    x = np.array([[0.0, 0.0, 0.0], [3e-3, 1e-3, -2e-3]])
    open_sim = Simulation(radius=[1e-3, 5e-4], position=x, materials=[LINEAR_GLASS], dt=1e-8)
    (frame,) = read_dump(write_dump(open_sim, tmp_path / "open.dump"))
    assert frame.boundary == ("ff", "ff", "ff")
    assert np.allclose(frame.origin, [-1e-3, -1e-3, -2.5e-3], rtol=0, atol=1e-18)
    assert np.allclose(np.diag(frame.box), [3.5e-3 + 1e-3, 2e-3 + 0.5e-3, 3.5e-3], rtol=1e-12)
    assert np.array_equal(frame.atoms["vx"], [0.0, 0.0])


def test_relative_velocities_and_other_units(tmp_path):
    sim = scene([6e-3, 7e-3, 8e-3])
    sim.velocity_gradient = np.diag([-100.0, 50.0, 50.0])
    (frame,) = read_dump(write_dump(sim, tmp_path / "r.dump", affine=False, units=THESIS))
    assert np.array_equal(frame.atoms["vx"], THESIS.to_engine(sim.velocity[:, 0], U.VELOCITY))
    assert np.array_equal(frame.atoms["radius"], THESIS.to_engine(sim.radius, U.LENGTH))


def test_frames_append_and_a_cut_last_frame_is_reported(tmp_path):
    sim = scene([6e-3, 7e-3, 8e-3])
    path = tmp_path / "movie.dump"
    write_dump(sim, path)
    for _ in range(2):
        sim.run(2)
        write_dump(sim, path, append=True)
    frames = read_dump(path)
    assert [f.timestep for f in frames] == [0, 2, 4]
    assert np.array_equal(frames[-1].atoms["x"], sim.position[:, 0])
    text = path.read_text()
    path.write_text(text[: len(text) - 200])
    with pytest.raises(ValueError, match="ends inside ATOMS"):
        read_dump(path)
    path.write_text("ITEM: TIMESTEP\n0\nITEM: BOX BOUNDS pp pp pp\n")
    with pytest.raises(ValueError, match="NUMBER OF ATOMS"):
        read_dump(path)
