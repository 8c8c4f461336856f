"""SwisTrack's chain on rendered (or real) frames.

1. Background subtraction against the empty arena, the largest channel
   difference thresholded (SwisTrack: BackgroundSubtraction + Threshold).
2. Binary opening to remove speckle (BinaryErosion + BinaryDilation).
3. Connected components filtered by area (BlobDetectionMinMax). A blob much
   larger than one robot is flagged ``merged``: robots touching appear as one
   particle, as in SwisTrack.
4. Pixels to metres through the calibration (CalibrationLinear).
5. Nearest-neighbour tracking (NearestNeighborTracking), greedy: the closest
   pair of track and blob is joined, then the closest of the rest, until
   the closest left is farther than ``max_distance_m``. As in SwisTrack
   (``ComponentNearestNeighborTracking.cpp``), ``tracking="swistrack"``
   keeps ``max_tracks`` tracks with ids 0..max_tracks-1 for the whole run
   (its MaxNumber, set to the number of robots): a track not yet seen takes
   any blob before a seen one does, a track without a blob this frame keeps
   its last position and waits for its robot there, and a blob no track
   claims is dropped (counted as ``unclaimed``). So ids persist, a robot
   hidden in a merged blob is missing until it reappears within
   ``max_distance_m`` of where it was last seen, and ids can swap when
   robots touch. ``tracking="open"`` is the alternative of trackers that
   open a new id for every unclaimed blob and drop a track unseen for
   ``max_lost_frames`` frames: a robot lost once comes back under a new id.
6. Heading from the marker where it has one (front patch, ArUco corners).

With ``aruco`` markers, steps 1-5 are replaced by the ArUco detector: the
marker's id is the track id.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

import cv2
import numpy as np

from tracker.calibration import Calibration
from tracker.camera import Camera, Scene, background
from tracker.frames import Track, TrackerFrame


@dataclass(frozen=True)
class PipelineConfig:
    threshold: int = 40
    open_kernel_px: int = 3
    min_area_fraction: float = 0.3
    """Blobs smaller than this fraction of one robot's expected area are noise."""
    merged_area_fraction: float = 1.5
    """Blobs larger than this fraction of one robot's area are robots touching."""
    max_distance_m: float = 0.05
    tracking: Literal["swistrack", "open"] = "swistrack"
    """``swistrack``: a fixed set of ``max_tracks`` ids, never dropped; ``open``: new ids for unclaimed
    blobs, tracks dropped after ``max_lost_frames`` (see the module's step 5)."""
    max_lost_frames: int = 10
    """``open`` only."""
    max_tracks: int = 64
    """``swistrack``: the ids 0..max_tracks-1 (SwisTrack's MaxNumber; ``image_tracker`` sets it to the number of
    robots); ``open``: the most tracks at once."""


@dataclass
class Blob:
    pixel: np.ndarray
    area_px: float
    world: np.ndarray
    heading_rad: float | None = None
    marker_id: int | None = None
    expected_area_px: float = 0.0


