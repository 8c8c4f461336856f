"""Differential drive against closed-form kinematics, contact and wheel slip."""

import math

import numpy as np
import pytest

from agents.api import Action
from testbed.arena import Arena
from testbed.drive import DRIVE_MODELS
from testbed.platforms import EPUCK, PLATFORMS
from testbed.world import World


def lone_robot(pose=(0.2, 0.45, 0.0), noise=False, platform=EPUCK, arena=None, drive="joint"):
    world = World(arena or Arena(area_m=(3.0, 3.0)), seed=3, sensor_noise=noise, drive_model=drive)
    return world, world.add_robot(platform, pose)


drives = pytest.mark.parametrize("drive", DRIVE_MODELS)


@drives
@pytest.mark.parametrize("name", sorted(PLATFORMS))
def test_straight_motion_at_platform_speed(name, drive):
    platform = PLATFORMS[name]
    world, robot = lone_robot(pose=(0.3, 1.5, 0.0), platform=platform,
                              arena=Arena(area_m=(1.0 + 10 * platform.spec.max_speed_m_s, 3.0)), drive=drive)
    w = platform.spec.max_wheel_speed_rad_s
    robot.act(Action(wheels=(w, w)))
    world.run(10.0)
    travelled = robot.pose[0] - 0.3
    assert travelled == pytest.approx(10.0 * platform.spec.max_speed_m_s, rel=0.02)
    assert abs(robot.pose[1] - 1.5) < 1e-6 and abs(robot.pose[2]) < 1e-6


@drives
def test_wheel_commands_are_clipped_to_the_platform(drive):
    world, robot = lone_robot(drive=drive)
    robot.act(Action(wheels=(100.0, 100.0)))
    world.run(1.0)
    assert robot.body.velocity.x == pytest.approx(EPUCK.spec.max_speed_m_s)


def test_a_command_is_clamped_as_min_and_max_clamp_it():
    _, robot = lone_robot()
    limit = EPUCK.spec.max_wheel_speed_rad_s
    values = [0.0, -0.0, 1.5, -1.5, limit, -limit, limit * (1 + 1e-16), 100.0, -100.0, math.inf, -math.inf,
              math.nan, np.float32(2.5), np.float64(-7.0), 3]
    for left in values:
        for right in values:
            robot.act(Action(wheels=(left, right)))
            written = robot.drive.table.wheels_rad_s[robot.drive.index].tolist()
            expected = [min(max(float(v), -limit), limit) for v in (left, right)]
            assert repr(written) == repr(expected)  # (repr: NaN and the sign of zero too)


@drives
def test_rotation_in_place_at_expected_rate(drive):
    world, robot = lone_robot(pose=(1.0, 1.0, 0.0), drive=drive)
    robot.act(Action(wheels=(-3.0, 3.0)))
    world.run(2.0)
    expected = 2 * EPUCK.spec.wheel_radius_m * 3.0 / EPUCK.spec.axle_m
    assert robot.body.angular_velocity == pytest.approx(expected, rel=1e-9)
    # Position stays put; the heading advanced at that rate (one physics step of lag).
    assert math.dist(robot.pose[:2], (1.0, 1.0)) < 1e-9
    turned = robot.body.angle
    assert turned == pytest.approx(expected * 2.0, rel=0.02)


@drives
def test_encoders_count_wheel_rotation_when_unobstructed(drive):
    world, robot = lone_robot(drive=drive)
    robot.act(Action(wheels=(2 * math.pi, math.pi)))
    world.run(4.005)
    left, right = robot.observe(world.env.now, 0).wheel_steps
    steps = world.physics_steps
    # exact up to the last step's float rounding
    assert abs(left - 1000 * steps * 0.01) <= 1
    assert abs(right - 500 * steps * 0.01) <= 1


