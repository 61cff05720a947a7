"""The rules of the standard form: how a fitted pose is turned and slid into it.

A fit determines a surface, not its pose: a cylinder turned half a turn about its x axis, or
slid along its axis, is the same cylinder. :func:`~meshmap.fitting.pipeline.canonical` picks
one pose by fixed rules, which each surface type states in a :class:`StandardForm` (its entry
in :data:`meshmap.fitting.rules.RULES`). A rule is a function of the pose so far: the rotation
``R`` (``world = R @ local + centre``), the centre ``c`` and the inliers ``q``, all in the
normalised coordinates of the fit.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

Array = np.ndarray

#: A rule for an axis: ``(R, c, q) -> R``.
AxisRule = Callable[[Array, Array, Array], Array]
#: A rule for the centre: ``(R, c, q) -> c``.
CentreRule = Callable[[Array, Array, Array], Array]
#: A rule for the order of the semi-axes: ``(R, params) -> (R, params)``.
OrderRule = Callable[[Array, dict[str, float]], tuple[Array, dict[str, float]]]

#: Quarter turn about z: x and y exchanged, the surface kept when its equation is even in both.
SWAP_XY = np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
#: x and y exchanged with z reversed: ``z = x^2/a^2 - y^2/b^2`` becomes the same saddle with
#: ``a`` and ``b`` exchanged.
SWAP_XY_FLIP_Z = np.array([[0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, -1.0]])
_FLIP_Z = np.diag([1.0, -1.0, -1.0])
_FLIP_XY = np.diag([-1.0, -1.0, 1.0])


@dataclass(frozen=True)
class StandardForm:
    """The rules that put one surface type's fitted pose in its standard form.

    :func:`~meshmap.fitting.pipeline.canonical` applies them in this order (None: the pose is
    kept as fitted), making the frame right-handed after ``order``.

    Attributes
    ----------
    order : callable, optional
        For the variants whose ``b`` is free: the semi-axes in order (``a >= b``, or
        ``a >= b >= c``) and the frame turned to match.
    z_axis : callable, optional
        The sense (or the direction) of the local z axis.
    centre : callable, optional
        Where the centre slides when the surface does not fix it.
    x_axis : callable, optional
        The local x axis of the variants whose ``b`` is free. Circular variants (``b`` tied to
        ``a``) turn about z unchanged and always take :func:`x_towards_data`.
    """

    order: OrderRule | None = None
    z_axis: AxisRule | None = None
    centre: CentreRule | None = None
    x_axis: AxisRule | None = None


# --- semi-axes -------------------------------------------------------------------------------
def swap_ab(turn: Array) -> OrderRule:
    """The rule ``a >= b``: when ``b > a`` they are exchanged and the frame turned by ``turn``.

    Parameters
    ----------
    turn : (3, 3) float
        The local rotation that exchanges the x and y axes and keeps the surface
        (:data:`SWAP_XY` or :data:`SWAP_XY_FLIP_Z`).

    Returns
    -------
    callable
        ``(R, params) -> (R, params)``.
    """
    def order(R: Array, p: dict[str, float]) -> tuple[Array, dict[str, float]]:
        if p["b"] > p["a"]:
            return R @ turn, {**p, "a": p["b"], "b": p["a"]}
        return R, p

    return order


def sort_axes(R: Array, p: dict[str, float]) -> tuple[Array, dict[str, float]]:
    """``a >= b >= c`` by permuting the frame's columns (the frame may become left-handed)."""
    order = np.argsort([-p["a"], -p["b"], -p["c"]], kind="stable")
    axes = np.array([p["a"], p["b"], p["c"]])[order]
    return R[:, order], dict(zip("abc", axes.tolist()))


# --- the z axis ------------------------------------------------------------------------------
def _positive_axis(R: Array, col: int) -> bool:
    """Whether the column's largest world component is positive."""
    v = R[:, col]
    return bool(v[np.argmax(np.abs(v))] > 0)


def z_towards_data(R: Array, c: Array, q: Array) -> Array:
    """+z towards the data's centroid (a cone's nappe, a two-sheet hyperboloid's sheet)."""
    local_mean = ((q - c) @ R).mean(axis=0)
    return R @ _FLIP_Z if local_mean[2] < 0 else R


def z_positive(R: Array, c: Array, q: Array) -> Array:
    """+z with its largest world component positive (surfaces symmetric in z)."""
    return R if _positive_axis(R, 2) else R @ _FLIP_Z


def z_through_data(R: Array, c: Array, q: Array) -> Array:
    """A new frame with +z from the centre through the data's centroid (the sphere).

    Its x axis is any direction across z: the surface turns about every axis unchanged.
    """
    d = q.mean(axis=0) - c
    z = d / np.linalg.norm(d) if np.linalg.norm(d) > 1e-9 else np.array([0.0, 0.0, 1.0])
    x = np.array([1.0, 0.0, 0.0]) if abs(z[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    x -= (x @ z) * z
    x /= np.linalg.norm(x)
    return np.column_stack([x, np.cross(z, x), z])


# --- the centre ------------------------------------------------------------------------------
def nearest_axis_point(R: Array, c: Array, q: Array) -> Array:
    """The point of the z axis nearest the data's centroid (a cylinder slides along it)."""
    local = (q - c) @ R
    return c + R[:, 2] * local[:, 2].mean()


def foot_of_centroid(R: Array, c: Array, q: Array) -> Array:
    """The foot of the data's centroid in the local xy plane (a plane slides within itself)."""
    m = ((q - c) @ R).mean(axis=0)
    return c + R[:, 0] * m[0] + R[:, 1] * m[1]


# --- the x axis ------------------------------------------------------------------------------
def _about_z(R: Array, direction_local: Array) -> Array:
    """R turned about its z axis so that local x points along ``direction_local`` (x, y)."""
    d = np.array([direction_local[0], direction_local[1]])
    norm = np.hypot(*d)
    if norm < 1e-9:
        world_x = np.array([1.0, 0.0, 0.0]) if abs(R[0, 2]) < 0.9 else np.array([0, 1.0, 0])
        d = (R.T @ world_x)[:2]
        norm = np.hypot(*d)
    ca, sa = d / norm
    P = np.array([[ca, -sa, 0.0], [sa, ca, 0.0], [0.0, 0.0, 1.0]])
    return R @ P


def x_towards_data(R: Array, c: Array, q: Array) -> Array:
    """+x towards the data's centroid, across z (surfaces of revolution)."""
    return _about_z(R, ((q - c) @ R).mean(axis=0))


def x_longest_spread(R: Array, c: Array, q: Array) -> Array:
    """x along the data's longest spread in the local xy plane (the plane)."""
    local = (q - c) @ R
    _, v = np.linalg.eigh(np.cov(local[:, :2].T))
    return _about_z(R, v[:, 1])


def x_positive(R: Array, c: Array, q: Array) -> Array:
    """+x with its largest world component positive (half a turn about z if not)."""
    return R if _positive_axis(R, 0) else R @ _FLIP_XY
