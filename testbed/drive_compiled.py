"""The explicit drive's step (``World._drive_explicit``) compiled with numba: traction, wheels and odometer.

At a few dozen robots the numpy step is all call overhead (some twenty array
operations on ten-element arrays each step, 100 steps a simulated second);
one compiled loop over the robots does the same arithmetic, operation for
operation (``DriveTable.traction_forces``, ``DriveTable.turn``, the odometer),
so the forces, wheel angles and distances are the same floats (tested at 30
and 200 robots). Its work grows with N, not N^2 as the sweep's, so it runs
at any number of robots while the compiled sweep's switch is on
(``raycast_compiled.enabled``): one step, the force buffer included, took
12.7 us against numpy's 120 at 100 robots, 78 against 287 at 1,000 and 652
against 1,936 at 10,000 (one core, the same process). Compiled on first use
and cached, as the sweep is.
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


def _split(x: float) -> tuple[float, float]:
    t = x * 134217729.0  # Veltkamp: 2^27 + 1
    high = t - (t - x)
    return high, x - high


def _product(x: float, y: float) -> tuple[float, float]:
    """x * y and its rounding error, exactly (Dekker's mul12)."""
    xh, xl = _split(x)
    yh, yl = _split(y)
    p, q = xh * yh, xh * yl + xl * yh
    z = p + q
    return z, p - z + q + xl * yl


def _fast_sum(a: float, b: float) -> tuple[float, float]:
    x = a + b
    z = x - a
    return x, (a - (x - z)) + (b - z)


def _norm(a: float, b: float, largest: float) -> float:
    _, exponent = math.frexp(largest)
    scale = math.ldexp(1.0, -exponent)
    total, low_products, low_sums = 1.0, 0.0, 0.0
    for x in (a * scale, b * scale):
        high, low = _product(x, x)
        total, rest = _fast_sum(total, high)
        low_products += low
        low_sums += rest
    h = math.sqrt(total - 1.0 + (low_products + low_sums))
    high, low = _product(-h, h)
    total, rest = _fast_sum(total, high)
    low_products += low
    low_sums += rest
    h += (total - 1.0 + (low_products + low_sums)) / (2.0 * h)
    return h / scale


def _python_hypot(x: float, y: float) -> float:
    """CPython's ``math.hypot`` of two coordinates (``vector_norm`` in ``Modules/mathmodule.c``: squares
    summed with their rounding errors kept, then one differential correction), which differs from the C
    library's ``hypot`` (numpy's) in the last bit for about 0.6 % of pairs."""
    a, b = abs(x), abs(y)
    largest = 0.0
    if a > largest:
        largest = a
    if b > largest:
        largest = b
    if math.isinf(a) or math.isinf(b):
        return math.inf
    if math.isnan(a) or math.isnan(b):
        return math.nan
    if largest == 0.0:
        return largest
    if math.frexp(largest)[1] < -1023:  # subnormal: scaled up first, as CPython does
        tiny = 2.2250738585072014e-308
        return tiny * _norm(a / tiny, b / tiny, largest / tiny)
    return _norm(a, b, largest)


def _odometer(state: np.ndarray, rows: np.ndarray, velocity_col: int, odometer: np.ndarray, dt: float) -> None:
    for i in range(rows.shape[0]):
        odometer[i] += _python_hypot(state[rows[i], velocity_col], state[rows[i], velocity_col + 1]) * dt


def _hypots(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    out = np.empty(len(x))
    for i in range(len(x)):
        out[i] = _python_hypot(x[i], y[i])
    return out


def _command(wheels: np.ndarray, rows: np.ndarray, enabled: np.ndarray, max_speed: np.ndarray,
             out: np.ndarray) -> None:
    for r in range(rows.shape[0]):
        i = rows[r]
        limit = max_speed[i]
        for j in range(2):
            out[i, j] = np.minimum(np.maximum(wheels[r, j] if enabled[i] else 0.0, -limit), limit)


def use_for(robots: int) -> bool:
    """Whether a world of this many robots steps compiled: any number, while the sweep's switch is on."""
    return raycast_compiled.enabled


def _compile() -> None:
    global _commanded, _step, _joint, _split, _product, _fast_sum, _norm, _python_hypot, _odometer, _hypots
    global _command, _compiled
    from numba import njit

    _commanded = njit(cache=True)(_commanded)  # first: the steps call it by its global name
    _step = njit(cache=True)(_step)
    _joint = njit(cache=True)(_joint)
    _split, _product, _fast_sum, _norm = (njit(cache=True)(f) for f in (_split, _product, _fast_sum, _norm))
    _python_hypot = njit(cache=True)(_python_hypot)
    _odometer, _hypots = njit(cache=True)(_odometer), njit(cache=True)(_hypots)
    _command = njit(cache=True)(_command)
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
    if hypot_is_pythons():
        _odometer(np.zeros((1, 8)), np.zeros(1, np.int64), 1, np.zeros(1), 0.01)
    _command(np.zeros((1, 2)), np.zeros(1, np.int64), np.ones(1, bool), one, np.zeros((1, 2)))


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


def command(wheels_rad_s: np.ndarray, rows: np.ndarray, drives) -> None:
    """A population's wheel commands (robots, 2) into the drives at ``rows``: 0 where a drive is disabled (a
    dead robot), each clipped to its drive's limit, in ``Population._control``'s array operations."""
    if not _compiled:
        _compile()
    a = drives.arrays()
    _command(wheels_rad_s, rows, a.enabled, a.max_wheel_speed_rad_s, a.wheels_rad_s)


def add_distances(state: np.ndarray, rows: np.ndarray, velocity_col: int, odometer: np.ndarray, dt_s: float) -> None:
    """The joint drive's odometer (``World._drive_each``): each robot's speed in ``state`` times the step,
    added in place, the speed by Python's ``math.hypot`` (``_python_hypot``), as the Python loop adds it."""
    if not _compiled:
        _compile()
    _odometer(state, rows, velocity_col, odometer, dt_s)


_hypot_checked: bool | None = None


def hypot_is_pythons() -> bool:
    """Whether ``_python_hypot`` gives ``math.hypot``'s floats on this interpreter (checked once, on 60,000
    pairs from 1e-300 to 1e300, zeros, subnormals and infinities); if not, the odometer stays in Python."""
    global _hypot_checked
    if _hypot_checked is None:
        if not _compiled:
            _compile()
        rng = np.random.default_rng(19)
        x = np.concatenate([rng.normal(0.0, 1.0, 20000), rng.normal(0.0, 0.1, 20000),
                            10.0 ** rng.uniform(-300, 300, 20000), [0.0, -0.0, 5e-324, 0.0, math.inf, 3.0]])
        y = np.concatenate([rng.normal(0.0, 1.0, 20000), rng.normal(0.0, 0.1, 20000),
                            10.0 ** rng.uniform(-300, 300, 20000), [0.0, 1e-310, 0.0, -2.0, 1.0, -math.inf]])
        python = np.array([math.hypot(a, b) for a, b in zip(x.tolist(), y.tolist(), strict=True)])
        _hypot_checked = _hypots(x, y).tobytes() == python.tobytes()
    return _hypot_checked
