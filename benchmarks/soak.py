"""Soak run: a dense frictional packing stepped for a million steps without background damping.

The packing: N spheres of the linear glass of Table 5.1 (k = 1e8 N/m, γ = 1 kg/s, k_t = 2e7 N/m,
γ_t = 0.2 kg/s) with friction μ = 0.5, radii uniform around ⟨r⟩ = 1 mm (W = 1.5), drawn as a gas
at ν = 0.3 in a periodic cube, compressed to ν = 0.59 (just above jamming for μ = 0.5:
the pressure jumps from ~1e4 Pa at 0.58 to ~3e8 Pa) by small affine steps (``deform_box_to``)
under the background damping γ_b = 0.1 kg/s of §3.2.5, and relaxed. Δt = 1e-8 s (Tables 5.1,
5.2), about t_c/45 for the lightest pair (eq. 3.4).

The soak: γ_b = 0, the whole packing given a uniform velocity U (a Galilean boost, so that
every sphere streams through the periodic faces many times) and, at the start of each of
``episodes`` equal episodes, a random velocity fluctuation of zero mean mass flux
(``kick`` m/s r.m.s.) that the contact dashpots and friction then dissipate. Recorded every
``record_every`` steps:

- the particle count and that every centre lies in the cell up to half a skin (positions are
  wrapped at each neighbour-list rebuild, and the list is rebuilt before any sphere moves more
  than half the skin from its wrapped reference);
- the total momentum P = Σ m v. Contact forces act in equal and opposite pairs and there is no
  body force, so dP/dt = 0 exactly; in floating point each step changes P by round-off only.
  The bound used here is ε Σ_i |m_i v_i| per step, ε = 2.2e-16 (a kick v += F Δt/m rounds each
  velocity by at most ε |v|), so after n steps |P(n) − P(0)| ≤ n ε Σ|m v|; the kicks at the
  episode starts set P again and the drift is counted from the momentum each kick leaves;
- the energies: kinetic energy of the fluctuations E_k − |P|²/(2M), the rotational and the
  elastic energies, their sum E and the dissipated energy E(episode start) − E(t);
- the resident memory (VmRSS of /proc/self/status) and the wall time.

Run:  ``python benchmarks/soak.py --steps 1000000 --out /tmp/soak.json --figure
docs/figures/soak.png`` (about 3 minutes per million steps of 300 spheres on one core).
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from graindem import BACKGROUND_DAMPING, LINEAR_GLASS, THESIS_TIME_STEP, Simulation
from graindem.packing import random_sample

EPS = float(np.finfo(float).eps)
FRICTION = 0.5
MATERIAL = LINEAR_GLASS.replace(friction=FRICTION, name="glass (Table 5.1), mu = 0.5")


def rss_bytes() -> int:
    """Resident set size of this process [bytes], from /proc/self/status."""
    for line in Path("/proc/self/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1]) * 1024
    raise RuntimeError("/proc/self/status has no VmRSS line")


def prepare(n: int = 300, *, volume_fraction: float = 0.59, seed: int = 1,
            compress_steps: int = 300, steps_per_increment: int = 100,
            relax_steps: int = 20_000, threads: int = 1) -> Simulation:
    """A dense frictional packing: a gas at ν = 0.3 compressed to ``volume_fraction`` in
    ``compress_steps`` affine increments (each followed by ``steps_per_increment`` damped
    steps), then relaxed for ``relax_steps`` with γ_b = 0.1 kg/s."""
    sample = random_sample(n, mean_radius=1e-3, polydispersity=1.5, materials=[MATERIAL],
                           seed=seed)
    sim = sample.simulation(law="linear", dt=THESIS_TIME_STEP,
                            background_damping=BACKGROUND_DAMPING, threads=threads)
    h0 = sim.box.copy()
    nu0 = sim.volume_fraction()
    for k in range(1, compress_steps + 1):
        nu = nu0 + (volume_fraction - nu0) * k / compress_steps
        sim.deform_box_to(h0 * (nu0 / nu) ** (1.0 / 3.0))
        sim.run(steps_per_increment)
    sim.run(relax_steps)
    return sim


def kick(sim: Simulation, rms: float, boost: np.ndarray, rng: np.random.Generator) -> None:
    """Sets v = U + ξ − Σ m ξ / M with ξ Gaussian of r.m.s. ``rms`` per component, and ω = 0."""
    m = sim.mass
    xi = rng.normal(0.0, rms, (sim.n, 3))
    xi -= (m[:, None] * xi).sum(axis=0) / m.sum()
    sim.velocity = boost + xi
    sim.angular_velocity = np.zeros((sim.n, 3))


def cell_excursion(sim: Simulation) -> float:
    """How far the centres lie outside the cell, in units of half the skin (≤ 1 is inside)."""
    h = sim.box
    s = np.linalg.solve(h, sim.position.T).T
    outside = np.maximum(-s, s - 1.0).clip(min=0.0)
    widths = np.abs(np.linalg.det(h)) / np.linalg.norm(
        np.cross(h[:, [1, 2, 0]].T, h[:, [2, 0, 1]].T), axis=1)
    half_skin = 0.5 * 0.1 * float(np.mean(sim.radius))
    return float((outside * widths).max() / half_skin)


@dataclass
class Record:
    step: int
    wall: float
    n: int
    momentum: list[float]
    momentum_drift: float
    momentum_bound: float
    abs_momentum: float
    kinetic_fluct: float
    rotational: float
    elastic: float
    energy: float
    dissipated: float
    excursion: float
    contacts: int
    rss: int
    neighbor_builds: int


def soak(sim: Simulation, *, steps: int, episodes: int, record_every: int,
         boost=(3.0, 2.0, 1.0), kick_rms: float = 1.0, seed: int = 2,
         log=None) -> list[Record]:
    """Runs the soak of the module doc; returns the records (one at each episode start, then
    one every ``record_every`` steps)."""
    rng = np.random.default_rng(seed)
    u = np.asarray(boost, float)
    sim.background_damping = 0.0
    mass = float(sim.mass.sum())
    n0 = sim.n
    chunks = max(steps // episodes // record_every, 1)
    records: list[Record] = []
    t0 = time.perf_counter()
    done = 0
    drift_before = bound_before = 0.0  # accumulated over the finished episodes

    def record(p0, bound, e0) -> Record:
        p = sim.momentum()
        e = sim.energies()
        fluct = e["kinetic_translational"] - float(p @ p) / (2 * mass)
        elastic = e["elastic_normal"] + e["elastic_tangential"]
        total = fluct + e["kinetic_rotational"] + elastic
        r = Record(
            step=done, wall=time.perf_counter() - t0, n=sim.n, momentum=p.tolist(),
            momentum_drift=drift_before + float(np.linalg.norm(p - p0)),
            momentum_bound=bound_before + bound, abs_momentum=abs_momentum(sim),
            kinetic_fluct=fluct, rotational=e["kinetic_rotational"], elastic=elastic,
            energy=total, dissipated=(total if e0 is None else e0) - total,
            excursion=cell_excursion(sim), contacts=len(sim.contacts()["i"]), rss=rss_bytes(),
            neighbor_builds=sim.neighbor_builds)
        if r.n != n0:
            raise AssertionError(f"particle count changed: {r.n} != {n0}")
        records.append(r)
        if log:
            log(r)
        return r

    for _ in range(episodes):
        kick(sim, kick_rms, u, rng)
        p0 = sim.momentum()
        bound = 0.0
        e0 = record(p0, bound, None).energy
        for _ in range(chunks):
            sim.run(record_every)
            done += record_every
            bound += record_every * EPS * abs_momentum(sim)
            last = record(p0, bound, e0)
        drift_before = last.momentum_drift
        bound_before = last.momentum_bound
    return records


def abs_momentum(sim: Simulation) -> float:
    """Σ_i |m_i v_i| summed over components [kg m/s]."""
    return float(np.sum(sim.mass[:, None] * np.abs(sim.velocity)))


def engine_rss(sim: Simulation, *, steps: int, every: int, seed: int = 2) -> np.ndarray:
    """The soak's boost and one kick, then ``steps`` steps with only VmRSS sampled every
    ``every`` steps into a preallocated array (no Python object grows meanwhile)."""
    sim.background_damping = 0.0
    kick(sim, 1.0, np.array([3.0, 2.0, 1.0]), np.random.default_rng(seed))
    samples = np.zeros(steps // every + 1, dtype=np.int64)
    samples[0] = rss_bytes()
    for k in range(1, len(samples)):
        sim.run(every)
        samples[k] = rss_bytes()
    return samples


def summary(records: list[Record]) -> dict:
    """The figures quoted in docs/reliability.md."""
    rss = np.array([r.rss for r in records], float)
    after_warmup = rss[len(rss) // 10:]
    return {
        "steps": records[-1].step,
        "wall_s": records[-1].wall,
        "particles": records[-1].n,
        "max_momentum_drift": max(r.momentum_drift for r in records),
        "momentum_bound": records[-1].momentum_bound,
        "momentum": records[-1].momentum,
        "max_excursion_half_skins": max(r.excursion for r in records),
        "rss_first_MiB": rss[0] / 2**20,
        "rss_last_MiB": rss[-1] / 2**20,
        "rss_growth_after_first_tenth_MiB": (after_warmup.max() - after_warmup.min()) / 2**20,
        "neighbor_builds": records[-1].neighbor_builds,
        "energy_first_J": records[0].energy,
        "energy_last_J": records[-1].energy,
    }


def plot(records: list[Record], path: Path, episode_steps: int) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    records = [r for r in records if r.step > 0]
    step = np.array([r.step for r in records])
    fig, ax = plt.subplots(3, 1, figsize=(7, 8), sharex=True)
    ax[0].semilogy(step, [r.momentum_drift for r in records], label="|P(t) − P₀|")
    ax[0].semilogy(step, [r.momentum_bound for r in records], "--", label="n ε Σ|m v|")
    ax[0].set_ylabel("momentum drift [kg m/s]")
    ax[0].legend()
    ax[1].semilogy(step, [r.kinetic_fluct + r.rotational for r in records], label="kinetic")
    ax[1].semilogy(step, [r.elastic for r in records], label="elastic")
    ax[1].set_ylabel("energy [J]")
    ax[1].legend()
    for k in range(0, int(step[-1]) + 1, episode_steps):
        ax[1].axvline(k, color="0.85", lw=0.5)
    rss = np.array([r.rss for r in records]) / 2**20
    ax[2].plot(step, rss)
    ax[2].set_ylim(rss.min() - 2, rss.max() + 2)
    ax[2].set_ylabel("RSS [MiB]")
    ax[2].set_xlabel("step")
    fig.suptitle(f"soak: {records[-1].n} frictional spheres, no background damping")
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--particles", type=int, default=300)
    ap.add_argument("--steps", type=int, default=1_000_000)
    ap.add_argument("--episodes", type=int, default=10)
    ap.add_argument("--record-every", type=int, default=10_000)
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--out", type=Path, default=Path("/tmp/soak.json"))
    ap.add_argument("--figure", type=Path, default=None)
    ap.add_argument("--rss-only", action="store_true",
                    help="run the same soak keeping nothing but RSS samples in a preallocated "
                         "array, to tell the engine's memory from the records'")
    args = ap.parse_args(argv)
    t = time.perf_counter()
    rss0 = rss_bytes()
    sim = prepare(args.particles, threads=args.threads)
    print(f"prepared {sim.n} spheres at nu = {sim.volume_fraction():.4f}, "
          f"P = {sim.pressure():.4e} Pa in {time.perf_counter() - t:.1f} s "
          f"(RSS {rss0 / 2**20:.1f} -> {rss_bytes() / 2**20:.1f} MiB)", flush=True)

    if args.rss_only:
        samples = engine_rss(sim, steps=args.steps, every=args.record_every)
        tenth = samples[len(samples) // 10:]
        print(f"RSS first {samples[0] / 2**20:.3f} MiB, last {samples[-1] / 2**20:.3f} MiB, "
              f"range after the first tenth {(tenth.max() - tenth.min()) / 2**10:.0f} KiB, "
              f"{sim.neighbor_builds} neighbour builds")
        return 0

    def log(r: Record) -> None:
        print(f"step {r.step:>8d}  drift {r.momentum_drift:.3e} (bound {r.momentum_bound:.3e})"
              f"  E {r.energy:.4e} J  excursion {r.excursion:.3f}  RSS {r.rss / 2**20:.1f} MiB"
              f"  wall {r.wall:.0f} s", flush=True)

    records = soak(sim, steps=args.steps, episodes=args.episodes,
                   record_every=args.record_every, log=log)
    s = summary(records)
    args.out.write_text(json.dumps({"summary": s, "records": [r.__dict__ for r in records]},
                                   indent=1))
    print(json.dumps(s, indent=1))
    if args.figure:
        plot(records, args.figure, args.steps // args.episodes)
    ok = s["max_momentum_drift"] <= s["momentum_bound"] and s["max_excursion_half_skins"] <= 1.0
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
