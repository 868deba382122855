"""The thesis's protocols (chapter 5), one module each:

- :mod:`~graindem.protocols.base`: phases of box deformation, their recorder, exact snapshots;
- :mod:`~graindem.protocols.prepare`: the preparation of §5.3.1 (``prepare``);
- :mod:`~graindem.protocols.relax`: relaxation to a static packing (``relax``);
- :mod:`~graindem.protocols.servo`: stress control by servoing the strain rate;
- :mod:`~graindem.protocols.target_pressure`: static states at a target pressure
  (``reach_pressure``);
- :mod:`~graindem.protocols.probe`: the strain probe of §5.3.2 giving B and G (``probe``).

Results are polars DataFrames or frozen dataclasses with an ``as_row()``. The functions are not
re-exported here, so that ``graindem.protocols.probe`` stays the module.
"""
