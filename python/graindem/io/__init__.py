"""Files that never lose work: atomic writes, exact checkpoints, LAMMPS dump snapshots.

- :mod:`graindem.io.atomic`: replace a file so that a crash leaves the old or the new one;
- :mod:`graindem.io.checkpoint`: save a :class:`~graindem.Simulation` and load it back so that
  the run continues bit for bit (format: ``docs/checkpoint-format.md``);
- :mod:`graindem.io.lammps_dump`: particle snapshots for OVITO and ParaView;
- :mod:`graindem.io.lammps_deck`: the same scene as a LAMMPS data file and input deck;
- :mod:`graindem.io.lammps_data`: a packing LAMMPS wrote (``write_data`` or a dump) as a
  graindem scene.
"""

from graindem.io.atomic import (
    atomic_write,
    remove_stale_temporaries,
    stale_temporaries,
    write_atomic,
    write_bytes_atomic,
    write_text_atomic,
)
from graindem.io.checkpoint import (
    Checkpoint,
    CheckpointError,
    load_checkpoint,
    read_checkpoint,
    save_checkpoint,
)
from graindem.io.lammps_data import LammpsData, from_dump, read_data, read_scene
from graindem.io.lammps_dump import DumpFrame, format_frame, read_dump, write_dump

__all__ = [
    "Checkpoint",
    "CheckpointError",
    "DumpFrame",
    "LammpsData",
    "atomic_write",
    "format_frame",
    "from_dump",
    "load_checkpoint",
    "read_checkpoint",
    "read_data",
    "read_dump",
    "read_scene",
    "remove_stale_temporaries",
    "save_checkpoint",
    "stale_temporaries",
    "write_atomic",
    "write_bytes_atomic",
    "write_dump",
    "write_text_atomic",
]
