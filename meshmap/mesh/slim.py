"""SLIM (scalable locally injective maps) of a mesh region, its linear solves by conjugate
gradients.

One SLIM iteration for the symmetric Dirichlet energy ``sum_f A_f (s1^2 + s1^-2 + s2^2 +
s2^-2)`` (Rabinovich, Poranne, Panozzo and Sorkine-Hornung, 2017), as libigl's ``slim_solve``
runs it:

1. **local step**: each face's 2 x 2 Jacobian ``J`` (rows u and v, columns the face's own
   plane axes), its singular value decomposition ``J = U diag(s1, s2) V^T``, the closest
   rotation ``R = U V^T`` and the weights ``W = U diag(w1, w2) U^T``, ``w = sqrt((s - s^-3) /
   (s - 1))`` (1 where ``|s - 1| < 1e-8``, as libigl sets it);
2. **global step**: the flat map ``x`` that minimises ``sum_f A_f |W_f (J_f(x) - R_f)|^2 +
   p |x - x_k|^2``, a ``2m x 2m`` symmetric positive definite system (``p = 5e-5``: with the
   3D areas as the face weights, libigl 2.6's iterates solve this system to rounding, where
   its source names a proximal weight of ``1e-4``);
3. **line search**: the step ``min(1, 0.8 t*)`` towards that map, ``t*`` the first step at
   which a face would lose its area, halved (at most twelve tries) until the energy falls.

Why here and not libigl's ``slim_solve``: libigl builds the system's sparse matrix and factors
it afresh with Eigen's simplicial LDLT in every iteration. Here the system is never assembled:
conjugate gradients apply it face by face, preconditioned by one factorisation of a scalar
``m x m`` Laplacian weighted by each face's mean weight, which both of the coupled
coordinates share. From a start near an isometry (ARAP's map, the usual start) the weights
hardly change, the factorisation serves every iteration, and the solve takes 2 to 7
conjugate-gradient steps. Measured (``benchmarks/bench_mesh_slim.py``,
``tests/test_mesh_slim.py``): the iterates are libigl's to 4e-9 of the region's size or
closer over 30 iterations from Tutte's and the harmonic map (1e-12 from ARAP's map), in 0.13
to 0.37 times libigl's time; where the conjugate gradients do not converge (:data:`CG_MAX`
steps) the whole system is factored instead, as libigl does in every iteration.
"""

from __future__ import annotations

import math

import numpy as np
import scipy.sparse as sp

from meshmap.mesh.data import Array, Index
from meshmap.mesh.distortion import FaceFrames, face_frames

#: The global step's pull towards the current map, per unit of 3D area (libigl's, measured).
PROXIMAL = 5e-5
#: Where a singular value is this close to 1, its weight is 1 (libigl's rule).
WEIGHT_EPS = 1e-8
#: The line search's step is this fraction of the first step that flattens a face.
FLIP_MARGIN = 0.8
#: Halvings of the line search's step, at most.
HALVINGS = 12
#: Conjugate gradients stop when the residual is this fraction of the right-hand side's.
CG_RTOL = 1e-12
#: Conjugate-gradient steps at most, per solve; past them, the system is factored whole.
CG_MAX = 200
#: A solve that needs more steps than this refactors the preconditioner with the current
#: weights, for the next iteration.
CG_REFACTOR = 25


