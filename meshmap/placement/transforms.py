"""The planar transform ``K = [[M, T], [0, 1]]`` (eq. 9), its families and objectives.

Each family writes K through a parameter vector ``p`` so that the placed pattern is linear in
it: ``uv(theta) = B(r_cp(theta)) p``. A family is a :class:`Transform` (:class:`Affine`,
:class:`Similarity`, :class:`Rigid`); :data:`TRANSFORMS` holds one of each by name.

============  ==================================  ===  =========================================
family        parameters ``p``                    dof  keeps
============  ==================================  ===  =========================================
``affine``    ``m11, m12, t1, m21, m22, t2``      6    nothing: the paper's K (shear, stretch)
``similarity`` ``a, b, t1, t2``, M = [[a,-b],[b,a]]  4  the shape (angles, proportions)
``rigid``     as similarity, with a^2 + b^2 = 1   3    shape and size
============  ==================================  ===  =========================================

Similarity and rigid transforms are proper (no mirror image), so a spiral keeps its handedness.

Objectives are quadratic forms ``p^T Q p + c``: ``paper`` is ``||K||_F^2`` (eq. 23, with the
constant 1 of K's corner); ``shape`` is the departure of M from the nearest scaled rotation,
``((m11 - m22)^2 + (m12 + m21)^2) / 2`` (zero for similarity and rigid transforms), with
``SHAPE_TIE_BREAK * ||K||_F^2`` added so that among placements that keep the shape equally well
the smallest is chosen (the translation is otherwise free).
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from typing import ClassVar

import numpy as np
from numpy.typing import ArrayLike, NDArray

from meshmap.errors import UnknownNameError

Array = NDArray[np.float64]

OBJECTIVES = ("paper", "shape")
#: Weight of ||K||^2 in the ``shape`` objective (breaks ties; the shape term dominates).
SHAPE_TIE_BREAK = 1e-6


class Transform(ABC):
    """One family of planar transforms (see the module docstring).

    Families are stateless: :data:`TRANSFORMS` holds one instance of each, and
    :func:`transform_family` looks them up by name.
    """

    #: The family's name, as ``place(transform=...)`` and the report spell it.
    name: ClassVar[str]
    #: Length of the parameter vector ``p``.
    size: ClassVar[int]
    #: Degrees of freedom (the rigid family's unit-norm condition removes one).
    dof: ClassVar[int]
    #: The family has mirror images (an improper M): half of the starts are mirrored.
    mirrored_starts: ClassVar[bool] = False
    #: Where each row ``(m_i1, m_i2, t_i)`` of K sits in ``p`` when the rows are parameters of
    #: their own (they may then be tilted apart, and aimed one by one); None when M couples them.
    row_slices: ClassVar[tuple[slice, slice] | None] = None
    #: M is a rotation (scale fixed at 1): the family is not linear in ``p``.
    unit_scale: ClassVar[bool] = False

    def __repr__(self) -> str:
        return f"{type(self).__name__}()"

    @abstractmethod
    def basis(self, r: Array) -> Array:
        """(..., 2) pattern points -> (..., 2, size) with ``uv = basis @ p``."""

    @abstractmethod
    def linear_part(self, p: Array) -> Array:
        """(..., size) -> (..., 2, 2) the matrix M."""

    @abstractmethod
    def translation(self, p: Array) -> Array:
        """(..., size) -> (..., 2) the vector T."""

    @abstractmethod
    def params(self, M: ArrayLike, T: ArrayLike) -> Array:
        """Parameters of the family member nearest ``(M, T)`` (exact for members)."""

    def params_many(self, M: Array, T: Array) -> Array:
        """Parameters (N, size) of members ``(M, T)`` (N, 2, 2), (N, 2) of the family."""
        return np.stack([self.params(m, t) for m, t in zip(M, T)]) if len(M) else \
            np.zeros((0, self.size))

    @abstractmethod
    def _norm_matrix(self) -> Array:
        """``Q`` of ``||K||_F^2 = p^T Q p + 1``."""

    def _add_shape(self, q: Array) -> None:
        """Add the departure of M from a scaled rotation to ``q`` (none in the family)."""

    def K(self, p: ArrayLike) -> Array:
        """The 3x3 matrix of eq. (9)."""
        k = np.eye(3)
        k[:2, :2] = self.linear_part(p)
        k[:2, 2] = self.translation(p)
        return k

    def start(self, scale: float, angle: float, mirror: bool, T: ArrayLike) -> Array:
        """Parameters of ``M = scale * rotation(angle)`` (mirrored in v where the family has
        mirror images; scale 1 where it has no scale), ``T``."""
        c, s = np.cos(angle), np.sin(angle)
        m = (1.0 if self.unit_scale else scale) * np.array([[c, -s], [s, c]])
        if mirror and self.mirrored_starts:
            m = m @ np.diag([1.0, -1.0])
        return self.params(m, T)

    def objective(self, name: str) -> tuple[Array, float]:
        """``(Q, c)`` with objective ``p^T Q p + c``."""
        if name not in OBJECTIVES:
            raise UnknownNameError(
                f"unknown objective {name!r} (objectives: {', '.join(OBJECTIVES)})"
            )
        paper = self._norm_matrix()
        if name == "paper":
            return paper, 1.0
        q = SHAPE_TIE_BREAK * paper
        self._add_shape(q)
        return q, SHAPE_TIE_BREAK

    def feasible(self, p: Array) -> Array:
        """``p`` moved onto the family (every ``p`` is a member but for the rigid family)."""
        return p

    def norm_condition(self, p: Array) -> tuple[Array, Array] | None:
        """The family's condition on ``p`` and its gradient; None when it has none."""
        return None


