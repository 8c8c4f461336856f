"""IR proximity and floor sensors against their documented response."""

import itertools
import math

import numpy as np
import pymunk
import pytest

from agents.api import Action
from testbed.arena import Arena
from testbed.platforms import EPUCK
from testbed.world import World


def reading_with_wall_at(distance_m, noise=False, seed=0):
    """Sensor ps7/ps0 face nearly ahead; put a wall segment ahead of the robot."""
    wall_x = 1.0
    arena = Arena(area_m=(3.0, 3.0), walls=(((wall_x, 0.5), (wall_x, 2.5)),), wall_thickness_m=0.0)
    world = World(arena, seed=seed, sensor_noise=noise)
    # put the front of ps0/ps7 (0.03 m ahead of the centre) distance_m from the wall
    robot = world.add_robot(EPUCK, (wall_x - 0.03 - distance_m, 1.5, 0.0))
    return robot.observe(0.0, 0).proximity


def test_ir_rises_monotonically_as_an_obstacle_approaches():
    # within range along ps0's slanted ray (range 0.07 m, 18 degrees off the wall's normal)
    distances = np.linspace(0.065, 0.001, 30)
    front = [reading_with_wall_at(d)[0] for d in distances]
    assert all(b > a for a, b in itertools.pairwise(front))
    # no obstacle in range: every sensor sits at the table's far value
    far = reading_with_wall_at(0.5)
    assert np.allclose(far, EPUCK.proximity_table[-1][1])


def test_ir_matches_the_lookup_table_along_the_ray():
    # ps0 looks along its own radial direction; its ray meets the wall at d / cos(angle)
    d = 0.02
    reading = reading_with_wall_at(d)[0]
    angle = EPUCK.spec.proximity_angles_rad[0]
    expected = EPUCK.proximity_reading(np.array([d / math.cos(angle)]))[0]
    assert math.isclose(reading, expected, rel_tol=1e-6)


def test_ir_noise_is_relative_and_seeded():
    a = reading_with_wall_at(0.01, noise=True, seed=1)
    b = reading_with_wall_at(0.01, noise=True, seed=1)
    c = reading_with_wall_at(0.01, noise=True, seed=2)
    assert a == b and a != c


def test_robot_sees_another_robot():
    world = World(Arena(), seed=0, sensor_noise=False)
    robot = world.add_robot(EPUCK, (0.5, 0.45, 0.0))
    world.add_robot(EPUCK, (0.5 + 0.071 + 0.005, 0.45, 0.0))  # 5 mm apart
    prox = robot.observe(0.0, 0).proximity
    assert max(prox[0], prox[7]) > EPUCK.spec.proximity_near
    assert prox[3] == EPUCK.proximity_table[-1][1]  # nothing behind


def test_floor_sensors_change_on_the_boundary_line():
    world = World(Arena(), seed=0, sensor_noise=False)
    robot = world.add_robot(EPUCK, (0.1, 0.45, math.pi))  # facing the left line at x = 0
    readings = []
    robot.act(Action(wheels=(2.0, 2.0)))
    for k in range(1, 60):
        world.run(k * 0.05)
        readings.append((robot.pose[0], robot.observe(world.env.now, k).floor))
    on_white = [f for x, f in readings if x - 0.03 > 0.0]
    on_line = [f for x, f in readings if -0.02 < x - 0.03 < 0.0]  # the line is 2 cm wide
    assert on_white and on_line
    assert all(v == EPUCK.floor_white for f in on_white for v in f)
    assert any(all(v == EPUCK.floor_black for v in f) for f in on_line)
    assert all(min(f) < EPUCK.spec.floor_line_threshold for f in on_line)


def test_sensor_streams_are_independent():
    """Turning floor noise off must not change the proximity draws (named streams)."""
    def prox(noise):
        world = World(Arena(), seed=5, sensor_noise=True)
        robot = world.add_robot(EPUCK, (0.5, 0.45, 0.0))
        robot.floor.noise = noise
        return [robot.observe(0.0, k).proximity for k in range(5)]
    assert prox(True) == prox(False)


