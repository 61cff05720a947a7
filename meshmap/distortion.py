"""How much a map distorts: singular values of its Jacobian and the paper's E_i, E_c (eq. 24)."""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

Array = NDArray[np.float64]


def singular_values(jacobian: ArrayLike) -> tuple[Array, Array]:
    """Singular values ``sigma1 >= sigma2`` of (..., 3, 2) Jacobians.

    Computed in closed form from the first fundamental form ``[[E, F], [F, G]]``
    (eq. 5): ``sigma^2 = (E + G)/2 +- sqrt(((E - G)/2)^2 + F^2)``.
    """
    j = np.asarray(jacobian, dtype=np.float64)
    e = np.sum(j[..., 0] ** 2, axis=-1)
    f = np.sum(j[..., 0] * j[..., 1], axis=-1)
    g = np.sum(j[..., 1] ** 2, axis=-1)
    mean = 0.5 * (e + g)
    rad = np.hypot(0.5 * (e - g), f)
    s1 = np.sqrt(mean + rad)
    # sigma1 * sigma2 = |J_u x J_v| = sqrt(EG - F^2), accurate where sigma2 is small
    area = np.linalg.norm(np.cross(j[..., 0], j[..., 1]), axis=-1)
    with np.errstate(divide="ignore", invalid="ignore"):
        s2 = np.where(s1 > 0, area / s1, 0.0)
    return s1, s2


@dataclass(frozen=True)
class Distortion:
    """Distortion of a map over a sampled path.

    ``sigma_min``/``sigma_max`` bound the length scale factors, ``conformal_max`` is the worst
    ratio ``sigma1 / sigma2`` (1 for angle-preserving), ``area_min``/``area_max`` bound
    ``sigma1 * sigma2``. ``E_i`` and ``E_c`` are the paper's eq. (24) taken over consecutive
    samples (see :func:`path_errors`).
    """

    sigma_min: float
    sigma_max: float
    conformal_max: float
    area_min: float
    area_max: float
    E_i: float
    E_c: float
    E_note: str = "E_i, E_c: paper eq. (24) over consecutive samples (arc length and turning angle)"

    def as_dict(self) -> dict:
        """JSON-ready dict."""
        return asdict(self)


def path_errors(points_3d: ArrayLike, points_2d: ArrayLike,
                drawn: ArrayLike | None = None) -> tuple[float, float]:
    """The paper's E_i and E_c (eq. 24) over consecutive samples.

    ``E_i = sum_k (|P_{k+1} - P_k| - |q_{k+1} - q_k|)^2`` compares segment lengths on the
    surface and in the plane; ``E_c = sum_k (a3_k - a2_k)^2`` compares the turning angles
    between consecutive segments (radians). ``drawn`` ((n - 1,) bool, optional) leaves out
    the segments that are not part of the path (the travels between pieces) and the turns
    next to them.
    """
    p = np.asarray(points_3d, dtype=np.float64)
    q = np.asarray(points_2d, dtype=np.float64)
    dp, dq = np.diff(p, axis=0), np.diff(q, axis=0)
    lp, lq = np.linalg.norm(dp, axis=1), np.linalg.norm(dq, axis=1)
    if drawn is None:
        e_i = float(np.sum((lp - lq) ** 2))
    else:
        drawn = np.asarray(drawn, dtype=bool)
        e_i = float(np.sum(((lp - lq) ** 2)[drawn]))

    def turning(d: Array, lengths: Array) -> Array:
        a, b = d[:-1], d[1:]
        cos = np.sum(a * b, axis=1)
        sin = np.linalg.norm(np.cross(np.pad(a, ((0, 0), (0, 3 - a.shape[1]))),
                                      np.pad(b, ((0, 0), (0, 3 - b.shape[1])))), axis=1)
        return np.arctan2(sin, cos)

    keep = (lp[:-1] > 0) & (lp[1:] > 0) & (lq[:-1] > 0) & (lq[1:] > 0)
    if drawn is not None:
        keep &= drawn[:-1] & drawn[1:]
    e_c = float(np.sum((turning(dp, lp) - turning(dq, lq))[keep] ** 2)) if len(dp) > 1 else 0.0
    return e_i, e_c


def distortion(jacobian: ArrayLike, points_3d: ArrayLike, points_2d: ArrayLike,
               drawn: ArrayLike | None = None) -> Distortion:
    """Summarise the distortion of a map along a sampled path.

    Parameters
    ----------
    jacobian : (n, 3, 2) float
        The map's Jacobian with respect to the flat coordinates, at each sample.
    points_3d : (n, 3) float
        The mapped samples.
    points_2d : (n, 2) float
        The flat samples.
    drawn : (n - 1,) bool, optional
        Which segments are part of the path (see :func:`path_errors`); all when omitted.
    """
    s1, s2 = singular_values(jacobian)
    ok = np.isfinite(s1) & np.isfinite(s2)
    s1, s2 = s1[ok], s2[ok]
    with np.errstate(divide="ignore"):
        ratio = np.where(s2 > 0, s1 / s2, np.inf)
    e_i, e_c = path_errors(points_3d, points_2d, drawn)
    return Distortion(
        sigma_min=float(np.min(s2)),
        sigma_max=float(np.max(s1)),
        conformal_max=float(np.max(ratio)),
        area_min=float(np.min(s1 * s2)),
        area_max=float(np.max(s1 * s2)),
        E_i=e_i,
        E_c=e_c,
    )
