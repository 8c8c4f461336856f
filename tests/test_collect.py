"""The robots.csv collector: shared columns read off real robots, a scenario's own columns kept, and a column
the scenario does not document refused."""

import math

import pytest

from agents import load_controller
from radio.config import RadioConfig
from runs.scenarios.base import attach_radio
from runs.scenarios.collect import robot_row
from runs.scenarios.columns import ROBOT, pick
from testbed.arena import Arena
from testbed.platforms import EPUCK
from testbed.world import World

COLUMNS = {**pick(ROBOT, "robot", "platform", "distance_m"), "own_count": "a scenario's own column",
           **pick(ROBOT, "final_x_m", "final_y_m", "final_heading_rad", "alive", "frames_sent", "frames_received")}


def driven_world(radio: bool) -> tuple[World, object]:
    world = World(Arena(area_m=(1.0, 1.0)), 3)
    network = attach_radio(world, RadioConfig()) if radio else None
    for k in range(2):
        world.add_agent(world.add_robot(EPUCK, (0.2 + 0.3 * k, 0.5, 0.0)), load_controller("random_walk"),
                        {"beacon_period_s": 0.2 if radio else math.inf})
    world.run(1.0)
    return world, network


def test_shared_columns_are_the_robots_own_values_in_the_documented_order():
    world, network = driven_world(radio=True)
    robot = world.robots[1]
    row = robot_row(robot, COLUMNS, {"own_count": 7}, network)
    assert list(row) == list(COLUMNS)
    x, y, heading = robot.pose
    assert row["robot"] == 1 and row["platform"] == "epuck" and row["own_count"] == 7
    assert row["distance_m"] == robot.counters.distance_m > 0.01
    assert (row["final_x_m"], row["final_y_m"], row["final_heading_rad"]) == (x, y, heading)
    assert row["alive"] is True
    assert row["frames_sent"] == network.counters[1].sent > 0
    assert row["frames_received"] == network.counters[1].received


def test_without_a_radio_the_frame_counts_are_left_out():
    world, _ = driven_world(radio=False)
    row = robot_row(world.robots[0], COLUMNS)
    assert "frames_sent" not in row and "frames_received" not in row and "own_count" not in row
    assert math.isfinite(row["final_x_m"])


def test_an_own_value_overrides_the_shared_one():
    world, _ = driven_world(radio=False)
    assert robot_row(world.robots[0], COLUMNS, {"distance_m": None})["distance_m"] is None


def test_a_column_the_scenario_does_not_document_is_refused():
    world, _ = driven_world(radio=False)
    with pytest.raises(ValueError, match="own_cuont"):
        robot_row(world.robots[0], COLUMNS, {"own_cuont": 1})
