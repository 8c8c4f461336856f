"""A robot's low-resolution forward camera for scenes of vertical faces: boxes, goals, walls, robots.

Seed 003's Khepera IV camera at 192 x 144 with its lens 2.5 cm above the
floor. Each image column is a ray from the lens; every face it crosses (a
vertical rectangle standing on the floor) and every robot (a cylinder) is
drawn from its base to its top at the depth where the ray meets it, behind
a per-pixel depth buffer, so a box hides the goal behind it: the occlusion
that seed 003's Observer exists to overcome. A face may carry coloured
bands (the box's red markers) between fractions of its length and heights.

Anything nearer than ``min_focus_m`` blacks its column out: the thesis says
the camera is "blacked out" when the robot touches the box.

Simplifications: a face's depth is taken along the optical axis at the
ray's hit (exact for a pinhole); one ray per pixel, then an isotropic
Gaussian blur (``blur_sigma_px``) standing for the lens and each pixel's
area, which mixes colours across edges as a real sensor does; flat colours,
no lighting or lens distortion; additive Gaussian noise, independent per
pixel and channel (colour noise; no Bayer demosaicing); the floor and the
space above the walls are uniform.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np

from testbed.onboard_camera import OnboardCamera

FLOOR_BGR = (120, 120, 120)
SKY_BGR = (200, 200, 200)

Point = tuple[float, float]


@dataclass(frozen=True)
class Face:
    """A vertical rectangle from ``a`` to ``b`` on the floor, ``height_m`` tall."""

    a: Point
    b: Point
    height_m: float
    bgr: tuple[int, int, int]
    bands: tuple[tuple[float, float, float, float, tuple[int, int, int]], ...] = ()
    """(from, to) as fractions of the length from ``a``, (low, high) in metres, colour."""


@dataclass(frozen=True)
class ColumnCamera(OnboardCamera):
    """The Khepera IV's camera as seed 003 uses it: 192 x 144, lens 2.5 cm up at the robot's front edge."""

    width_px: int = 192
    height_px: int = 144
    hfov_deg: float = 60.0
    height_m: float = 0.025
    offset_m: float = 0.07
    min_focus_m: float = 0.03
    blur_sigma_px: float = 0.0
    """Gaussian blur of the lens and the pixels' area (0: sharp, one ray per pixel)."""


def box_faces(corners: np.ndarray, height_m: float, bgr, marker_m: float, marker_bgr) -> list[Face]:
    """The four sides of a box (corners counter-clockwise, long side first) with a marker square at each end.

    The markers are ``marker_m`` squares centred on the side's height, at both ends of the long sides and
    across the end faces."""
    faces = []
    low, high = max(0.0, (height_m - marker_m) / 2), min(height_m, (height_m + marker_m) / 2)
    for k in range(4):
        a, b = corners[k], corners[(k + 1) % 4]
        length = float(np.hypot(*(np.subtract(b, a))))
        if length > 1.5 * marker_m:
            f = marker_m / length
            bands = ((0.0, f, low, high, marker_bgr), (1.0 - f, 1.0, low, high, marker_bgr))
        else:
            bands = ((0.0, 1.0, low, high, marker_bgr),)
        faces.append(Face(tuple(a), tuple(b), height_m, bgr, bands))
    return faces


def render(camera: ColumnCamera, pose: tuple[float, float, float], faces: list[Face],
           cylinders: list[tuple[float, float, float, float, tuple[int, int, int]]],
           rng: np.random.Generator | None = None) -> np.ndarray:
    """The BGR image from ``pose``; ``cylinders`` are (x, y, radius, height, colour)."""
    w, h, f = camera.width_px, camera.height_px, camera.focal_px
    cx, cy = (w - 1) / 2, (h - 1) / 2
    x, y, heading = pose
    ox, oy = x + camera.offset_m * math.cos(heading), y + camera.offset_m * math.sin(heading)
    lateral = -(np.arange(w) - cx) / f
    c, s = math.cos(heading), math.sin(heading)
    dx, dy = c - s * lateral, s + c * lateral  # ray direction per unit of depth
    rows = np.arange(h, dtype=float)[:, None]
    horizon = np.broadcast_to(rows < cy, (h, w))
    image = np.where(horizon[..., None], np.array(SKY_BGR, np.uint8), np.array(FLOOR_BGR, np.uint8))
    depth = np.full((h, w), np.inf)
    nearest = np.full(w, np.inf)

    def paint(t: np.ndarray, hit: np.ndarray, low_m, high_m, bgr) -> None:
        with np.errstate(divide="ignore", invalid="ignore"):
            top = cy - f * (high_m - camera.height_m) / t
            base = cy - f * (low_m - camera.height_m) / t
        mask = hit & (rows >= top) & (rows <= base) & (t < depth)
        image[mask] = bgr
        depth[mask] = np.broadcast_to(t, (h, w))[mask]

    for face in faces:
        ex, ey = face.b[0] - face.a[0], face.b[1] - face.a[1]
        denom = dx * ey - dy * ex
        with np.errstate(divide="ignore", invalid="ignore"):
            t = ((face.a[0] - ox) * ey - (face.a[1] - oy) * ex) / denom
            along = ((face.a[0] - ox) * dy - (face.a[1] - oy) * dx) / denom
        hit = (denom != 0) & (t > 1e-6) & (along >= 0) & (along <= 1)
        if not hit.any():
            continue
        nearest = np.where(hit, np.minimum(nearest, t), nearest)
        paint(t, hit, 0.0, face.height_m, face.bgr)
        for lo, hi, z0, z1, bgr in face.bands:
            band = hit & (along >= lo) & (along <= hi)
            if band.any():
                paint(t - 1e-9, band, z0, z1, bgr)
    for px, py, radius, height, bgr in cylinders:
        qx, qy = px - ox, py - oy
        a = dx * dx + dy * dy
        b = dx * qx + dy * qy
        disc = b * b - a * (qx * qx + qy * qy - radius * radius)
        with np.errstate(invalid="ignore"):
            t = (b - np.sqrt(disc)) / a
        hit = (disc > 0) & (t > 1e-6)
        if hit.any():
            nearest = np.where(hit, np.minimum(nearest, t), nearest)
            paint(np.where(hit, t, np.inf), hit, 0.0, height, bgr)
    image[:, nearest < camera.min_focus_m] = 0
    if camera.blur_sigma_px > 0:
        image = cv2.GaussianBlur(image, (0, 0), camera.blur_sigma_px, borderType=cv2.BORDER_REPLICATE)
    if rng is not None and camera.noise_std > 0:
        noisy = rng.standard_normal(image.shape, dtype=np.float32) * camera.noise_std + image
        image = np.clip(noisy, 0, 255).astype(np.uint8)
    return image
