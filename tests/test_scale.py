"""The vectorized paths against the reference paths on small N: ray casts, sensing, drives, whole runs."""

import math

import numpy as np
import pytest

from agents.api import Action
from agents.random_walk import RandomWalkAgent, RandomWalkPopulation
from radio.config import RadioConfig
from runs.cli import main
from runs.scenarios.scale import SCALE, ScaleParams
from runs.spec import RecordSpec, RunSpec
from testbed import drive_compiled, raycast_compiled
from testbed.arena import ROBOT, WALL, Arena
from testbed.placement import random_poses
from testbed.platforms import EPUCK
from testbed.world import World


def crowded_world(n=40, seed=5, noise=False):
    """A small table with an interior wall, packed: most rays hit a robot or a wall."""
    arena = Arena(area_m=(0.8, 0.5), walls=(((0.4, 0.05), (0.4, 0.3)),))
    world = World(arena, seed, sensor_noise=noise)
    rng = np.random.default_rng(seed)
    poses = [p for p in random_poses(60, (0, 0, 0.8, 0.5), EPUCK.radius_m, rng, clearance_m=0.004)
             if abs(p[0] - 0.4) > EPUCK.radius_m + 0.006 or p[1] > 0.3 + EPUCK.radius_m + 0.006][:n]
    robots = [world.add_robot(EPUCK, p) for p in poses]
    return world, robots


@pytest.mark.parametrize("compiled", [True, False], ids=["numba", "numpy"])
def test_batched_ray_casts_equal_pymunk_queries(monkeypatch, compiled):
    monkeypatch.setattr("testbed.raycast_compiled.enabled", compiled)
    world, robots = crowded_world()
    population = world.add_population("epuck", robots, RandomWalkPopulation(), {"beacon_period_s": math.inf})
    batched = population.proximity_distances_m()
    reference = np.array([r.proximity.distances_m(world.space, r.body, r.query_filter) for r in robots])
    assert np.array_equal(np.isfinite(batched), np.isfinite(reference))
    hits = np.isfinite(reference)
    assert hits.sum() > 40  # the test sees many robots and walls, not only empty rays
    np.testing.assert_allclose(batched[hits], reference[hits], rtol=0, atol=1e-9)


def test_the_compiled_sweep_is_the_numpy_sweep_float_for_float():
    from testbed import raycast

    world, robots = crowded_world()
    population = world.add_population("epuck", robots, RandomWalkPopulation(), {"beacon_period_s": math.inf})
    population.proximity_distances_m()  # sets the radii
    poses = np.column_stack([world.bodies.positions(), world.bodies.angles()])
    args = (poses, population.radii_m, population.offsets_m, population.angles_rad,
            EPUCK.proximity_table[-1][0], population.walls)
    compiled, reference = raycast_compiled.ray_distances_m(*args), raycast.ray_distances_m(*args)
    assert np.isfinite(reference).sum() > 40 and np.array_equal(compiled, reference)


def test_the_compiled_grid_sweep_is_the_numpy_sweep_float_for_float():
    """Past ``MAX_ROBOTS`` the compiled sweep finds its discs in a cell grid: a crowded table (robots in
    contact, walls) and a sparse field, where most cells would be empty."""
    from testbed import raycast

    for area_m, n, hits in (((2.4, 1.6), 400, 100), ((60.0, 5.0), 300, 10)):
        world = World(Arena(area_m=area_m), 2, drive_model="explicit")
        for p in random_poses(n, (0, 0, *area_m), EPUCK.radius_m, np.random.default_rng(3), clearance_m=0.001):
            world.add_robot(EPUCK, p)
        population = world.add_population("epuck", world.robots, RandomWalkPopulation(),
                                          {"beacon_period_s": math.inf})
        population.proximity_distances_m()  # sets the radii
        poses = np.column_stack([world.bodies.positions(), world.bodies.angles()])
        args = (poses, population.radii_m, population.offsets_m, population.angles_rad,
                EPUCK.proximity_table[-1][0], population.walls)
        compiled, reference = raycast_compiled.ray_distances_m(*args), raycast.ray_distances_m(*args)
        assert len(poses) > raycast_compiled.MAX_ROBOTS and np.isfinite(reference).sum() > hits
        assert np.array_equal(compiled, reference)