class Affine(Transform):
    """Any M: ``p = (m11, m12, t1, m21, m22, t2)`` (the paper's K)."""

    name = "affine"
    size = 6
    dof = 6
    mirrored_starts = True
    row_slices = (slice(0, 3), slice(3, 6))
    #: Where M's entries (row-major) and T's sit in ``p``.
    _M = np.array([0, 1, 3, 4])
    _T = np.array([2, 5])

    def basis(self, r: Array) -> Array:
        x, y = r[..., 0], r[..., 1]
        out = np.zeros(r.shape[:-1] + (2, self.size))
        out[..., 0, 0], out[..., 0, 1], out[..., 0, 2] = x, y, 1.0
        out[..., 1, 3], out[..., 1, 4], out[..., 1, 5] = x, y, 1.0
        return out

    def linear_part(self, p: Array) -> Array:
        p = np.asarray(p, dtype=np.float64)
        return p[..., self._M].reshape(p.shape[:-1] + (2, 2))

    def translation(self, p: Array) -> Array:
        return np.asarray(p, dtype=np.float64)[..., self._T]

    def params(self, M: ArrayLike, T: ArrayLike) -> Array:
        m, t = np.asarray(M, dtype=np.float64), np.asarray(T, dtype=np.float64)
        return np.array([m[0, 0], m[0, 1], t[0], m[1, 0], m[1, 1], t[1]])

    def params_many(self, M: Array, T: Array) -> Array:
        return np.stack([M[:, 0, 0], M[:, 0, 1], T[:, 0], M[:, 1, 0], M[:, 1, 1], T[:, 1]], -1)

    def _norm_matrix(self) -> Array:
        return np.eye(6)

    def _add_shape(self, q: Array) -> None:
        # ((m11 - m22)^2 + (m12 + m21)^2) / 2
        for i, j, sign in ((0, 4, -1.0), (1, 3, 1.0)):
            q[i, i] += 0.5
            q[j, j] += 0.5
            q[i, j] += 0.5 * sign
            q[j, i] += 0.5 * sign


class Similarity(Transform):
    """M a scaled rotation: ``p = (a, b, t1, t2)``, ``M = [[a, -b], [b, a]]``."""

    name = "similarity"
    size = 4
    dof = 4

    def basis(self, r: Array) -> Array:
        x, y = r[..., 0], r[..., 1]
        out = np.zeros(r.shape[:-1] + (2, self.size))
        out[..., 0, 0], out[..., 0, 1], out[..., 0, 2] = x, -y, 1.0
        out[..., 1, 0], out[..., 1, 1], out[..., 1, 3] = y, x, 1.0
        return out

    def linear_part(self, p: Array) -> Array:
        p = np.asarray(p, dtype=np.float64)
        out = np.empty(p.shape[:-1] + (2, 2))
        out[..., 0, 0] = out[..., 1, 1] = p[..., 0]
        out[..., 1, 0] = p[..., 1]
        np.negative(p[..., 1], out=out[..., 0, 1])
        return out

    def translation(self, p: Array) -> Array:
        return np.asarray(p, dtype=np.float64)[..., 2:4]

    def params(self, M: ArrayLike, T: ArrayLike) -> Array:
        m, t = np.asarray(M, dtype=np.float64), np.asarray(T, dtype=np.float64)
        a, b = self._rotation_part(0.5 * (m[0, 0] + m[1, 1]), 0.5 * (m[1, 0] - m[0, 1]))
        return np.array([a, b, t[0], t[1]])

    def params_many(self, M: Array, T: Array) -> Array:
        return np.stack([M[:, 0, 0], M[:, 1, 0], T[:, 0], T[:, 1]], -1)

    def _rotation_part(self, a: float, b: float) -> tuple[float, float]:
        """``(a, b)`` of the member nearest M's scaled-rotation part ``(a, b)``."""
        return a, b

    def _norm_matrix(self) -> Array:
        return np.diag([2.0, 2.0, 1.0, 1.0])


class Rigid(Similarity):
    """M a rotation: a similarity with ``a^2 + b^2 = 1``."""

    name = "rigid"
    dof = 3
    unit_scale = True

    def _rotation_part(self, a: float, b: float) -> tuple[float, float]:
        n = np.hypot(a, b)
        return (a / n, b / n) if n > 0 else (1.0, 0.0)

    def feasible(self, p: Array) -> Array:
        """``p`` with ``(a, b)`` scaled to unit norm."""
        out = np.array(p, dtype=np.float64, copy=True)
        n = np.hypot(out[..., 0], out[..., 1])[..., None]
        out[..., :2] = np.where(n > 0, out[..., :2] / np.where(n > 0, n, 1.0), [1.0, 0.0])
        return out

    def norm_condition(self, p: Array) -> tuple[Array, Array] | None:
        """``(a^2 + b^2 - 1, its gradient)``."""
        grad = np.zeros_like(p)
        grad[..., 0], grad[..., 1] = 2 * p[..., 0], 2 * p[..., 1]
        return p[..., 0] ** 2 + p[..., 1] ** 2 - 1.0, grad


#: The families by name.
TRANSFORMS: dict[str, Transform] = {t.name: t for t in (Affine(), Similarity(), Rigid())}


def transform_family(transform: str | Transform) -> Transform:
    """The family named ``transform`` (a family is returned as it is).

    Raises
    ------
    UnknownNameError
        For a name that is not in :data:`TRANSFORMS`.
    """
    if isinstance(transform, Transform):
        return transform
    try:
        return TRANSFORMS[transform]
    except (KeyError, TypeError):
        raise UnknownNameError(
            f"unknown transform {transform!r} (transforms: {', '.join(TRANSFORMS)})"
        ) from None
