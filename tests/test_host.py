"""The cross-core round trip the benchmarks print beside their timings."""

import math

import pytest

import graindem


def test_round_trip_is_a_positive_time() -> None:
    t = graindem.core_round_trip_ns(2000)
    # At least one load and one store of a shared line; at most a scheduler's time slice.
    assert math.isfinite(t) and 0.0 < t < 1e7


@pytest.mark.parametrize("rounds", [0, -1, 2**32, 1.5, "many"])
def test_bad_rounds_name_the_field(rounds: object) -> None:
    with pytest.raises(ValueError, match="rounds"):
        graindem.core_round_trip_ns(rounds)
