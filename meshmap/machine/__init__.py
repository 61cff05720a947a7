"""The tool along a toolpath: its pose at every sample, and the joints of machines that hold it.

* :mod:`meshmap.machine.poses`: a tool frame per sample (the tool's axis into the surface, its
  x-axis along the travel), with a standoff, a lead and a tilt, as positions and continuous
  quaternions, for robots;
* :mod:`meshmap.machine.kinematics`: the joints of a table-table A/C machine that put the tool
  there (inverse and forward kinematics), and the tool-vector form.

The conventions, the equations and the pictures in words are in ``docs/poses.md``.
"""