@pytest.mark.parametrize("n", [30, 200])
def test_the_compiled_explicit_drive_step_is_the_numpy_step_bit_for_bit(n, monkeypatch):
    """Pushing, turning, colliding robots and a stopped one, explicit-drive steps either way (200 robots: past
    the compiled sweep's limit, where the drive step still runs compiled)."""
    runs = []
    for compiled in (True, False):
        monkeypatch.setattr("testbed.raycast_compiled.enabled", compiled)
        if n <= 60:
            world, robots = crowded_world(n=n, seed=2)
            arena, poses = world.arena, [r.pose for r in robots]
        else:  # a table as crowded, grown to n
            arena = Arena(area_m=(2.4, 1.6))
            poses = random_poses(n, (0, 0, 2.4, 1.6), EPUCK.radius_m, np.random.default_rng(2), clearance_m=0.004)
        world = World(arena, 2, drive_model="explicit")
        for p in poses:
            world.add_robot(EPUCK, p)
        assert drive_compiled.use_for(len(world.robots)) == compiled
        assert raycast_compiled.use_for(len(world.robots)) == compiled
        for i, r in enumerate(world.robots):
            r.act(Action(wheels=(3.0 - i % 4, 2.0 + i % 3)))
        world.robots[3].stop()
        world.run(2.0 if n <= 60 else 1.0)
        runs.append((world.poses(), world.odometer_m.copy(), world.drives.wheel_angle_rad.copy(),
                     sum(r.counters.robot_collisions for r in world.robots)))
    (poses, odometer, wheels, collisions), reference = runs
    assert np.array_equal(poses, reference[0]) and np.array_equal(odometer, reference[1])
    assert np.array_equal(wheels, reference[2]) and collisions == reference[3] > 0


def test_population_observations_equal_per_robot_observations():
    world, robots = crowded_world()
    population = world.add_population("epuck", robots, RandomWalkPopulation(), {"beacon_period_s": math.inf})
    for i, r in enumerate(robots):
        r.act(Action(wheels=(1.0 + i % 3, 2.0)))
    world.run(0.5)
    obs = population.observe(world.env.now, 0)
    for row, robot in enumerate(robots):
        ref = robot.observe(world.env.now, 0)
        np.testing.assert_allclose(obs.proximity[row], ref.proximity, rtol=1e-9, atol=1e-9)
        assert tuple(obs.floor[row]) == pytest.approx(ref.floor)
        assert tuple(int(v) for v in obs.wheel_steps[row]) == ref.wheel_steps


def per_robot_reference_step(world: World) -> None:
    """The physics step as it was before the batch table: attribute access per robot."""
    dt = world.physics_dt_s
    for robot in world.robots:
        left, right = robot.drive.wheels_rad_s if robot.drive.enabled else (0.0, 0.0)
        spec = robot.platform.spec
        speed = spec.wheel_radius_m * (left + right) / 2
        angle = robot.body.angle
        robot.drive.control.velocity = (speed * math.cos(angle), speed * math.sin(angle))
        robot.drive.control.angular_velocity = spec.wheel_radius_m * (right - left) / spec.axle_m
    world.space.step(dt)


