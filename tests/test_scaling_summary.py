"""The scaling benchmark's summary of how the cost per particle-step spreads with N."""

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))

import scaling  # noqa: E402


def _row(n: int, ns_one: float, ns_two: float, steps: int = 10) -> dict:
    """A row whose median costs are ``ns_one`` and ``ns_two`` ns per particle-step."""
    seconds = {"1": [n * steps * ns_one * 1e-9] * 3, "2": [n * steps * ns_two * 1e-9] * 3}
    return {"n": n, "steps": steps, "seconds": seconds}


def test_spread_is_the_largest_over_the_smallest_cost_from_ten_thousand_on() -> None:
    rows = [_row(4096, 10.0, 5.0), _row(32768, 50.0, 30.0), _row(262144, 60.0, 33.0),
            _row(1048576, 80.0, 36.0)]
    one, two = scaling.cost_spread(rows)
    assert one == "1 thread(s): largest/smallest cost for N = 32768–1048576 = 1.60"
    assert two == "2 thread(s): largest/smallest cost for N = 32768–1048576 = 1.20"


def test_a_run_with_one_size_above_ten_thousand_reports_no_spread() -> None:
    lines = scaling.cost_spread([_row(1000, 40.0, 30.0), _row(32768, 50.0, 30.0)])
    assert all("needs two sizes" in line and "has 1" in line for line in lines)
