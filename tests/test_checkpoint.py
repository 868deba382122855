"""Checkpoints restart a run bit for bit, and damaged or foreign files are refused by name.

Exactness is the claim, so every comparison here is bitwise (``tobytes``), not within a
tolerance: the engine sums forces in a fixed order and a restart rebuilds the neighbour list from
the saved reference, so nothing may differ.
"""

from __future__ import annotations

import json
import zipfile

import numpy as np
import pytest

import graindem.io.checkpoint as checkpoint_module
from graindem import GLASS, LINEAR_GLASS, RUBBER_1, Bond, Simulation, UnitSystem
from graindem.io import CheckpointError, load_checkpoint, read_checkpoint, save_checkpoint

SIDE = 6            # particles per lattice row: 216 in all
SPACING = 2.05e-3   # lattice spacing [m], radii in [0.8, 1.0] mm: a gas without overlaps


def lattice(seed: int):
    rng = np.random.default_rng(seed)
    g = np.stack(np.meshgrid(*[np.arange(SIDE)] * 3, indexing="ij"), -1).reshape(-1, 3)
    x = (g + 0.5) * SPACING + rng.uniform(-2e-5, 2e-5, g.shape)
    r = rng.uniform(0.8e-3, 1.0e-3, len(g))
    v = rng.normal(0.0, 0.5, g.shape)
    return x, r, v


def periodic_packing(threads: int = 0) -> Simulation:
    """A frictional packing made by compressing a gas (L = −2500 I s⁻¹ for 8000 steps: the
    volume fraction goes from 0.36 to 0.36·e^0.6 ≈ 0.65, past jamming)."""
    x, r, v = lattice(1)
    sim = Simulation(radius=r, position=x, velocity=v, law="linear", dt=1e-8,
                     materials=[LINEAR_GLASS.replace(friction=0.5)], box=[SIDE * SPACING] * 3,
                     skin=5e-5, background_damping=0.1, threads=threads)
    sim.velocity_gradient = -2500.0 * np.eye(3)
    sim.run(8000)
    return sim


def open_cluster() -> Simulation:
    """A frictionless cluster in open space, every sphere thrown at its centre at 20 m/s."""
    x, r, v = lattice(2)
    towards = x - x.mean(axis=0)
    v = v - 20.0 * towards / np.linalg.norm(towards, axis=1)[:, None]
    return Simulation(radius=r, position=x, velocity=v, law="linear", dt=1e-8,
                      materials=[LINEAR_GLASS], skin=5e-5)


def final_state(sim: Simulation) -> dict[str, bytes]:
    s = sim._engine.export_state()
    out = {k: np.asarray(s[k]).tobytes() for k in
           ("position", "velocity", "angular_velocity", "force", "torque", "spring_i", "spring_j",
            "spring", "velocity_gradient")}
    out["box"] = b"" if s["box"] is None else s["box"].tobytes()
    out["step_time"] = np.array([s["step"], s["time"]]).tobytes()
    return out


def restart_matches(make, prepare, before: int, after: int, tmp_path, threads=None):
    """Runs ``before`` steps, saves, runs ``after`` more; a fresh load of the file runs ``after``
    steps too. Returns both simulations and the neighbour-build counts of the first."""
    sim = make()
    prepare(sim)
    builds = [sim.neighbor_builds]
    sim.run(before)
    builds.append(sim.neighbor_builds)
    path = save_checkpoint(sim, tmp_path / "state.npz")
    springs_at_save = len(sim._engine.export_state()["spring_i"])
    sim.run(after)
    builds.append(sim.neighbor_builds)
    restarted = load_checkpoint(path, threads=threads)
    restarted.run(after)
    return sim, restarted, builds, springs_at_save


def test_a_frictional_packing_in_a_deforming_box_restarts_bit_for_bit(tmp_path):
    def prepare(sim):
        # Compression with shear: a non-zero, non-symmetric velocity gradient.
        sim.velocity_gradient = [[-100.0, 400.0, 0.0], [0.0, -50.0, 60.0], [30.0, 0.0, -80.0]]
        sim.dt = 0.8e-8          # setters before the checkpoint must be saved too
        sim.background_damping = 0.2
        sim.rotational_damping = 3e-9

    sim, restarted, builds, springs = restart_matches(periodic_packing, prepare, 1500, 1500,
                                                      tmp_path, threads=1)
    # The scene exercises what a restart must carry: neighbour rebuilds on both sides of the
    # checkpoint, hundreds of sticking springs, a box that moved.
    assert builds[1] > builds[0] and builds[2] > builds[1], builds
    assert springs > 300
    assert not np.array_equal(sim.box, np.diag([SIDE * SPACING] * 3))
    assert restarted.dt == sim.dt and restarted.background_damping == sim.background_damping
    assert restarted.rotational_damping == sim.rotational_damping
    assert final_state(restarted) == final_state(sim)