@pytest.mark.parametrize("batch_from", [0, 10**9], ids=["batched", "robot-by-robot"])
def test_physics_step_equals_the_reference_step_bit_for_bit(monkeypatch, batch_from):
    monkeypatch.setattr("testbed.world.BATCH_MIN_ROBOTS", batch_from)
    worlds = [crowded_world(n=30, seed=2)[0] for _ in range(2)]
    for world in worlds:
        for i, r in enumerate(world.robots):
            r.act(Action(wheels=(3.0 - i % 4, 2.0 + i % 3)))  # pushing, turning, colliding
        world.robots[3].stop()
    batched, reference = worlds
    odometer = np.zeros(len(reference.robots))
    for until, spin in ((0.8, None), (1.4, 1.5), (2.0, 2.5)):  # then turns on the spot at two rates: only the
        if spin is not None:                                      # angular velocity changes between them
            for world in worlds:
                for r in world.robots[:8]:
                    r.act(Action(wheels=(-spin, spin)))
        steps = batched.physics_steps
        batched.run(until)
        for _ in range(batched.physics_steps - steps):
            per_robot_reference_step(reference)
            odometer += [math.hypot(*r.body.velocity) * reference.physics_dt_s for r in reference.robots]
    assert batched.physics_steps >= 199
    for a, b in zip(batched.robots, reference.robots, strict=True):
        assert (a.body.position.x, a.body.position.y, a.body.angle) == (b.body.position.x, b.body.position.y,
                                                                        b.body.angle)
    if batch_from:  # robot by robot, the odometer adds Python's math.hypot of the speed after each step
        assert drive_compiled.hypot_is_pythons()  # so compiled: drive_compiled.add_distances
        assert batched.odometer_m.tobytes() == odometer.tobytes()
    assert sum(r.counters.robot_collisions for r in batched.robots) > 0


def scale_run(interface, **params):
    p = ScaleParams(robots=24, interface=interface, sensor_noise=False, tumble_rate_hz=0.0, density_per_m2=14.0,
                    **params)
    return SCALE.run(RunSpec("0000", 0, "scale", 0, 11, 30.0, p, RecordSpec(trajectories=True)))


def test_population_run_equals_per_robot_run():
    population, per_robot = scale_run("population"), scale_run("per_robot")
    assert population.trajectories == per_robot.trajectories
    assert population.robots == per_robot.robots
    m = population.metrics
    assert m["frames_received"] > 0 and m["mean_distance_m"] > 0.5
    # with tumbles off, turning on the spot is IR avoidance: the runs exercised it
    samples = np.array(population.trajectories).reshape(-1, 24, 5)
    moved = np.hypot(*np.diff(samples[:, :, 2:4], axis=0).transpose(2, 0, 1))
    turned = np.abs(np.diff(np.unwrap(samples[:, :, 4], axis=0), axis=0))
    assert ((moved < 1e-4) & (turned > 0.05)).sum() > 10


def test_population_noise_and_tumbles_are_seeded():
    p = ScaleParams(robots=12, radio=None)
    run = RunSpec("0000", 0, "scale", 0, 4, 10.0, p, RecordSpec(trajectories=True))
    first, again = SCALE.run(run), SCALE.run(run)
    other = SCALE.run(RunSpec("0000", 0, "scale", 0, 5, 10.0, p, RecordSpec(trajectories=True)))
    assert first.trajectories == again.trajectories and first.trajectories != other.trajectories


def test_scale_experiment_runs_from_the_cli(tmp_path):
    out = tmp_path / "scale"
    assert main(["run", "runs/experiments/scale.toml", "--out", str(out), "--runs", "2", "--quiet",
                 "--set", "duration_s=3"]) == 0
    import pandas as pd
    runs = pd.read_csv(out / "runs.csv")
    assert list(runs.robots) == [10, 100] and set(runs.status) == {"ok"}
    assert len(pd.read_csv(out / "robots.csv")) == 110


def test_recording_messages_does_not_change_a_scale_run():
    """Losses are counted in bulk unless messages are recorded: the rows must not notice."""
    p = ScaleParams(robots=40, density_per_m2=6.0)
    quiet, logged = (SCALE.run(RunSpec("0000", 0, "scale", 0, 8, 4.0, p, RecordSpec(trajectories=True, messages=m)))
                     for m in (False, True))
    assert quiet.robots == logged.robots and quiet.metrics == logged.metrics
    assert quiet.trajectories == logged.trajectories
    assert logged.messages and quiet.metrics["frames_received"] > 1000
    assert {m[8] for m in logged.messages} >= {"received", "busy", "collision"}


def test_the_reference_medium_gives_the_same_scale_run(monkeypatch):
    from radio import network

    p = ScaleParams(robots=40, density_per_m2=6.0)
    run = RunSpec("0000", 0, "scale", 0, 8, 3.0, p, RecordSpec(trajectories=True))
    array = SCALE.run(run)
    monkeypatch.setitem(network.MEDIUMS, "array", network.MEDIUMS["reference"])
    reference = SCALE.run(run)
    assert array.robots == reference.robots and array.trajectories == reference.trajectories


