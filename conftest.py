"""pytest at the repository's root: the package under test is the installed meshmap.

The doctests of ``meshmap/``, ``fitting/`` and ``cli/`` are collected from their files. Importing
the installed package first makes those files' modules resolve inside it (``fitting/`` and
``cli/`` install as ``meshmap.fitting`` and ``meshmap.cli``), whatever order the folders are
collected in, and whichever of them a command line names.
"""

import meshmap  # noqa: F401
