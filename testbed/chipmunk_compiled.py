"""Body reads, and the explicit drive's physics step up to pymunk's own, each in one compiled call.

``BodyTable.read`` reads every body through pymunk's batch iterator, and
``World._drive_explicit`` then runs the drive's compiled step on what it
read (``drive_compiled.explicit_step``) and pushes the forces through the
set iterator (``BodyTable.push``): three calls into compiled code with
Python between them, and the IR sweeps gather every robot's centre and
heading from the read. Run between other work, that Python cost more than
the calls' work. Here ``read`` is one numba call: it calls Chipmunk's
``cpSpaceEachBody`` with pymunk's get iterator on the arrays the table lends
(``bodies._Lent``), compares the ids it read with the table's, copies the
state and gathers the robots' centres and headings. ``step`` adds the drive's
step (``drive_compiled._step``) and ``cpSpaceEachBody`` with the set
iterator. The same C functions on the same arrays, the same arithmetic: the
same floats (tested). Where the ids differ (a body added or removed) they
stop and the table's own path runs. ``steps`` makes a run of such steps,
each followed by Chipmunk's ``cpSpaceStep`` (called by its address, where
the world found that pymunk's ``Space.step`` would do nothing more), one
call: between a population's ticks nothing else happens, and the Python
around each step cost more than the step. ``joint_steps`` does the same for
the joint drive robot by robot (``World._drive_each``, the lamp's): the
control velocities from the headings, each control body set where they
changed by Chipmunk's own ``cpBodySetVelocity`` and
``cpBodySetAngularVelocity`` (pymunk's properties call just these), the
step, the read and the odometer; a lamp physics event 33 us -> 26.

Chipmunk's ``cpSpaceEachBody`` and pymunk's iterators are C functions of
pymunk's own extension; the kernel takes their addresses as integers and
calls them through ``_call``, a numba intrinsic of a few lines (an address
cast to a function pointer, then a call), so that it can be cached like the
other kernels (a kernel that holds a ctypes function cannot: it would be
compiled again in every process, 0.9 s here).

numba keys a cached kernel on a hash of its own file's source, not on the
kernels it calls: after editing ``drive_compiled._step``, ``make
clean-kernels`` deletes the cached copies (touching this file does nothing;
``test_the_explicit_drives_read_drive_and_push_in_one_call_give_the_three_calls_floats``
fails on a stale copy that computes other floats).
"""

from __future__ import annotations

import platform
from typing import Any

import numpy as np
from pymunk._chipmunk import ffi, lib

from testbed import drive_compiled


def _addresses() -> tuple[int, int, int, int, int, int] | None:
    """The addresses of Chipmunk's body iteration, of pymunk's batch get and set iterators, of Chipmunk's
    step and of its body velocity setters, where pymunk's batch structs are laid out as this module reads them
    (a count first, as an int32; 8-byte floats and ids): checked, not assumed, since they are pymunk's own (its
    7.x); else None."""
    try:
        laid_out = (ffi.offsetof("pmFloatArray", "num") == 0 and ffi.offsetof("pmIntArray", "num") == 0
                    and ffi.sizeof("int") == 4 and ffi.sizeof("cpFloat") == 8 and ffi.sizeof("uintptr_t") == 8
                    and ffi.sizeof("cpVect") == 16)
        names = ("cpSpaceEachBody", "pmSpaceBodyGetIteratorFuncBatched", "pmSpaceBodySetIteratorFuncBatched",
                 "cpSpaceStep", "cpBodySetVelocity", "cpBodySetAngularVelocity")
        addresses = tuple(int(ffi.cast("uintptr_t", ffi.addressof(lib, name))) for name in names)
    except (AttributeError, TypeError, ffi.error):
        return None
    return addresses if laid_out else None


_found = _addresses()
EACH_BODY, GET, SET, SPACE_STEP, SET_VELOCITY, SET_ANGULAR_VELOCITY = _found or (0, 0, 0, 0, 0, 0)
available = _found is not None
"""Whether pymunk's batch structs are as this module reads them."""
VECTORS_BY_VALUE = platform.system() != "Windows" and platform.machine().lower() in ("x86_64", "amd64", "aarch64",
                                                                                     "arm64")
