"""The tracker's one output, whichever model produced it."""

from __future__ import annotations

from dataclasses import dataclass, field


@dataclass(frozen=True, init=False)
class Track:
    track_id: int
    x_m: float
    y_m: float
    heading_rad: float | None = None
    area_px: float = 0.0
    merged: bool = False
    """The blob was larger than one robot: several robots touching."""

    def __init__(self, track_id: int, x_m: float, y_m: float, heading_rad: float | None = None,
                 area_px: float = 0.0, merged: bool = False) -> None:
        # The fields in one dict update, not the frozen __init__'s object.__setattr__ for each: the analytic
        # tracker makes one per robot at every frame (ten took 13 us, a quarter of the lamp's frame; 8 us so).
        # The same instance as the dataclass's own __init__ makes (tested), and still frozen.
        self.__dict__.update(track_id=track_id, x_m=x_m, y_m=y_m, heading_rad=heading_rad, area_px=area_px,
                             merged=merged)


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
