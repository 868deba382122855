"""Thesis §2.7.1: two masses joined by a spring, moving along x, dimensionless.

m = 1, k = 30, x_e = 10, x_1 = 0, x_2 = x_e + 1, v_1 = 0, v_2 = 1.5, Δt = 0.01, t_f = 1.5.
The centre of mass drifts at 0.75; the stretch u = x_2 − x_1 − x_e oscillates at
ω = sqrt(k/m_ij) = sqrt(60) (m_ij = ½) with amplitude sqrt(1 + (1.5/ω)²). The force on body 1 is
k u, the thesis's "F_1,an = k·x_rel" (Fig. 2.6). (Appendix A.1.1 prints the three-mass script
of §2.7.2 instead of this one.)
"""

from __future__ import annotations

from pathlib import Path

import _scene_tools as tools

MASS, STIFFNESS, REST = 1.0, 30.0, 10.0
X1, X2, V1, V2 = 0.0, REST + 1.0, 0.0, 1.5
DT, TOTAL_TIME = 0.01, 1.5


def main(out_dir: Path = tools.DEFAULT_OUT) -> dict[str, tools.Check]:
    run = tools.spring_run([[X1, 0, 0], [X2, 0, 0]], [[V1, 0, 0], [V2, 0, 0]], [MASS, MASS],
                           STIFFNESS, REST, 0.0, DT, TOTAL_TIME)
    tools.print_checks("§2.7.1 two masses with a spring, 1D (k = 30, Δt = 0.01)", run.checks)
    tools.plot_panels(out_dir / "s2_7_1_two_masses_spring.png", "§2.7.1 two masses, spring",
                      tools.standard_panels(run.rec, ("1", "2"), (0,), run.exact))
    return run.checks


if __name__ == "__main__":
    tools.cli(main)