"""Whether a ``cpVect`` argument (two doubles, by value) is passed as two doubles, as ``_call_vect`` passes it:
so on x86-64 (System V: two SSE registers) and on 64-bit ARM (a homogeneous aggregate: two FP registers), not
on Windows (by reference). Only there do the joint drive's steps set control bodies from compiled code."""
enabled = available
"""Whether body reads and the explicit drive's step take their one call where it applies (and the table lends
arrays for it); benchmarks turn it off."""

_compiled = False


def _call_intrinsics() -> tuple[Any, Any]:
    """``_call(function, a, b, c)``: call the C function at address ``function`` (``void f(void *, void *,
    void *)``) with three addresses; ``_call_step(function, a, x)``: one of ``void f(void *, double)``;
    ``_call_vect(function, a, x, y)``: one of ``void f(void *, cpVect)`` (see ``VECTORS_BY_VALUE``). Made at the
    first compile, so that importing this module loads no numba."""
    from llvmlite import ir
    from numba import types
    from numba.extending import intrinsic

    def calling(arguments: tuple[Any, ...]) -> Any:
        def codegen(context: Any, builder: Any, sig: Any, args: Any) -> Any:
            kinds = [context.get_value_type(kind) for kind in arguments]
            pointer = builder.inttoptr(args[0], ir.FunctionType(ir.VoidType(), kinds).as_pointer())
            builder.call(pointer, args[1:])
            return context.get_dummy_value()

        return codegen

    @intrinsic
    def call(typingctx: Any, function: Any, a: Any, b: Any, c: Any) -> tuple[Any, Any]:
        return types.void(types.uintp, types.uintp, types.uintp, types.uintp), calling((types.uintp,) * 3)

    @intrinsic
    def call_step(typingctx: Any, function: Any, a: Any, x: Any) -> tuple[Any, Any]:
        return types.void(types.uintp, types.uintp, types.float64), calling((types.uintp, types.float64))

    @intrinsic
    def call_vect(typingctx: Any, function: Any, a: Any, x: Any, y: Any) -> tuple[Any, Any]:
        return (types.void(types.uintp, types.uintp, types.float64, types.float64),
                calling((types.uintp, types.float64, types.float64)))

    return call, call_step, call_vect


_call: Any = None
_call_step: Any = None
_call_vect: Any = None


def _read(each_body: int, get: int, space: int, get_data: int, get_floats: np.ndarray, get_ints: np.ndarray,
          floats: np.ndarray, ints: np.ndarray, ids: np.ndarray, state: np.ndarray, rows: np.ndarray,
          cols: np.ndarray, centres: np.ndarray, headings: np.ndarray) -> bool:
    """Read every body into ``state`` (their ids into ``ints``); if the ids are ``ids``, gather the robots'
    centres and headings (robot i's body at ``state`` row ``rows[i]``) and True. ``get_floats``, ``get_ints``:
    the count fields of the lent arrays' structs (0: from the start), as int32 views."""
    get_floats[0] = 0
    get_ints[0] = 0
    _call(each_body, space, get, get_data)
    count, stride = get_ints[0], state.shape[1]
    if count != ids.shape[0] or count != state.shape[0]:
        return False
    for i in range(count):
        if ints[i] != ids[i]:
            return False
    for r in range(count):
        for c in range(stride):
            state[r, c] = floats[r * stride + c]
    for i in range(rows.shape[0]):
        centres[i, 0] = state[rows[i], cols[5]]
        centres[i, 1] = state[rows[i], cols[5] + 1]
        headings[i] = state[rows[i], cols[0]]
    return True


