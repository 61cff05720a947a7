"""The candidate families of ``meshmap fit``: constraints, degrees of freedom, first guesses.

Each :class:`Family` is one variant of a surface type of :mod:`meshmap.surfaces` with its own
constraints (a circular cylinder ties ``b = a``), the pose freedoms that change the surface (a
circular family cannot turn about its axis, a cylinder cannot slide along it) and a first
guess by linear least squares in a candidate frame. Its number of degrees of freedom (shape
parameters plus pose) is what the type selection charges for complexity. The families of each
type are listed in its entry of :data:`meshmap.fitting.rules.RULES`.

All of this works in normalised coordinates (the cloud centred at its centroid, unit RMS
radius); :meth:`Family.scaled` converts parameters back to the input's units (lengths scale
with the size, a cone's slopes do not, a paraboloid's ``a`` scales with its square root).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from meshmap.numerics import rotate

Array = np.ndarray


@dataclass
class Model:
    """A posed surface of one family: ``world = rotation @ local + center``."""

    family: Family
    params: dict[str, float]
    rotation: Array
    center: Array

    def to_local(self, q: Array) -> Array:
        """(n, 3) points in the model's frame (rotated by components: see
        :func:`meshmap.numerics.rotate`)."""
        return rotate(self.rotation.T, q - self.center)


@dataclass(frozen=True, eq=False)
class Family:
    """One candidate family.

    Attributes
    ----------
    label : str
        For people, e.g. ``"circular cylinder"``.
    kind : str
        The meshmap surface type.
    free : tuple of str
        Shape parameters that vary (all positive, refined in log space).
    ties : dict
        Parameters set equal to another (``{"b": "a"}``).
    rotation_free, translation_free : tuple of 3 bool
        Local rotation and translation components that change the surface.
    units : dict
        Power of the length unit in each parameter (default 1).
    guess : callable
        ``guess(family, q, frame)``: first guesses (a list of :class:`Model`) from normalised
        points ``q`` in one candidate frame.
    variant : str
        Which variant of its type the family is (``"circular"``, ``"elliptic"``, ...).
    axial : bool
        Whether the family has a distinguished local z axis that may lie along any principal
        axis of the data, so that its first guesses are tried in each cyclic permutation of
        the principal frame (not the plane, the sphere or the triaxial ellipsoid).
    """

    label: str
    kind: str
    free: tuple[str, ...]
    ties: dict[str, str] = field(default_factory=dict)
    rotation_free: tuple[bool, bool, bool] = (True, True, True)
    translation_free: tuple[bool, bool, bool] = (True, True, True)
    units: dict[str, float] = field(default_factory=dict)
    guess: Callable[[Family, Array, Array], list[Model]] | None = None
    variant: str = ""
    axial: bool = True

    @property
    def circular(self) -> bool:
        """Whether ``b`` is tied to ``a`` (the surface turns about its z axis unchanged)."""
        return "b" in self.ties

    @property
    def dof(self) -> int:
        """Degrees of freedom: shape parameters plus pose."""
        return len(self.free) + sum(self.rotation_free) + sum(self.translation_free)

    def full_params(self, free_values: dict[str, float]) -> dict[str, float]:
        """The shape's parameters, ties filled in."""
        out = dict(free_values)
        for name, source in self.ties.items():
            out[name] = out[source]
        return out

    def output_params(self, params: dict[str, float]) -> dict[str, float]:
        """Parameters as reported: a tied ``b`` that defaults to ``a`` is left out."""
        from meshmap.surfaces import shape_class

        defaults = {p.name: p.default_from for p in shape_class(self.kind).PARAMS}
        return {k: v for k, v in params.items()
                if not (k in self.ties and defaults.get(k) == self.ties[k])}

    def scaled(self, params: dict[str, float], s: float) -> dict[str, float]:
        """Parameters of the same surface in coordinates scaled by ``s`` (world = s * norm)."""
        return {k: v * s ** self.units.get(k, 1.0) for k, v in params.items()}

    def guesses(self, q: Array, frames: list[Array]) -> list[Model]:
        """First guesses from normalised points ``q`` in each candidate frame."""
        out = []
        with np.errstate(all="ignore"):  # degenerate guesses come out non-finite: dropped
            for frame in frames:
                for m in self.guess(self, q, frame):
                    if all(np.isfinite(v) and v > 0 for v in m.params.values()) and np.all(
                            np.isfinite(m.center)):
                        out.append(m)
        return out


