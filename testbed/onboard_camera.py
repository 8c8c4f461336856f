"""A robot's forward-looking pinhole camera: neighbours as coloured cylinders, arena walls, floor.

The camera looks horizontally along the robot's heading from ``offset_m``
ahead of its centre at ``height_m``. A point ``(X, Y, Z)`` in the camera
frame (X forward, Y left, Z up from the floor) appears at column
``cx - f Y / X`` and row ``cy - f (Z - height) / X``, ``f`` from the
horizontal field of view. Each column of the background is the ray's first
arena wall (a band from the floor to ``wall_height_m``) over the floor; each
robot is drawn, farthest first, as the quadrilateral between its silhouette's
tangent bearings, from its base to its top at the depth of its nearest point,
with a dark outline so that overlapping robots stay apart.

Simplifications: flat shading, no lighting, lens distortion, motion blur or
rolling shutter; a cylinder's curved top and base edges are drawn straight;
the camera sees robots and walls only (no obstacles, objects or markings),
and a wall hides a robot column by column where it stands nearer;
additive Gaussian pixel noise stands for sensor noise.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np

from testbed.geometry import to_robot_frame

FLOOR_BGR = (150, 150, 150)
WALL_BGR = (225, 225, 225)
SKY_BGR = (240, 240, 240)
ROBOT_BGR = (40, 40, 200)
"""Robots are red: the colour the detector (``agents.camera_detector``) looks for."""
OUTLINE_BGR = (20, 20, 60)


@dataclass(frozen=True)
class OnboardCamera:
    """Seed 001's CSI camera: 70 degree field of view, 640 x 480 at 30 fps; mount approximate."""

    width_px: int = 640
    """Image width (seed 001: 640)."""
    height_px: int = 480
    """Image height (seed 001: 480)."""
    hfov_deg: float = 70.0
    """Horizontal field of view (seed 001: 70 degrees)."""
    fps: float = 30.0
    """Frames per second (seed 001: 30)."""
    height_m: float = 0.12
    """Lens height above the floor (approximate for the Osoyoo car)."""
    offset_m: float = 0.1
    """Lens position ahead of the robot's centre (approximate)."""
    noise_std: float = 2.0
    """Gaussian pixel noise on the 0-255 scale."""

    @property
    def focal_px(self) -> float:
        return (self.width_px / 2) / math.tan(math.radians(self.hfov_deg) / 2)

    @property
    def centre_px(self) -> tuple[float, float]:
        return ((self.width_px - 1) / 2, (self.height_px - 1) / 2)


def camera_pose(camera: OnboardCamera, pose: np.ndarray) -> tuple[float, float, float]:
    x, y, heading = (float(v) for v in pose)
    return (x + camera.offset_m * math.cos(heading), y + camera.offset_m * math.sin(heading), heading)


def _wall_depths(camera: OnboardCamera, cam: tuple[float, float, float],
                 walls: tuple[tuple[tuple[float, float], tuple[float, float]], ...]) -> np.ndarray:
    """Depth (along the optical axis) of the first wall in each column; inf where none."""
    f, (cx, _) = camera.focal_px, camera.centre_px
    u = np.arange(camera.width_px)
    lateral = -(u - cx) / f  # Y / X of each column's ray
    c, s = math.cos(cam[2]), math.sin(cam[2])
    dx, dy = c - s * lateral, s + c * lateral  # ray direction per unit depth, world frame
    depth = np.full(camera.width_px, np.inf)
    for (ax, ay), (bx, by) in walls:
        ex, ey = bx - ax, by - ay
        denom = dx * ey - dy * ex
        with np.errstate(divide="ignore", invalid="ignore"):
            t = ((ax - cam[0]) * ey - (ay - cam[1]) * ex) / denom  # depth at which the ray meets the line
            w = ((ax - cam[0]) * dy - (ay - cam[1]) * dx) / denom  # position along the wall, 0..1
        hit = (denom != 0) & (t > 1e-6) & (w >= 0) & (w <= 1)
        depth = np.where(hit & (t < depth), t, depth)
    return depth


def render(camera: OnboardCamera, pose: np.ndarray, others: np.ndarray, radius_m: float, robot_height_m: float,
           walls: tuple[tuple[tuple[float, float], tuple[float, float]], ...], wall_height_m: float = 0.5,
           rng: np.random.Generator | None = None) -> np.ndarray:
    """The BGR image seen from ``pose`` (x, y, heading) with the other robots at ``others`` (N, 3)."""
    f, (_, cy) = camera.focal_px, camera.centre_px
    h = camera.height_px
    cam = camera_pose(camera, pose)
    depth = _wall_depths(camera, cam, walls)
    rows = np.arange(h)[:, None]
    with np.errstate(divide="ignore"):
        wall_top = np.where(np.isfinite(depth), cy - f * (wall_height_m - camera.height_m) / depth, -1.0)
        wall_base = np.where(np.isfinite(depth), cy + f * camera.height_m / depth, cy)
    layer = (rows >= wall_top[None]).astype(np.uint8) + (rows >= wall_base[None])  # 0 sky, 1 wall, 2 floor
    image = np.array([SKY_BGR, WALL_BGR, FLOOR_BGR], np.uint8)[layer]
    rel = to_robot_frame(np.array(cam), others)
    order = np.argsort(-np.hypot(rel[:, 0], rel[:, 1]))
    for X, Y in rel[order]:
        quad = _silhouette(X, Y, radius_m, robot_height_m, camera)
        if quad is None:
            continue
        u0, u1 = max(int(quad[:, 0].min()), 0), min(int(quad[:, 0].max()), camera.width_px - 1)
        hidden = depth[u0:u1 + 1] < X - radius_m  # columns where a wall stands in front of the robot
        if hidden.all():
            continue
        target = image.copy() if hidden.any() else image
        cv2.fillConvexPoly(target, quad, ROBOT_BGR, lineType=cv2.LINE_8)
        cv2.polylines(target, [quad], True, OUTLINE_BGR, 1, lineType=cv2.LINE_8)
        if hidden.any():
            seen = np.flatnonzero(~hidden) + u0
            image[:, seen] = target[:, seen]
    if rng is not None and camera.noise_std > 0:
        noisy = rng.standard_normal(image.shape, dtype=np.float32)
        noisy *= camera.noise_std
        noisy += image
        image = np.clip(noisy, 0, 255, out=noisy).astype(np.uint8)
    return image


def _silhouette(X: float, Y: float, r: float, height: float, camera: OnboardCamera) -> np.ndarray | None:
    d = math.hypot(X, Y)
    if d <= r or X <= 0:
        return None
    bearing, half = math.atan2(Y, X), math.asin(r / d)
    lo, hi = bearing - half, bearing + half
    limit = math.radians(89.0)
    if hi < -limit or lo > limit:
        return None
    lo, hi = max(lo, -limit), min(hi, limit)
    near = (d - r) * math.cos(bearing)
    if near <= 0.02:
        return None
    f, (cx, cy) = camera.focal_px, camera.centre_px
    u_left, u_right = cx - f * math.tan(hi), cx - f * math.tan(lo)
    top, base = cy - f * (height - camera.height_m) / near, cy + f * camera.height_m / near
    big = 4 * max(camera.width_px, camera.height_px)  # keep coordinates drawable
    pts = np.clip(np.array([[u_left, top], [u_right, top], [u_right, base], [u_left, base]]), -big, big)
    return np.round(pts).astype(np.int32)