class Slim:
    """SLIM iterations of the symmetric Dirichlet energy over one mesh region.

    Parameters
    ----------
    points : (m, 3) float
        Vertex positions.
    faces : (k, 3) int
        Triangles without degenerate faces, every vertex used.
    frames : FaceFrames, optional
        Each face laid in its plane (:func:`meshmap.mesh.distortion.face_frames`), if the
        caller has them.

    Examples
    --------
    >>> import numpy as np
    >>> points = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [1, 1, 0.2]], dtype=float)
    >>> slim = Slim(points, np.array([[0, 1, 2], [1, 3, 2]]))
    >>> start = np.array([[0, 0], [1.1, 0], [0, 0.9], [1, 1]], dtype=float)
    >>> slim.energy(slim.step(start)) < slim.energy(start)
    True
    """

    def __init__(self, points: Array, faces: Index, frames: FaceFrames | None = None):
        faces = np.asarray(faces, dtype=np.int64)
        frames = frames if frames is not None else face_frames(points, faces)
        self.faces, self.area = faces, frames.area
        self.m, k = len(points), len(faces)
        # gradient of the affine function with corner values (f0, f1, f2) in the face's plane
        # (corners at (0, 0), (first, 0), third): gx = (f1 - f0) / first, gy from the third
        x1, (x2, y2) = frames.first, frames.third.T
        gx = np.stack([-1.0 / x1, 1.0 / x1, np.zeros(k)], axis=1)
        gy = np.stack([(x2 / x1 - 1.0) / y2, -(x2 / x1) / y2, 1.0 / y2], axis=1)
        g = np.stack([gx, gy], axis=1)  # (k, 2, 3)
        rows = np.repeat(np.arange(2 * k).reshape(k, 2), 3, axis=1).ravel()
        cols = np.repeat(faces, 2, axis=0).ravel()
        #: (2k, m): rows 2f and 2f + 1 give face f's derivatives along its plane's two axes
        self._grad = sp.csr_matrix((g.ravel(), (rows, cols)), shape=(2 * k, self.m))
        self._grad_t = self._grad.T.tocsr()
        # the per-face 3 x 3 stiffness (g^T g) laid out for one sparse matrix of weights
        stiff = np.einsum("kai,kaj->kij", g, g)
        self._stiff_rows = np.repeat(faces, 3, axis=1).ravel()
        self._stiff_cols = np.tile(faces, (1, 3)).ravel()
        self._stiff = stiff.reshape(k, 9)
        self._factor = None  # the preconditioner's factorisation, made at the first solve
        self.cg_steps: list[int] = []  # conjugate-gradient steps of each solve, for reports

    # -------------------------------------------------------------------------- the pieces
    def jacobians(self, uv: Array) -> Array:
        """(k, 2, 2) Jacobians of the flat map: rows u and v, columns the plane's axes."""
        d = (self._grad @ uv).reshape(-1, 2, 2)  # [f, axis, coordinate]
        return d.transpose(0, 2, 1)

    def energy(self, uv: Array) -> float:
        """The symmetric Dirichlet energy ``sum_f A_f (s1^2 + s1^-2 + s2^2 + s2^-2)``."""
        j = self.jacobians(uv)
        frob = np.einsum("kij,kij->k", j, j)
        det = j[:, 0, 0] * j[:, 1, 1] - j[:, 0, 1] * j[:, 1, 0]
        return float(np.sum(self.area * frob * (1.0 + 1.0 / (det * det))))

    def _local(self, uv: Array) -> tuple[Array, Array, Array, Array, Array]:
        """Each face's ``C = W^T W`` (as ``cuu, cuv, cvv``) and closest rotation (cos, sin)."""
        j = self.jacobians(uv)
        a, b, c, d = j[:, 0, 0], j[:, 0, 1], j[:, 1, 0], j[:, 1, 1]
        e, f, g, h = (a + d) / 2, (a - d) / 2, (c + b) / 2, (c - b) / 2
        q, r = np.hypot(e, h), np.hypot(f, g)
        phi = 0.5 * (np.arctan2(h, e) + np.arctan2(g, f))  # U = rot(phi)
        w1, w2 = _weight(q + r), _weight(q - r)
        cu, su = np.cos(phi), np.sin(phi)
        # C = W^2 = U diag(w1^2, w2^2) U^T
        p1, p2 = w1 * w1, w2 * w2
        cuu = cu * cu * p1 + su * su * p2
        cvv = su * su * p1 + cu * cu * p2
        cuv = cu * su * (p1 - p2)
        return cuu, cuv, cvv, e / q, h / q  # R = rot(a2): cos = e / q, sin = h / q

    def _apply(self, x: Array, cuu: Array, cuv: Array, cvv: Array) -> Array:
        """The global step's matrix times ``x`` ((m, 2))."""
        d = (self._grad @ x).reshape(-1, 2, 2)  # [f, axis, coordinate]
        ju, jv = d[:, :, 0], d[:, :, 1]
        w = self.area[:, None]
        out = np.empty_like(d)
        out[:, :, 0] = w * (cuu[:, None] * ju + cuv[:, None] * jv)
        out[:, :, 1] = w * (cuv[:, None] * ju + cvv[:, None] * jv)
        return self._grad_t @ out.reshape(-1, 2) + PROXIMAL * x

    def _precondition(self, cuu: Array, cvv: Array) -> None:
        """Factor the scalar Laplacian weighted by each face's mean weight."""
        self._factor = self._factored([[0.5 * (cuu + cvv)]])

    def _factored(self, blocks: list[list[Array]]):
        """The sparse LU of ``sum_f A_f kron(C_f, g_f^T g_f) + p I``, ``C_f`` the faces' n x n
        ``blocks`` of weights (one block: a scalar Laplacian; 2 x 2: the whole system)."""
        from scipy.sparse.linalg import splu

        m, n, w = self.m, len(blocks), self.area[:, None]
        pairs = [(i, j) for i in range(n) for j in range(n)]
        rows = np.concatenate([self._stiff_rows + i * m for i, _ in pairs])
        cols = np.concatenate([self._stiff_cols + j * m for _, j in pairs])
        vals = np.concatenate([(self._stiff * (w * blocks[i][j][:, None])).ravel()
                               for i, j in pairs])
        matrix = sp.csc_matrix((vals, (rows, cols)), shape=(n * m, n * m))
        matrix = matrix + PROXIMAL * sp.identity(n * m, format="csc")
        return splu(matrix, permc_spec="MMD_AT_PLUS_A", diag_pivot_thresh=0.0,
                    options={"SymmetricMode": True})

    def _solve(self, rhs: Array, x: Array, cuu: Array, cuv: Array, cvv: Array) -> Array:
        """The global step: preconditioned conjugate gradients from ``x``; the whole system
        factored where they do not converge."""
        if self._factor is None:
            self._precondition(cuu, cvv)
        r = rhs - self._apply(x, cuu, cuv, cvv)
        goal = CG_RTOL * float(np.linalg.norm(rhs))
        if float(np.linalg.norm(r)) <= goal:  # already the solution (an isometry, say)
            self.cg_steps.append(0)
            return x
        z = self._factor.solve(r)
        p = z.copy()
        rz = float(np.vdot(r, z))
        for steps in range(1, CG_MAX + 1):
            q = self._apply(p, cuu, cuv, cvv)
            alpha = rz / float(np.vdot(p, q))
            x = x + alpha * p
            r = r - alpha * q
            if float(np.linalg.norm(r)) <= goal:
                break
            z = self._factor.solve(r)
            rz, rz_old = float(np.vdot(r, z)), rz
            p = z + (rz / rz_old) * p
        else:
            return self._direct(rhs, cuu, cuv, cvv)
        self.cg_steps.append(steps)
        if steps > CG_REFACTOR:  # the weights moved away from the preconditioner's
            self._factor = None
        return x

    def _direct(self, rhs: Array, cuu: Array, cuv: Array, cvv: Array) -> Array:
        """The global step by one sparse LU of the whole ``2m x 2m`` system."""
        lu = self._factored([[cuu, cuv], [cuv, cvv]])
        self.cg_steps.append(-1)
        self._factor = None  # the weights are far from its: the next solve refactors
        return lu.solve(rhs.T.ravel()).reshape(2, self.m).T

    def _max_step(self, uv: Array, step: Array) -> float:
        """The first positive ``t`` at which a face of ``uv + t step`` has no area (inf if
        none), as libigl's ``compute_max_step_from_singularities``."""
        f = self.faces
        u1, u2, u3 = uv[f[:, 0]], uv[f[:, 1]], uv[f[:, 2]]
        v1, v2, v3 = step[f[:, 0]], step[f[:, 1]], step[f[:, 2]]
        eu, fu, ev, fv = u2 - u1, u3 - u1, v2 - v1, v3 - v1
        # det[e + t ev, f + t fv] = a t^2 + b t + c
        a = ev[:, 0] * fv[:, 1] - ev[:, 1] * fv[:, 0]
        b = (eu[:, 0] * fv[:, 1] - eu[:, 1] * fv[:, 0]
             + ev[:, 0] * fu[:, 1] - ev[:, 1] * fu[:, 0])
        c = eu[:, 0] * fu[:, 1] - eu[:, 1] * fu[:, 0]
        with np.errstate(invalid="ignore", divide="ignore"):
            delta = b * b - 4 * a * c
            root = np.sqrt(delta)
            t1, t2 = (-b + root) / (2 * a), (-b - root) / (2 * a)
        hi, lo = np.maximum(t1, t2), np.minimum(t1, t2)
        # the smallest positive root; none where the roots are complex or equal, or a = 0
        t = np.where(lo > 0, lo, hi)
        fine = (a != 0) & (delta >= 0) & (hi != lo) & (hi > 0)
        return float(np.min(t[fine])) if np.any(fine) else math.inf

    # ---------------------------------------------------------------------------- iterate
    def step(self, uv: Array) -> Array:
        """One SLIM iteration from the flip-free map ``uv`` ((m, 2)); the map it ends at."""
        uv = np.ascontiguousarray(uv, dtype=np.float64)
        cuu, cuv, cvv, cos, sin = self._local(uv)
        # right-hand side grad^T A (C R): target[f, axis, coordinate] = A_f (C R)[coordinate,
        # axis], laid out as in _apply; R = [[cos, -sin], [sin, cos]]
        target = np.empty((len(cuu), 2, 2))
        w = self.area
        target[:, 0, 0] = w * (cuu * cos + cuv * sin)
        target[:, 1, 0] = w * (-cuu * sin + cuv * cos)
        target[:, 0, 1] = w * (cuv * cos + cvv * sin)
        target[:, 1, 1] = w * (-cuv * sin + cvv * cos)
        rhs = self._grad_t @ target.reshape(-1, 2) + PROXIMAL * uv
        goal = self._solve(rhs, uv.copy(), cuu, cuv, cvv)
        return self._line_search(uv, goal - uv)

    def _line_search(self, uv: Array, direction: Array) -> Array:
        """libigl's flip-avoiding line search from ``uv`` along ``direction``."""
        t = min(1.0, FLIP_MARGIN * self._max_step(uv, direction))
        old = self.energy(uv)
        for _ in range(HALVINGS):
            trial = uv + t * direction
            if self.energy(trial) < old:
                return trial
            t /= 2
        return uv


def _weight(s: Array) -> Array:
    """SLIM's weight of a singular value for the symmetric Dirichlet energy."""
    with np.errstate(invalid="ignore", divide="ignore"):
        w = np.sqrt(2 * (s - s ** -3) / (2 * (s - 1)))
    return np.where(np.abs(s - 1) < WEIGHT_EPS, 1.0, w)
