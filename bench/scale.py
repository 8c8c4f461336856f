"""Scale: simulated seconds per wall second, robot-seconds per wall second and peak memory, N = 10 to 10,000.

The scale scenario (runs/scenarios/scale.py): random-walking e-pucks with IR,
floor sensors and odometry, beaconing at 1 Hz over the radio, on a table
grown with N at seed 002's density. Each configuration runs in a fresh
subprocess, so its peak resident memory is its own (``ru_maxrss``); setup
(placing and building N robots) is timed apart and not in the rates.

Per N, side by side:
- ``population``: every robot ticked by one numpy call (the vectorized path),
  radio off, then radio on; ``per_robot``: one agent call and pymunk's ray
  queries per robot (the reference path; run in Chipmunk's own arithmetic,
  compiled, up to 256 shapes: ``testbed.segment_query_compiled``), radio off.
- Time by layer: physics (drive, pymunk step, odometer), sensors (ray casts,
  floor, encoders, inbox collection), agents (the controller), and the rest
  (radio MAC, medium and network, plus the SimPy kernel) as total minus those.

Before/after ratios of each optimization, measured in this run:
- the explicit drive (no joints) against the joint drive, each with batch
  body state (pymunk.batch), and batch body state against the per-robot
  attribute loop it replaced: one physics step at N robots;
- batched ray casts against pymunk ``segment_query_first`` per ray: one IR
  sweep of every robot;
- the radio's array medium against the reference medium (one receiver at a
  time), and its range query over the world's position array against a
  position call per node: the same radio run, each optimization undone in
  turn;
- the explicit drive's step compiled (``testbed.drive_compiled``, any N)
  against its numpy version: one physics step;
- up to 128 robots, within one run, switched on and off in turn: body reads
  (and the explicit drive's read, step and force push) in one compiled call
  on arrays lent to pymunk's batch iterators (``testbed.chipmunk_compiled``),
  a tick's sensing in one compiled call
  (``testbed.population_sensing_compiled``), the random walk's decisions
  in one compiled loop (``RandomWalkPopulation.compiled``), a run of
  explicit drive steps with Chipmunk's own step in one compiled call
  (``World.steps_in_one_call``) and physics steps back to back where
  nothing is due between them (``World.back_to_back``; off, each step is an
  event, so neither runs);
- at every N, one IR sweep of every robot three ways on the same poses: the
  population's (compiled: every pair up to 128 robots, a cell grid beyond),
  numpy's k-d tree sweep (``testbed.raycast``), pymunk's queries per ray;
- up to 128 robots, the IR sweep and the explicit drive's step compiled
  with numba (``testbed.raycast_compiled``, ``testbed.drive_compiled``), and
  the IR readings, floor readings and encoder counts compiled
  (``proximity_compiled``, ``floor_compiled``, ``encoders_compiled``)
  against their numpy versions: the same whole run, radio off. numba's
  import and its cached kernels load during setup (about a second), which
  is timed apart.

With the radio on, every beacon reaches every robot on these tables (the
-110 dBm cutoff lies about 130 m away at 0 dBm), so radio work grows as N^2;
at N >= 1000 it runs for ``--radio-duration`` only.

The field (``--field N``, default 10,000): the same robots at the CC2420's
lowest power, -25 dBm (PA_LEVEL 3), spread at 0.0538 per m^2, the density at
which a beacon's expected receivers above the -110 dBm cutoff (path loss and
4 dB shadowing of the generic profile, integrated over the disc the cutoff
range bounds, 18.9 m) number 50: neighbourhoods bounded by the channel, so
the radio's work grows with N. Its runs report the receivers per beacon
they saw. Its rate in the last line is from the start, where the first
second draws every sender's link shadowing; one more run gives the steady
state (1 s after 1.2 s), two more undo the compiled MAC loop
(``radio/mac_compiled.py``: a SimPy process per MAC) in the steady state and
from the start, and three more, with the processes on both sides, undo the
cell grid, the compiled signal sums and segments (``radio/air_compiled.py``)
and the compiled range query in that steady state. Every radio run but those
runs its MACs in the compiled loop (``build``'s ``mac_loop``). One more gives the same floats on
and off, so one field run measures it, switched on and off in turn:
``one_call`` (a frame's links, received powers and start in one compiled
call, ``air_compiled.arrive``); and with the loop, ``queue_in_one_call`` (a
population's tick queued by ``send_many`` in one call) and
``hand_over_in_one_call`` (a run's copies to the population in one call),
``radio.mac_compiled``'s switches.

Usage: python bench/scale.py [--robots 10 100 1000 10000] [--duration S] [--radio-duration S]
                             [--field N] [--field-duration S] [--table N]
Final line: field_rtf (the field), table_rtf (the saturated table, radio on), field_peak_mem_mb, small_rtf
(the smallest N, population path, radio off). Run it with ``taskset -c 0`` for one core.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import resource
import subprocess
import sys
import time

sys.path[:] = [p for p in sys.path if os.path.abspath(p or ".") != os.path.dirname(os.path.abspath(__file__))]

from agents import random_walk  # noqa: E402
from agents.random_walk import RandomWalkPopulation  # noqa: E402
from radio import air_compiled, links_compiled, mac_compiled, medium, range_query_compiled  # noqa: E402
from radio.config import RadioConfig  # noqa: E402
from radio.network import RadioNetwork  # noqa: E402
from runs.scenarios.scale import SCALE, ScaleParams  # noqa: E402
from testbed import (  # noqa: E402
    chipmunk_compiled,
    drive_compiled,
    encoders_compiled,
    floor_compiled,
    population_sensing_compiled,
    proximity_compiled,
    raycast,
    raycast_compiled,
)
from testbed.placement import random_poses  # noqa: E402
from testbed.platforms import EPUCK  # noqa: E402
from testbed.world import World  # noqa: E402

FIELD_DENSITY_PER_M2 = 0.0538
"""Robots per m^2 on the field: 50 expected receivers above the cutoff per beacon at -25 dBm."""
FIELD_TX_POWER_DBM = -25.0
"""The CC2420's lowest PA_LEVEL (3) setting."""