def test_a_moving_field_on_the_grid_gives_the_reference_run(monkeypatch):
    """Robots walking on a field where a beacon reaches a part of it: the cell grid, the signal sums that
    visit only the transmissions near and the links kept around each sender (all forced on from 1) give
    the reference medium's run."""
    from radio import medium, network

    p = ScaleParams(robots=300, density_per_m2=0.05, radio=RadioConfig(tx_power_dbm=-25.0), beacon_period_s=0.2)
    run = RunSpec("0000", 0, "scale", 0, 8, 2.0, p, RecordSpec(trajectories=True))
    monkeypatch.setattr(medium, "GRID_MIN_NODES", 1)
    monkeypatch.setattr(medium, "AIR_NEAR_MIN", 1)
    monkeypatch.setattr(medium, "LINK_ROWS_MAX", 1)  # links kept per sender around it, drawn again as it moves
    monkeypatch.setattr(medium, "LINK_MARGIN_M", 0.05)
    grid = SCALE.run(run)
    monkeypatch.setitem(network.MEDIUMS, "array", network.MEDIUMS["reference"])
    reference = SCALE.run(run)
    assert grid.robots == reference.robots and grid.trajectories == reference.trajectories
    heard = [r["frames_received"] for r in grid.robots]
    assert 0 < np.mean(heard) < 0.5 * 299 * 10  # each hears some beacons, far from all of them


class Recording(RandomWalkPopulation):
    """The random walk, keeping every frame it was handed, per robot."""

    def reset(self, info):
        super().reset(info)
        self.seen = []

    def step(self, obs):
        self.seen.append(obs.rx.per_robot() if obs.rx is not None else None)
        return super().step(obs)


@pytest.mark.parametrize("wrapped", [False, True])
def test_frames_in_bulk_are_the_frames_one_by_one(wrapped):
    """A population's frames from the radio's bulk path equal those handed over one call per copy, in
    order, before and after robots die; and a scenario that wraps ``on_receive`` still sees every copy
    (the bulk path stands aside)."""
    from radio.network import RadioNetwork

    seen, wrapper_calls = [], []
    for bulk in (True, False):
        world = World(Arena(area_m=(1.5, 0.9)), 3, bulk_rx=bulk)
        network = RadioNetwork(world.env, RadioConfig(rx_host_drop_prob=0.1), world.streams.get)
        world.attach_radio(network)
        if wrapped:
            inner = network.on_receive
            network.on_receive = lambda *frame, inner=inner: (wrapper_calls.append(frame), inner(*frame))
        poses = random_poses(12, (0.0, 0.0, 1.5, 0.9), EPUCK.radius_m, world.streams.get("placement"))
        robots = [world.add_robot(EPUCK, pose) for pose in poses]
        agent = Recording()
        world.add_population("epuck", robots[:10], agent, {"beacon_period_s": 0.2})
        for robot in robots[10:]:  # two robots on their own agents hear the same broadcasts
            world.add_agent(robot, RandomWalkAgent(), {"beacon_period_s": 0.2})
        world.at(1.5, lambda _t, dying=(robots[2], robots[11]): [r.stop() for r in dying])  # then hear nothing
        world.run(3.0)
        seen.append((agent.seen, agent.heard_total.tolist(), [r.pose for r in robots]))
    assert seen[0] == seen[1]
    assert sum(seen[0][1]) > 500 and any(s is not None and len(s[0]) > 1 for s in seen[0][0])
    if wrapped:
        assert len(wrapper_calls) == 2 * sum(c.received for c in network.counters.values())


class Sensing(RandomWalkPopulation):
    """The random walk, keeping every tick's readings as bytes."""

    def reset(self, info):
        super().reset(info)
        self.read = []

    def step(self, obs):
        self.read.append((obs.proximity.tobytes(), obs.floor.tobytes(), obs.wheel_steps.tobytes()))
        return super().step(obs)


