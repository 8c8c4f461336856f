"""The tracker's one output, whichever model produced it."""

from __future__ import annotations

from dataclasses import dataclass, field


@dataclass(frozen=True)
class Track:
    track_id: int
    x_m: float
    y_m: float
    heading_rad: float | None = None
    area_px: float = 0.0
    merged: bool = False
    """The blob was larger than one robot: several robots touching."""


@dataclass(frozen=True)
class TrackerFrame:
    t_s: float
    """Capture time."""
    frame_number: int
    tracks: tuple[Track, ...]
    events: dict[str, int] = field(default_factory=dict)
    """Counts of what went wrong in this frame (the image pipeline's: blobs, merged blobs, blobs no track
    claimed, and with ``tracking="open"`` lost and new tracks)."""

    def positions(self, robots: int) -> tuple[tuple[float, float] | None, ...]:
        """Positions indexed by id for ids 0..robots-1 (None where not tracked)."""
        out: list[tuple[float, float] | None] = [None] * robots
        for track in self.tracks:
            if 0 <= track.track_id < robots:
                out[track.track_id] = (track.x_m, track.y_m)
        return tuple(out)
