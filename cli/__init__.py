"""The ``meshmap`` command: a thin layer over the Python API."""