@pytest.mark.parametrize("noise", [True, False])
def test_a_populations_compiled_sensing_gives_the_arrays_floats(monkeypatch, noise):
    """``Population.observe`` in one compiled call (``population_sensing_compiled``), through each sensor's
    compiled loop alone, and through numpy arrays: every tick's readings the same bytes, on a crowded table
    with a wall (most rays hit, lines are crossed), for two populations that each hold every other robot (rows
    that are not the world's), with the noise switched off and on again halfway."""
    from testbed import encoders_compiled, floor_compiled, population_sensing_compiled, proximity_compiled

    runs = []
    for fused, compiled in ((True, True), (False, True), (False, False)):
        monkeypatch.setattr(population_sensing_compiled, "enabled", fused)
        for module in (proximity_compiled, floor_compiled, encoders_compiled):
            monkeypatch.setattr(module, "enabled", compiled)
        world, robots = crowded_world(n=30, seed=3, noise=noise)
        agents = [Sensing(), Sensing()]
        populations = [world.add_population(f"epuck{k}", robots[k::2], agent, {"beacon_period_s": math.inf})
                       for k, agent in enumerate(agents)]
        world.run(3.0)
        world.sensor_noise = not noise
        world.run(4.5)
        world.sensor_noise = noise
        world.run(6.0)
        runs.append([agent.read for agent in agents])
        assert all((p.sensing_kit is not None) == fused for p in populations)
    assert runs[0] == runs[1] == runs[2] and min(len(read) for read in runs[0]) > 80
    floors = np.frombuffer(b"".join(floor for read in runs[0] for _, floor, _ in read))
    assert (floors < EPUCK.floor_white * 0.8).any() and (floors > EPUCK.floor_white * 0.8).any()


@pytest.mark.parametrize("drive", ["explicit", "joint"])
def test_reads_through_lent_arrays_give_pymunk_batchs_floats(monkeypatch, drive):
    """``BodyTable`` reads in one compiled call on arrays it lends to pymunk's batch iterator
    (``chipmunk_compiled.read``): every read equals a read through ``pymunk.batch`` (ids and floats), across a
    robot added and one removed mid-run (the arrays sized again), the robots' centres and headings it gathers
    equal numpy's gather, and a run through the lent arrays ends where the same run through ``pymunk.batch``
    does, bit for bit."""
    import pymunk.batch as batch

    from testbed import bodies as bodies_module
    from testbed import chipmunk_compiled

    ends, reads, gathered = [], 0, 0
    for lend in (True, False):
        monkeypatch.setattr(chipmunk_compiled, "enabled", lend)
        world, robots = crowded_world(n=20, seed=6)
        world = World(world.arena, 6, drive_model=drive)
        robots = [world.add_robot(EPUCK, r.pose) for r in robots]
        for i, r in enumerate(robots):
            r.act(Action(wheels=(3.0 - i % 4, 2.0 + i % 3)))
        for until in np.arange(0.1, 3.0, 0.1):
            if abs(until - 1.0) < 1e-9:
                robots.append(world.add_robot(EPUCK, (0.05, 0.45, 0.0)))
                robots[-1].act(Action(wheels=(2.0, 2.0)))
            if abs(until - 2.0) < 1e-9:
                world.space.remove(robots[5].shape)
            world.run(float(until))
            state = world.bodies.read()
            gathered += world.bodies._gathered is not None and world.bodies._gathered[0] is state  # by the read
            reference = batch.Buffer()
            batch.get_space_bodies(world.space, bodies_module.FLAGS, reference)
            assert world.bodies._ids == bytes(reference.int_buf())
            assert state.tobytes() == bytes(reference.float_buf())
            centres, headings = world.bodies.centres_headings()  # gathered by the compiled read where it ran
            assert centres.tobytes() == np.ascontiguousarray(world.bodies.positions()).tobytes()
            assert headings.tobytes() == world.bodies.angles().tobytes()
            reads += lend and world.bodies._lent is not None and world.bodies._lent[0] == world.space.changes
        ends.append([(r.body.position.x, r.body.position.y, r.body.angle) for r in robots])
    assert ends[0] == ends[1] and reads == gathered == 29  # every read here compiled (the steps read first)