class Pipeline:
    def __init__(self, camera: Camera, scene: Scene, calibration: Calibration | None = None,
                 config: PipelineConfig = PipelineConfig()) -> None:
        self.camera, self.scene, self.config = camera, scene, config
        self.calibration = calibration or Calibration.for_camera(camera, scene.table_m, scene.robot_height_m)
        self.background = background(camera, scene).astype(np.int16)
        self.kernel = np.ones((config.open_kernel_px, config.open_kernel_px), np.uint8)
        self.tracks: dict[int, tuple[np.ndarray, int]] = {}  # id -> (last position, frames unseen: "open" only)
        self.next_id = 0
        self.seeded: list[int] | None = None  # the ids ``seed`` started
        self.frame_number = 0
        if scene.marker == "aruco":
            self.aruco = cv2.aruco.ArucoDetector(cv2.aruco.getPredefinedDictionary(cv2.aruco.DICT_4X4_250),
                                                 cv2.aruco.DetectorParameters())

    def seed(self, positions: dict[int, tuple[float, float]]) -> None:
        """Start tracks at known positions with known ids (the operator's initialisation). With SwisTrack's
        tracking these are then the tracks, whatever ``max_tracks`` says: a track never seen would take any
        blob before a seeded one could (its cost is -1)."""
        for track_id, xy in positions.items():
            self.tracks[track_id] = (np.asarray(xy, float), 0)
        self.next_id = max(self.next_id, max(positions, default=-1) + 1)
        self.seeded = sorted(self.tracks)

    def expected_area_px(self, world_xy: np.ndarray) -> float:
        """One robot's top as seen at ``world_xy``: smaller far from a tilted camera."""
        a = np.linspace(0, 2 * np.pi, 16, endpoint=False)
        r, z = self.scene.robot_radius_m, self.scene.robot_height_m
        disc = np.column_stack([world_xy[0] + r * np.cos(a), world_xy[1] + r * np.sin(a), np.full(16, z)])
        return float(cv2.contourArea(self.camera.project(disc).astype(np.float32)))

    # --- detection ------------------------------------------------------------------
    def detect(self, image: np.ndarray) -> list[Blob]:
        if self.scene.marker == "aruco":
            return self._detect_aruco(image)
        diff = np.abs(image.astype(np.int16) - self.background).max(axis=2).astype(np.uint8)
        _, binary = cv2.threshold(diff, self.config.threshold, 255, cv2.THRESH_BINARY)
        binary = cv2.morphologyEx(binary, cv2.MORPH_OPEN, self.kernel)
        count, _, stats, centroids = cv2.connectedComponentsWithStats(binary, connectivity=8)
        candidates = [k for k in range(1, count) if stats[k, cv2.CC_STAT_AREA] >= 4]
        if not candidates:
            return []
        world = self.calibration.to_world(centroids[candidates])
        blobs = []
        for k, w in zip(candidates, world, strict=True):
            area, expected = float(stats[k, cv2.CC_STAT_AREA]), self.expected_area_px(w)
            if area >= self.config.min_area_fraction * expected:
                blobs.append(Blob(centroids[k], area, w, expected_area_px=expected))
        if self.scene.marker == "patches":
            self._headings_from_patches(image, blobs)
        return blobs

    def _headings_from_patches(self, image: np.ndarray, blobs: list[Blob]) -> None:
        b, g, r = (image[:, :, k].astype(np.int16) for k in range(3))
        front = ((r > 150) & (g < 110) & (b < 110)).astype(np.uint8)
        count, _, _, centroids = cv2.connectedComponentsWithStats(front, connectivity=8)
        if count <= 1:
            return
        spots = self.calibration.to_world(centroids[1:])
        for blob in blobs:
            d = np.linalg.norm(spots - blob.world, axis=1)
            k = int(np.argmin(d))
            if d[k] < self.scene.robot_radius_m:
                v = spots[k] - blob.world
                blob.heading_rad = math.atan2(v[1], v[0])

    def _detect_aruco(self, image: np.ndarray) -> list[Blob]:
        gray = cv2.cvtColor(image, cv2.COLOR_BGR2GRAY)
        corners, ids, _ = self.aruco.detectMarkers(gray)
        if ids is None:
            return []
        blobs = []
        for quad, marker_id in zip(corners, ids.ravel(), strict=True):
            world = self.calibration.to_world(quad.reshape(4, 2))
            centre = world.mean(axis=0)
            forward = (world[0] + world[1]) / 2 - (world[2] + world[3]) / 2
            blobs.append(Blob(quad.reshape(4, 2).mean(axis=0), float(cv2.contourArea(quad.reshape(4, 2))),
                              centre, math.atan2(forward[1], forward[0]), int(marker_id)))
        return blobs

    # --- tracking --------------------------------------------------------------------
    def process(self, image: np.ndarray, t_s: float) -> TrackerFrame:
        blobs = self.detect(image)
        events = {"blobs": len(blobs), "merged": 0, "unclaimed": 0, "new_tracks": 0, "lost_tracks": 0}
        if self.scene.marker == "aruco":
            assigned = {b.marker_id: b for b in blobs}
        elif self.config.tracking == "swistrack":
            assigned, claimed = self._associate(blobs, self.config.max_tracks)
            events["unclaimed"] = len(blobs) - len(claimed)
        else:
            assigned, claimed = self._associate(blobs, None)
            for k, blob in enumerate(blobs):
                if k in claimed:
                    continue
                if len(self.tracks) < self.config.max_tracks:
                    assigned[self.next_id] = blob
                    self.next_id += 1
                    events["new_tracks"] += 1
                else:
                    events["unclaimed"] += 1
            for track_id, (pos, unseen) in list(self.tracks.items()):
                if track_id not in assigned:
                    if unseen + 1 > self.config.max_lost_frames:
                        del self.tracks[track_id]
                        events["lost_tracks"] += 1
                    else:
                        self.tracks[track_id] = (pos, unseen + 1)
        tracks = []
        for track_id, blob in sorted(assigned.items()):
            self.tracks[track_id] = (blob.world, 0)
            merged = (self.scene.marker != "aruco"
                      and blob.area_px > self.config.merged_area_fraction * blob.expected_area_px)
            events["merged"] += merged
            tracks.append(Track(track_id, float(blob.world[0]), float(blob.world[1]), blob.heading_rad,
                                blob.area_px, merged))
        frame = TrackerFrame(t_s, self.frame_number, tuple(tracks), events)
        self.frame_number += 1
        return frame

    def _associate(self, blobs: list[Blob], fixed: int | None) -> tuple[dict[int, Blob], set[int]]:
        """Greedy nearest neighbour: the closest track and blob join, then the closest of the rest, until
        the closest left is farther than ``max_distance_m``. ``fixed``: the tracks are ids 0..fixed-1 (or those
        seeded), and one not yet seen is at distance -1 from every blob (SwisTrack's cost); else the tracks
        held. Ties go to the lower track id, then the earlier blob (SwisTrack's scan keeps the first minimum).
        Returns the blob of each track that has one, and the blobs (by index) claimed."""
        ids = sorted(self.tracks) if fixed is None else self.seeded if self.seeded is not None else range(fixed)
        pairs = sorted(
            (float(np.linalg.norm(blob.world - self.tracks[i][0])) if i in self.tracks else -1.0, i, k)
            for i in ids for k, blob in enumerate(blobs))
        assigned: dict[int, Blob] = {}
        used: set[int] = set()
        for d, track_id, k in pairs:
            if d > self.config.max_distance_m:
                break
            if track_id in assigned or k in used:
                continue
            assigned[track_id] = blobs[k]
            used.add(k)
        return assigned, used
