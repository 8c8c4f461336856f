"""One robot's control-tick sensing in one compiled call: IR sweep, IR readings, floor sensors, encoders.

A robot with an agent of its own reads its sensors alone at each tick. Each
sensor already had a compiled loop (``segment_query_compiled``,
``proximity_compiled``, ``floor_compiled``), but each was a call of its own,
and the Python around four calls (arguments gathered, arrays made and turned
into lists) cost more than the loops: about 26 us of a 54 us lamp tick. This
module calls the same loops from one compiled function, so the readings are
their floats, and the encoders' few lines (``WheelEncoders.counts``) in the
same operations. The normal draws stay numpy's, taken from each sensor's own
stream as before.

Every robot's centre and heading come from the scene's one gather per
physics step (``RayScene.body_state``), which the sweep alone used too. A
robot's constants (IR geometry and lookup table, floor sensor offsets, the
platform's floor and encoder figures, the arena's floor, its row of wheel
angles) are packed once into one float array, its ``kit``
(``kit_of``; the ``K_*`` offsets below name its fields): a numba call costs
about 0.4 us and 0.05-0.1 us more per array argument (0.02 per float), measured
on this project's VM in 2026-12; the fewer arrays, the cheaper the tick.

numba keys a cached kernel on a hash of its own file's source, not on the
loops it calls: after editing one of those (the sweep, the IR table lookup,
the floor), ``make clean-kernels`` deletes the cached copies (touching this
file does nothing). ``test_a_robots_fused_sensing_gives_each_sensors_floats``
fails on a stale copy that computes other floats.
"""

from __future__ import annotations

import math

import numpy as np

from testbed import floor_compiled, proximity_compiled, segment_query_compiled
from testbed.arena import Arena

enabled = True
"""Whether ``Robot.observe`` uses the one call where the space and the arena allow; benchmarks turn it off."""

K_IR, K_TABLE, K_FLOOR = 0, 1, 2
"""Counts: IR sensors, lookup-table rows, floor sensors."""
K_RANGE, K_BLACK, K_SPAN, K_FLOOR_NOISE, K_STEPS_PER_RAD, K_ENCODER_NOISE = 3, 4, 5, 6, 7, 8
K_LINES, K_LINE_WIDTH, K_LENGTH, K_WIDTH = 9, 10, 11, 12
K_NOISY = 13
"""Noise on (1) or off (0): IR, floor, encoders, at K_NOISY + 0, 1, 2."""
K_WHEEL_ROW = 16
"""The robot's row of wheel angles."""
K_ARRAYS = 17
"""From here: IR (x, y, angle) per sensor, the table's (distance, reading, noise) rows, floor (x, y) offsets."""

NO_DRAWS = np.zeros(2)
_compiled = False


def _sense(own: int, centres: np.ndarray, headings: np.ndarray, heading: float, radii: np.ndarray,
           segments: np.ndarray, kit: np.ndarray, wheel_angle_rad: np.ndarray, encoder: np.ndarray,
           ir_at: int, ir_block: np.ndarray, floor_at: int, floor_block: np.ndarray, encoder_at: int,
           encoder_block: np.ndarray, out: np.ndarray) -> None:
    """Robot ``own``'s readings into ``out``: IR, then floor, then the two encoder counts. ``centres`` and
    ``headings``: every robot's, as the sweep takes them (``RayScene``); ``heading``: the robot's in
    [-pi, pi] (``Robot.pose``'s, which the floor takes); ``encoder``: the wheels' last true rotations and
    slips (steps), updated; each sensor's normal draws from ``*_at`` in its ``*_block``
    (``NormalDraws.reserve``)."""
    k, t, m = int(kit[K_IR]), int(kit[K_TABLE]), int(kit[K_FLOOR])
    ir_draws = ir_block[ir_at:ir_at + k]
    floor_draws = floor_block[floor_at:floor_at + m]
    encoder_draws = encoder_block[encoder_at:encoder_at + 2]
    ir = kit[K_ARRAYS:K_ARRAYS + 3 * k].reshape(k, 3)
    table = kit[K_ARRAYS + 3 * k:K_ARRAYS + 3 * k + 3 * t].reshape(t, 3)
    floor = kit[K_ARRAYS + 3 * k + 3 * t:K_ARRAYS + 3 * k + 3 * t + 2 * m].reshape(m, 2)
    range_m = kit[K_RANGE]
    if k:
        distances = segment_query_compiled._sweep(own, centres, headings, ir[:, :2], ir[:, 2], range_m, radii,
                                                  segments)
        out[:k] = proximity_compiled._readings(distances, range_m, table[:, 0], table[:, 1], table[:, 2],
                                               ir_draws, kit[K_NOISY] != 0.0)
    if m:
        out[k:k + m] = floor_compiled._readings(centres[own, 0], centres[own, 1], math.cos(heading),
                                                math.sin(heading), floor, kit[K_BLACK], kit[K_SPAN],
                                                kit[K_LINES] != 0.0, kit[K_LINE_WIDTH], kit[K_LENGTH],
                                                kit[K_WIDTH], floor_draws, kit[K_FLOOR_NOISE],
                                                kit[K_NOISY + 1] != 0.0)
    wheel = int(kit[K_WHEEL_ROW])
    steps = kit[K_STEPS_PER_RAD]
    for j in range(2):  # WheelEncoders.counts, wheel by wheel
        true = wheel_angle_rad[wheel, j] * steps
        if kit[K_NOISY + 2] != 0.0:
            moved = abs(true - encoder[j])
            encoder[2 + j] = encoder[2 + j] + math.sqrt(kit[K_ENCODER_NOISE] * moved) * encoder_draws[j]
        encoder[j] = true
        out[k + m + j] = math.floor(true + encoder[2 + j])


