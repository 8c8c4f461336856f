"""Seed 003's Observer: a corner-mounted camera that finds colour blobs and reports their pixels.

The Observer of the thesis (Sec. 4.2) is a webcam high in a corner of the
arena. It segments the frame by colour, takes the centres of the box's two
red markers and of the green goal, and shares those pixel coordinates as
they are: no calibration, no translation to the floor. The robots compare
pixel distances (D1, D2) and nothing else.

``render_scene`` draws what the camera sees with ``tracker.camera``'s
projection: the floor, the goal's top, the robots' tops and the box's top
with a red marker square at each end. ``find_blobs`` thresholds the frame in
HSV with OpenCV and returns the centroids of the two largest red blobs, the
largest green blob and, for each robot colour, the largest blob of it.

Deviation from the thesis, for a reason: the thesis' SEARCH behaviour turns
a robot towards the box "as seen by the Observer", which needs the robot's
own place in the Observer's image, yet the thesis does not say how the
Observer finds robots. Here each robot carries a top marker of its own
colour (blue, yellow, magenta, ...) and the Observer reports it like the
others: a pixel centroid, untranslated.

Simplifications: top faces only, drawn lowest first (a taller top occludes a
lower one wherever they overlap in the image, which is right for a camera
looking down); flat colours with additive Gaussian noise; no lighting,
shadows or white balance; the box's sides are not drawn.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np

from tracker.camera import OUTSIDE_BGR, TABLE_BGR, Camera, _disc, _polygon, _rect

BOX_TOP_BGR = (60, 110, 150)
"""Cardboard brown."""
MARKER_BGR = (30, 30, 220)
GOAL_BGR = (40, 200, 40)
ROBOT_TOP_BGR = ((220, 80, 20), (20, 220, 230), (200, 40, 200), (230, 230, 20))
"""Top-marker colour of robot 0, 1, ...: blue, yellow, magenta, cyan."""
ROBOT_HUES = ((100, 125), (20, 35), (140, 165), (80, 99))
"""OpenCV hue ranges (0-179) of those colours."""


@dataclass(frozen=True)
class ObserverScene:
    """What the Observer's frame shows, in world coordinates (metres, radians)."""

    floor_m: tuple[float, float, float, float]
    box_corners_m: tuple[tuple[float, float], ...]
    box_height_m: float
    markers_m: tuple[tuple[tuple[float, float], ...], ...]
    """Each marker's corners on the box top (two markers)."""
    goal_corners_m: tuple[tuple[float, float], ...]
    goal_height_m: float
    robot_poses: np.ndarray
    robot_radius_m: float
    robot_height_m: float


@dataclass(frozen=True)
class Blobs:
    """Pixel centroids (u, v) found in one frame; None where a colour was not found."""

    markers: tuple[tuple[float, float], ...]
    """Zero, one or two red blobs, largest first."""
    goal: tuple[float, float] | None
    robots: tuple[tuple[float, float] | None, ...]


def corner_camera(floor_m: tuple[float, float, float, float], height_m: float, back_m: float,
                  width_px: int = 640, height_px: int = 480, hfov_deg: float = 70.0,
                  noise_std: float = 2.0) -> Camera:
    """A camera ``height_m`` above the floor, ``back_m`` outside the lower-left corner, aimed at the centre."""
    x0, y0, x1, y1 = floor_m
    diagonal = math.hypot(x1 - x0, y1 - y0)
    ux, uy = (x1 - x0) / diagonal, (y1 - y0) / diagonal
    centre = ((x0 + x1) / 2, (y0 + y1) / 2, 0.0)
    return Camera(width_px=width_px, height_px=height_px, hfov_deg=hfov_deg, noise_std=noise_std,
                  position_m=(x0 - back_m * ux, y0 - back_m * uy, height_m), look_at_m=centre, up=(0.0, 0.0, 1.0))


def mounted_camera(position_m: tuple[float, float, float], floor_m: tuple[float, float, float, float],
                   width_px: int = 640, height_px: int = 480, hfov_deg: float = 70.0,
                   noise_std: float = 2.0) -> Camera:
    """A camera fixed at ``position_m`` (a room's corner or wall, under the ceiling) and aimed so the floor
    rectangle ``floor_m`` sits centred in its image, as one mounts a camera to watch an arena: Newton steps
    on the floor point it looks at, until the arena's bounding box in the image is centred to a pixel."""
    x0, y0, x1, y1 = floor_m
    corners = np.array([[x0, y0, 0.0], [x1, y0, 0.0], [x1, y1, 0.0], [x0, y1, 0.0]])
    middle = np.array([(width_px - 1) / 2, (height_px - 1) / 2])

    def camera(look: np.ndarray) -> Camera:
        return Camera(width_px=width_px, height_px=height_px, hfov_deg=hfov_deg, noise_std=noise_std,
                      position_m=position_m, look_at_m=(float(look[0]), float(look[1]), 0.0), up=(0.0, 0.0, 1.0))

    def offset(look: np.ndarray) -> np.ndarray:
        px = camera(look).project(corners)
        return (px.min(axis=0) + px.max(axis=0)) / 2 - middle

    look = np.array([(x0 + x1) / 2, (y0 + y1) / 2])
    for _ in range(20):
        error = offset(look)
        if np.abs(error).max() < 0.5:
            break
        step = 0.01
        jacobian = np.column_stack([(offset(look + d) - error) / step for d in np.eye(2) * step])
        look = look - np.linalg.solve(jacobian, error)
    return camera(look)