def test_the_bounding_box_query_first_gives_what_casting_every_ray_gives():
    """Crowded robots, walls and an obstacle: the sweep that asks for nearby shapes first and the sweep
    that casts all eight rays agree exactly, and both kinds of sweep occur (some robots see nothing)."""
    arena = Arena(area_m=(1.2, 1.2), walls=(((0.3, 0.0), (0.3, 0.25)),),
                  obstacles=(((0.45, 0.45), (0.5, 0.45), (0.5, 0.5)),))
    world = World(arena, seed=4)
    rng = np.random.default_rng(4)
    robots = [world.add_robot(EPUCK, (float(x), float(y), float(h)))
              for x, y, h in zip(rng.uniform(0.04, 1.16, 60), rng.uniform(0.04, 1.16, 60),
                                 rng.uniform(-math.pi, math.pi, 60), strict=True)]
    world.run(0.05)  # let pymunk push the overlapping ones apart and update its bounding boxes
    seen = []
    for robot in robots:
        args = (world.space, robot.body, robot.query_filter)
        fast, every = robot.proximity.distances_m(*args), robot.proximity.distances_m(*args, bounding_box_first=False)
        assert np.array_equal(fast, every)
        seen.append(np.isfinite(every).any())
    assert any(seen) and not all(seen)


def test_one_point_reflectance_is_the_arrays_reflectance():
    arena = Arena(area_m=(1.5, 0.9), lines=True)
    xs, ys = np.meshgrid(np.linspace(-0.1, 1.6, 347), np.linspace(-0.1, 1.0, 223))
    expected = arena.floor_reflectance(xs, ys)
    assert 0 < expected.sum() < expected.size  # both the line and the table
    assert [arena.reflectance_at(x, y) for x, y in zip(xs.ravel().tolist(), ys.ravel().tolist(), strict=True)] \
        == expected.ravel().tolist()


def crowd(arena, seed, n=60):
    world = World(arena, seed=seed)
    rng = np.random.default_rng(seed)
    robots = [world.add_robot(EPUCK, (float(x), float(y), float(h)))
              for x, y, h in zip(rng.uniform(-0.05, 1.25, n), rng.uniform(-0.05, 1.25, n),
                                 rng.uniform(-math.pi, math.pi, n), strict=True)]
    for i, robot in enumerate(robots):
        robot.act(Action(wheels=(3.0 - i % 4, 2.0 + i % 3)))
    return world, robots


def pymunk_sweep(robot):
    return robot.proximity.distances_m(robot.space, robot.body, robot.query_filter, bounding_box_first=False)


def test_compiled_ir_queries_are_pymunks_floats_bit_for_bit():
    """Crowded robots (overlapping at first, so rays start inside discs), thick and thin walls, the table's
    edge: every sweep through the compiled Chipmunk queries equals pymunk's, to the bit."""
    hits = sweeps = 0
    for seed, thickness in itertools.product(range(6), (0.01, 0.0)):
        arena = Arena(area_m=(1.2, 1.2), walls=(((0.3, 0.0), (0.3, 0.25)), ((0.6, 0.6), (0.9, 0.8))),
                      wall_thickness_m=thickness)
        world, robots = crowd(arena, seed)
        for until in (0.0, 0.05, 0.4):
            world.run(until)
            for robot in robots:
                compiled, reference = world.ray_scene.distances_m(robot), pymunk_sweep(robot)
                assert compiled.tobytes() == reference.tobytes()
                sweeps += 1
                hits += int(np.isfinite(reference).sum())
        assert world.ray_scene._is_modelled()
    assert sweeps == 12 * 3 * 60 and hits > sweeps  # most sweeps see something


def test_shapes_the_compiled_queries_do_not_model_go_to_pymunk_and_carried_robots_are_seen_where_they_land():
    from testbed.arena import MovableObject
    box = MovableObject("box", ((-0.05, -0.05), (0.05, -0.05), (0.05, 0.05), (-0.05, 0.05)), (0.6, 0.6))
    for arena in (Arena(area_m=(1.2, 1.2), obstacles=(((0.45, 0.45), (0.5, 0.45), (0.5, 0.5)),)),
                  Arena(area_m=(1.2, 1.2), movables=(box,))):
        world, robots = crowd(arena, 1, n=20)
        world.run(0.1)
        assert not world.ray_scene._is_modelled()
        assert all(world.ray_scene.distances_m(r).tobytes() == pymunk_sweep(r).tobytes() for r in robots)
    world, robots = crowd(Arena(area_m=(1.2, 1.2)), 3, n=20)
    world.run(0.1)
    assert world.ray_scene._is_modelled()
    world.space.remove(robots[5].shape)  # a robot's disc out of the space: the sweep would still test it
    world.space.add(pymunk.Segment(world.space.static_body, (0.2, 0.2), (0.4, 0.2), 0.0))  # the same count
    assert not world.ray_scene._is_modelled()
    assert all(world.ray_scene.distances_m(r).tobytes() == pymunk_sweep(r).tobytes() for r in robots)
    world, robots = crowd(Arena(area_m=(1.2, 1.2)), 2, n=20)
    world.run(0.1)
    world.ray_scene.distances_m(robots[0])  # centres read at this step
    robots[1].carry_to((robots[0].pose[0] + 0.09, robots[0].pose[1], 0.0))  # within robot 0's reach
    robots[0].carry_to((robots[0].pose[0], robots[0].pose[1], 0.0))  # facing it
    assert world.ray_scene._is_modelled()
    sweep = world.ray_scene.distances_m(robots[0])
    assert sweep.tobytes() == pymunk_sweep(robots[0]).tobytes() and np.isfinite(sweep).any()


