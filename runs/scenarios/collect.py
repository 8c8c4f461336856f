"""A run's robots.csv rows, collected in one place (Mesa's ``DataCollector`` with agent reporters).

The columns several scenarios share (``columns.ROBOT``: counters, final pose, radio counts) are read off the
robot here, once; a scenario hands over only the values of its own columns. A row holds the scenario's
``robot_columns`` in their documented order, so robots.csv and its page in ``docs/results/`` agree by
construction, and a value for a column the scenario does not document is refused rather than written.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from typing import Any

from radio.network import RadioNetwork
from testbed.robot import Robot

Reporter = Callable[[Robot, RadioNetwork | None], Any]

REPORTERS: dict[str, Reporter] = {
    "robot": lambda robot, _: robot.id,
    "platform": lambda robot, _: robot.platform.spec.name,
    "distance_m": lambda robot, _: robot.counters.distance_m,
    "robot_collisions": lambda robot, _: robot.counters.robot_collisions,
    "wall_collisions": lambda robot, _: robot.counters.wall_collisions,
    "final_x_m": lambda robot, _: robot.pose[0],
    "final_y_m": lambda robot, _: robot.pose[1],
    "final_heading_rad": lambda robot, _: robot.pose[2],
    "alive": lambda robot, _: robot.alive,
    "frames_sent": lambda robot, network: network.counters[robot.id].sent,
    "frames_received": lambda robot, network: network.counters[robot.id].received,
}
"""How each shared column is read off a robot (and its radio, for the frame counts)."""

NEEDS_RADIO = frozenset({"frames_sent", "frames_received"})
"""Shared columns left empty when the run has no radio."""


def robot_row(robot: Robot, columns: Mapping[str, str], own: Mapping[str, Any] | None = None,
              network: RadioNetwork | None = None) -> dict[str, Any]:
    """One robot's row: for each of ``columns`` (a scenario's ``robot_columns``) in order, the scenario's own
    value if ``own`` has one, else the shared reporter's. A column neither gives (a radio count without a
    radio, a column only some rows have) is left out, and robots.csv shows it empty."""
    own = own or {}
    undocumented = [name for name in own if name not in columns]
    if undocumented:
        raise ValueError(f"robot columns {undocumented} are not in the scenario's robot_columns")
    row: dict[str, Any] = {}
    for name in columns:
        if name in own:
            row[name] = own[name]
        elif name in REPORTERS and (network is not None or name not in NEEDS_RADIO):
            row[name] = REPORTERS[name](robot, network)
    return row