def _explicit(each_body: int, get: int, set_: int, space: int, get_data: int, get_floats: np.ndarray,
              get_ints: np.ndarray, set_data: int, set_floats: np.ndarray, floats: np.ndarray, ints: np.ndarray,
              ids: np.ndarray, state: np.ndarray, rows: np.ndarray, cols: np.ndarray, centres: np.ndarray,
              headings: np.ndarray, wheels: np.ndarray, enabled: np.ndarray, wheel_radius: np.ndarray,
              axle: np.ndarray, traction_m_s2: np.ndarray, traction_rad_s2: np.ndarray, mass: np.ndarray,
              moment: np.ndarray, dt: float, push: np.ndarray, wheel_angle: np.ndarray, odometer: np.ndarray) -> bool:
    """``_read``; if it read the bodies it knows, the drive's step into ``push`` (zeros) and its force push
    (``set_floats``: the push struct's count field), and True."""
    if not _read(each_body, get, space, get_data, get_floats, get_ints, floats, ints, ids, state, rows, cols,
                 centres, headings):
        return False
    drive_compiled._step(state, rows, cols[0], cols[1], cols[2], wheels, enabled, wheel_radius, axle,
                         traction_m_s2, traction_rad_s2, mass, moment, dt, push, cols[3], cols[4], wheel_angle,
                         odometer)
    set_floats[0] = 0
    _call(each_body, space, set_, set_data)
    return True


def _explicit_steps(each_body: int, get: int, set_: int, space_step: int, count: int, space: int, get_data: int,
                    get_floats: np.ndarray, get_ints: np.ndarray, set_data: int, set_floats: np.ndarray,
                    floats: np.ndarray, ints: np.ndarray, ids: np.ndarray, state: np.ndarray, rows: np.ndarray,
                    cols: np.ndarray, centres: np.ndarray, headings: np.ndarray, wheels: np.ndarray,
                    enabled: np.ndarray, wheel_radius: np.ndarray, axle: np.ndarray, traction_m_s2: np.ndarray,
                    traction_rad_s2: np.ndarray, mass: np.ndarray, moment: np.ndarray, dt: float, push: np.ndarray,
                    wheel_angle: np.ndarray, odometer: np.ndarray) -> int:
    """Up to ``count`` times ``_explicit`` and Chipmunk's step at address ``space_step`` (0: no step, pymunk's
    ``Space.step`` follows); the steps made (fewer where a read found bodies it does not know). ``push``'s rows
    of bodies that are not robots stay zero, as ``_step`` never writes them."""
    for i in range(count):
        if not _explicit(each_body, get, set_, space, get_data, get_floats, get_ints, set_data, set_floats, floats,
                         ints, ids, state, rows, cols, centres, headings, wheels, enabled, wheel_radius, axle,
                         traction_m_s2, traction_rad_s2, mass, moment, dt, push, wheel_angle, odometer):
            return i
        if space_step:
            _call_step(space_step, space, dt)
    return count


def _joint_steps(each_body: int, get: int, space_step: int, set_velocity: int, set_angular_velocity: int,
                 count: int, space: int, get_data: int, get_floats: np.ndarray, get_ints: np.ndarray,
                 floats: np.ndarray, ints: np.ndarray, ids: np.ndarray, before: np.ndarray, state: np.ndarray,
                 rows: np.ndarray, cols: np.ndarray, centres: np.ndarray, headings: np.ndarray, wheels: np.ndarray,
                 enabled: np.ndarray, wheel_radius: np.ndarray, axle: np.ndarray, written: np.ndarray,
                 changed: np.ndarray, controls: np.ndarray, wheel_angle: np.ndarray, odometer: np.ndarray,
                 dt: float) -> int:
    """Up to ``count`` steps of the joint drive (``World._drive_each``'s): from the headings in ``before`` (the
    state after the last step), each robot's control velocities and wheel turns (``drive_compiled._joint``),
    the control body (at address ``controls[i]``) of each that changed set by Chipmunk's setters, as pymunk's
    properties set it, robot by robot; Chipmunk's step; a read into ``state``; the odometer
    (``drive_compiled._odometer``). The steps whose read found the bodies it knows."""
    now = before
    for k in range(count):
        for j in range(drive_compiled._joint(now, rows, cols[0], wheels, enabled, wheel_radius, axle, written,
                                             changed, wheel_angle, dt)):
            i = changed[j]
            _call_vect(set_velocity, controls[i], written[i, 0], written[i, 1])
            _call_step(set_angular_velocity, controls[i], written[i, 2])
        _call_step(space_step, space, dt)
        if not _read(each_body, get, space, get_data, get_floats, get_ints, floats, ints, ids, state, rows, cols,
                     centres, headings):
            return k
        drive_compiled._odometer(state, rows, cols[1], odometer, dt)
        now = state
    return count


