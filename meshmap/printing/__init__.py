"""Printing a toolpath on a 3-axis printer: printer profiles, the bead's extrusion, offsets
and layers, travels that clear the surface, and the moves of the job.

* :mod:`~meshmap.printing.profiles`: printers as TOML profiles (built in, or a file);
* :mod:`~meshmap.printing.settings`: a job's settings, a profile with overrides;
* :mod:`~meshmap.printing.extrusion`: filament per millimetre of path;
* :mod:`~meshmap.printing.layers`: where the tip goes, and the fold rule of offsets;
* :mod:`~meshmap.printing.travel`: how high a travel must pass over the surface;
* :mod:`~meshmap.printing.program`: the job's moves, checked against the machine.

:mod:`meshmap.export.gcode` writes a program as G-code. Importing this package is cheap.
"""
