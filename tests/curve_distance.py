"""Distances between a sampled path and the true curve it stands for, computed exactly
(no meshmap code): a round trip through the plane is within the chord tolerance when every
sample is that close to the curve and every point of the curve that close to the samples'
polyline."""

from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree


def to_dense_curve(points: np.ndarray, dense: np.ndarray) -> np.ndarray:
    """(m,) distance from each point to a densely sampled curve (ordered points): to the two
    segments beside its nearest dense point. The error is the dense chords' (tiny), and a
    nearest segment missed only makes the distance larger: the measure errs on the safe
    side."""
    _, idx = cKDTree(dense).query(points)
    lo = np.clip(idx - 1, 0, len(dense) - 2)
    hi = np.clip(idx, 0, len(dense) - 2)
    d1 = point_segment_distance_pairs(points, dense[lo], dense[lo + 1])
    d2 = point_segment_distance_pairs(points, dense[hi], dense[hi + 1])
    return np.minimum(d1, d2)


def point_segment_distance_pairs(p: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """(m,) distance from p[i] to the segment a[i] b[i]."""
    ab, ap = b - a, p - a
    f = np.clip(np.sum(ap * ab, axis=1) / np.maximum(np.sum(ab * ab, axis=1), 1e-300), 0, 1)
    return np.linalg.norm(ap - f[:, None] * ab, axis=1)


def densify(polyline: np.ndarray, points: int = 100_000) -> np.ndarray:
    """The same polyline with points added along its segments (about ``points`` in all)."""
    seg = np.linalg.norm(np.diff(polyline, axis=0), axis=1)
    step = max(seg.sum() / points, 1e-300)
    k = np.maximum(1, np.ceil(seg / step)).astype(int)
    i = np.repeat(np.arange(len(seg)), k)
    f = (np.arange(len(i)) - np.repeat(np.cumsum(k) - k, k)) / k[i]
    out = polyline[i] + f[:, None] * (polyline[i + 1] - polyline[i])
    return np.vstack([out, polyline[-1:]])


def round_trip_error(samples: np.ndarray, truth: np.ndarray) -> tuple[float, float]:
    """(largest distance from a sample to the curve, largest distance from the curve to the
    samples' polyline), the curve given as a polyline whose chords are far below the
    tolerance (its straight parts may be long: they are filled in here)."""
    dense = densify(truth)
    there = float(to_dense_curve(samples, dense).max())
    back = float(to_dense_curve(dense[:: max(1, len(dense) // 50_000)], densify(samples)).max())
    return there, back