def test_encoder_slip_noise_grows_with_distance():
    errors = {4.0: [], 16.0: []}
    for seed in range(40):
        for duration in errors:
            world = World(Arena(area_m=(3.0, 3.0)), seed=seed, sensor_noise=True)
            robot = world.add_robot(EPUCK, (1.5, 1.5, 0.0))
            robot.act(Action(wheels=(-2.0, 2.0)))  # spin in place: no wall in reach
            world.run(duration)
            true = robot.drive.wheel_angle_rad[0] * 1000 / math.tau
            errors[duration].append(robot.observe(world.env.now, 0).wheel_steps[0] - true)
    spread = {d: (sum(e * e for e in v) / len(v)) ** 0.5 for d, v in errors.items()}
    assert 0 < spread[4.0] < spread[16.0]
    # variance grows linearly with distance: 4x the distance, about 2x the spread
    assert 1.3 < spread[16.0] / spread[4.0] < 3.0


@drives
def test_head_on_robots_stop_in_contact_without_overlap(drive):
    world = World(Arena(), seed=1, sensor_noise=False, drive_model=drive)
    a = world.add_robot(EPUCK, (0.5, 0.45, 0.0))
    b = world.add_robot(EPUCK, (0.8, 0.45, math.pi))
    for r in (a, b):
        r.act(Action(wheels=(2 * math.pi, 2 * math.pi)))
    world.run(5.0)
    gap = math.dist(a.pose[:2], b.pose[:2]) - EPUCK.spec.diameter_m
    assert -0.001 < gap < 0.0005
    assert a.counters.robot_collisions >= 1 and b.counters.robot_collisions >= 1
    assert a.body.velocity.length < 1e-3 and b.body.velocity.length < 1e-3


@drives
def test_robot_pushed_by_a_moving_one_is_shoved_not_passed_through(drive):
    world = World(Arena(), seed=1, sensor_noise=False, drive_model=drive)
    pusher = world.add_robot(EPUCK, (0.5, 0.45, 0.0))
    idle = world.add_robot(EPUCK, (0.6, 0.45, 0.0))
    pusher.act(Action(wheels=(2 * math.pi, 2 * math.pi)))
    world.run(5.0)
    assert pusher.pose[0] < idle.pose[0]
    assert math.dist(pusher.pose[:2], idle.pose[:2]) > EPUCK.spec.diameter_m - 0.001


@drives
def test_robot_driving_into_a_wall_slips_its_wheels(drive):
    world, robot = lone_robot(pose=(2.9, 1.5, 0.0), drive=drive)
    robot.act(Action(wheels=(2 * math.pi, 2 * math.pi)))
    world.run(3.0)
    pose, steps = robot.pose, robot.observe(world.env.now, 0).wheel_steps
    world.run(6.0)
    assert math.dist(robot.pose[:2], pose[:2]) < 1e-4
    later = robot.observe(world.env.now, 0).wheel_steps
    assert later[0] - steps[0] == pytest.approx(3000, abs=2)
    assert robot.counters.wall_collisions >= 1


def test_movable_box_slides_when_pushed_and_stops_with_floor_friction():
    from testbed.arena import MovableObject

    box = MovableObject("box", ((-0.05, -0.05), (0.05, -0.05), (0.05, 0.05), (-0.05, 0.05)), (1.0, 1.5),
                        mass_kg=0.05, floor_friction=0.3)
    world = World(Arena(area_m=(3.0, 3.0), movables=(box,)), seed=1, sensor_noise=False)
    robot = world.add_robot(EPUCK, (0.85, 1.5, 0.0))
    robot.act(Action(wheels=(2 * math.pi, 2 * math.pi)))
    world.run(3.0)
    body = world.movables["box"]
    assert body.position.x > 1.2
    robot.act(Action(wheels=(0.0, 0.0)))
    world.run(4.0)
    assert body.velocity.length < 1e-6