@pytest.mark.parametrize("platform_name", ["epuck", "gritsbot"])
def test_the_random_walks_compiled_decisions_are_its_arrays(platform_name):
    """``RandomWalkPopulation``'s one compiled loop against its numpy arrays (``compiled=False``), from the same
    stream and observations: the same wheels, turn times and beacons as bytes at every tick, with readings
    that cross the near threshold on either side, tumbles on, for readings that rise near (e-puck) and
    distances that fall near (GRITSbot)."""
    from agents.api import PopulationInfo, PopulationObservation
    from testbed.platforms import PLATFORMS

    spec = PLATFORMS[platform_name].spec
    n, k = 40, len(spec.proximity_angles_rad)
    params = {"tumble_rate_hz": 1.5, "beacon_period_s": 0.5}
    agents = [RandomWalkPopulation(compiled=c) for c in (True, False)]
    for agent in agents:
        agent.reset(PopulationInfo(tuple(range(n)), spec, spec.control_period_s, params, np.random.default_rng(8)))
    rng = np.random.default_rng(9)
    turned, steps = 0, np.zeros((n, 2), np.int64)
    for tick in range(300):
        near = rng.random((n, k)) < 0.04  # a few sensors near, now and then
        above, below = rng.uniform(1.01, 2.0, (n, k)), rng.uniform(0.5, 0.99, (n, k))
        if not spec.proximity_rises_near:  # distances: near is below the threshold
            above, below = below, above
        proximity = spec.proximity_near * np.where(near, above, below)
        obs = PopulationObservation(tick * spec.control_period_s, tick, proximity, np.zeros((n, 0)), steps)
        a, b = (agent.step(obs) for agent in agents)
        assert a.wheels.tobytes() == np.asarray(b.wheels, float).tobytes()
        assert agents[0].turn_left_s.tobytes() == agents[1].turn_left_s.tobytes()
        assert [(r, f.payload) for r, f in a.tx] == [(r, f.payload) for r, f in b.tx]
        turned += int((agents[0].turn_left_s != 0).sum())
    assert turned > 1000 and (agents[0].turn_left_s > 0).any() and (agents[0].turn_left_s < 0).any()


def test_a_populations_compiled_wheel_commands_are_its_arrays(monkeypatch):
    """``Population._command`` through ``drive_compiled.command`` against its numpy arrays: beyond the limit
    either way, within it, and a dead robot's (0), as bytes; a list of wheels takes the arrays."""
    commands = []
    for compiled in (True, False):
        monkeypatch.setattr(raycast_compiled, "enabled", compiled)  # drive_compiled.use_for's switch
        world, robots = crowded_world(n=8, seed=2)
        population = world.add_population("epuck", robots[1:], RandomWalkPopulation(), {})
        robots[3].stop()
        limit = EPUCK.spec.max_wheel_speed_rad_s
        wheels = np.array([[-2 * limit, 2 * limit], [0.5, -0.25], [limit, -limit], [3.0, 4.0],
                           [-limit * 1.0000001, 0.0], [1e9, -1e9], [0.1, 0.2]])
        population._command(wheels)
        commands.append(world.drives.wheels_rad_s.tobytes())
        population._command(wheels.tolist())
        assert world.drives.wheels_rad_s.tobytes() == commands[-1]
    assert commands[0] == commands[1]
    assert (np.frombuffer(commands[0]).reshape(-1, 2)[3] == 0).all()


