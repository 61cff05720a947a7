"""Exceptions raised by meshmap.

Every error a user can cause (bad parameters, unknown names, unreadable files) is a
:class:`MeshmapError`; the command line turns it into one line on stderr and exit code 2.
"""

from __future__ import annotations


class MeshmapError(Exception):
    """Base class for errors caused by the input, reported to the user in one line."""


class ParameterError(MeshmapError, ValueError):
    """A surface, map or pattern parameter is missing, unknown or impossible."""


class UnknownNameError(MeshmapError, KeyError):
    """A surface, map or pattern name that meshmap does not know."""

    def __str__(self) -> str:  # KeyError would quote the message
        return str(self.args[0]) if self.args else ""


class InputError(MeshmapError, ValueError):
    """A file or value given by the user cannot be used (missing, empty, malformed)."""


class OutsideDomainError(ParameterError):
    """A path or point leaves the domain of a surface's chart.

    On a mesh, the chart covers a region of the mesh: :func:`meshmap.mesh.build.on_region`
    catches this error and grows the region.
    """