def kit_of(robot, arena) -> np.ndarray:
    """``robot``'s constants for ``_sense``, packed (the ``K_*`` offsets)."""
    proximity, floor, encoders = robot.proximity, robot.floor, robot.encoders
    p = robot.platform
    table = np.asarray(p.proximity_table, float).reshape(-1, 3)
    ir = np.column_stack([proximity.offsets_array, proximity.angles_array]).reshape(-1, 3)
    head = np.zeros(K_ARRAYS)
    head[K_IR], head[K_TABLE], head[K_FLOOR] = len(ir), len(table), len(floor.offsets)
    head[K_RANGE], head[K_BLACK], head[K_SPAN] = proximity.range_m, p.floor_black, p.floor_white - p.floor_black
    head[K_FLOOR_NOISE], head[K_STEPS_PER_RAD] = p.floor_relative_noise, encoders.steps_per_rad
    head[K_ENCODER_NOISE] = p.encoder_noise_steps2_per_step
    head[K_LINES], head[K_LINE_WIDTH] = bool(arena.lines), arena.line_width_m
    head[K_LENGTH], head[K_WIDTH] = arena.area_m
    head[K_NOISY:K_NOISY + 3] = proximity.noise, floor.noise, encoders.noise
    head[K_WHEEL_ROW] = robot.drive.index
    return np.concatenate([head, ir.ravel(), table.ravel(), floor.offsets_array.ravel()])


def readings(robot, scene) -> list[float] | None:
    """``robot``'s IR readings, floor readings and two encoder counts, in one list (as ``Robot.observe``'s
    three sensors give them, the counts as floats); None where the one call does not apply: ``scene``
    (the world's ``RayScene``) does not model the space, the arena has a floor of its own, or a kernel
    is switched off (``Robot.observe`` then asks each sensor)."""
    if not (enabled and segment_query_compiled.enabled and proximity_compiled.enabled and floor_compiled.enabled):
        return None
    shapes = scene.shapes()
    if shapes is None:
        return None
    proximity, floor, encoders = robot.proximity, robot.floor, robot.encoders
    noise = (proximity.noise, floor.noise, encoders.noise)
    kit = robot.sensing_kit
    if kit is None or kit[2] != noise:  # made at the first tick, and again if a sensor's noise was switched
        if not proximity.angles or type(robot.arena).reflectance_at is not Arena.reflectance_at:
            return None  # (a robot's sensors and arena do not change: checked until a kit is made)
        kit = robot.sensing_kit = (kit_of(robot, robot.arena),
                                   np.zeros(len(proximity.angles) + len(floor.offsets) + 2), noise)
    values, out, _ = kit
    _, centres, headings = scene.body_state()
    if not _compiled:
        _compile()
    k, m = len(proximity.angles), len(floor.offsets)
    ir, fl, en = proximity.draws, floor.draws, encoders.draws
    _sense(robot.id, centres, headings, math.remainder(headings[robot.id], math.tau), *shapes, values,
           robot.drive.table.arrays().wheel_angle_rad, encoders.state,
           *((ir.reserve(k), ir.block) if proximity.noise else (0, proximity._no_draws)),  # (reserved first:
           *((fl.reserve(m), fl.block) if floor.noise else (0, floor._no_draws)),  # it may draw a new block)
           *((en.reserve(2), en.block) if encoders.noise else (0, NO_DRAWS)), out)
    return out.tolist()


def _compile() -> None:
    global _sense, _compiled
    from numba import njit

    for kernel in (segment_query_compiled, proximity_compiled, floor_compiled):  # the loops _sense calls
        if not kernel._compiled:
            kernel._compile()
    _sense = njit(cache=True)(_sense)
    _compiled = True


def warm() -> None:
    """Compile, or load from the cache, now rather than at the first tick."""
    kit = np.zeros(K_ARRAYS + 3 + 6 + 2)
    kit[K_IR] = kit[K_FLOOR] = 1
    kit[K_TABLE] = 2
    kit[K_ARRAYS + 3:K_ARRAYS + 9] = (0.0, 3.0, 0.1, 0.07, 1.0, 0.1)  # the table: two rows
    segments = np.array([[0.0, -1.0, 0.0, 1.0, -1.0, 0.0, 0.01]])
    if not _compiled:
        _compile()
    _sense(0, np.zeros((2, 2)), np.zeros(2), 0.0, np.full(2, 0.1), segments, kit, np.zeros((2, 2)), np.zeros(4),
           0, np.zeros(1), 0, np.zeros(1), 0, np.zeros(2), np.zeros(4))