def build(n: int, interface: str, radio: bool, seed: int = 1, drive: str = "explicit", table: bool = True,
          medium_kind: str = "array", field: bool = False, grid: bool = True, air_near: bool = True,
          mac_loop: str = "compiled"):
    config = RadioConfig(tx_power_dbm=FIELD_TX_POWER_DBM) if field else RadioConfig()
    density = {"density_per_m2": FIELD_DENSITY_PER_M2} if field else {}
    p = ScaleParams(robots=n, interface=interface, radio=config if radio else None, drive=drive, **density)
    world = World(SCALE.arena(p), seed, drive_model=drive)
    network = None
    if radio:
        network = RadioNetwork(world.env, p.radio, world.streams.get, medium=medium_kind, mac_loop=mac_loop)
        world.attach_radio(network, p.radio.antenna_height_m)
        if not table:  # undo: every position by its own callable
            network.medium.use_position_table(None)
        if not grid:  # undo: scan every node for each transmission's receivers
            network.medium.grid_min_nodes = None
        if not air_near:  # undo: every signal sum visits every transmission on the air
            medium.AIR_NEAR_MIN = 10**12
    poses = random_poses(n, (0.0, 0.0, *world.arena.area_m), EPUCK.radius_m, world.streams.get("placement"))
    robots = [world.add_robot(EPUCK, pose) for pose in poses]
    params = {"beacon_period_s": 1.0 if radio else math.inf}
    population = None
    if interface == "population":
        population = world.add_population("epuck", robots, RandomWalkPopulation(), params)
    else:
        from agents.random_walk import RandomWalkAgent
        for robot in robots:
            world.add_agent(robot, RandomWalkAgent(), params, phase_s=0.0)
    return world, population, network


