"""Thesis §2.7.2: three masses joined by springs between two walls, along x, dimensionless.

m = 1, k = 1, x_e = 2; the masses start at rest at x_e, 2x_e, 3x_e; Δt = 0.01, t_f = 15. As in
Appendix A.1.2 the walls are two fixed particles at 0 and 5x_e (the right wall was "moved by
x_w = x_e"), so there are four springs and the equilibrium is 2.5, 5, 7.5. The chain moves in
its three normal modes, ω_k = 2 sqrt(k/m) sin(kπ/8), k = 1..3.

The frequencies are fitted from the trajectories by ESPRIT (the shift invariance of the
signal subspace of a block Hankel matrix of the three displacements): 15 time units hold only
1.8 periods of the slowest mode, too few for an FFT to separate 0.765, 1.414 and 1.848. The
fit returns the frequencies at which velocity Verlet samples each mode,
ω̃ = (2/Δt) arcsin(ωΔt/2), to rounding.
"""

from __future__ import annotations

from pathlib import Path

import _scene_tools as tools
import numpy as np

import graindem
from graindem import analytic

MASS, STIFFNESS, REST = 1.0, 1.0, 2.0
N = 3
WALLS = (0.0, 5 * REST)
DT, TOTAL_TIME = 0.01, 15.0
FIT_EVERY = 10
"""The fit uses every 10th sample (151 samples, Δt_fit = 0.1)."""
FIT_ACCURACY = 1e-9
"""Relative accuracy of ESPRIT on noise-free sampled sinusoids (rounding amplified by the
conditioning of the signal subspace); measured ~1e-14."""


def fitted_frequencies(t: np.ndarray, signals: np.ndarray, n_modes: int) -> np.ndarray:
    """ESPRIT: the angular frequencies of ``n_modes`` sinusoids plus a constant common to the
    columns of ``signals`` (T, C), uniformly sampled at ``t``. The rank 2n+1 signal subspace
    U of the stacked Hankel matrices satisfies U[1:] = U[:−1] Φ, and Φ's eigenvalues are
    e^{±iωΔt} and 1."""
    dt = t[1] - t[0]
    rows = len(t) // 2
    hankel = np.hstack([np.lib.stride_tricks.sliding_window_view(signals[:, c], rows).T
                        for c in range(signals.shape[1])])
    u = np.linalg.svd(hankel, full_matrices=False)[0][:, : 2 * n_modes + 1]
    phi = np.linalg.lstsq(u[:-1], u[1:], rcond=None)[0]
    angles = np.angle(np.linalg.eigvals(phi))
    w = np.sort(angles[angles > 1e-9]) / dt
    if len(w) != n_modes:
        raise ValueError(f"signals: found {len(w)} oscillating modes, expected {n_modes}")
    return w


def main(out_dir: Path = tools.DEFAULT_OUT) -> dict[str, tools.Check]:
    x0 = REST * np.arange(1, N + 1)
    position = np.zeros((N + 2, 3))
    position[1:-1, 0] = x0
    position[[0, -1], 0] = WALLS
    bonds = [graindem.Bond(i, i + 1, STIFFNESS, REST) for i in range(N + 1)]
    sim = graindem.Simulation(
        radius=[0.5] * (N + 2), position=position, mass=[MASS] * (N + 2),
        fixed=[True] + [False] * N + [True], bonds=bonds, law=None,
        materials=[graindem.Material("point", density=1.0)], units=graindem.SI, dt=DT,
        threads=1)
    rec = tools.record(sim, tools.steps_for(TOTAL_TIME, DT))
    exact = analytic.spring_chain(x0, np.zeros(N), WALLS, STIFFNESS, MASS, REST, rec.t)
    x = rec.position[:, 1:-1, 0]

    omega = analytic.chain_frequencies(N, STIFFNESS, MASS)
    modal = np.abs(analytic.chain_modes(N).T @ (x0 - analytic.chain_equilibrium(N, WALLS)))
    # Each mode k carries the Verlet error of an oscillator of amplitude |a_k|; |φ_jk| ≤
    # sqrt(2/(N+1)) maps it onto a mass.
    bound = np.sqrt(2.0 / (N + 1)) * sum(
        analytic.verlet_position_error(a, w, DT, TOTAL_TIME) for a, w in zip(modal, omega,
                                                                              strict=True))
    scale = float(np.max(np.abs(x0 - analytic.chain_equilibrium(N, WALLS))))
    checks = {
        "max position error / max displacement": tools.check(
            float(np.max(np.abs(x - exact.position))) / scale, 0.0,
            (bound + tools.roundoff_floor(rec, DT)) / scale),
        # The fastest mode has the largest shadow-energy fluctuation.
        "max |E - E(0)| / E(0)": tools.check(
            float(np.max(np.abs(rec.total - rec.total[0]))) / rec.total[0], 0.0,
            analytic.verlet_energy_error(omega[-1], DT)),
        "walls stay fixed": tools.check(
            float(np.max(np.abs(rec.position[:, [0, -1], 0] - np.array(WALLS)))), 0.0, 0.0),
    }
    sl = slice(None, None, FIT_EVERY)
    fit = fitted_frequencies(rec.t[sl], x[sl], N)
    for k in range(N):
        # Verlet's dispersion: ω̃ − ω = ω(ωΔt)²/24 + O(Δt⁴); the tolerance doubles it.
        checks[f"omega_{k + 1} fit vs 2 sqrt(k/m) sin({k + 1}pi/8)"] = tools.check(
            fit[k], omega[k], omega[k] * (omega[k] * DT) ** 2 / 12.0)
        checks[f"omega_{k + 1} fit vs Verlet's (2/dt) asin(omega dt/2)"] = tools.check(
            fit[k], analytic.verlet_frequency(omega[k], DT), FIT_ACCURACY * omega[k])
    notes = (f"fitted ω = {', '.join(f'{w:.8f}' for w in fit)}",
             f"modal amplitudes |a_k| = {', '.join(f'{a:.4f}' for a in modal)}",
             "walls at 0 and 5·x_e as in Appendix A.1.2: four springs")
    tools.print_checks("§2.7.2 three masses with springs between walls (k = 1, Δt = 0.01)",
                       checks, notes)
    tools.plot_panels(out_dir / "s2_7_2_three_masses_chain.png", "§2.7.2 chain of three masses",
                      _panels(rec, exact))
    return checks


def _panels(rec: tools.Record, exact: analytic.ChainMotion) -> dict[str, list[tools.Curve]]:
    t = rec.t
    panels: dict[str, list[tools.Curve]] = {"position": [], "velocity": [], "force": []}
    for j in range(1, N + 1):
        panels["position"] += [tools.Curve(t, rec.position[:, j, 0], f"x {j}"),
                               tools.Curve(t, exact.position[:, j - 1], f"x {j} exact", "k--")]
        panels["velocity"] += [tools.Curve(t, rec.velocity[:, j, 0], f"v {j}"),
                               tools.Curve(t, exact.velocity[:, j - 1], f"v {j} exact", "k--")]
        panels["force"].append(tools.Curve(t, rec.force[:, j, 0], f"f {j}"))
    panels["energy"] = [tools.Curve(t, rec.kinetic, "kinetic"),
                        tools.Curve(t, rec.potential, "potential"),
                        tools.Curve(t, rec.total, "total"),
                        tools.Curve(t, exact.total, "total exact", "k--")]
    return panels


if __name__ == "__main__":
    tools.cli(main)
