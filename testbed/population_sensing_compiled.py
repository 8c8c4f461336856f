"""A population's control-tick sensing in one compiled call: IR sweep, IR readings, floor sensors, encoders.

A population reads every robot's sensors at each tick. Each sensor had a
compiled loop of its own (``raycast_compiled``, ``proximity_compiled``,
``floor_compiled``, ``encoders_compiled``), but at ten robots the Python
around the four calls (arguments gathered, arrays sliced and made) cost
about 120 us of a 150 us observation. This module calls the same loops from
one compiled function, so the readings are their floats: the sweep of the
population's own robots (``raycast_compiled._sweep_robot``, against every
robot's disc and the walls), the IR table lookup, the floor and the
encoders, robot by robot. What numpy computed before stays numpy's: the
normal draws, from each sensor's own stream in the same shapes, and the
cosine and sine of the headings the floor sensors take.

The population's constants (ray ends, IR offsets, the lookup table, floor
offsets, the platform's floor and encoder figures, the arena's floor) are
packed once into one float array, its ``kit`` (``kit_of``; the ``K_*``
offsets name its fields): numba's call cost grows with each argument.

numba keys a cached kernel on a hash of its own file's source, not on the
loops it calls: after editing one of those, ``make clean-kernels`` deletes
the cached copies (touching this file does nothing). A stale copy keeps the
old loops: ``test_a_populations_compiled_sensing_gives_the_arrays_floats``
fails on one that computes other floats; one that computes the same floats
more slowly (the sweep before it skipped far robots) passes.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from testbed import encoders_compiled, floor_compiled, proximity_compiled, raycast_compiled
from testbed.arena import Arena

enabled = True
"""Whether ``Population.observe`` uses the one call where it applies; benchmarks turn it off."""

K_IR, K_TABLE, K_FLOOR, K_WALLS = 0, 1, 2, 3
"""Counts: IR sensors, lookup-table rows, floor sensors, wall segments."""
K_RANGE, K_WALL_RADIUS, K_BLACK, K_SPAN, K_FLOOR_NOISE, K_STEPS_PER_RAD, K_ENCODER_NOISE = 4, 5, 6, 7, 8, 9, 10
K_LINES, K_LINE_WIDTH, K_LENGTH, K_WIDTH = 11, 12, 13, 14
K_NOISY = 15
"""Noise on (1) or off (0): IR, floor, encoders, at K_NOISY + 0, 1, 2."""
K_ARRAYS = 18
"""From here: the IR sensors' angles, then their offsets (x, y) in the robot's frame, the table's
distance, reading and noise columns, the floor (x, y) offsets, the walls' starts and ends (x, y)."""

_compiled = False


def _sense_many(kit: np.ndarray, rows: np.ndarray, poses: np.ndarray, radii: np.ndarray, cos_h: np.ndarray,
                sin_h: np.ndarray, wheel_angle_rad: np.ndarray, wheel_rows: np.ndarray, last_true: np.ndarray,
                slip: np.ndarray, ir_draws: np.ndarray, floor_draws: np.ndarray, encoder_draws: np.ndarray,
                ir: np.ndarray, floor: np.ndarray, steps: np.ndarray) -> None:
    """Readings into ``ir``, ``floor`` and ``steps`` for robot rows ``rows`` of ``poses`` (every robot's x, y,
    heading, as the sweep takes them); ``cos_h``, ``sin_h``: the population's headings' (numpy's, as the floor
    took them); ``last_true`` and ``slip``: the encoders' state, updated."""
    k, t, m, w = int(kit[K_IR]), int(kit[K_TABLE]), int(kit[K_FLOOR]), int(kit[K_WALLS])
    at = K_ARRAYS
    angles = kit[at:at + k]
    offsets = kit[at + k:at + 3 * k].reshape(k, 2)
    at += 3 * k
    distance, reading, noise = kit[at:at + t], kit[at + t:at + 2 * t], kit[at + 2 * t:at + 3 * t]
    at += 3 * t
    floor_offsets = kit[at:at + 2 * m].reshape(m, 2)
    at += 2 * m
    starts, stops = kit[at:at + 2 * w].reshape(w, 2), kit[at + 2 * w:at + 4 * w].reshape(w, 2)
    range_m = kit[K_RANGE]
    ca, sa = raycast_compiled._ray_ends(np.ascontiguousarray(angles), range_m)
    distances = np.empty(k)
    true = np.empty((rows.shape[0], 2))
    for r in range(rows.shape[0]):
        i = rows[r]
        if k:
            raycast_compiled._sweep_robot(i, poses, radii, offsets, ca, sa, range_m, starts, stops,
                                          kit[K_WALL_RADIUS], distances)
            ir[r] = proximity_compiled._readings(distances, range_m, distance, reading, noise, ir_draws[r],
                                                 kit[K_NOISY] != 0.0)
        if m:
            floor[r] = floor_compiled._readings(poses[i, 0], poses[i, 1], cos_h[r], sin_h[r], floor_offsets,
                                                kit[K_BLACK], kit[K_SPAN], kit[K_LINES] != 0.0, kit[K_LINE_WIDTH],
                                                kit[K_LENGTH], kit[K_WIDTH], floor_draws[r], kit[K_FLOOR_NOISE],
                                                kit[K_NOISY + 1] != 0.0)
        for j in range(2):
            true[r, j] = wheel_angle_rad[wheel_rows[r], j] * kit[K_STEPS_PER_RAD]
    encoders_compiled._counts(true, last_true, slip, kit[K_ENCODER_NOISE], encoder_draws, kit[K_NOISY + 2] != 0.0,
                              steps)


