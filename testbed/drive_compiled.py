"""The explicit drive's step (``World._drive_explicit``) compiled with numba: traction, wheels and odometer.

At a few dozen robots the numpy step is all call overhead (some twenty array
operations on ten-element arrays each step, 100 steps a simulated second);
one compiled loop over the robots does the same arithmetic, operation for
operation (``DriveTable.traction_forces``, ``DriveTable.turn``, the odometer),
so the forces, wheel angles and distances are the same floats (tested). It
serves the worlds the compiled sweep serves (``raycast_compiled.use_for``:
its switch and its robot limit; the step alone was not timed at other
limits). Compiled on first use and cached, as the sweep is.
"""

from __future__ import annotations

import math

import numpy as np

from testbed import raycast_compiled

_compiled = False


def _commanded(i: int, angle: float, wheels: np.ndarray, enabled: np.ndarray, wheel_radius: np.ndarray,
               axle: np.ndarray) -> tuple[float, float, float, float, float]:
    """Robot ``i``'s wheel speeds (0 when disabled) and the body velocity (vx, vy, angular) they command at
    heading ``angle``: ``DriveTable.control_velocities`` for one robot, shared by both compiled steps."""
    left, right = (wheels[i, 0], wheels[i, 1]) if enabled[i] else (0.0, 0.0)
    speed = wheel_radius[i] * (left + right) / 2
    return (left, right, speed * math.cos(angle), speed * math.sin(angle),
            wheel_radius[i] * (right - left) / axle[i])


def _step(state: np.ndarray, rows: np.ndarray, angle_col: int, velocity_col: int, angular_col: int,
          wheels: np.ndarray, enabled: np.ndarray, wheel_radius: np.ndarray, axle: np.ndarray,
          traction_m_s2: np.ndarray, traction_rad_s2: np.ndarray, mass: np.ndarray, moment: np.ndarray,
          dt: float, push: np.ndarray, force_col: int, torque_col: int, wheel_angle: np.ndarray,
          odometer: np.ndarray) -> None:
    for i in range(rows.shape[0]):
        row = rows[i]
        angle = state[row, angle_col]
        vx, vy, w = state[row, velocity_col], state[row, velocity_col + 1], state[row, angular_col]
        left, right, cvx, cvy, angular = _commanded(i, angle, wheels, enabled, wheel_radius, axle)
        dvx, dvy = cvx - vx, cvy - vy
        dv = math.hypot(dvx, dvy)
        cap = traction_m_s2[i] * dt
        scale = (cap / max(dv, 1e-300) if dv > cap else 1.0) * mass[i] / dt
        w_cap = traction_rad_s2[i] * dt
        push[row, force_col] = dvx * scale
        push[row, force_col + 1] = dvy * scale
        push[row, torque_col] = min(max(angular - w, -w_cap), w_cap) * moment[i] / dt
        wheel_angle[i, 0] += left * dt
        wheel_angle[i, 1] += right * dt
        odometer[i] += math.hypot(vx, vy) * dt


def _joint(state: np.ndarray, rows: np.ndarray, angle_col: int, wheels: np.ndarray, enabled: np.ndarray,
           wheel_radius: np.ndarray, axle: np.ndarray, written: np.ndarray, changed: np.ndarray,
           wheel_angle: np.ndarray, dt: float) -> int:
    k = 0
    for i in range(rows.shape[0]):
        angle = state[rows[i], angle_col]
        left, right, vx, vy, w = _commanded(i, angle, wheels, enabled, wheel_radius, axle)
        if vx != written[i, 0] or vy != written[i, 1] or w != written[i, 2]:
            written[i, 0], written[i, 1], written[i, 2] = vx, vy, w
            changed[k] = i
            k += 1
        wheel_angle[i, 0] += left * dt
        wheel_angle[i, 1] += right * dt
    return k


use_for = raycast_compiled.use_for
"""Whether a world of this many robots steps compiled."""


def _compile() -> None:
    global _commanded, _step, _joint, _compiled
    from numba import njit

    _commanded = njit(cache=True)(_commanded)  # first: the steps call it by its global name
    _step = njit(cache=True)(_step)
    _joint = njit(cache=True)(_joint)
    _compiled = True


def warm() -> None:
    """Compile the step, or load it from the cache, now rather than at the first step."""
    if not _compiled:
        _compile()
    one = np.ones(1)
    _step(np.zeros((1, 8)), np.zeros(1, np.int64), 0, 1, 3, np.zeros((1, 2)), np.ones(1, bool), one, one, one,
          one, one, one, 0.01, np.zeros((1, 3)), 0, 2, np.zeros((1, 2)), np.zeros(1))
    _joint(np.zeros((1, 8)), np.zeros(1, np.int64), 0, np.zeros((1, 2)), np.ones(1, bool), one, one,
           np.full((1, 3), np.nan), np.zeros(1, np.int64), np.zeros((1, 2)), 0.01)


def explicit_step(state: np.ndarray, rows: np.ndarray, cols: tuple[int, int, int], drives, dt_s: float,
                  push: np.ndarray, push_cols: tuple[int, int], odometer: np.ndarray) -> None:
    """Fill ``push`` (bodies, push stride; zeros but for the robots' rows) with every robot's drive force and
    torque for the coming step, turn the wheels and add the step's distance to ``odometer``, in place."""
    if not _compiled:
        _compile()
    a = drives.arrays()
    _step(state, rows, *cols, a.wheels_rad_s, a.enabled, a.wheel_radius_m, a.axle_m, a.traction_m_s2,
          a.traction_rad_s2, a.mass_kg, a.moment_kg_m2, dt_s, push, *push_cols, a.wheel_angle_rad, odometer)


def joint_step(state: np.ndarray, rows: np.ndarray, angle_col: int, drives, written: np.ndarray,
               changed: np.ndarray, dt_s: float) -> int:
    """The joint drive's control velocities for the coming step, from the headings in ``state``: each
    robot's (vx, vy, angular) into its row of ``written`` where it differs from what is there, that
    robot's index into ``changed``; the wheels turned through the step. Returns how many changed (the
    caller sets those control bodies: Python's ``_drive_each`` loop, in the same arithmetic)."""
    if not _compiled:
        _compile()
    a = drives.arrays()
    return _joint(state, rows, angle_col, a.wheels_rad_s, a.enabled, a.wheel_radius_m, a.axle_m, written, changed,
                  a.wheel_angle_rad, dt_s)
