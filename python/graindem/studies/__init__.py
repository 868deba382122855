"""Studies: the thesis's numerical experiments as TOML files, run as resumable sweeps.

- :mod:`~graindem.studies.config` — :class:`Study` and its parts, from TOML or Python;
- :mod:`~graindem.studies.samples` — the Cartesian product of the sweep axes, one
  :class:`Sample` (one prepared packing) per point, each named by a hash of its parameters;
- :mod:`~graindem.studies.sweep` — :class:`Sweep`: every sample computed once and stored at
  once, on local worker processes or a Dask cluster, gathered into one table;
- :mod:`~graindem.studies.plots` — figures from the tables.
"""

from graindem.studies.config import PRESETS, ConfigError, Study, quick
from graindem.studies.samples import Sample, samples
from graindem.studies.sweep import (
    Sweep,
    SweepError,
    SweepInterrupted,
    SweepProgress,
    SweepResult,
    SweepTiming,
)

__all__ = [
    "PRESETS",
    "ConfigError",
    "Sample",
    "Study",
    "Sweep",
    "SweepError",
    "SweepInterrupted",
    "SweepProgress",
    "SweepResult",
    "SweepTiming",
    "quick",
    "samples",
]