def _compile() -> None:
    global _call, _call_step, _call_vect, _read, _explicit, _explicit_steps, _joint_steps, _compiled
    from numba import njit

    _call, _call_step, _call_vect = _call_intrinsics()
    if not drive_compiled._compiled:
        drive_compiled._compile()
    _read = njit(cache=True)(_read)  # first: _explicit calls it by its global name
    _explicit = njit(cache=True)(_explicit)
    _explicit_steps = njit(cache=True)(_explicit_steps)
    _joint_steps = njit(cache=True)(_joint_steps)
    _compiled = True


def _warm_call() -> None:
    """A read, a read, drive and push, a run of them, and a joint drive step, of a space with one body."""
    import pymunk

    from testbed.bodies import BodyTable
    from testbed.drive import DriveArrays
    from testbed.segment_query_compiled import CountingSpace

    space = CountingSpace()
    body = pymunk.Body(1.0, 1.0)
    space.add(body, pymunk.Circle(body, 0.1))
    table = BodyTable(space)
    table.add(body, None)
    table.read()
    one = np.ones(1)
    arrays = DriveArrays(np.zeros((1, 2)), np.ones(1, bool), one, one, np.zeros((1, 2)), one, one, one, one, one)
    step(table, arrays, 0.01, np.zeros(1), 0)
    read(table)
    steps(table, arrays, 0.01, np.zeros(1), 1, 2)
    control = pymunk.Body(body_type=pymunk.Body.KINEMATIC)  # (a control body outside the space)
    joint_steps(table, arrays, np.array([int(ffi.cast("uintptr_t", control._body))], np.uintp), np.full((1, 3), np.nan),
                np.zeros(1, np.int64), 0.01, np.zeros(1), 3, 1)


def warm() -> None:
    """Compile the kernel, or load it from the cache, now rather than at the first physics step."""
    if not _compiled:
        _compile()
    _warm_call()


def _lent_and_room(bodies: Any) -> tuple[Any, np.ndarray, np.ndarray, np.ndarray] | None:
    """``bodies``' lent arrays (None where they do not fit the space as it is) and room for a read's state, the
    robots' centres and headings; the kernels compiled."""
    lent = bodies.lent()
    if lent is None:
        return None
    if not _compiled:
        _compile()
    return lent, np.empty(bodies.state.shape), np.empty((len(bodies.rows), 2)), np.empty(len(bodies.rows))


def read(bodies: Any) -> bool:
    """A read of every body in one call (``BodyTable.read``'s), with the robots' centres and headings
    gathered; False where it does not apply (no lent arrays, or the bodies changed): nothing was kept."""
    room = _lent_and_room(bodies)
    if room is None:
        return False
    lent, state, centres, headings = room
    if not _read(EACH_BODY, GET, bodies.space_address, lent.address, lent.float_count, lent.int_count, lent.floats,
                 lent.ints, bodies.id_array, state, bodies.rows, bodies.kernel_cols, centres, headings):
        return False
    bodies.keep(state, centres, headings)
    return True


def step(bodies: Any, arrays: Any, dt_s: float, odometer: np.ndarray, step_index: int) -> bool:
    """The explicit drive's step up to pymunk's own, in one call (``World._drive_explicit``'s read, drive step
    and push); ``arrays``: the drives' (``DriveTable.arrays``). False where it does not apply (no lent arrays,
    or the bodies changed): nothing was done, and the table's own path runs. ``step_index``: the physics steps
    made so far (the read is the state after them)."""
    return _made(bodies, arrays, dt_s, odometer, step_index, 1, 0)