def test_the_explicit_drives_read_drive_and_push_in_one_call_give_the_three_calls_floats(monkeypatch):
    """``chipmunk_compiled.step`` (the read, the drive's step and the force push in one compiled call) against
    the table's three calls: the same poses and odometer as bytes after a run with contacts, a robot added
    mid-run (the one call resumes once the arrays are sized again), and the ids it compares made stale (it
    then does nothing and the three calls run)."""
    from testbed import chipmunk_compiled

    ends, step = [], chipmunk_compiled.step
    for fused in (True, False):
        monkeypatch.setattr(chipmunk_compiled, "enabled", fused)
        calls: list[bool] = []

        def counted(*args, calls=calls):
            calls.append(step(*args))
            return calls[-1]

        monkeypatch.setattr(chipmunk_compiled, "step", counted)
        world, robots = crowded_world(n=20, seed=7)
        world = World(world.arena, 7, drive_model="explicit")
        world.steps_in_one_call = False  # every step through step (steps: the test below)
        robots = [world.add_robot(EPUCK, r.pose) for r in robots]
        for i, r in enumerate(robots):
            r.act(Action(wheels=(3.0 - i % 4, 2.0 + i % 3)))
        world.run(1.0)
        robots.append(world.add_robot(EPUCK, (0.05, 0.45, 0.0)))
        robots[-1].act(Action(wheels=(2.0, 2.0)))
        world.run(2.0)
        taken = sum(calls)
        world.bodies.id_array = world.bodies.id_array[::-1].copy()  # as if pymunk had reordered its bodies
        world.run(3.0)
        ends.append((world.poses().tobytes(), world.odometer_m.tobytes()))
        if fused:
            assert 195 <= taken < 200 and sum(calls) == taken and len(calls) == world.physics_steps
    assert ends[0] == ends[1]
    assert sum(r.counters.robot_collisions for r in robots) > 0


def back_to_back_run(back_to_back: bool, drive: str = "joint", in_one_call: bool = True) -> list:
    """A crowded table's run with calls between physics steps and at a step's exact time, a command changed
    mid-run, and runs split between steps and on them: what each call saw (time, step count, poses, odometers,
    contacts). The run adds a robot mid-run, and later a collision handler of its own."""
    world, robots = crowded_world(n=12, seed=4)
    if drive != "joint":
        world = World(world.arena, 4, drive_model=drive)
        robots = [world.add_robot(EPUCK, r.pose) for r in robots]
    world.at(0.7, lambda t: robots.append(world.add_robot(EPUCK, (0.05, 0.45, 0.0))))
    world.at(1.5, lambda t: world.space.on_collision(ROBOT, WALL, begin=lambda *a: None))
    world.back_to_back, world.steps_in_one_call = back_to_back, in_one_call
    for i, r in enumerate(robots):
        r.act(Action(wheels=(3.0 - i % 4, 2.0 + i % 3)))
    log = []

    def look(t_s: float) -> None:
        log.append((t_s, world.physics_steps, world.poses().tobytes(), world.odometer_m.tobytes(),
                    world.robot_contacts))

    def at_a_steps_time(t_s: float) -> None:  # a call due exactly when a step is, scheduled before that step
        step_s = 0.0
        while step_s <= t_s + world.physics_dt_s:
            step_s += world.physics_dt_s  # the steps' times, as their timeouts add them
        assert t_s + (step_s - t_s) == step_s
        world.env.timeout(step_s - t_s).callbacks.append(lambda _event: look(world.env.now))

    for k in (75, 130):  # calls due at a step's exact time, scheduled from the start (inside runs of steps)
        step_s = 0.0
        for _ in range(k):
            step_s += world.physics_dt_s
        world.env.timeout(step_s).callbacks.append(lambda _event: look(world.env.now))
    world.every(0.137, look)
    world.at(0.3, lambda t: (robots[0].act(Action(wheels=(-2.0, 2.0))), look(t)))
    world.at(0.3 + 1e-9, look)
    for t_s in (0.005, 0.505, 1.2345):
        world.at(t_s, at_a_steps_time)
    for until in (0.25, 0.6, 1.0, 2.005):
        world.run(until)
        look(world.env.now)
    return log


def test_physics_steps_back_to_back_give_the_runs_of_one_event_each(monkeypatch):
    """``World.back_to_back`` (steps with nothing due between them taken without an event each,
    ``testbed.kernel``) against one event per step: every call sees the same time, step count and poses as
    bytes; the steps did run back to back."""
    from testbed.kernel import Kernel

    advanced, advance = [], Kernel.advance_to

    def counted(env, t_s):
        advanced.append(t_s)
        advance(env, t_s)

    monkeypatch.setattr(Kernel, "advance_to", counted)
    together = back_to_back_run(True, in_one_call=False)  # (steps in one call: the tests below)
    assert len(advanced) > 100
    advanced.clear()
    assert back_to_back_run(False) == together and len(together) > 15 and not advanced