def kit_of(population: Any) -> np.ndarray:
    """``population``'s constants for ``_sense_many``, packed (the ``K_*`` offsets)."""
    p, world = population.platform, population.world
    arena = world.arena
    range_m = p.proximity_table[-1][0]
    angles = population.angles_rad
    table = np.column_stack(population._table_columns).reshape(-1, 3)
    starts, stops, wall_radius = population.walls
    head = np.zeros(K_ARRAYS)
    head[K_IR], head[K_TABLE], head[K_FLOOR], head[K_WALLS] = len(angles), len(table), \
        len(population.floor_offsets_m), len(starts)
    head[K_RANGE], head[K_WALL_RADIUS] = range_m, wall_radius
    head[K_BLACK], head[K_SPAN], head[K_FLOOR_NOISE] = p.floor_black, p.floor_white - p.floor_black, \
        p.floor_relative_noise
    head[K_STEPS_PER_RAD], head[K_ENCODER_NOISE] = population.steps_per_rad, p.encoder_noise_steps2_per_step
    head[K_LINES], head[K_LINE_WIDTH] = bool(arena.lines), arena.line_width_m
    head[K_LENGTH], head[K_WIDTH] = arena.area_m
    head[K_NOISY:K_NOISY + 3] = (world.sensor_noise,) * 3
    return np.concatenate([head, angles, population.offsets_m.ravel(), table.T.ravel(),
                           population.floor_offsets_m.ravel(), np.asarray(starts, float).ravel(),
                           np.asarray(stops, float).ravel()])


def applies(population: Any) -> bool:
    """Whether the one call gives ``population``'s readings: every kernel on, a sweep small enough to run
    compiled by all pairs (``raycast_compiled.MAX_ROBOTS``), no shapes but robots and walls for the rays, and the
    arena's own floor."""
    world = population.world
    arena = world.arena
    return (enabled and raycast_compiled.use_for(len(world.robots))
            and len(world.robots) <= raycast_compiled.MAX_ROBOTS and proximity_compiled.enabled
            and floor_compiled.enabled and encoders_compiled.enabled and not (arena.obstacles or arena.movables)
            and type(arena).floor_reflectance is Arena.floor_reflectance)


def readings(population: Any, poses: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``population``'s IR readings, floor readings and encoder counts (as ``Population.observe``'s three
    sensors give them) with every robot at ``poses`` (its own at ``population.poses``); the caller checked
    ``applies``."""
    if not _compiled:
        _compile()
    kit = population.sensing_kit
    if kit is None or kit[1] != population.world.sensor_noise:
        kit = population.sensing_kit = (kit_of(population), population.world.sensor_noise)
    n, k, m = len(population.ids), len(population.angles_rad), len(population.floor_offsets_m)
    noise, rng = population.world.sensor_noise, population.rng
    ir_draws = rng["proximity"].standard_normal((n, k)) if noise else np.zeros((n, k))
    floor_draws = rng["floor"].standard_normal((n, m)) if noise and m else np.zeros((n, m))
    encoder_draws = rng["odometry"].standard_normal((n, 2)) if noise else np.zeros((n, 2))
    headings = population.poses[:, 2]  # a column, as the floor sensors' numpy took it
    ir, floor, steps = np.empty((n, k)), np.empty((n, m)), np.empty((n, 2), np.int64)
    _sense_many(kit[0], population.ids, poses, population.radii_m, np.cos(headings), np.sin(headings),
                population.world.drives.wheel_angle_rad, population.drive_rows, population.last_true,
                population.slip, ir_draws, floor_draws, encoder_draws, ir, floor, steps)
    return ir, floor, steps


def _compile() -> None:
    global _sense_many, _compiled
    from numba import njit

    for kernel in (raycast_compiled, proximity_compiled, floor_compiled, encoders_compiled):  # the loops it calls
        if not kernel._compiled:
            kernel._compile()
    _sense_many = njit(cache=True)(_sense_many)
    _compiled = True


def warm() -> None:
    """Compile, or load from the cache, now rather than at the first tick."""
    kit = np.zeros(K_ARRAYS + 3 + 6 + 2 + 4)
    kit[K_IR] = kit[K_FLOOR] = kit[K_WALLS] = 1
    kit[K_TABLE] = 2
    kit[K_RANGE] = 0.07
    kit[K_ARRAYS + 3:K_ARRAYS + 9] = (0.0, 0.07, 3.0, 1.0, 0.1, 0.1)  # the table: two rows, by column
    kit[-4:] = (0.5, -1.0, 0.5, 1.0)  # a wall from (0.5, -1) to (0.5, 1)
    if not _compiled:
        _compile()
    _sense_many(kit, np.zeros(2, np.int64), np.zeros((2, 3)), np.full(2, 0.1), np.ones(2), np.zeros(2),
                np.zeros((2, 2)), np.arange(2), np.zeros((2, 2)), np.zeros((2, 2)), np.zeros((2, 1)),
                np.zeros((2, 1)), np.zeros((2, 2)), np.empty((2, 1)), np.empty((2, 1)), np.empty((2, 2), np.int64))