def steps(bodies: Any, arrays: Any, dt_s: float, odometer: np.ndarray, step_index: int, count: int) -> bool:
    """``count`` explicit drive steps, each ``step``'s and Chipmunk's own step, in one call; False where it does
    not apply, as for ``step`` (nothing was done). Chipmunk's step is called directly, not through pymunk's
    ``Space.step``: the caller checked that the space's wrapper would do nothing more (``World``'s
    ``_space_steps_directly``). Collision callbacks run inside it as they do under ``Space.step``; they must not
    add or remove bodies (the world's only count), so only the first read can find bodies it does not know."""
    return count > 0 and _made(bodies, arrays, dt_s, odometer, step_index, count, SPACE_STEP)


def joint_steps(bodies: Any, arrays: Any, controls: np.ndarray, written: np.ndarray, changed: np.ndarray,
                dt_s: float, odometer: np.ndarray, step_index: int, count: int) -> bool:
    """``count`` steps of the joint drive in one call (``_joint_steps``; ``controls``: the robots' control bodies'
    addresses; ``written``: the control velocities last set, and ``changed``: room for the rows that change,
    ``World._drive_each``'s); False where it does not
    apply (no lent arrays, or the bodies changed): nothing was done. Chipmunk's step is called directly, as in
    ``steps`` (the caller checked the same)."""
    if not (VECTORS_BY_VALUE and SET_VELOCITY and SET_ANGULAR_VELOCITY) or count < 1:
        return False
    before = bodies.current(step_index)  # (as ``_drive_each`` reads it: a first read makes the lent arrays)
    room = _lent_and_room(bodies)
    if room is None:
        return False
    lent, state, centres, headings = room
    a = arrays
    made = _joint_steps(EACH_BODY, GET, SPACE_STEP, SET_VELOCITY, SET_ANGULAR_VELOCITY, count, bodies.space_address,
                        lent.address, lent.float_count, lent.int_count, lent.floats, lent.ints, bodies.id_array,
                        before, state, bodies.rows, bodies.kernel_cols, centres, headings, a.wheels_rad_s, a.enabled,
                        a.wheel_radius_m, a.axle_m, written, changed, controls, a.wheel_angle_rad, odometer, dt_s)
    if made < count:
        raise RuntimeError(f"the bodies changed in the joint drive's step {made + 1} of {count} made in one call")
    bodies.keep(state, centres, headings, step_index + count)
    return True


def _made(bodies: Any, arrays: Any, dt_s: float, odometer: np.ndarray, step_index: int, count: int,
          space_step: int) -> bool:
    """``count`` steps of ``_explicit_steps``, each with Chipmunk's step at address ``space_step`` (0: none),
    and the last read kept; False (nothing done) where the lent arrays do not fit or the ids differ."""
    room = _lent_and_room(bodies)
    if room is None:
        return False
    lent, state, centres, headings = room
    push = bodies.push_buffer()
    pushed = bodies.lent_push()
    a = arrays
    made = _explicit_steps(EACH_BODY, GET, SET, space_step, count, bodies.space_address, lent.address,
                           lent.float_count, lent.int_count, pushed.address, pushed.float_count, lent.floats,
                           lent.ints, bodies.id_array, state, bodies.rows, bodies.kernel_cols, centres, headings,
                           a.wheels_rad_s, a.enabled, a.wheel_radius_m, a.axle_m, a.traction_m_s2,
                           a.traction_rad_s2, a.mass_kg, a.moment_kg_m2, dt_s, push, a.wheel_angle_rad, odometer)
    if made == 0:
        bodies.moved()  # it read bodies in another order: the table's own read looks their rows up again
        return False
    if made < count:
        raise RuntimeError(f"the bodies changed after {made} of {count} steps made in one call")
    bodies.keep(state, centres, headings, step_index + made - 1)
    return True