def test_saving_does_not_perturb_the_run(tmp_path):
    a = periodic_packing()
    b = periodic_packing()
    a.run(500)
    save_checkpoint(a, tmp_path / "a.npz")
    a.run(500)
    b.run(1000)
    assert final_state(a) == final_state(b)


def test_an_open_frictionless_cluster_restarts_bit_for_bit(tmp_path):
    sim, restarted, builds, _ = restart_matches(open_cluster, lambda s: None, 2500, 2500,
                                                tmp_path)
    assert builds[1] > builds[0] and builds[2] > builds[1], builds
    assert len(sim.contacts()["i"]) > 0
    assert restarted.box is None
    assert final_state(restarted) == final_state(sim)


def test_every_construction_input_survives(tmp_path):
    """Two Hertz materials with Mindlin friction, a bond, a fixed sphere, gravity, the predicted
    integrator, clamped attraction and a unit system of its own: the rebuilt simulation has the
    same inputs and continues bit for bit."""
    x, r, v = lattice(3)
    rubbery = RUBBER_1.replace(friction=0.3, friction_dynamic=0.2)
    fixed = np.zeros(len(r), dtype=bool)
    fixed[5] = True
    sim = Simulation(radius=r, position=x, velocity=v, materials=[GLASS.replace(friction=0.4),
                                                                  rubbery],
                     material=np.arange(len(r)) % 2, law="hertz", tangential="mindlin",
                     attraction="clamped", integrator="velocity_verlet_predicted",
                     gravity=(0.0, 0.0, -9.81), fixed=fixed, dt=5e-9, skin=5e-5,
                     bonds=[Bond(0, 1, stiffness=1e3, rest_length=2.05e-3, damping=0.01)],
                     units=UnitSystem(mass=1e-6, length=1e-3, time=1e-5), max_overlap_fraction=0.4)
    sim.run(300)
    path = save_checkpoint(sim, tmp_path / "all.npz")
    again = load_checkpoint(path)
    for key, value in sim._spec.items():
        got = again._spec[key]
        assert np.array_equal(got, value) if isinstance(value, np.ndarray) else got == value, key
    sim.run(300)
    again.run(300)
    assert final_state(again) == final_state(sim)


def test_the_random_generator_state_travels_with_the_checkpoint(tmp_path):
    sim = open_cluster()
    for rng in (np.random.default_rng(7), np.random.Generator(np.random.MT19937(7))):
        rng.normal(size=5)
        save_checkpoint(sim, tmp_path / "r.npz", rng=rng, metadata={"phase": "relax", "k": 3})
        ck = read_checkpoint(tmp_path / "r.npz")
        assert np.array_equal(ck.rng().normal(size=10), rng.normal(size=10))
        assert ck.metadata == {"phase": "relax", "k": 3}
    save_checkpoint(sim, tmp_path / "none.npz")
    assert read_checkpoint(tmp_path / "none.npz").rng() is None


def test_bad_arguments_name_the_field(tmp_path):
    sim = open_cluster()
    with pytest.raises(ValueError, match="metadata"):
        save_checkpoint(sim, tmp_path / "x.npz", metadata={"f": float("nan")})
    with pytest.raises(ValueError, match="rng"):
        save_checkpoint(sim, tmp_path / "x.npz", rng=42)
    with pytest.raises(ValueError, match="sim"):
        save_checkpoint(object(), tmp_path / "x.npz")
    assert not (tmp_path / "x.npz").exists()


# ---- damaged and foreign files ------------------------------------------------------------------


@pytest.fixture(scope="module")
def good_file(tmp_path_factory):
    sim = open_cluster()
    sim.run(200)
    path = tmp_path_factory.mktemp("ck") / "good.npz"
    save_checkpoint(sim, path)
    return path


