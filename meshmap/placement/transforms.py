"""The planar transform ``K = [[M, T], [0, 1]]`` (eq. 9), its families and objectives.

Each family writes K through a parameter vector ``p`` so that the placed pattern is linear in
it: ``uv(theta) = B(r_cp(theta)) p``.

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

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from meshmap.errors import UnknownNameError

Array = NDArray[np.float64]

#: Where M's entries (row-major) and T's sit in the affine parameters.
_AFFINE_M = np.array([0, 1, 3, 4])
_AFFINE_T = np.array([2, 5])

TRANSFORMS = ("affine", "similarity", "rigid")
OBJECTIVES = ("paper", "shape")
#: Weight of ||K||^2 in the ``shape`` objective (breaks ties; the shape term dominates).
SHAPE_TIE_BREAK = 1e-6


@dataclass(frozen=True)
class Transform:
    """One family of planar transforms (see the module docstring)."""

    name: str

    def __post_init__(self) -> None:
        if self.name not in TRANSFORMS:
            raise UnknownNameError(
                f"unknown transform {self.name!r} (transforms: {', '.join(TRANSFORMS)})"
            )

    @property
    def size(self) -> int:
        """Length of the parameter vector."""
        return 6 if self.name == "affine" else 4

    @property
    def dof(self) -> int:
        """Degrees of freedom (the rigid family's unit-norm condition removes one)."""
        return {"affine": 6, "similarity": 4, "rigid": 3}[self.name]

    def basis(self, r: Array) -> Array:
        """(..., 2) pattern points -> (..., 2, size) with ``uv = basis @ p``."""
        x, y = r[..., 0], r[..., 1]
        out = np.zeros(r.shape[:-1] + (2, self.size))
        if self.name == "affine":
            out[..., 0, 0], out[..., 0, 1], out[..., 0, 2] = x, y, 1.0
            out[..., 1, 3], out[..., 1, 4], out[..., 1, 5] = x, y, 1.0
        else:
            out[..., 0, 0], out[..., 0, 1], out[..., 0, 2] = x, -y, 1.0
            out[..., 1, 0], out[..., 1, 1], out[..., 1, 3] = y, x, 1.0
        return out

    def linear_part(self, p: Array) -> Array:
        """(..., size) -> (..., 2, 2) the matrix M."""
        p = np.asarray(p, dtype=np.float64)
        if self.name == "affine":
            return p[..., _AFFINE_M].reshape(p.shape[:-1] + (2, 2))
        out = np.empty(p.shape[:-1] + (2, 2))
        out[..., 0, 0] = out[..., 1, 1] = p[..., 0]
        out[..., 1, 0] = p[..., 1]
        np.negative(p[..., 1], out=out[..., 0, 1])
        return out

    def translation(self, p: Array) -> Array:
        """(..., size) -> (..., 2) the vector T."""
        p = np.asarray(p, dtype=np.float64)
        return p[..., _AFFINE_T] if self.name == "affine" else p[..., 2:4]

    def K(self, p: ArrayLike) -> Array:
        """The 3x3 matrix of eq. (9)."""
        k = np.eye(3)
        k[:2, :2] = self.linear_part(p)
        k[:2, 2] = self.translation(p)
        return k

    def params(self, M: ArrayLike, T: ArrayLike) -> Array:
        """Parameters of the family member nearest ``(M, T)`` (exact for members)."""
        m, t = np.asarray(M, dtype=np.float64), np.asarray(T, dtype=np.float64)
        if self.name == "affine":
            return np.array([m[0, 0], m[0, 1], t[0], m[1, 0], m[1, 1], t[1]])
        a, b = 0.5 * (m[0, 0] + m[1, 1]), 0.5 * (m[1, 0] - m[0, 1])
        if self.name == "rigid":
            n = np.hypot(a, b)
            a, b = (a / n, b / n) if n > 0 else (1.0, 0.0)
        return np.array([a, b, t[0], t[1]])

    def start(self, scale: float, angle: float, mirror: bool, T: ArrayLike) -> Array:
        """Parameters of ``M = scale * rotation(angle)`` (mirrored in v for affine), ``T``."""
        c, s = np.cos(angle), np.sin(angle)
        m = (1.0 if self.name == "rigid" else scale) * np.array([[c, -s], [s, c]])
        if mirror and self.name == "affine":
            m = m @ np.diag([1.0, -1.0])
        return self.params(m, T)

    def objective(self, name: str) -> tuple[Array, float]:
        """``(Q, c)`` with objective ``p^T Q p + c``."""
        if name not in OBJECTIVES:
            raise UnknownNameError(
                f"unknown objective {name!r} (objectives: {', '.join(OBJECTIVES)})"
            )
        paper = np.eye(6) if self.name == "affine" else np.diag([2.0, 2.0, 1.0, 1.0])
        if name == "paper":
            return paper, 1.0
        q = SHAPE_TIE_BREAK * paper
        if self.name == "affine":  # ((m11 - m22)^2 + (m12 + m21)^2) / 2
            for i, j, sign in ((0, 4, -1.0), (1, 3, 1.0)):
                q[i, i] += 0.5
                q[j, j] += 0.5
                q[i, j] += 0.5 * sign
                q[j, i] += 0.5 * sign
        return q, SHAPE_TIE_BREAK

    def feasible(self, p: Array) -> Array:
        """``p`` moved onto the family: a rigid transform's ``(a, b)`` scaled to unit norm."""
        if self.name != "rigid":
            return p
        out = np.array(p, dtype=np.float64, copy=True)
        n = np.hypot(out[..., 0], out[..., 1])[..., None]
        out[..., :2] = np.where(n > 0, out[..., :2] / np.where(n > 0, n, 1.0), [1.0, 0.0])
        return out

    def norm_condition(self, p: Array) -> tuple[Array, Array] | None:
        """Rigid: ``(a^2 + b^2 - 1, its gradient)``; None for the other families."""
        if self.name != "rigid":
            return None
        grad = np.zeros_like(p)
        grad[..., 0], grad[..., 1] = 2 * p[..., 0], 2 * p[..., 1]
        return p[..., 0] ** 2 + p[..., 1] ** 2 - 1.0, grad
