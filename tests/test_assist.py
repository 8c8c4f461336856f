"""Seed 004: planner, localization, marker camera, messages, the simple robot's states, and every
failure-recovery path of Table III in a whole deployment."""

import itertools
import math

import numpy as np
import pandas as pd
import pymunk
import pytest

from agents.api import AgentInfo, Observation, RxFrame
from agents.deploy_simple import DeploySimpleAgent
from agents.deploy_wire import ACK, ADP, CMD, LDN, RTW, SDN, SNDR, START, Message
from agents.planner import GridMap
from agents.scan_match import match, predicted_ranges
from runs.cli import main
from runs.scenarios.assist import ASSIST
from runs.scenarios.assist_buildings import BUILDINGS, OFFICES, ROOMS
from runs.spec import RecordSpec, RunSpec, SpecError
from testbed.arena import WALL, Arena
from testbed.fiducial_camera import FiducialCamera
from testbed.laser import LaserScanner
from testbed.pan_tilt import EVI_D30, PanTiltUnit
from testbed.platforms import AMIGOBOT, PIONEER
from testbed.world import World

MAP = Arena(area_m=ROOMS.size_m, lines=False, table_margin_m=0.0, walls=ROOMS.walls).wall_segments()


def test_planner_goes_through_doorways_and_around_a_blocked_one():
    grid = GridMap(list(MAP), (0.0, 0.0, *ROOMS.size_m))
    path = grid.plan((1.9, 4.0), (3.0, 0.6))
    assert path[-1] == (3.0, 0.6)
    assert any(2.5 < x < 3.5 and abs(y - 3.0) < 0.3 for x, y in path)  # through the lower-left doorway
    for (ax, ay), (bx, by) in zip([(1.9, 4.0), *path], path, strict=False):  # never through a wall
        for t in np.linspace(0, 1, 20):
            i, j = grid.cell((ax + t * (bx - ax), ay + t * (by - ay)))
            assert grid.static_free[i, j] or math.dist((ax, ay), (bx, by)) < 0.2
    for x in np.arange(2.5, 3.6, 0.1):
        grid.block((x, 3.0), 0.2)
    around = grid.plan((1.9, 4.0), (3.0, 0.6))
    assert any(x > 8.4 for x, _ in around) and any(abs(x - 6.0) < 0.3 for x, _ in around)  # the long way
    grid.free[:] = False
    assert grid.plan((1.9, 4.0), (3.0, 0.6)) is None


def offices_grid(max_radius_m: float) -> GridMap:
    walls = Arena(area_m=OFFICES.size_m, lines=False, table_margin_m=0.0, walls=OFFICES.walls).wall_segments()
    return GridMap(list(walls), (0.0, 0.0, *OFFICES.size_m), max_radius_m=max_radius_m)


def crossing_x(path, start, y_line: float) -> float:
    """Where the path from ``start`` crosses the horizontal line ``y_line`` (the first time)."""
    for (ax, ay), (bx, by) in zip([start, *path], path, strict=False):
        if (ay - y_line) * (by - y_line) <= 0 and ay != by:
            return ax + (y_line - ay) / (by - ay) * (bx - ax)
    raise AssertionError("the path never crosses the line")


def test_player_wavefront_cost_keeps_to_the_middle_of_corridors_and_doorways():
    """Player's wavefront driver penalises cells within max_radius of a wall, so the leader passes the
    lower-left office's 0.85 m doorway (x 3.2 to 4.05) through its centre, 3.625, and runs along the 1.5 m
    corridor's centre line (y 4.25) until it turns into the doorway; the shortest path runs along the wall at
    the planner's clearance (0.35 m) from the start."""
    start, goal = OFFICES.home[:2], OFFICES.sites["lower_left"][1]
    middle = offices_grid(1.0).plan(start, goal)
    shortest = offices_grid(0.0).plan(start, goal)
    assert abs(crossing_x(middle, start, 3.5) - 3.625) <= 0.1
    assert crossing_x(middle, start, 4.0) > 2.9  # it leaves the centre line just before the doorway
    assert crossing_x(shortest, start, 4.0) < 2.5  # it drops to the wall at once, and runs along it
    assert min(y for _, y in shortest if y > 3.5) < 3.9
    along = offices_grid(1.0).plan(start, (8.5, 4.25))
    assert all(abs(y - 4.25) <= 0.1 for _, y in along)
    assert offices_grid(1.0).plan(start, (12.0, 8.0)) is not None  # the lobby office, through its door