def pivot_from_pushed_end_m(friction_cells: int, force_factor: float = 1.1) -> float:
    """Push seed 003's box (0.84 x 0.11 m, 0.3 kg, mu 0.4) sideways at one end, on the floor friction of
    ``testbed.arena``, and return how far from the pushed end it turns (its instantaneous centre of rotation,
    from its velocity after 0.2 s), the push ``force_factor`` times the uniform bar's breakaway force."""
    import pymunk

    from testbed.arena import MovableObject, add_movable

    length, width, mass, mu = 0.84, 0.11, 0.3, 0.4
    space = pymunk.Space()
    space.iterations = 20
    box = MovableObject("box", ((-length / 2, -width / 2), (length / 2, -width / 2), (length / 2, width / 2),
                                (-length / 2, width / 2)), (1.0, 1.0), 0.3, mass, mu, friction_cells)
    body = add_movable(space, box)
    force = force_factor * (math.sqrt(2) - 1) * mu * mass * 9.81
    for _ in range(20):
        body.apply_force_at_local_point((0.0, force), (length / 2, 0.0))
        space.step(0.01)
    velocity = body.velocity.rotated(-body.angle)
    return length / 2 + velocity.y / body.angular_velocity


def test_a_long_box_pushed_at_one_end_pivots_where_a_uniform_bar_does():
    """The hand computation: a bar of length L on uniform Coulomb friction (mu m g / L per metre), pushed
    sideways at one end by F, turns about a point a distance c beyond its centre. Force balance:
    F = mu m g 2c / L; moment balance about the pivot: F (L/2 + c) = mu m g ((L/2 + c)^2 + (L/2 - c)^2) / (2L).
    Together c^2 + L c - L^2 / 4 = 0, c = L (sqrt(2) - 1) / 2, so the pivot is L / sqrt(2) from the pushed end
    (0.594 m for 0.84 m) and the breakaway force (sqrt(2) - 1) mu m g. Spread over the footprint the model turns
    there; with all friction at the centre it turns about the centre (0.42 m), the simplification it replaces."""
    assert pivot_from_pushed_end_m(16) == pytest.approx(0.84 / math.sqrt(2), abs=0.015)
    assert pivot_from_pushed_end_m(32) == pytest.approx(0.84 / math.sqrt(2), abs=0.015)
    assert pivot_from_pushed_end_m(1, force_factor=1.5) == pytest.approx(0.42, abs=0.005)


def test_friction_points_cover_the_footprint_and_only_it():
    from testbed.arena import friction_points

    bar = friction_points(((-0.42, -0.055), (0.42, -0.055), (0.42, 0.055), (-0.42, 0.055)), 16)
    assert len(bar) == 32 and max(x for x, _ in bar) == pytest.approx(0.42 - 0.84 / 32)
    triangle = ((-0.5, -0.5), (0.5, -0.5), (0.0, 0.5))
    points = friction_points(triangle, 4)
    assert 0 < len(points) < 16 and all(y <= 0.5 - 2 * abs(x) + 1e-9 for x, y in points)


def test_explicit_drive_moves_unobstructed_robots_exactly_as_commanded():
    """With nothing in reach and changes within the traction limit, the explicit drive's pose is the Euler
    integration of the commanded wheel speeds, one step late (Chipmunk moves bodies, then applies forces)."""
    world, robot = lone_robot(pose=(1.5, 1.5, 0.3), drive="explicit")
    spec = EPUCK.spec
    x, y, heading = robot.pose
    v = (0.0, 0.0, 0.0)
    for left, right in ((3.0, 1.0), (-2.0, 2.0), (3.0, 3.0)):
        robot.act(Action(wheels=(left, right)))
        steps = world.physics_steps
        world.run(world.env.now + 1.0)
        speed, turn = spec.wheel_radius_m * (left + right) / 2, spec.wheel_radius_m * (right - left) / spec.axle_m
        for _ in range(world.physics_steps - steps):
            command = (speed * math.cos(heading), speed * math.sin(heading), turn)
            x, y, heading = x + v[0] * 0.01, y + v[1] * 0.01, heading + v[2] * 0.01
            v = command
        assert robot.pose == pytest.approx((x, y, math.remainder(heading, math.tau)), abs=1e-9)
    assert world.odometer_m[0] > 0.05