class NoiseBank:
    """Gaussian pixel noise for large frames: ``frames`` noise images drawn once, one picked per frame.

    Drawing 6 million normals per 1080p frame would cost more than rendering and segmenting it; the
    colours are far from every threshold, so a repeating pattern changes no decision (approximate)."""

    def __init__(self, camera: Camera, rng: np.random.Generator, frames: int = 8) -> None:
        shape = (camera.height_px, camera.width_px, 3)
        self.rng = rng
        self.frames = [np.clip(np.rint(rng.standard_normal(shape, dtype=np.float32) * camera.noise_std), -127, 127)
                       .astype(np.int16) for _ in range(frames)]

    def apply(self, image: np.ndarray) -> np.ndarray:
        noise = self.frames[int(self.rng.integers(len(self.frames)))]
        return cv2.add(image.astype(np.int16), noise).clip(0, 255).astype(np.uint8)


def render_scene(camera: Camera, scene: ObserverScene, noise: NoiseBank | None = None) -> np.ndarray:
    image = np.full((camera.height_px, camera.width_px, 3), OUTSIDE_BGR, np.uint8)
    _polygon(image, camera, _rect(*scene.floor_m), TABLE_BGR)

    def top(corners, z: float, colour) -> None:
        pts = np.asarray(corners, float)
        _polygon(image, camera, np.column_stack([pts, np.full(len(pts), z)]), colour)

    layers = [(scene.goal_height_m, lambda: top(scene.goal_corners_m, scene.goal_height_m, GOAL_BGR)),
              (scene.robot_height_m, lambda: _robots(image, camera, scene)),
              (scene.box_height_m, lambda: [top(scene.box_corners_m, scene.box_height_m, BOX_TOP_BGR),
                                            *(top(m, scene.box_height_m + 1e-3, MARKER_BGR) for m in scene.markers_m)])]
    for _, draw in sorted(layers, key=lambda layer: layer[0]):
        draw()
    return noise.apply(image) if noise is not None and camera.noise_std > 0 else image


def _robots(image: np.ndarray, camera: Camera, scene: ObserverScene) -> None:
    for k, (x, y, _) in enumerate(np.asarray(scene.robot_poses, float).reshape(-1, 3)):
        colour = ROBOT_TOP_BGR[k % len(ROBOT_TOP_BGR)]
        _polygon(image, camera, _disc(x, y, scene.robot_height_m, scene.robot_radius_m), colour)


def find_blobs(image: np.ndarray, robots: int, min_area_px: int = 6) -> Blobs:
    """Colour blobs by HSV thresholds and connected components (what the thesis' Observer does with OpenCV)."""
    hsv = cv2.cvtColor(image, cv2.COLOR_BGR2HSV)

    def hue(lo: int, hi: int) -> np.ndarray:
        return cv2.inRange(hsv, (lo, 120, 80), (hi, 255, 255))
    markers = _largest(cv2.bitwise_or(hue(0, 8), hue(172, 179)), 2, min_area_px)
    goal = _largest(hue(45, 75), 1, min_area_px)
    found = []
    for k in range(robots):
        blob = _largest(hue(*ROBOT_HUES[k % len(ROBOT_HUES)]), 1, min_area_px)
        found.append(blob[0] if blob else None)
    return Blobs(tuple(markers), goal[0] if goal else None, tuple(found))


def _largest(mask: np.ndarray, count: int, min_area_px: int) -> list[tuple[float, float]]:
    x, y, w, h = cv2.boundingRect(mask)  # label only the part of the frame that holds the colour
    if w == 0 or h == 0:
        return []
    _, _, stats, centroids = cv2.connectedComponentsWithStats(mask[y:y + h, x:x + w], connectivity=8)
    areas = stats[1:, cv2.CC_STAT_AREA]
    order = [i for i in np.argsort(-areas, kind="stable")[:count] if areas[i] >= min_area_px]
    return [(float(centroids[i + 1, 0]) + x, float(centroids[i + 1, 1]) + y) for i in order]