def test_offices_doorways_and_positions_are_as_the_paper_plans_them():
    """0.85 m doorways; every position reachable, behind the leader as it arrives at its assist point and
    within the marker camera's range and the pan unit's reach; none in a doorway."""
    doors = []  # the gaps between walls along one horizontal line: (x0, x1, y)
    for y in sorted({a[1] for a, b in OFFICES.walls if a[1] == b[1]}):
        spans = sorted((min(a[0], b[0]), max(a[0], b[0])) for a, b in OFFICES.walls if a[1] == b[1] == y)
        doors += [(end, start, y) for (_, end), (start, _) in itertools.pairwise(spans) if start > end]
    assert [(x0, y) for x0, _, y in doors] == [(3.2, 3.5), (5.4, 3.5), (4.6, 5.0), (10.8, 6.5)]
    assert {round(x1 - x0, 3) for x0, x1, _ in doors} == {0.85}
    for building in BUILDINGS.values():
        walls = Arena(area_m=building.size_m, lines=False, table_margin_m=0.0, walls=building.walls).wall_segments()
        grid = GridMap(list(walls), (0.0, 0.0, *building.size_m), max_radius_m=1.0)
        for name, (target, assist) in building.sites.items():
            path = grid.plan(building.home[:2], assist)
            assert path is not None, name
            before = next(p for p in reversed([building.home[:2], *path[:-1]]) if math.dist(p, assist) > 0.3)
            heading = math.atan2(assist[1] - before[1], assist[0] - before[0])
            off_rear = math.remainder(math.atan2(target[1] - assist[1], target[0] - assist[0]) - heading - math.pi,
                                      math.tau)
            assert 0.5 <= math.dist(target, assist) <= 2.5, name
            assert abs(off_rear) < math.radians(100.0 + EVI_D30.hfov_deg / 2), name
    for target, _ in OFFICES.sites.values():
        assert all(math.dist(target, ((x0 + x1) / 2, y)) > 0.9 for x0, x1, y in doors)


def test_scan_matching_recovers_a_small_error_and_flags_a_large_one():
    space = pymunk.Space()
    for a, b in MAP:
        space.add(pymunk.Segment(space.static_body, a, b, 0.005))
    laser = LaserScanner()
    truth = (4.0, 4.2, 0.3)
    scan = np.array(laser.scan(space, truth, pymunk.ShapeFilter(), np.random.default_rng(0)))
    walls = np.array([[*a, *b] for a, b in MAP])
    angles = laser.angles_rad()
    exact = predicted_ranges(walls, np.array([truth]), angles, laser.range_m, laser.offset_m)[0]
    assert np.median(np.abs(exact - scan)) < 0.03
    pose, residual = match(walls, (3.9, 4.28, 0.36), scan, angles, laser.range_m, laser.offset_m)
    assert math.dist(pose[:2], truth[:2]) < 0.03 and abs(pose[2] - truth[2]) < 0.02 and residual < 0.03
    _, lost = match(walls, (4.0, 4.2, 1.3), scan, angles, laser.range_m, laser.offset_m)
    assert lost > 0.15  # beyond the window: the residual says so (localization drift)


def test_marker_camera_range_line_of_sight_and_rear_field():
    space = pymunk.Space()
    wall = pymunk.Segment(space.static_body, (5.0, -1.0), (5.0, 1.0), 0.005)
    wall.collision_type = WALL
    space.add(wall)
    camera, rng, query = FiducialCamera(), np.random.default_rng(0), pymunk.ShapeFilter()

    def rate(target, heading=math.pi):
        return np.mean([bool(camera.detect(space, (6.0, 0.0, heading), {1: target}, query, rng))
                        for _ in range(400)])
    assert rate((7.5, 0.0, 0.0)) > 0.95  # 1.5 m behind
    assert rate((8.6, 0.0, 0.0)) < 0.01  # 2.6 m: beyond the reliable range
    assert rate((7.5, 0.0, 0.0), heading=0.0) == 0  # in front: the camera faces the rear
    assert rate((4.5, 0.0, 0.0), heading=0.0) == 0  # behind a wall
    found = [camera.detect(space, (6.0, 0.0, math.pi), {1: (7.2, 0.0, 0.0)}, query, rng) for _ in range(400)]
    errors = [abs(f[0][1] - 1.2) for f in found if f]
    assert 0.04 < np.mean(errors) < 0.08  # the paper's 6 cm average distance error


