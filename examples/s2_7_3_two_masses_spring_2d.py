"""Thesis §2.7.3: two masses joined by a spring in the xy plane, dimensionless.

m = 1, k = 1, x_e = 10, body 1 at (0, 0) at rest, body 2 at (x_e, x_e) with velocity (1, 1),
Δt = 0.01, t_f = 10. The spring starts stretched to 10√2 and the relative velocity lies along
the diagonal, so the motion is an oscillation along the diagonal, oblique to the axes:
ω = sqrt(k/m_ij) = √2, stretch u(0) = 10√2 − 10, u̇(0) = √2.
"""

from __future__ import annotations

from pathlib import Path

import _scene_tools as tools

MASS, STIFFNESS, REST = 1.0, 1.0, 10.0
DT, TOTAL_TIME = 0.01, 10.0


def main(out_dir: Path = tools.DEFAULT_OUT) -> dict[str, tools.Check]:
    run = tools.spring_run([[0, 0, 0], [REST, REST, 0]], [[0, 0, 0], [1, 1, 0]], [MASS, MASS],
                           STIFFNESS, REST, 0.0, DT, TOTAL_TIME)
    tools.print_checks("§2.7.3 two masses with a spring, 2D (k = 1, Δt = 0.01)", run.checks)
    tools.plot_panels(out_dir / "s2_7_3_two_masses_spring_2d.png",
                      "§2.7.3 two masses, spring, oblique",
                      tools.standard_panels(run.rec, ("1", "2"), (0, 1), run.exact))
    return run.checks


if __name__ == "__main__":
    tools.cli(main)