def test_the_explicit_drives_steps_in_one_call_give_the_steps_one_by_one(monkeypatch):
    """``World.steps_in_one_call`` (a run of explicit drive steps, Chipmunk's own included, in one compiled call:
    ``chipmunk_compiled.steps``) against the same steps one by one, and against one event each: every call sees
    the same time, step count, poses, odometers and contacts as bytes, across a robot added mid-run and a
    collision handler a scenario adds (after which no step is called directly)."""
    from testbed import chipmunk_compiled

    made, steps = [], chipmunk_compiled.steps

    def counted(bodies, arrays, dt_s, odometer, step_index, count):
        made.append((step_index, count, steps(bodies, arrays, dt_s, odometer, step_index, count)))
        return made[-1][2]

    monkeypatch.setattr(chipmunk_compiled, "steps", counted)
    together = back_to_back_run(True, "explicit")
    assert sum(count for _, count, done in made if done) > 100
    after_the_robot = [i for i, _, _ in made if 70 < i < 150]
    assert after_the_robot and max(i for i, _, _ in made) < 150  # none once the scenario's handler is there
    assert together[-1][4] > 0  # contacts, counted by the world's handlers inside the one call
    made.clear()
    assert back_to_back_run(True, "explicit", in_one_call=False) == together and not made
    assert back_to_back_run(False, "explicit") == together and not made


def test_the_joint_drives_steps_in_one_call_give_the_steps_one_by_one(monkeypatch):
    """The same for the joint drive robot by robot (``chipmunk_compiled.joint_steps``: each control body set by
    Chipmunk's own setters where its velocities changed, Chipmunk's step, the read and the odometer in one call),
    against ``World._drive_each``'s steps one by one and one event each: the robots turn, so their control
    bodies are set at most steps."""
    from testbed import chipmunk_compiled

    made, joint_steps = [], chipmunk_compiled.joint_steps

    def counted(bodies, arrays, controls, written, changed, dt_s, odometer, step_index, count):
        made.append((step_index, count, joint_steps(bodies, arrays, controls, written, changed, dt_s, odometer,
                                                    step_index, count)))
        return made[-1][2]

    monkeypatch.setattr(chipmunk_compiled, "joint_steps", counted)
    together = back_to_back_run(True)
    assert sum(count for _, count, done in made if done) > 100
    assert [i for i, _, _ in made if 70 < i < 150] and max(i for i, _, _ in made) < 150
    assert together[-1][4] > 0
    made.clear()
    assert back_to_back_run(True, in_one_call=False) == together and not made
    assert back_to_back_run(False) == together and not made


def test_a_random_walk_populations_beacons_carry_each_robots_id_sequence_and_encoder_counts():
    """Robot i beacons at ticks i (mod the period): (id, sequence, left and right counts) of that robot."""
    from agents.api import PopulationInfo, PopulationObservation
    from agents.random_walk import BEACON

    agent = RandomWalkPopulation()
    ids = (4, 7, 9, 12)
    agent.reset(PopulationInfo(ids, EPUCK.spec, 0.1, {"beacon_period_s": 0.2}, np.random.default_rng(1)))
    sent = []
    for tick in range(6):
        steps = np.array([[100 * tick + i, -3 * i - tick] for i in range(len(ids))], np.int64)
        action = agent.step(PopulationObservation(0.1 * tick, tick, np.zeros((len(ids), 8)), np.zeros((len(ids), 3)),
                                                  steps))
        sent += [(tick, row, BEACON.unpack(frame.payload)) for row, frame in action.tx]
    expected = [(tick, row, ids[row], 100 * tick + row, -3 * row - tick)
                for tick in range(6) for row in range(len(ids)) if (tick - ids[row]) % 2 == 0]
    assert [(tick, row, robot, left, right) for tick, row, (robot, _, left, right) in sent] == expected
    for row in range(len(ids)):  # each robot's own sequence, 1, 2, 3
        assert [b[1] for _, r, b in sent if r == row] == [1, 2, 3]