def test_the_pan_tilt_unit_pans_at_its_top_speed_at_most_and_stops_at_the_ends():
    unit = PanTiltUnit(EVI_D30)
    unit.command(0.0, math.radians(200.0))  # asked for more than the EVI-D30's 80 degrees/s
    assert math.degrees(unit.angle_at(1.0)) == pytest.approx(80.0)
    assert math.degrees(unit.angle_at(5.0)) == pytest.approx(100.0)  # held at the end of its range
    unit.command(5.0, -math.radians(20.0))
    assert math.degrees(unit.angle_at(7.5)) == pytest.approx(50.0)


def test_the_narrow_marker_camera_sees_only_where_it_is_panned():
    space, rng, query = pymunk.Space(), np.random.default_rng(0), pymunk.ShapeFilter()
    camera = FiducialCamera(field_deg=EVI_D30.hfov_deg)
    left = (6.0, 1.5, 0.0)  # 1.5 m to the left of a leader at the origin facing +x: bearing +90 degrees
    assert not any(camera.detect(space, (6.0, 0.0, 0.0), {1: left}, query, rng, pan_rad=0.0) for _ in range(50))
    seen = [camera.detect(space, (6.0, 0.0, 0.0), {1: left}, query, rng, pan_rad=-math.pi / 2) for _ in range(50)]
    assert sum(map(bool, seen)) > 45 and abs(seen[0][0][2] - math.pi / 2) < 0.1  # bearing still robot-frame
    wide = FiducialCamera()  # the model before: 200 degrees behind at once, pan or not
    assert any(wide.detect(space, (6.0, 0.0, 0.0), {1: (5.0, 1.5, 0.0)}, query, rng) for _ in range(5))


def first_sighting_s(marker_camera: str) -> float:
    """A leader with a robot to lead 1.5 m away, 80 degrees off straight back on its right (outside the
    pan-tilt camera's 24.4 degree half field at rest): when does it first see the marker?"""
    from agents.deploy_leader import DeployLeaderAgent

    world = World(Arena(area_m=(6.0, 6.0), lines=False, table_margin_m=0.0), seed=2)
    leader = world.add_robot(PIONEER, (3.0, 3.0, 0.0))
    angle = math.pi - math.radians(80.0)  # bearing -100 degrees: behind, on the right
    world.add_robot(AMIGOBOT, (3.0 + 1.5 * math.cos(-angle), 3.0 + 1.5 * math.sin(-angle), 0.0))
    agent = DeployLeaderAgent()
    walls = [list(map(list, w)) for w in world.arena.wall_segments()]
    world.add_agent(leader, agent, {"walls": walls, "bounds_m": [0.0, 0.0, 6.0, 6.0], "home": [3.0, 3.0, 0.0],
                                    "team": [{"id": 1, "target": [1.0, 1.0], "assist": [2.0, 1.5]}],
                                    "retries": 1000},  # no radio here: unanswered messages must not end it
                    phase_s=0.0)
    ASSIST._leader_sensors(world, leader, ASSIST.Params(marker_camera=marker_camera))
    world.at(0.05, lambda t: agent.begin(t))  # Start: lead robot 1
    world.run(0.15)
    while agent.last_seen[1] is None and world.env.now < 20.0:
        world.run(world.env.now + 0.1)
    return math.inf if agent.last_seen[1] is None else agent.last_seen[1]


def test_a_leader_that_cannot_see_its_robot_pans_slowly_until_it_does():
    """The hand computation: the marker shows once the camera's axis is within 24.4 degrees of it, at
    80 - 24.4 = 55.6 degrees of pan; sweeping at 20 degrees/s from the first tick after Start (0.1 s) that
    takes 2.78 s, so the first sighting is at the tick at or after 2.88 s (ticks every 0.1 s; the marker is
    found with probability 0.98 per frame). The model before sees it on the first tick."""
    assert 2.85 <= first_sighting_s("pan_tilt") <= 3.3
    assert first_sighting_s("wide") <= 0.15


def test_messages_round_trip_and_reject_garbage():
    for msg in (Message(START, 1), Message(CMD, 2, 0.15, -0.3, 1.0), Message(ACK, 0, acked=7)):
        assert Message.decode(msg.encode()) == msg
    for bad in (b"", b"\xd4\x09\x00\x00", Message(CMD, 1, 0.1, 0.1, 1.0).encode()[:-1], b"\xd4\x00\x01\x00\x00"):
        with pytest.raises(ValueError):
            Message.decode(bad)


