"""Thesis §2.11.1: two masses joined by a spring and a dashpot, along x, dimensionless.

m = 1, k = 30, x_e = 10, γ = 1, x_1 = 0, x_2 = x_e + 1, v_1 = 0, v_2 = 1.5, Δt = 0.01, t_f = 10
(the parameter table; the script of Appendix A.2.1 sets k = 80). The stretch is a damped
oscillator, m_ij ü = −k u − γ u̇: η = γ/(2 m_ij) = 1, ω = sqrt(k/m_ij − η²) = sqrt(59), and the
energy decays as e^{−2ηt} on average (§2.10).

The thesis integrates this case with x_{n+1} = x_n + Δt v_n + ½Δt² a_n, v_{n+1} = v_n + Δt a_n
(Appendix A.2), a first-order scheme; the engine's velocity Verlet is also first order here,
because the dashpot sees the mid-step velocity: k and γ act as if scaled by 1 + ηΔt.
"""

from __future__ import annotations

from pathlib import Path

import _scene_tools as tools

MASS, STIFFNESS, REST, DAMPING = 1.0, 30.0, 10.0, 1.0
X1, X2, V1, V2 = 0.0, REST + 1.0, 0.0, 1.5
DT, TOTAL_TIME = 0.01, 10.0


def main(out_dir: Path = tools.DEFAULT_OUT) -> dict[str, tools.Check]:
    run = tools.spring_run([[X1, 0, 0], [X2, 0, 0]], [[V1, 0, 0], [V2, 0, 0]], [MASS, MASS],
                           STIFFNESS, REST, DAMPING, DT, TOTAL_TIME)
    notes = (f"energy {run.rec.total[0]:.4f} → {run.rec.total[-1]:.6f} "
             f"(exact {run.exact.total[-1]:.6f})",
             "k = 30 from the parameter table (the script of A.2.1 uses k = 80)")
    tools.print_checks("§2.11.1 two masses with a spring and a damper (k = 30, γ = 1, Δt = 0.01)",
                       run.checks, notes)
    tools.plot_panels(out_dir / "s2_11_1_spring_damper.png", "§2.11.1 spring and damper",
                      tools.standard_panels(run.rec, ("1", "2"), (0,), run.exact))
    return run.checks


if __name__ == "__main__":
    tools.cli(main)
