"""Seed 004's buildings: the maps a leader deploys its team through, with their deployment positions.

The paper's environment (its Fig. 1) is not given, only what made it hard:
"moving through tight doorways and making sharp turns" (Sec. VII-E), single
assignments being the hardest "because they typically involved sharper
turns", and chaining robust "up to a 90 degree turn angle" (Sec. VII-B). Both
maps here are approximate, built to that description:

- ``rooms`` (the model before): a 2 m corridor with 1 m doorways into four
  rooms; the lower two also connect through a door of their own. Every site
  is one 90 degree turn off the corridor at most.
- ``offices``: a 1.5 m corridor with 0.85 m doorways (a door leaf of 36 in
  less its frame: approximate, the paper gives no width), a Pioneer 3-DX of
  0.45 m passing with 0.2 m a side. Offices are entered with a 90 degree
  turn off the corridor through a doorway. The corridor opens into a lobby,
  reached straight on, and the lobby office is entered from the lobby's open
  floor (two turns of about 45 degrees each side of its door). The lower
  offices connect through a door of their own, so a blocked corridor doorway
  has a way round.

Deployment positions are placed as the paper's planner keeps them (Sec. II):
out of doorways and pathways, each beside where the chain ends, within the
leader's marker camera range (0.5 to 2.5 m) and behind the leader as it
arrives, so Short-Dist-Navigation covers the last metre or two. Two-robot
assignments are grouped to keep turns gentle, as the paper's teams were
(Sec. II: "grouped to minimize the turning angles"): both lobby positions
straight on from the corridor, the lower-left then the lower-middle office
(straight through their connecting door), the upper office's two positions;
single ones take the offices off the corridor (Sec. VII-E: the hardest
positions were single assignments "because they typically involved sharper
turns"), and the lobby office. The doorway walls are
segments of the arena's wall thickness; door frames, furniture and the
paper's clutter are not modelled.
"""

from __future__ import annotations

from dataclasses import dataclass

Point = tuple[float, float]


@dataclass(frozen=True)
class Building:
    size_m: tuple[float, float]
    walls: tuple[tuple[Point, Point], ...]
    home: tuple[float, float, float]
    """Where the leader starts and returns (its team lines up behind it, facing it)."""
    sites: dict[str, tuple[Point, Point]]
    """Per deployment position: its target, and where the leader stops to assist."""
    assignments: tuple[tuple[str, ...], ...]
    """Each a team's deployment positions, first robot first."""
    doorway_block: tuple[Point, ...]
    """The polygon ``blocked_doorway`` fills: a corridor doorway with a second way round it."""
    depot: tuple[tuple[float, float, float], ...]
    """Where a campaign's later teams wait, one robot a place, clear of the routes (approximate)."""


ROOMS = Building(
    size_m=(12.0, 8.0),
    walls=(  # corridor walls with doorways, the rooms' dividing walls
        ((0.0, 3.0), (2.5, 3.0)), ((3.5, 3.0), (8.5, 3.0)), ((9.5, 3.0), (12.0, 3.0)),
        ((0.0, 5.0), (5.5, 5.0)), ((6.5, 5.0), (10.0, 5.0)), ((11.0, 5.0), (12.0, 5.0)),
        ((6.0, 0.0), (6.0, 1.0)), ((6.0, 2.0), (6.0, 3.0)), ((8.0, 5.0), (8.0, 8.0)),
    ),
    home=(1.9, 4.0, 0.0),
    sites={
        "corridor": ((4.2, 3.3), (6.0, 4.0)),
        "lower_left": ((1.2, 1.0), (3.0, 0.7)),
        "upper_middle": ((7.3, 6.8), (6.0, 7.4)),
        "lower_right": ((7.5, 2.4), (8.6, 0.9)),
        "upper_right": ((11.4, 6.4), (10.5, 7.4)),
    },
    assignments=(("corridor",), ("lower_left",), ("upper_middle",), ("lower_right",),
                 ("corridor", "upper_middle"), ("lower_left", "lower_right"), ("upper_right", "corridor")),
    doorway_block=((2.55, 2.8), (3.45, 2.8), (3.45, 3.2), (2.55, 3.2)),
    depot=tuple((0.5 + 0.8 * k, 7.5, 0.0) for k in range(5)),
)

OFFICES = Building(
    size_m=(14.0, 9.0),
    walls=(
        # the corridor (y 3.5 to 5, x 0 to 9), its south wall with doors into the lower-left (x 3.2-4.05) and
        # lower-middle (5.4-6.25) offices, its north wall with a door into the upper office (4.6-5.45)
        ((0.0, 3.5), (3.2, 3.5)), ((4.05, 3.5), (5.4, 3.5)), ((6.25, 3.5), (9.0, 3.5)),
        ((0.0, 5.0), (4.6, 5.0)), ((5.45, 5.0), (9.0, 5.0)),
        # the lower offices' dividing wall with a door near the outer wall (y 0.5-1.35), their east wall
        ((4.5, 0.0), (4.5, 0.5)), ((4.5, 1.35), (4.5, 3.5)), ((9.0, 0.0), (9.0, 3.5)),
        # the upper office's east wall; the corridor opens east into a lobby (x 9 to 14)
        ((9.0, 5.0), (9.0, 9.0)),
        # the lobby office in the lobby's north-east, its door at the west end of its south wall (x 10.8-11.65)
        ((10.5, 6.5), (10.8, 6.5)), ((11.65, 6.5), (14.0, 6.5)), ((10.5, 6.5), (10.5, 9.0)),
    ),
    home=(1.9, 4.25, 0.0),
    sites={
        "lower_left": ((2.5, 2.6), (3.6, 1.2)),
        "lower_middle": ((7.3, 2.6), (5.8, 1.2)),
        "upper_left": ((3.8, 6.1), (5.0, 7.4)),
        "upper_middle": ((6.6, 6.0), (7.6, 7.4)),
        "lobby_office": ((12.0, 8.5), (13.0, 7.8)),
        "lobby_south": ((10.6, 2.0), (12.0, 3.0)),
        "lobby_east": ((12.6, 5.3), (13.2, 4.0)),
    },
    assignments=(("lower_left",), ("lobby_office",), ("lower_middle",), ("upper_left",),
                 ("lobby_south", "lobby_east"), ("lower_left", "lower_middle"), ("upper_left", "upper_middle")),
    doorway_block=((3.25, 3.3), (4.0, 3.3), (4.0, 3.7), (3.25, 3.7)),
    depot=tuple((0.5 + 0.8 * k, 8.5, 0.0) for k in range(6)),
)

BUILDINGS = {"rooms": ROOMS, "offices": OFFICES}