def test_simple_robot_states_commands_and_acknowledgements():
    agent = DeploySimpleAgent()
    agent.reset(AgentInfo(1, AMIGOBOT.spec, 0.1, {}, np.random.default_rng(0)))
    blank = np.full((120, 160, 3), 150, np.uint8)
    t = [0.0]

    def tick(*messages):
        rx = tuple(RxFrame(m.encode(), 0, -50.0, t[0]) for m in messages)
        action = agent.step(Observation(t[0], 0, (), (), (0, 0), rx, blank))
        t[0] = round(t[0] + 0.1, 6)
        return action
    assert tick().wheels == (0.0, 0.0) and agent.state == "wait"
    action = tick(Message(START, 1))
    assert agent.state == "ldn" and Message.decode(action.tx[0].payload) == Message(ACK, 0, acked=1)
    tick(Message(SDN, 2))
    assert agent.state == "sdn"
    wheels = tick(Message(CMD, 3, 0.2, 0.0, 0.5)).wheels
    assert wheels[0] == wheels[1] > 0
    for _ in range(5):
        tick()
    assert tick().wheels == (0.0, 0.0)  # the command's duration is over
    again = tick(Message(CMD, 3, 0.2, 0.0, 0.5))  # a retransmission: acknowledged, not executed
    assert again.wheels == (0.0, 0.0) and len(again.tx) == 1
    tick(Message(ADP, 4), Message(SNDR, 5))
    assert agent.state == "sensor_net" and agent.at_position
    tick(Message(LDN, 6), Message(RTW, 7))
    assert agent.state == "sensor_net"  # stays a sensor until a leader moves it
    agent.step(Observation(t[0], 0, (), (), (0, 0), (RxFrame(b"\xd4garbage", 0, -50.0, t[0]),), blank))
    assert agent.malformed == 1


def deploy(seed=1, duration=600.0, **params):
    p = ASSIST.Params(**params)
    ASSIST.check(p)
    result = ASSIST.run(RunSpec("r", 0, "assist", 0, seed, duration, p, RecordSpec(trajectories=False)))
    return result.metrics, {row["robot"]: row for row in result.robots}


def test_one_robot_is_deployed_and_the_leader_returns_home():
    metrics, robots = deploy(assignment=1)
    assert metrics["leader_home"] and metrics["success_rate"] == 1.0
    assert robots[1]["placement_error_m"] < 0.4 and robots[1]["deploy_time_s"] > 0 and robots[1]["chaining_ok"]


@pytest.mark.parametrize(("fault", "at", "expect"), [
    ("leader_camera", 25.0, "leader_camera_failure"),
    ("simple_motor", 3.0, "simple_motor_failure"),
    ("lost_robot", 8.0, "lost_simple_robot"),
    ("localization_drift", 15.0, "localization_drift"),
    ("radio", 20.0, "communication_failure"),
])
def test_each_failure_is_diagnosed_and_recovered(fault, at, expect):
    metrics, robots = deploy(assignment=4, fault=fault, fault_at_s=at)
    assert expect in metrics["failures"]
    first = robots[1]
    if fault == "leader_camera":  # everyone left waiting, the leader goes home
        assert robots[2]["failure"] == expect and robots[2]["state"] == "wait"
    elif fault == "radio":  # no RTW can reach the chain, which follows the leader home (and may jam it)
        assert first["failure"] == expect and metrics["leader_state"] in ("return_home", "done")
    elif fault == "simple_motor":  # close enough: deployed as if successful
        assert first["failure"] == expect and first["deployed"]
    elif fault == "lost_robot":  # left waiting; the leader moves on (the next is lost behind it)
        assert first["failure"] == expect and first["state"] == "wait" and not first["deployed"]
    elif fault == "localization_drift":
        assert metrics["relocalizations"] >= 1 and metrics["leader_localization_error_m"] < 0.2
    if fault != "radio":
        assert metrics["leader_home"]  # the recovery ends with the leader home


def test_blocked_doorway_is_seen_and_planned_around():
    metrics, _ = deploy(assignment=1, fault="blocked_doorway")
    assert "cant_reach_waypoint" in metrics["failures"] and metrics["replans"] >= 1 and metrics["leader_home"]