# --- linear first guesses -------------------------------------------------------------
def _lstsq(columns: list[Array], rhs: Array) -> Array:
    A = np.column_stack(columns)
    return np.linalg.lstsq(A, rhs, rcond=None)[0]


def _model(family: Family, params: dict, frame: Array, center_frame: Array) -> Model:
    return Model(family, family.full_params(params), frame.copy(), frame @ center_frame)


def _flip_z(frame: Array) -> Array:
    """The frame turned half a turn about its x axis (y and z reversed)."""
    return frame * np.array([1.0, -1.0, -1.0])


def _sqrt_pos(x: float) -> float:
    return float(np.sqrt(x)) if x > 0 else float("nan")


def guess_plane(fam: Family, q: Array, frame: Array) -> list[Model]:
    c = q.mean(axis=0)
    _, _, vt = np.linalg.svd(q - c, full_matrices=False)
    rot = vt.T.copy()
    if np.linalg.det(rot) < 0:
        rot[:, 0] = -rot[:, 0]
    return [Model(fam, {}, rot, c)]


def guess_sphere(fam: Family, q: Array, frame: Array) -> list[Model]:
    sol = _lstsq([2 * q[:, 0], 2 * q[:, 1], 2 * q[:, 2], np.ones(len(q))], np.sum(q * q, 1))
    c = sol[:3]
    return [Model(fam, {"R": _sqrt_pos(sol[3] + c @ c)}, np.eye(3), c)]


def _centre_axes(A: Array, lin: Array, k0: float) -> tuple[Array, float]:
    """Complete the squares of ``sum A_i y_i^2 + lin . y = k0``: centre and right side."""
    c = -lin / (2 * A)
    return c, k0 + np.sum(A * c * c)


def guess_ellipsoid(fam: Family, q: Array, frame: Array) -> list[Model]:
    y = q @ frame
    X, Y, Z = y.T
    one = np.ones(len(y))
    if fam.ties:  # spheroid: a = b about the frame's z
        s = _lstsq([X * X + Y * Y, Z * Z, X, Y, Z], one)
        A = np.array([s[0], s[0], s[1]])
        lin = s[2:]
    else:
        s = _lstsq([X * X, Y * Y, Z * Z, X, Y, Z], one)
        A, lin = s[:3], s[3:]
    c, k = _centre_axes(A, lin, 1.0)
    axes = [_sqrt_pos(k / Ai) for Ai in A]
    params = {"a": axes[0], "c": axes[2]} if fam.ties else dict(zip("abc", axes))
    return [_model(fam, params, frame, c)]


def guess_cylinder(fam: Family, q: Array, frame: Array) -> list[Model]:
    y = q @ frame
    X, Y = y[:, 0], y[:, 1]
    if fam.ties:
        s = _lstsq([X, Y, np.ones(len(y))], X * X + Y * Y)
        c = np.array([s[0] / 2, s[1] / 2])
        params = {"a": _sqrt_pos(s[2] + c @ c)}
    else:
        s = _lstsq([X * X, Y * Y, X, Y], np.ones(len(y)))
        c, k = _centre_axes(s[:2], s[2:], 1.0)
        params = {"a": _sqrt_pos(k / s[0]), "b": _sqrt_pos(k / s[1])}
    return [_model(fam, params, frame, np.append(c, 0.0))]


def _cone_like(fam: Family, q: Array, frame: Array) -> tuple[Array, Array, float, Array] | None:
    """``A x^2 + B y^2 - (z - z0)^2 = K`` about the frame's z: ``(A, centre, K, local z)``."""
    y = q @ frame
    X, Y, Z = y.T
    one = np.ones(len(y))
    if fam.ties:
        s = _lstsq([X * X + Y * Y, X, Y, Z, one], Z * Z)
        A = np.array([s[0], s[0]])
        D, E, F, G = s[1:]
    else:
        s = _lstsq([X * X, Y * Y, X, Y, Z, one], Z * Z)
        A = s[:2]
        D, E, F, G = s[2:]
    if not np.all(A > 0):
        return None
    x0, y0, z0 = -D / (2 * A[0]), -E / (2 * A[1]), F / 2
    K = A[0] * x0 * x0 + A[1] * y0 * y0 - z0 * z0 - G
    return A, np.array([x0, y0, z0]), K, Z - z0


def _oriented(frame: Array, local_z: Array) -> Array:
    """The frame with +z towards the side holding most points."""
    return frame if np.count_nonzero(local_z > 0) >= len(local_z) / 2 else _flip_z(frame)