def test_compiled_ir_readings_are_numpys_floats_bit_for_bit(monkeypatch):
    """Distances at every sample point of each platform's table, between them and beyond it, with and
    without noise: the compiled readings equal numpy's (``np.interp``) to the bit, and draw the same normals."""
    from testbed import proximity_compiled
    from testbed.platforms import PLATFORMS
    from testbed.sensors import ProximitySensors
    checked = 0
    for platform in PLATFORMS.values():
        if not platform.spec.proximity_angles_rad:
            continue
        points = np.array([row[0] for row in platform.proximity_table])
        rng = np.random.default_rng(7)
        k = len(platform.spec.proximity_angles_rad)
        samples = np.concatenate([points, np.nextafter(points, np.inf), np.nextafter(points, -np.inf).clip(0),
                                  rng.uniform(0, points[-1] * 1.3, 4000), [np.inf, 0.0]])
        samples = np.resize(samples, (len(samples) + k - 1) // k * k).reshape(-1, k)
        for noise in (True, False):
            fast, slow = (ProximitySensors(platform, np.random.default_rng(3), noise) for _ in range(2))
            for d in samples:
                compiled = fast.readings(d)
                monkeypatch.setattr(proximity_compiled, "enabled", False)
                reference = slow.readings(d)
                monkeypatch.setattr(proximity_compiled, "enabled", True)
                assert compiled.tobytes() == reference.tobytes()
                checked += 1
    assert checked > 1000


def test_normal_draws_from_blocks_are_the_generators_draws_call_by_call():
    """A sensor's noise taken from blocks drawn ahead equals ``standard_normal(n)`` called each time, across
    block boundaries and for takes larger than a block."""
    from testbed.rng import NormalDraws

    sizes = [*np.random.default_rng(4).integers(0, 9, 3000).tolist(), NormalDraws.BLOCK + 3, 2, 8]
    draws, direct = NormalDraws(np.random.default_rng(12)), np.random.default_rng(12)
    taken = [draws.take(n).tobytes() for n in sizes]
    assert taken == [direct.standard_normal(n).tobytes() for n in sizes]
    assert sum(sizes) > 4 * NormalDraws.BLOCK
    reserving, direct = NormalDraws(np.random.default_rng(12)), np.random.default_rng(12)
    mixed = []  # reserve (the fused sensing's: read the block after the call) and take in turn, as robots mix
    for k, n in enumerate(sizes):
        if k % 3:
            at = reserving.reserve(n)
            mixed.append(reserving.block[at:at + n].tobytes())
        else:
            mixed.append(reserving.take(n).tobytes())
    assert mixed == taken


@pytest.mark.parametrize("lines", [True, False])
def test_compiled_floor_readings_are_the_python_loops_floats(monkeypatch, lines):
    """``floor_compiled`` against ``FloorSensors``' Python loop: poses all over and around the table, many on
    and beside the boundary lines, noise on and off, the draws from equal streams."""
    from testbed import floor_compiled
    from testbed.platforms import PLATFORMS
    from testbed.sensors import FloorSensors

    arena = Arena(lines=lines)
    rng = np.random.default_rng(8)
    length, width = arena.area_m
    edges = np.array([-arena.line_width_m, 0.0, length, length + arena.line_width_m])
    xs = np.concatenate([rng.uniform(-0.1, length + 0.1, 3000), rng.choice(edges, 1000) + rng.normal(0, 0.02, 1000)])
    ys = np.concatenate([rng.uniform(-0.1, width + 0.1, 3000), rng.uniform(-0.05, width + 0.05, 1000)])
    headings = rng.uniform(-math.pi, math.pi, len(xs))
    for platform in PLATFORMS.values():
        poses = list(zip(xs.tolist(), ys.tolist(), headings.tolist(), strict=True))
        for ox, oy in platform.floor_positions_m:  # a sensor's point within a few floats of each line's edge
            for h in rng.uniform(-math.pi, math.pi, 40).tolist():
                c, s = math.cos(h), math.sin(h)
                for edge in edges.tolist():
                    x = edge - (c * ox - s * oy)
                    y = edge * width / length - (s * ox + c * oy)
                    for k in range(-4, 5):
                        poses.append((x + k * math.ulp(x), width / 2, h))
                        poses.append((length / 2, y + k * math.ulp(y), h))
        for noise in (True, False):
            read = []
            for compiled in (True, False):
                monkeypatch.setattr(floor_compiled, "enabled", compiled)
                sensors = FloorSensors(platform, np.random.default_rng(3), noise)
                read.append([sensors.readings(arena, x, y, h) for x, y, h in poses])
            assert read[0] == read[1]
            if lines and not noise and platform.floor_positions_m:  # both black and white were read
                assert {v for values in read[0] for v in values} == {platform.floor_black, platform.floor_white}


@pytest.mark.parametrize("noise", [True, False])
def test_a_robots_fused_sensing_gives_each_sensors_floats(monkeypatch, noise):
    """Crowded robots crossing the boundary lines, with walls: each tick's observation from the one compiled
    call (``sensing_compiled``) equals the sensors' own paths', readings and encoder counts as bytes, on
    platforms with three and four floor sensors, with floor and encoder noise switched halfway; and a robot
    switching between the two paths tick by tick keeps the same encoder state and draws."""
    from testbed import sensing_compiled
    from testbed.platforms import PLATFORMS
    checked = 0
    for platform in (EPUCK, PLATFORMS["khepera4"]):
        arena = Arena(area_m=(1.2, 1.2), walls=(((0.3, 0.0), (0.3, 0.25)), ((0.6, 0.6), (0.9, 0.8))), lines=True)
        worlds = []
        for _ in range(3):  # fused, each sensor alone, the two in turn
            world = World(arena, seed=4, sensor_noise=noise)
            rng = np.random.default_rng(4)
            robots = [world.add_robot(platform, (float(x), float(y), float(h)))
                      for x, y, h in zip(rng.uniform(-0.05, 1.25, 30), rng.uniform(-0.05, 1.25, 30),
                                         rng.uniform(-math.pi, math.pi, 30), strict=True)]
            for i, robot in enumerate(robots):
                robot.act(Action(wheels=(3.0 - i % 4, 2.0 + i % 3)))
            worlds.append((world, robots))
        seen = []
        for tick, until in enumerate(np.arange(0.0, 1.5, 0.05)):
            observations = []
            for k, (world, robots) in enumerate(worlds):
                world.run(float(until))
                if tick == 15:  # a sensor's noise switched in the middle of the run
                    for robot in robots:
                        robot.floor.noise = robot.encoders.noise = not noise
                monkeypatch.setattr(sensing_compiled, "enabled", k == 0 or (k == 2 and tick % 2 == 0))
                observations.append([robot.observe(float(until), tick) for robot in robots])
            fused, alone, mixed = observations
            seen += fused
            for a, b, c in zip(fused, alone, mixed, strict=True):
                assert a == b == c
                assert (np.array(a.proximity).tobytes() == np.array(b.proximity).tobytes()
                        and np.array(a.floor).tobytes() == np.array(b.floor).tobytes())
                checked += 1
        assert all(r.sensing_kit is not None for r in worlds[0][1]) and all(r.sensing_kit is None
                                                                           for r in worlds[1][1])
        far = platform.proximity_table[-1][1]  # the reading of a sensor that sees nothing, without noise
        assert min(min(o.floor) for o in seen) < platform.spec.floor_line_threshold  # lines were crossed
        assert any(v != far for o in seen for v in o.proximity)
    assert checked == 2 * 30 * 30


def test_a_carried_robot_transmits_from_where_it_was_put():
    """``carry_to`` between two physics steps: the radio's range query sees the robot where it now stands
    (its positions are read once per step, and again after a carry)."""
    from radio.config import RadioConfig
    from runs.scenarios.base import attach_radio
    world = World(Arena(area_m=(30.0, 1.0)), seed=1)
    robots = [world.add_robot(EPUCK, (x, 0.5, 0.0)) for x in (0.2, 0.4, 29.0)]
    network = attach_radio(world, RadioConfig(tx_power_dbm=-25.0))
    world.run(0.05)
    near_before, _ = network.medium.in_range(robots[0].id)
    robots[2].carry_to((0.6, 0.5, 0.0))  # from 29 m away to beside the others, between two steps
    near_after, _ = network.medium.in_range(robots[0].id)
    assert near_before == [robots[1].id] and near_after == [robots[1].id, robots[2].id]