UNDO = ("array_medium", "range_table", "explicit_drive", "cell_grid", "air_near", "compiled", "compiled_range",
        "compiled_air", "compiled_sensing", "compiled_links", "compiled_mac")
"""Optimizations a configuration can undo, to measure each against what it replaced."""


def one(n: int, interface: str, radio: bool, duration_s: float, undo: tuple[str, ...] = (),
        field: bool = False, warm_s: float = 0.0) -> dict:
    """One configuration, in this process: rates, layers, peak memory (``warm_s``: simulated first, untimed,
    so that the rates are the steady state's: on the field the first second draws every sender's links)."""
    start = time.perf_counter()
    raycast_compiled.enabled = "compiled" not in undo
    sensing = (proximity_compiled, floor_compiled, encoders_compiled)  # a population's readings: any N
    for kernel in sensing:
        kernel.enabled = "compiled_sensing" not in undo
        if kernel.enabled:
            kernel.warm()
    range_query_compiled.enabled = "compiled_range" not in undo
    air_compiled.enabled = "compiled_air" not in undo
    links_compiled.enabled = "compiled_links" not in undo
    for kernel in (range_query_compiled, air_compiled, links_compiled):
        if radio and kernel.enabled:
            kernel.warm()
    if radio and "compiled_mac" not in undo:
        mac_compiled.warm()
    if raycast_compiled.use_for(n):  # load numba and the kernels here, not in the timed run
        raycast_compiled.warm()
        if all(kernel.enabled for kernel in sensing):
            population_sensing_compiled.warm()
    random_walk.warm()
    if drive_compiled.use_for(n):
        drive_compiled.warm()
        chipmunk_compiled.warm()
    world, population, network = build(n, interface, radio, drive="joint" if "explicit_drive" in undo else "explicit",
                                       table="range_table" not in undo,
                                       medium_kind="reference" if "array_medium" in undo else "array",
                                       field=field, grid="cell_grid" not in undo, air_near="air_near" not in undo,
                                       mac_loop="processes" if "compiled_mac" in undo else "compiled")
    setup = time.perf_counter() - start
    if warm_s:
        world.run(warm_s)
    before = {"physics": world.physics_wall_s, "sensors+agents": world.control_wall_s,
              **(population.timing_s if population is not None else {})}
    start = time.perf_counter()
    world.run(warm_s + duration_s)
    wall = time.perf_counter() - start
    layers = {"physics": world.physics_wall_s}
    if population is not None:
        layers.update(population.timing_s)
    else:
        layers["sensors+agents"] = world.control_wall_s  # per-robot ticks: sensing and agent together
    layers = {k: v - before[k] for k, v in layers.items()}
    layers["radio+kernel"] = wall - sum(layers.values())
    return {"n": n, "interface": interface, "radio": radio, "duration_s": duration_s, "setup_s": setup,
            "wall_s": wall, "rtf": duration_s / wall, "robot_s_per_s": n * duration_s / wall,
            "layers_s_per_sim_s": {k: v / duration_s for k, v in layers.items()},
            "frames_sent": sum(c.sent for c in network.counters.values()) if network else 0,
            "receivers_per_frame": (sum(n for (kind, _), n in network.fates.items() if kind == "data")
                                    / max(1, sum(c.sent for c in network.counters.values()))) if network else 0,
            "peak_mem_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024}


def subprocess_one(n: int, interface: str, radio: bool, duration_s: float, undo: tuple[str, ...] = (),
                   field: bool = False, warm_s: float = 0.0) -> dict:
    cmd = [sys.executable, os.path.abspath(__file__), "--one", str(n), interface, str(int(radio)), str(duration_s),
           ",".join(undo), str(int(field)), str(warm_s)]
    out = subprocess.run(cmd, capture_output=True, text=True, check=True).stdout
    return json.loads(out.strip().splitlines()[-1])


def alternating(world: World, t_s: float, switches: tuple[tuple[str, object], ...], slots: int = 12,
                slot_s: float = 0.1) -> list[tuple[str, float, float]]:
    """The wall time of ``world``'s run from ``t_s`` with each switch (a module's flag) on and off, in turn
    within one run, in slots of ``slot_s`` simulated: these optimizations give the same floats, so one run
    serves both sides, and slots seconds apart see the same machine (its speed drifts by tens of percent from
    minute to minute here)."""
    out = []
    for name, module in switches:
        wall = {True: 0.0, False: 0.0}
        for k in range(slots):
            for on in (True, False) if k % 2 else (False, True):
                setattr(module, name, on)
                start = time.perf_counter()
                t_s += slot_s
                world.run(t_s)
                wall[on] += time.perf_counter() - start
        setattr(module, name, True)
        out.append((name, wall[True], wall[False]))
    return out


def warmed(n: int, radio: bool, field: bool, t_s: float, mac_loop: str = "compiled") -> tuple[World, object]:
    """A population world run for ``t_s`` (the field's first 1.2 s draw its links), every kernel loaded, and
    its population."""
    from runs.kernels import warm_all

    warm_all()
    world, population, _ = build(n, "population", radio, field=field, mac_loop=mac_loop)
    world.run(t_s)
    return world, population


def physics_step_ms(n: int, steps: int = 50) -> tuple[float, float, float, float]:
    """Wall ms per physics step (drive, pymunk step, odometer): the explicit drive, the joint drive with the
    batch table, the joint drive with attribute access per robot, and the explicit drive in numpy (its
    compiled step undone: ``testbed.drive_compiled``, at any N).

    For the joint drive the world picks the faster of the middle two by N (``testbed.world.BATCH_MIN_ROBOTS``);
    both give the same bits."""
    out, was = [], raycast_compiled.enabled
    for drive, step, compiled in (("explicit", "_drive_explicit", True), ("joint", "_drive_batched", True),
                                  ("joint", "_drive_each", True), ("explicit", "_drive_explicit", False)):
        raycast_compiled.enabled = compiled  # the compiled drive step's switch
        if compiled:
            drive_compiled.warm()
        world, _, _ = build(n, "population", False, drive=drive)
        for i, r in enumerate(world.robots):
            r.drive.command(3.0 - i % 3, 3.0)
        dt, run = world.physics_dt_s, getattr(world, step)
        for _ in range(3):  # the first steps build Chipmunk's collision tree
            run(dt)
        start = time.perf_counter()
        for _ in range(steps):
            run(dt)
        out.append((time.perf_counter() - start) / steps * 1000)
    raycast_compiled.enabled = was
    return tuple(out)


def ray_cast_ratio(n: int, sweeps: int = 5) -> tuple[float, float, float]:
    """Wall ms for one IR sweep of every robot: the population's (compiled), the numpy sweep on the same poses
    (``testbed.raycast``: its k-d tree), and pymunk queries per ray."""
    world, population, _ = build(n, "population", False)
    population.proximity_distances_m()  # the compiled sweep loads on its first call
    start = time.perf_counter()
    for _ in range(sweeps):
        population.proximity_distances_m()
    batched = (time.perf_counter() - start) / sweeps * 1000
    args = (population._all_poses(), population.radii_m, population.offsets_m, population.angles_rad,
            population.platform.proximity_table[-1][0], population.walls)
    start = time.perf_counter()
    for _ in range(sweeps):
        raycast.ray_distances_m(*args)
    numpy_sweep = (time.perf_counter() - start) / sweeps * 1000
    start = time.perf_counter()
    for _ in range(sweeps):
        for r in world.robots:
            r.proximity.distances_m(world.space, r.body, r.query_filter)
    reference = (time.perf_counter() - start) / sweeps * 1000
    return batched, numpy_sweep, reference


def main() -> None:
    if len(sys.argv) > 1 and sys.argv[1] == "--one":
        n, interface, radio, duration, undo, field, *warm = sys.argv[2:9]
        print(json.dumps(one(int(n), interface, radio == "1", float(duration), tuple(filter(None, undo.split(","))),
                             field == "1", float(warm[0]) if warm else 0.0)))
        return
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--robots", type=int, nargs="+", default=[10, 100, 1000, 10000])
    parser.add_argument("--duration", type=float, default=None, help="simulated s, radio off (default 2000/N, 1-200)")
    parser.add_argument("--radio-duration", type=float, default=None,
                        help="simulated s, radio on (default 200000/N^2 s, 0.1-20)")
    parser.add_argument("--per-robot-max", type=int, default=1000, help="largest N for the per-robot reference run")
    parser.add_argument("--field", type=int, default=10000, help="robots on the field")
    parser.add_argument("--field-duration", type=float, default=2.0, help="simulated s on the field")
    parser.add_argument("--table", type=int, default=1000, help="robots on the saturated table (radio on)")
    args = parser.parse_args()
    rows = []
    print(f"{'N':>6} {'config':>18} {'rtf':>9} {'robot-s/s':>10} {'setup s':>8} {'peak MB':>8}  "
          "wall s per simulated s: physics / sensors / agents / radio+kernel")
    for n in args.robots:
        duration = args.duration or min(200.0, max(1.0, 2000.0 / n))  # 10 robots: 0.3 s of wall time
        radio_duration = args.radio_duration or min(20.0, max(0.1, 200000.0 / n ** 2))
        configs = [("population", False, duration), ("population", True, radio_duration)]
        if n <= args.per_robot_max:
            configs.append(("per_robot", False, duration))
        for interface, radio, d in configs:
            r = subprocess_one(n, interface, radio, d)
            rows.append(r)
            layers = r["layers_s_per_sim_s"]
            if "sensors+agents" in layers:
                split = (f"{layers['physics']:.3f} / {layers['sensors+agents']:.3f} (sensors+agents) / "
                         f"{layers['radio+kernel']:.3f}")
            else:
                split = " / ".join(f"{layers[k]:.3f}" for k in ("physics", "sensors", "agents", "radio+kernel"))
            name = f"{interface}{' +radio' if radio else ''}"
            print(f"{n:>6} {name:>18} {r['rtf']:>9.2f} {r['robot_s_per_s']:>10.0f} {r['setup_s']:>8.2f} "
                  f"{r['peak_mem_mb']:>8.0f}  {split}   ({d:g} s simulated)", flush=True)
    print("before/after, same run:")
    for n in args.robots:
        explicit, batched, reference, numpy_step = physics_step_ms(n, steps=max(5, min(100, 20000 // n)))
        print(f"  N={n:>5} physics step: explicit drive {explicit:.3f} ms, joint drive batched {batched:.3f} ms, "
              f"joint per-robot {reference:.3f} ms; joint/explicit {min(batched, reference) / explicit:.2f}, "
              f"per-robot/batched {reference / batched:.2f}; explicit in numpy {numpy_step:.3f} ms, "
              f"numpy/compiled {numpy_step / explicit:.2f}")
        batched, numpy_sweep, reference = ray_cast_ratio(n, sweeps=max(2, min(20, 20000 // n)))
        print(f"  N={n:>5} IR sweep: batched {batched:.3f} ms, pymunk per ray {reference:.3f} ms, "
              f"ratio {reference / batched:.2f}; numpy's k-d tree sweep {numpy_sweep:.3f} ms, "
              f"numpy/compiled {numpy_sweep / batched:.2f}")
        per = [r for r in rows if r["n"] == n and not r["radio"]]
        if len(per) == 2:
            print(f"  N={n:>5} whole run, population / per-robot rtf ratio {per[0]['rtf'] / per[1]['rtf']:.2f}")
        if raycast_compiled.use_for(n) and n <= raycast_compiled.MAX_ROBOTS:
            off = subprocess_one(n, "population", False, per[0]["duration_s"], ("compiled",))
            print(f"  N={n:>5} whole run, radio off: compiled sweep and drive (numba) rtf {per[0]['rtf']:.2f}, "
                  f"numpy {off['rtf']:.2f}, ratio {per[0]['rtf'] / off['rtf']:.2f}")
            off = subprocess_one(n, "population", False, per[0]["duration_s"], ("compiled_sensing",))
            print(f"  N={n:>5} whole run, radio off: compiled readings, floor and encoders rtf {per[0]['rtf']:.2f}, "
                  f"numpy {off['rtf']:.2f}, ratio {per[0]['rtf'] / off['rtf']:.2f}")
            slot_s = min(2.0, max(0.1, 20.0 / n))
            world, population = warmed(n, False, False, 1.0)
            switches = (("enabled", chipmunk_compiled), ("enabled", population_sensing_compiled),
                        ("compiled", population.agent), ("steps_in_one_call", world), ("back_to_back", world))
            for (name, owner), (_, on, off) in zip(switches, alternating(world, 1.0, switches, 20, slot_s),
                                                   strict=True):
                print(f"  N={n:>5} one run, radio off, {getattr(owner, '__name__', type(owner).__name__)}.{name} on "
                      f"and off in turn (20 slots of {slot_s:g} s each): {on:.3f} s on, {off:.3f} s off, "
                      f"ratio {off / on:.2f}")
    n_radio = min(args.robots, key=lambda n: abs(n - 1000))
    d_radio = 1.0 if n_radio >= 1000 else 5.0
    on = subprocess_one(n_radio, "population", True, d_radio, ("compiled_mac",))  # (the medium's own rows)
    for undo in ("array_medium", "range_table"):
        off = subprocess_one(n_radio, "population", True, d_radio, (undo, "compiled_mac"))
        print(f"  N={n_radio:>5} radio run ({d_radio:g} s): rtf {on['rtf']:.3f}, without {undo} {off['rtf']:.3f}, "
              f"ratio {on['rtf'] / off['rtf']:.2f}")
    big_n = max(args.robots)
    joint = subprocess_one(big_n, "population", False, min(2.0, args.duration or 2.0), ("explicit_drive",))
    explicit = next(r for r in rows if r["n"] == big_n and r["interface"] == "population" and not r["radio"])
    print(f"  N={big_n:>5} whole run, radio off: explicit drive rtf {explicit['rtf']:.3f}, joint drive "
          f"{joint['rtf']:.3f}, ratio {explicit['rtf'] / joint['rtf']:.2f}")
    big = [r for r in rows if r["n"] == max(args.robots)]
    no_radio = next(r for r in big if r["interface"] == "population" and not r["radio"])
    with_radio = next(r for r in big if r["radio"])
    print(f"largest table: robots={no_radio['n']} rtf={no_radio['rtf']:.3f} rtf_radio={with_radio['rtf']:.4f} "
          f"robot_s_per_s={no_radio['robot_s_per_s']:.0f} peak_mem_mb={max(r['peak_mem_mb'] for r in big):.0f} "
          f"physics_s_per_s={no_radio['layers_s_per_sim_s']['physics']:.3f} "
          f"sensors_s_per_s={no_radio['layers_s_per_sim_s']['sensors']:.3f}")
    field = subprocess_one(args.field, "population", True, args.field_duration, field=True)
    layers = " / ".join(f"{field['layers_s_per_sim_s'][k]:.3f}" for k in ("physics", "sensors", "agents",
                                                                            "radio+kernel"))
    print(f"field: {args.field} robots, {FIELD_DENSITY_PER_M2} per m^2, {FIELD_TX_POWER_DBM:g} dBm: rtf "
          f"{field['rtf']:.3f}, {field['receivers_per_frame']:.1f} receivers above the cutoff per beacon, peak "
          f"{field['peak_mem_mb']:.0f} MB, setup {field['setup_s']:.1f} s; wall s per simulated s: {layers}")
    # The steady state, once every sender has drawn its links: the undo runs compare it, because the first
    # second's link draws differ between the grid (links kept within range plus a margin) and the scan.
    steady = subprocess_one(args.field, "population", True, 1.0, field=True, warm_s=1.2)
    print(f"  field, steady state (1 s after 1.2 s, once every sender has drawn its links): rtf {steady['rtf']:.3f}")
    processes = subprocess_one(args.field, "population", True, 1.0, ("compiled_mac",), field=True, warm_s=1.2)
    print(f"  field, steady state: rtf {steady['rtf']:.3f}, without compiled_mac (a SimPy process per MAC) "
          f"{processes['rtf']:.3f}, ratio {steady['rtf'] / processes['rtf']:.2f}")
    first = subprocess_one(args.field, "population", True, args.field_duration, ("compiled_mac",), field=True)
    print(f"  field, from the start: rtf {field['rtf']:.3f}, without compiled_mac {first['rtf']:.3f}, "
          f"ratio {field['rtf'] / first['rtf']:.2f}")
    # The medium's own optimizations, each against the processes' steady state (the compiled loop needs them)
    for undo in ("cell_grid", "compiled_air", "compiled_range"):
        off = subprocess_one(args.field, "population", True, 1.0, (undo, "compiled_mac"), field=True, warm_s=1.2)
        print(f"  field, steady state, processes: rtf {processes['rtf']:.3f}, without {undo} {off['rtf']:.3f}, "
              f"ratio {processes['rtf'] / off['rtf']:.2f}")
    slots = 12
    for name, on, off in alternating(warmed(args.field, True, True, 1.2, "processes")[0], 1.2,
                                     (("one_call", air_compiled),), slots):
        print(f"  field, processes, one run, {name} on and off in turn ({slots} slots of 0.1 s each): {on:.2f} s "
              f"on, {off:.2f} s off, ratio {off / on:.2f}")
    for name, on, off in alternating(warmed(args.field, True, True, 1.2)[0], 1.2,
                                     (("queue_in_one_call", mac_compiled), ("hand_over_in_one_call", mac_compiled)),
                                     slots):
        print(f"  field, compiled loop, one run, {name} on and off in turn ({slots} slots of 0.1 s each): "
              f"{on:.2f} s on, {off:.2f} s off, ratio {off / on:.2f}")
    table = subprocess_one(args.table, "population", True, 2.0)
    print(f"saturated table: {args.table} robots, radio on, 2 s: rtf {table['rtf']:.3f}, "
          f"{table['receivers_per_frame']:.0f} receivers per beacon")
    off = subprocess_one(args.table, "population", True, 2.0, ("compiled_mac",))
    print(f"  saturated table: rtf {table['rtf']:.3f}, without compiled_mac (a SimPy process per MAC) "
          f"{off['rtf']:.3f}, ratio {table['rtf'] / off['rtf']:.2f}")
    off = subprocess_one(args.table, "population", True, 2.0, ("compiled_links",))
    print(f"  saturated table: rtf {table['rtf']:.3f}, without compiled_links (each sender's first draw of its "
          f"links in numpy) {off['rtf']:.3f}, ratio {table['rtf'] / off['rtf']:.2f}")
    small = next((r for r in rows if r["n"] == min(args.robots) and r["interface"] == "population"
                  and not r["radio"]), None)
    small_rtf = small["rtf"] if small is not None else float("nan")
    print(f"field_rtf={field['rtf']:.3f} table_rtf={table['rtf']:.3f} field_peak_mem_mb={field['peak_mem_mb']:.0f} "
          f"small_rtf={small_rtf:.1f}")

if __name__ == "__main__":
    main()