def reason(path):
    with pytest.raises(CheckpointError) as info:
        read_checkpoint(path)
    assert isinstance(info.value, ValueError)
    assert str(path) in str(info.value)
    return info.value


def test_a_missing_file_is_not_a_damaged_checkpoint(tmp_path):
    with pytest.raises(FileNotFoundError, match="nowhere.npz"):
        load_checkpoint(tmp_path / "nowhere.npz")


def test_a_truncated_file_is_reported_truncated(good_file, tmp_path):
    data = good_file.read_bytes()
    for cut in (0, 3, 100, len(data) // 2, len(data) - 30, len(data) - 1):
        bad = tmp_path / f"cut{cut}.npz"
        bad.write_bytes(data[:cut])
        err = reason(bad)
        assert err.kind == "truncated", (cut, err)


def test_foreign_files_are_reported_foreign(good_file, tmp_path):
    text = tmp_path / "notes.npz"
    text.write_text("ITEM: TIMESTEP\n0\n")
    assert reason(text).kind == "foreign"
    plain = tmp_path / "plain.npz"
    np.savez(plain, position=np.zeros((3, 3)))
    assert "without a graindem header" in str(reason(plain))
    npy = tmp_path / "array.npz"
    with open(npy, "wb") as f:
        np.save(f, np.zeros(3))
    assert reason(npy).kind == "foreign"
    other = tmp_path / "other.npz"
    np.savez(other, header=np.frombuffer(b'{"format":"someone-else","version":1}', np.uint8))
    assert "someone-else" in str(reason(other))


def rewrite(src, dst, change):
    """Copies the archive member by member, letting ``change(name, array)`` alter arrays; the
    result is a valid zip with valid CRCs."""
    with np.load(src, allow_pickle=False) as z:
        members = {k: z[k] for k in z.files}
    np.savez(dst, **{k: change(k, a) for k, a in members.items()})


def test_a_changed_array_in_a_valid_archive_fails_the_checksum(good_file, tmp_path):
    bad = tmp_path / "edited.npz"

    def nudge(name, a):
        if name == "state/velocity":
            a = a.copy()
            a[7, 1] = np.nextafter(a[7, 1], np.inf)
        return a

    rewrite(good_file, bad, nudge)
    err = reason(bad)
    assert err.kind == "corrupt" and "checksum" in str(err)


def test_a_newer_version_is_refused_by_version(good_file, tmp_path):
    bad = tmp_path / "future.npz"

    def bump(name, a):
        if name != "header":
            return a
        h = json.loads(a.tobytes())
        h["version"] = checkpoint_module.VERSION + 1
        return np.frombuffer(checkpoint_module._canonical(h), np.uint8)

    rewrite(good_file, bad, bump)
    assert reason(bad).kind == "version"


def test_flipped_bytes_are_reported_corrupt(good_file, tmp_path):
    """A flip inside any member's data is caught (zip CRC, then SHA-256). A flip anywhere else in
    the file either raises or leaves the decoded checkpoint identical (e.g. a zip timestamp):
    damage never loads silently as a different state."""
    data = bytearray(good_file.read_bytes())
    original = read_checkpoint(good_file)
    spans = []  # (offset, size) of each member's data, after its local header
    with zipfile.ZipFile(good_file) as z:
        for info in z.infolist():
            local = data[info.header_offset:info.header_offset + 30]
            name_len = int.from_bytes(local[26:28], "little")
            extra_len = int.from_bytes(local[28:30], "little")
            spans.append((info.header_offset + 30 + name_len + extra_len, info.compress_size))
    rng = np.random.default_rng(3)
    inside = [int(start + rng.integers(size)) for start, size in spans]
    anywhere = [int(p) for p in rng.integers(0, len(data), 60)]
    for k, at in enumerate(inside + anywhere):
        flipped = bytearray(data)
        flipped[at] ^= 1 << int(rng.integers(8))
        bad = tmp_path / f"flip{k}.npz"
        bad.write_bytes(bytes(flipped))
        try:
            got = read_checkpoint(bad)
        except CheckpointError as err:
            assert err.kind in ("corrupt", "truncated", "foreign"), err
            if at in inside:
                assert err.kind == "corrupt", (at, err)
            continue
        assert at not in inside, at
        assert got.header == original.header
        assert all(np.array_equal(got.arrays[n], original.arrays[n]) for n in original.arrays)
