"""Ray casts for many robots at once: IR rays against robot discs and wall capsules, in numpy.

The same geometry as pymunk's ``segment_query_first`` with a zero-radius ray
(the per-robot sensors' query): a ray hits a disc or a capsule (a wall
segment with half its thickness as radius) at the first point where it
enters it; a ray that starts inside a shape does not see it. Results agree
with pymunk's to floating-point rounding (tested to 1e-9 m).

Candidate robots come from a k-d tree (``scipy.spatial.cKDTree``) of the disc
centres: only pairs closer than the ray reach plus both radii are tested, so
the work grows with the number of robots, not its square.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree


def ray_disc_alpha(origin: np.ndarray, delta: np.ndarray, centre: np.ndarray, radius: np.ndarray) -> np.ndarray:
    """Fraction along ``origin + alpha * delta`` where each ray enters its disc; inf if it does not."""
    m = origin - centre
    a = np.einsum("...i,...i", delta, delta)
    b = np.einsum("...i,...i", m, delta)
    c = np.einsum("...i,...i", m, m) - radius ** 2
    disc = b * b - a * c
    with np.errstate(invalid="ignore"):
        alpha = (-b - np.sqrt(disc)) / a
    hit = (disc >= 0) & (alpha >= 0) & (alpha <= 1)
    return np.where(hit, alpha, np.inf)


def ray_capsule_alpha(origin: np.ndarray, delta: np.ndarray, a: np.ndarray, b: np.ndarray,
                      radius: float) -> np.ndarray:
    """Rays (M, 2) against capsules (S, 2)-(S, 2) of one radius: (M, S) entry fractions (inf: miss)."""
    o, d = origin[:, None, :], delta[:, None, :]
    seg = (b - a)[None]
    length = np.linalg.norm(seg, axis=-1)
    normal = np.stack([-seg[..., 1], seg[..., 0]], axis=-1) / length[..., None]
    side = np.sign(np.einsum("...i,...i", o - a[None], normal))
    side = np.where(side == 0, 1.0, side)
    offset = normal * (side * radius)[..., None]  # the flat face that faces the ray's start
    p = a[None] + offset
    denom = np.einsum("...i,...i", d, normal)
    with np.errstate(divide="ignore", invalid="ignore"):
        alpha = np.einsum("...i,...i", p - o, normal) / denom
        along = np.einsum("...i,...i", o + alpha[..., None] * d - p, seg) / length ** 2
    face = np.where((alpha >= 0) & (alpha <= 1) & (along >= 0) & (along <= 1) & (denom != 0), alpha, np.inf)
    caps = np.minimum(ray_disc_alpha(o, d, a[None], radius), ray_disc_alpha(o, d, b[None], radius))
    return np.minimum(face, caps)


def ray_distances_m(poses: np.ndarray, radii_m: np.ndarray, offsets_m: np.ndarray, angles_rad: np.ndarray,
                    range_m: float, walls: tuple[np.ndarray, np.ndarray, float] | None = None) -> np.ndarray:
    """(robots, sensors) distance to the first robot or wall along each sensor's ray; inf beyond range.

    ``poses`` (N, 3) x, y, heading; ``offsets_m`` (K, 2) sensor positions in the robot frame;
    ``angles_rad`` (K,) their directions; ``walls`` (starts, ends, radius).
    """
    n, k = len(poses), len(angles_rad)
    x, y, h = poses[:, 0], poses[:, 1], poses[:, 2]
    c, s = np.cos(h)[:, None], np.sin(h)[:, None]
    ox, oy = offsets_m[:, 0][None], offsets_m[:, 1][None]
    origin = np.empty((n, k, 2))  # (N, K, 2)
    origin[..., 0], origin[..., 1] = x[:, None] + c * ox - s * oy, y[:, None] + s * ox + c * oy
    ca, sa = range_m * np.cos(angles_rad)[None], range_m * np.sin(angles_rad)[None]
    delta = np.empty((n, k, 2))  # the rays' directions by angle addition: two cosines per robot, not per ray
    delta[..., 0], delta[..., 1] = c * ca - s * sa, s * ca + c * sa
    alpha = np.full((n, k), np.inf)
    reach = range_m + float(np.max(np.hypot(offsets_m[:, 0], offsets_m[:, 1]))) + 2 * float(np.max(radii_m))
    if n > 1:
        # an unbalanced tree builds in half the time and finds the same pairs
        pairs = cKDTree(poses[:, :2], balanced_tree=False, compact_nodes=False).query_pairs(
            reach, output_type="ndarray")
        if len(pairs):
            i = np.concatenate([pairs[:, 0], pairs[:, 1]])  # each pair both ways: i's rays against j's disc
            j = np.concatenate([pairs[:, 1], pairs[:, 0]])
            hits = ray_disc_alpha(origin[i], delta[i], poses[j, None, :2], radii_m[j, None])
            np.minimum.at(alpha, i, hits)
    if walls is not None and len(walls[0]):
        starts, ends, radius = walls
        # only robots within reach of a wall's bounding box can see it
        lo, hi = np.minimum(starts, ends) - reach - radius, np.maximum(starts, ends) + reach + radius
        close = np.zeros(n, bool)
        for (x0, y0), (x1, y1) in zip(lo.tolist(), hi.tolist(), strict=True):  # few walls, many robots
            close |= (x >= x0) & (x <= x1) & (y >= y0) & (y <= y1)
        near = np.flatnonzero(close)
        if len(near):
            hits = ray_capsule_alpha(origin[near].reshape(-1, 2), delta[near].reshape(-1, 2), starts, ends, radius)
            alpha[near] = np.minimum(alpha[near], hits.min(axis=1).reshape(len(near), k))
    return alpha * range_m
