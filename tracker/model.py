"""The analytic tracker: ground truth plus error, dropout and id loss on contact.

Thousands of times cheaper than rendering and segmenting images, and with the
same output. Its parameters are meant to be measured from the image pipeline
(``testbed tracker calibrate``), or from the real SwisTrack, not guessed:
- ``position_sigma_m``: Gaussian error per axis;
- ``dropout_prob``: a robot missing from a frame while clear of others;
- ``contact_dropout_prob``: missing while within ``contact_distance_m`` of
  another robot (merged blobs: SwisTrack reports one particle for two);
- ``latency_s``: from capture to the frame being available (the image
  pipeline's own computing time is not simulated, so this is a parameter of
  both models; seed 002 says it was measured on the real system, without the
  figure).
Ids never swap in this model; the image pipeline's tracker can swap them.
"""

from __future__ import annotations

import tomllib
from collections.abc import Callable
from dataclasses import dataclass, fields, replace
from pathlib import Path

import numpy as np

from tracker.frames import Track, TrackerFrame


@dataclass(frozen=True)
class AnalyticTrackerParams:
    position_sigma_m: float = 0.001
    """Gaussian error of each reported coordinate (before the packets' 1 cm quantization)."""
    dropout_prob: float = 0.0
    """Chance that a robot standing alone is missing from a frame."""
    contact_dropout_prob: float = 0.5
    """Chance that a robot touching another is missing from a frame (merged blobs are not found)."""
    contact_distance_m: float = 0.076
    """Centre distance under which robots count as touching (e-puck diameter + 5 mm)."""
    latency_s: float = 0.1
    """From capture to the frame's delivery to the basestation."""
    heading: bool = False
    """Whether frames report headings (SwisTrack's blob tracking gives positions only)."""
    heading_sigma_rad: float = 0.02
    """Gaussian error of a reported heading."""

    def __post_init__(self) -> None:
        for name in ("dropout_prob", "contact_dropout_prob"):
            if not 0 <= getattr(self, name) <= 1:
                raise ValueError(f"{name} must be between 0 and 1")
        if self.position_sigma_m < 0 or self.latency_s < 0:
            raise ValueError("position_sigma_m and latency_s must not be negative")

    def with_file(self, path: str | Path | None) -> AnalyticTrackerParams:
        if not path:
            return self
        data = tomllib.loads(Path(path).read_text())
        values = data.get("tracker", data)
        unknown = sorted(set(values) - {f.name for f in fields(self)})
        if unknown:
            raise ValueError(f"{path}: unknown tracker parameter(s) {', '.join(unknown)}")
        return replace(self, **values)


class AnalyticTracker:
    def __init__(self, params: AnalyticTrackerParams, rng: np.random.Generator) -> None:
        self.params, self.rng = params, rng
        self.frame_number = 0

    def frame(self, t_s: float, poses: np.ndarray, visible: np.ndarray | None = None) -> TrackerFrame:
        """A frame from (N, 3) true poses; ``visible`` masks robots outside the camera's view."""
        return self.capture(t_s, poses, visible)()

    def capture(self, t_s: float, poses: np.ndarray,
                visible: np.ndarray | None = None) -> Callable[[], TrackerFrame]:
        """``frame``'s random draws, taken now, and a call that makes the frame from them: the same frame,
        whenever it is made, and the generator where ``frame`` leaves it. A frame nobody reads need not be
        made (``TrackerService``): seed 002's basestation reads one of the ten a second, and making one cost
        55 us, its draws 4.

        The per-robot choices are made on Python lists: for the ten robots of a lamp run, numpy's fixed
        cost per call (``where``, ``sum``, ``flatnonzero`` on ten values) was most of the frame."""
        p = self.params
        poses = np.array(poses, float).reshape(-1, 3)  # (a copy: the frame may be made after the caller's changes)
        n = len(poses)
        shown = [True] * n if visible is None else np.asarray(visible, bool).reshape(n).tolist()
        draws = self.rng.random(n).tolist()
        error = self.rng.normal(0.0, p.position_sigma_m, (n, 2))
        heading_error = self.rng.normal(0.0, p.heading_sigma_rad, n)
        frame_number = self.frame_number
        self.frame_number += 1

        def make() -> TrackerFrame:
            d = np.hypot(poses[:, None, 0] - poses[None, :, 0], poses[:, None, 1] - poses[None, :, 1])
            d.flat[::n + 1] = np.inf  # (np.fill_diagonal's assignment)
            touching = (d.min(axis=1, initial=np.inf) < p.contact_distance_m).tolist()
            alone_p, contact_p = p.dropout_prob, p.contact_dropout_prob
            drop = [u < (contact_p if t else alone_p) for u, t in zip(draws, touching, strict=True)]
            # Plain floats from whole columns (the same sums as element by element): indexing numpy scalars
            # robot by robot cost half the frame.
            xs, ys = (poses[:, 0] + error[:, 0]).tolist(), (poses[:, 1] + error[:, 1]).tolist()
            headings = (poses[:, 2] + heading_error).tolist() if p.heading else [None] * n
            tracks = tuple(Track(i, xs[i], ys[i], headings[i], merged=touching[i]) for i in range(n)
                           if shown[i] and not drop[i])
            return TrackerFrame(t_s, frame_number, tracks, {"dropped": sum(drop), "touching": sum(touching)})
        return make
