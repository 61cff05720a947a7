"""5-axis kinematics: the joints of a table-table A/C machine that hold the tool on a path.

**The machine** (``ac-table``): a vertical spindle, its tool pointing down (the tool vector,
from the tip towards the holder, is machine ``+Z``), over a tilting table. The A axis tilts the
table about a line parallel to machine ``X``; the C axis, mounted on it, turns the part about
the table's own ``Z``. Both axes pass through the *rotary centre* ``c``. At ``A = C = 0`` the
part's coordinates (meshmap's world coordinates) are the machine's. Angles are right-handed
turns of the table: ``A`` about ``+X``, ``C`` about the table's ``+Z``.

**Forward kinematics.** With ``R = R_x(A) R_z(C)``, a point ``p`` of the part is at machine
position ``X = R (p - c) + c``, and a direction ``t`` of the part points along ``R t``. The
tool vector in part coordinates is therefore ``t = R^T e_z``:

``t = (sin A sin C, sin A cos C, cos A)``.

**Inverse kinematics.** For a tool vector ``t`` and tip ``p``: ``C = atan2(t_x, t_y)``,
``A = atan2(sqrt(t_x^2 + t_y^2), t_z)``, or the other solution ``(-A, C + 180 deg)``, then
``X = R (p - c) + c``. meshmap keeps the joints continuous along the path:

* **Branch.** Between consecutive samples it takes, of the two solutions, the one that moves
  the joints least (``|dA| + |dC|``, ``dC`` the shortest turn): away from the vertical this
  keeps the sign of A; where the tool passes through the vertical it changes the sign of A and
  keeps C, instead of turning C by half a turn. The first sample takes the branch asked for
  (A >= 0 by default).
* **Unwrapping.** C is the running sum of its shortest steps: it never jumps by 360 degrees and
  may run past +-360 on a path that circles the vertical (a spiral over a dome turns C once a
  turn). A is unwrapped the same way.
* **The singular configuration.** With the tool vertical (``A = 0``) every C is a solution.
  Samples within ``singular_deg`` of the vertical (and always those within 1e-10 rad of it)
  take C interpolated along the path between the nearest samples outside that cone (held at
  the ends), and the A that points the tool closest to its direction for that C; C never spins
  there. The tool's direction is then off by at most the cone's angle (reported: 0 for an
  exactly vertical tool).

**The tool-vector form** (``tool-vector``) needs no kinematics: the tip in part coordinates and
the unit tool vector, ``G1 X Y Z I J K``, for controllers that take a tool direction and solve
their own joints (tool-centre-point control).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from meshmap.surface import Array

__all__ = ["KINEMATICS", "ACTableJoints", "ac_table_forward", "ac_table_inverse"]

#: The kinematics the 5-axis writer knows.
KINEMATICS = ("ac-table", "tool-vector")
#: A tool vector within this angle (rad) of the vertical is singular whatever the cone asked.
SINGULAR_FLOOR = 1e-10


@dataclass(frozen=True)
class ACTableJoints:
    """Joint values of a table-table A/C machine along a path.

    Attributes
    ----------
    xyz : (n, 3) float
        Machine position of the tool's tip.
    a, c : (n,) float
        The A and C angles in radians, continuous along the path.
    singular : (n,) bool
        Samples whose C was interpolated (the tool within the singular cone of the vertical).
    deviation : (n,) float
        Angle in radians between the tool vector asked for and the one the joints give (zero,
        to rounding, outside the singular cone).
    """

    xyz: Array
    a: Array
    c: Array
    singular: NDArray[np.bool_]
    deviation: Array


def _wrap(angle: Array) -> Array:
    """Angles in ``[-pi, pi)``."""
    return (angle + np.pi) % (2 * np.pi) - np.pi


def _unwrap(angle: Array) -> Array:
    """The running sum of the shortest steps, from the first angle."""
    if len(angle) < 2:
        return angle.copy()
    return np.concatenate([angle[:1], angle[0] + np.cumsum(_wrap(np.diff(angle)))])


def _turn_table(v: Array, a: Array, c: Array) -> Array:
    """``R_x(a) R_z(c) v`` per row."""
    ca, sa, cc, sc = np.cos(a), np.sin(a), np.cos(c), np.sin(c)
    x = v[:, 0] * cc - v[:, 1] * sc
    y = v[:, 0] * sc + v[:, 1] * cc
    return np.column_stack([x, y * ca - v[:, 2] * sa, y * sa + v[:, 2] * ca])


def _unturn_table(v: Array, a: Array, c: Array) -> Array:
    """``R_z(-c) R_x(-a) v`` per row (the inverse of :func:`_turn_table`)."""
    ca, sa, cc, sc = np.cos(a), np.sin(a), np.cos(c), np.sin(c)
    y = v[:, 1] * ca + v[:, 2] * sa
    z = -v[:, 1] * sa + v[:, 2] * ca
    return np.column_stack([v[:, 0] * cc + y * sc, -v[:, 0] * sc + y * cc, z])


def ac_table_inverse(tips: ArrayLike, tool_vectors: ArrayLike, center: ArrayLike = (0, 0, 0), *,
                     along: ArrayLike | None = None, singular_deg: float = 0.0,
                     negative_a: bool = False) -> ACTableJoints:
    """Joints of the table-table A/C machine for tool tips and tool vectors along a path.

    Parameters
    ----------
    tips : (n, 3) float
        The tool's tip in part coordinates.
    tool_vectors : (n, 3) float
        Unit tool vectors in part coordinates, from the tip towards the holder.
    center : (3,) float
        The rotary centre, where the A and C axes cross, in part coordinates at A = C = 0.
    along : (n,) float, optional
        Increasing positions of the samples along the path, to interpolate C by in the
        singular cone (the path parameter; the sample index by default).
    singular_deg : float
        Half-angle in degrees of the cone about the vertical where C is interpolated, in
        ``[0, 90)``.
    negative_a : bool
        Start on the branch A <= 0 instead of A >= 0.

    Returns
    -------
    ACTableJoints

    Examples
    --------
    >>> j = ac_table_inverse([[1.0, 0.0, 0.0]], [[0.0, math.sqrt(0.5), math.sqrt(0.5)]])
    >>> round(math.degrees(j.a[0]), 9), round(math.degrees(j.c[0]), 9)
    (45.0, 0.0)
    """
    p = np.asarray(tips, dtype=np.float64).reshape(-1, 3)
    t = np.asarray(tool_vectors, dtype=np.float64).reshape(-1, 3)
    t = t / np.linalg.norm(t, axis=1, keepdims=True)
    centre = np.asarray(center, dtype=np.float64).reshape(3)
    n = len(t)
    at = np.arange(n, dtype=np.float64) if along is None else np.asarray(along, np.float64)
    rho = np.hypot(t[:, 0], t[:, 1])
    singular = ~(rho > math.sin(max(math.radians(singular_deg), SINGULAR_FLOOR)))
    free = np.flatnonzero(~singular)
    if len(free):
        base_c = np.arctan2(t[free, 0], t[free, 1])
        base_a = np.arctan2(rho[free], t[free, 2])  # in [0, pi]
        # keep or change the branch at each step, whichever moves the joints less; the cost of
        # each choice depends only on whether the branch changes, so every step is decided at
        # once and the branch is the running parity of the changes
        dc = np.diff(base_c)
        keep = np.abs(np.diff(base_a)) + np.abs(_wrap(dc))
        change = np.abs(base_a[1:] + base_a[:-1]) + np.abs(_wrap(dc + np.pi))
        parity = (np.concatenate([[0], np.cumsum(change < keep)]) + int(negative_a)) % 2
        c_free = _unwrap(_wrap(base_c + np.pi * parity))
        c = np.interp(at, at[free], c_free)
    else:  # a path with the tool vertical throughout: C stays at 0
        c = np.zeros(n)
    # the A that points the tool closest to t for this C: (u, v, w) = R_z(C) t, A = atan2(v, w)
    cc, sc = np.cos(c), np.sin(c)
    a = _unwrap(np.arctan2(t[:, 0] * sc + t[:, 1] * cc, t[:, 2]))
    given = _unturn_table(np.tile([0.0, 0.0, 1.0], (n, 1)), a, c)
    deviation = np.arctan2(np.linalg.norm(np.cross(t, given), axis=1),
                           np.einsum("ij,ij->i", t, given))
    xyz = _turn_table(p - centre, a, c) + centre
    return ACTableJoints(xyz=xyz, a=a, c=c, singular=singular, deviation=deviation)


def ac_table_forward(xyz: ArrayLike, a: ArrayLike, c: ArrayLike, center: ArrayLike = (0, 0, 0)
                     ) -> tuple[Array, Array]:
    """Where the machine's joints put the tool on the part: the forward kinematics.

    Parameters
    ----------
    xyz : (n, 3) float
        Machine position of the tool's tip.
    a, c : (n,) float
        The A and C angles in radians.
    center : (3,) float
        The rotary centre.

    Returns
    -------
    tips : (n, 3) float
        The tip in part coordinates, ``R^T (X - c) + c``.
    tool_vectors : (n, 3) float
        The tool vector in part coordinates, ``R^T e_z``.
    """
    X = np.asarray(xyz, dtype=np.float64).reshape(-1, 3)
    a = np.asarray(a, dtype=np.float64).reshape(-1)
    c = np.asarray(c, dtype=np.float64).reshape(-1)
    centre = np.asarray(center, dtype=np.float64).reshape(3)
    tips = _unturn_table(X - centre, a, c) + centre
    vectors = _unturn_table(np.tile([0.0, 0.0, 1.0], (len(X), 1)), a, c)
    return tips, vectors
