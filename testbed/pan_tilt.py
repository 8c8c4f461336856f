"""A pan-tilt camera mount: the camera turns at the commanded rate, within the unit's speed and range.

Seed 004's leader carries "a pan-tilt-zoom camera" facing the rear of its
Pioneer 3-DX; the paper names no model. The defaults are Sony's EVI-D30
(the pan-tilt-zoom camera sold for Pioneers in the paper's years: an
assumption), from Sony's EVI-D70 and EVI-D100 technical manuals, which give
the D30's figures for their D30/D31 emulation mode: pan -100 to +100
degrees at 3.3 to 80 degrees/s in 24 steps; tilt -25 to +25 degrees at 2.5
to 50 degrees/s; horizontal field of view 48.8 degrees at the wide end.

Only pan is modelled. Seed 004's marker is a 48 cm cylinder on a robot on
the same floor, seen from 0.5 to 2.5 m, so it stays within the camera's
vertical field without tilting (tilt's range and speed are kept for the
record). The unit starts and stops instantly (no acceleration), and a
commanded rate is held until the next command, as VISCA's Pan-tilt Drive
does; it stops at the ends of its range.
"""

from __future__ import annotations

import math
from dataclasses import dataclass


@dataclass(frozen=True)
class PanTiltSpec:
    pan_limit_rad: float = math.radians(100.0)
    """Either side of the rest direction."""
    pan_max_rad_s: float = math.radians(80.0)
    tilt_limit_rad: float = math.radians(25.0)
    tilt_max_rad_s: float = math.radians(50.0)
    hfov_deg: float = 48.8
    """The camera's horizontal field of view (wide end, no zoom)."""


EVI_D30 = PanTiltSpec()


@dataclass
class PanTiltUnit:
    spec: PanTiltSpec = EVI_D30
    pan_rad: float = 0.0
    """At ``since_s``; counter-clockwise from the rest direction."""
    rate_rad_s: float = 0.0
    since_s: float = 0.0

    def angle_at(self, t_s: float) -> float:
        """The pan angle at ``t_s`` (no earlier than the last command)."""
        limit = self.spec.pan_limit_rad
        return max(-limit, min(limit, self.pan_rad + self.rate_rad_s * (t_s - self.since_s)))

    def command(self, t_s: float, rate_rad_s: float) -> None:
        """Pan at ``rate_rad_s`` from ``t_s`` on (clipped to the unit's top speed)."""
        top = self.spec.pan_max_rad_s
        self.pan_rad, self.since_s = self.angle_at(t_s), t_s
        self.rate_rad_s = max(-top, min(top, float(rate_rad_s)))