def test_assist_experiment_from_the_cli_repeats_byte_for_byte(tmp_path):
    args = ["--runs", "2", "--set", "duration_s=60", "--quiet"]
    assert main(["run", "runs/experiments/assist.toml", "--out", str(tmp_path / "a"), *args, "--jobs", "1"]) == 0
    assert main(["run", "runs/experiments/assist.toml", "--out", str(tmp_path / "b"), *args, "--jobs", "2"]) == 0
    trajectories = sorted(str(p.relative_to(tmp_path / "a")) for p in (tmp_path / "a/trajectories").iterdir())
    assert len(trajectories) == 2
    for f in ("runs.csv", "robots.csv", *trajectories):
        assert (tmp_path / "a" / f).read_bytes() == (tmp_path / "b" / f).read_bytes()
    robots = pd.read_csv(tmp_path / "a/robots.csv")
    assert {"placement_error_m", "deploy_time_s", "chaining_ok", "marker_detection_ok", "communication_ok",
            "localization_ok", "navigation_ok", "path_planning_ok"} <= set(robots.columns)


def test_a_fault_without_a_time_is_refused(tmp_path, capsys):
    assert main(["run", "runs/experiments/assist_faults.toml", "--set", "grid.fault_at_s=[0.0]",
                 "--out", str(tmp_path / "never")]) == 2
    assert "params.fault_at_s" in capsys.readouterr().err and not (tmp_path / "never").exists()


def test_doorway_block_is_inside_the_lower_left_doorway():
    xs, ys = zip(*ROOMS.doorway_block, strict=True)
    assert 2.5 <= min(xs) < max(xs) <= 3.5 and min(ys) < 3.0 < max(ys)


def test_a_campaign_numbers_its_teams_and_refuses_to_deploy_a_position_twice():
    teams = ASSIST.teams(ASSIST.Params(assignment=4, campaign=(1, 5)))
    assert [[m["id"] for m in team] for team in teams] == [[1, 2], [3], [4, 5]]
    with pytest.raises(SpecError, match=r"params.campaign: sends two robots to corridor, upper_middle; a "):
        ASSIST.check(ASSIST.Params(assignment=0, campaign=(4, 2)))
    ASSIST.check(ASSIST.Params(assignment=0, campaign=(5, 2)))


def test_a_campaign_takes_its_teams_out_one_after_another():
    """Two single-robot teams: the second waits in the depot, is lined up behind the leader once it is home
    again, and is deployed; the first stays where it was deployed."""
    p = ASSIST.Params(assignment=0, campaign=(3,))
    result = ASSIST.run(RunSpec("0000", 0, "assist", 0, 5, 900.0, p, RecordSpec(trajectories=True)))
    m, robots = result.metrics, {r["robot"]: r for r in result.robots}
    assert m["teams"] == 2 and m["team_size"] == 2 and m["leader_home"]
    assert (robots[1]["team"], robots[2]["team"], robots[2]["team_size"]) == (0, 1, 1)
    rows = np.array(result.trajectories, dtype=float)
    second = rows[rows[:, 1] == 2]
    assert math.dist(second[0, 2:4], ROOMS.depot[0][:2]) < 0.05  # it waited in the depot
    moved = second[np.hypot(second[:, 2] - ROOMS.depot[0][0], second[:, 3] - ROOMS.depot[0][1]) > 0.5]
    assert len(moved)
    first = rows[(rows[:, 1] == 1) & (rows[:, 0] == moved[0, 0])][0]
    assert robots[1]["deployed"] and math.dist(first[2:4], ROOMS.sites["corridor"][0]) < 0.5  # out after the first
    assert robots[2]["deployed"] and robots[2]["final_error_m"] < 0.5


def test_an_assignment_the_building_lacks_is_refused():
    with pytest.raises(SpecError, match=r"params.campaign: 7 is not an assignment of building 'offices': 0 to 6"):
        ASSIST.check(ASSIST.Params(building="offices", campaign=(7,)))


def test_in_the_offices_a_team_of_two_is_deployed_in_the_lobby():
    """The lobby's two positions lie straight on from the corridor (a team grouped to keep turns gentle):
    the leader leads both there and deploys them, planning with Player's wavefront cost."""
    metrics, robots = deploy(building="offices", planner="player_wavefront", wall_friction=1.0, assignment=4)
    assert metrics["success_rate"] == 1.0 and metrics["leader_home"]
    assert all(robots[k]["final_error_m"] < 0.4 for k in (1, 2))