def guess_cone(fam: Family, q: Array, frame: Array) -> list[Model]:
    got = _cone_like(fam, q, frame)
    if got is None:
        return []
    A, c, K, z = got
    params = {"a": 1 / np.sqrt(A[0])} if fam.ties else {"a": 1 / np.sqrt(A[0]),
                                                       "b": 1 / np.sqrt(A[1])}
    return [Model(fam, fam.full_params(params), _oriented(frame, z), frame @ c)]


def _hyperboloid(fam: Family, q: Array, frame: Array, oriented: bool) -> list[Model]:
    """Both hyperboloids; ``oriented``: +z towards the sheet holding most points."""
    got = _cone_like(fam, q, frame)
    if got is None:
        return []
    A, c, K, z = got
    k = max(abs(K), 1e-4)
    params = {"a": np.sqrt(k / A[0]), "c": np.sqrt(k)}
    if not fam.ties:
        params["b"] = np.sqrt(k / A[1])
    out_frame = _oriented(frame, z) if oriented else frame
    # the frame flip keeps the centre: it is a point, not a direction
    return [Model(fam, fam.full_params(params), out_frame.copy(), frame @ c)]


def guess_hyperboloid_one(fam: Family, q: Array, frame: Array) -> list[Model]:
    """Hyperboloid of one sheet about the frame's z axis (symmetric in z: not oriented)."""
    return _hyperboloid(fam, q, frame, oriented=False)


def guess_hyperboloid_two(fam: Family, q: Array, frame: Array) -> list[Model]:
    """Hyperboloid of two sheets about the frame's z axis, +z towards the fuller sheet."""
    return _hyperboloid(fam, q, frame, oriented=True)


def _graph(fam: Family, q: Array, frame: Array, saddle: bool) -> list[Model]:
    """Both paraboloids, ``z = A x^2 + B y^2 + ...``; ``saddle``: A and B of opposite signs."""
    y = q @ frame
    X, Y, Z = y.T
    one = np.ones(len(y))
    if fam.ties:
        s = _lstsq([X * X + Y * Y, X, Y, one], Z)
        A = np.array([s[0], s[0]])
        D, E, G = s[1:]
    else:
        s = _lstsq([X * X, Y * Y, X, Y, one], Z)
        A = s[:2]
        D, E, G = s[2:]
    if saddle:
        if A[0] * A[1] >= 0:
            return []
        sign = 1.0 if A[0] > 0 else -1.0
    else:
        if not (np.all(A > 0) or np.all(A < 0)):
            return []
        sign = 1.0 if A[0] > 0 else -1.0
    x0, y0 = -D / (2 * A[0]), -E / (2 * A[1])
    z0 = G - A[0] * x0 * x0 - A[1] * y0 * y0
    centre = frame @ np.array([x0, y0, z0])
    out = frame if sign > 0 else _flip_z(frame)
    A = sign * A
    params = {"a": 1 / np.sqrt(A[0])}
    if not fam.ties:
        params["b"] = 1 / np.sqrt(abs(A[1]))
    return [Model(fam, fam.full_params(params), out.copy(), centre)]


def guess_paraboloid(fam: Family, q: Array, frame: Array) -> list[Model]:
    """Elliptic (or circular) paraboloid opening along the frame's z axis, either way."""
    return _graph(fam, q, frame, saddle=False)


def guess_hyperbolic_paraboloid(fam: Family, q: Array, frame: Array) -> list[Model]:
    """Saddle ``z = x^2/a^2 - y^2/b^2`` in the frame (z flipped when x curves down)."""
    return _graph(fam, q, frame, saddle=True)


def guess_torus(fam: Family, q: Array, frame: Array) -> list[Model]:
    y = q @ frame
    X, Y, Z = y.T
    one = np.ones(len(y))
    s = _lstsq([X, Y, one], X * X + Y * Y)
    x0, y0 = s[0] / 2, s[1] / 2
    rho = np.hypot(X - x0, Y - y0)
    t = _lstsq([2 * rho, 2 * Z, one], rho * rho + Z * Z)
    c, z0, k = t
    a2 = k + c * c + z0 * z0
    if not (c > 0 and a2 > 0):
        return []
    a = min(np.sqrt(a2), 0.9 * c)
    return [_model(fam, {"c": c, "a": a}, frame, np.array([x0, y0, z0]))]