def test_explicit_and_joint_drives_trace_the_same_path_a_step_apart():
    paths = {}
    for drive in DRIVE_MODELS:
        world, robot = lone_robot(pose=(1.5, 1.5, 0.0), drive=drive)
        path = []
        for left, right in ((3.0, 1.0), (-2.0, 2.0), (6.0, 6.0)):
            robot.act(Action(wheels=(left, right)))
            world.run(world.env.now + 1.0)
            path.append(robot.pose)
        paths[drive] = path
    step_m = EPUCK.spec.max_speed_m_s * 0.01
    for a, b in zip(paths["joint"], paths["explicit"], strict=True):
        assert math.dist(a[:2], b[:2]) < 3 * step_m and abs(a[2] - b[2]) < 0.05



def test_a_robot_driving_into_a_wall_at_an_angle_slides_along_it_slower_with_wall_friction():
    """An AmigoBot at half speed (0.375 m/s), 30 degrees into a wall: on a frictionless wall it slides on at
    the speed's component along the wall, 0.375 cos 30 = 0.325 m/s (the hand computation, which ignores the
    0.24 s before contact, a few cm); with the wall's friction (pymunk's product with the robot's 0.3) the
    wall holds it back."""
    from testbed.platforms import AMIGOBOT

    def x_after_4_s(wall_friction: float) -> float:
        arena = Arena(area_m=(4.0, 2.0), lines=False, table_margin_m=0.0, walls=(((0.0, 1.0), (4.0, 1.0)),),
                      wall_friction=wall_friction)
        world = World(arena, seed=3)
        robot = world.add_robot(AMIGOBOT, (0.5, 0.8, math.radians(30)))
        w = AMIGOBOT.spec.max_wheel_speed_rad_s / 2
        robot.act(Action(wheels=(w, w)))
        world.run(4.0)
        assert robot.pose[1] == pytest.approx(1.0 - 0.005 - AMIGOBOT.radius_m, abs=0.01)  # against the wall
        return robot.pose[0]
    assert x_after_4_s(0.0) == pytest.approx(0.5 + 4.0 * 0.375 * math.cos(math.radians(30)), abs=0.05)
    assert x_after_4_s(1.0) < x_after_4_s(0.0) - 0.1


def test_world_poses_are_each_robots_pose_and_a_new_array_each_time():
    """Poses are gathered once per physics step (``World.poses``): every call between two steps, after a robot
    is carried by hand, or added, still gives each robot's own ``pose``, in an array of the caller's own."""
    world = World(Arena(area_m=(2.0, 2.0)), seed=3, sensor_noise=False)
    robots = [world.add_robot(EPUCK, (0.3 + 0.2 * i, 0.5, 0.3 * i)) for i in range(3)]
    for i, robot in enumerate(robots):
        robot.act(Action(wheels=(2.0 + i, -1.0)))
    seen = []

    def check(t_s: float) -> None:
        first, second = world.poses(), world.poses()
        assert first is not second
        expected = [robot.pose for robot in world.robots]
        assert first.tolist() == second.tolist() == [list(p) for p in expected]
        first[:] = np.nan  # the caller's own array: the next call is not changed
        assert world.poses().tolist() == [list(p) for p in expected]
        seen.append(t_s)
    world.every(0.005, check)  # twice per physics step
    world.run(0.5)
    robots[1].carry_to((1.5, 1.5, 1.0))
    assert world.poses()[1].tolist() == [1.5, 1.5, 1.0]
    world.add_robot(EPUCK, (1.0, 1.0, 0.0))
    assert len(world.poses()) == 4
    world.run(1.0)
    assert len(seen) > 150
