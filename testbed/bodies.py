"""Every robot's body state in one call (``pymunk.batch``), instead of attribute access per robot.

Per robot and physics step, the drive needs its body's heading and sets its
control body's velocity, and the odometer reads the body's speed. At 10,000
robots, a Python attribute access each costs more than the pymunk step. The
table reads the angle and velocity of every body in the space into numpy
arrays, and writes the control bodies' velocities back in one call. The rows
follow pymunk's iteration order, which changes when bodies are added, so the
row of each body is looked up again whenever the body ids change.

Where the space counts its adds and removes (``CountingSpace.changes``), a
read is one compiled call (``chipmunk_compiled.read``) that calls pymunk's
batch iterator itself on arrays the table lends it, in C structs made once
(``_Lent``), instead of ``pymunk.batch``'s Python (a struct made and a
function looked up per call, the floats copied out of its own array): the
same C function on the same fields, so the same floats (tested). pymunk's
arrays grow by ``realloc`` when a read nears their end, which on an array
lent from numpy would be a crash: so the lent arrays hold ``SLACK`` more
values than the bodies need, and are sized by a read through
``pymunk.batch`` after every add or remove, the only way the number of
bodies changes.
"""

from __future__ import annotations

import numpy as np
import pymunk
import pymunk.batch as batch
from pymunk._chipmunk import ffi

from testbed import chipmunk_compiled

F = batch.BodyFields
FLAGS = F.BODY_ID | F.ANGLE | F.POSITION | F.VELOCITY | F.ANGULAR_VELOCITY
WRITE = F.VELOCITY | F.ANGULAR_VELOCITY
PUSH = F.FORCE | F.TORQUE
SLACK = 8
"""Values a lent array holds beyond what a read writes: pymunk reallocates its array when a push finds fewer
than three free."""


class _Lent:
    """Arrays of ours lent to pymunk's batch iterators, in C structs made once."""

    def __init__(self, fields: batch.BodyFields, floats: np.ndarray, ints: np.ndarray) -> None:
        self.floats, self.ints = floats, ints  # kept alive while pymunk holds their addresses
        self.float_array = ffi.new("pmFloatArray *")
        self.float_array.max = floats.size
        self.float_array.arr = ffi.cast("cpFloat *", ffi.from_buffer(floats))
        self.int_array = ffi.new("pmIntArray *")
        self.int_array.max = ints.size
        self.int_array.arr = ffi.cast("uintptr_t *", ffi.from_buffer(ints))
        self.data = ffi.new("pmBatchedData *")
        self.data.fields = fields.value
        self.data.floatArray, self.data.intArray = self.float_array, self.int_array
        self.address = int(ffi.cast("uintptr_t", self.data))
        """The data struct's address, and the structs' count fields as int32 views (``chipmunk_compiled``)."""
        self.float_count = np.frombuffer(ffi.buffer(self.float_array), np.int32)[:1]
        self.int_count = np.frombuffer(ffi.buffer(self.int_array), np.int32)[:1]


class BodyTable:
    def __init__(self, space: pymunk.Space) -> None:
        self.space = space
        layout = batch.get_body_layout(FLAGS)
        self.stride = layout.float_stride
        self.col = {f: layout[f][0] for f in (F.ANGLE, F.POSITION, F.VELOCITY, F.ANGULAR_VELOCITY)}
        self.motion_cols = (self.col[F.ANGLE], self.col[F.VELOCITY], self.col[F.ANGULAR_VELOCITY])
        """The state's columns of angle, velocity (x; y follows) and angular velocity (looked up once: a
        flag enum hashes slowly, and the compiled drive step asks every step)."""
        write = batch.get_body_layout(WRITE)
        self.write_col = {f: write[f][0] for f in (F.VELOCITY, F.ANGULAR_VELOCITY)}
        self.write_stride = write.float_stride
        push = batch.get_body_layout(PUSH)
        self.push_col, self.push_stride = (push[F.FORCE][0], push[F.TORQUE][0]), push.float_stride
        self.bodies: list[pymunk.Body] = []
        self.controls: list[pymunk.Body] = []
        self._ids = b""
        self._read_at: int | None = None
        self._buffer = batch.Buffer()
        self.rows = np.zeros(0, int)
        self.control_rows = np.zeros(0, int)
        self._pose_index = (np.zeros((0, 1), int), np.zeros(3, int))
        self.state = np.zeros((0, self.stride))
        self._push: tuple[np.ndarray, batch.Buffer] | None = None
        self._lent: tuple[int, _Lent] | None = None
        """The space's change count and the arrays lent for reads, sized by the read after it last changed."""
        self._lent_push: _Lent | None = None
        self.id_array = np.zeros(0, np.uintp)
        """The ids of the last read, in its order."""
        self.kernel_cols = np.array([self.col[F.ANGLE], self.col[F.VELOCITY], self.col[F.ANGULAR_VELOCITY],
                                     *self.push_col, self.col[F.POSITION]], np.int64)
        """The state's angle, velocity and angular velocity columns, the push's force and torque, the state's
        position (``chipmunk_compiled``)."""
        self._gathered: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None
        """(the state they come from, every robot's centre, its heading)."""
        self.space_address = int(ffi.cast("uintptr_t", space._space))

    def add(self, body: pymunk.Body, control: pymunk.Body | None) -> None:
        """``control``: the robot's kinematic control body (joint drive), or None (explicit drive)."""
        self.bodies.append(body)
        if control is not None:
            self.controls.append(control)
        self._ids = b""  # look the rows up again
        self._read_at = None

    def read(self) -> np.ndarray:
        """(bodies in the space, stride) floats; robot i's row is ``rows[i]``."""
        if chipmunk_compiled.read(self):  # in one compiled call, where the lent arrays fit and the ids are known
            return self.state
        self._buffer.clear()
        batch.get_space_bodies(self.space, FLAGS, self._buffer)
        ids = bytes(self._buffer.int_buf())
        state = np.frombuffer(self._buffer.float_buf(), float).reshape(-1, self.stride).copy()
        changes = getattr(self.space, "changes", None)
        lend = chipmunk_compiled.available and chipmunk_compiled.enabled and changes is not None
        if lend:  # arrays this size, until the space changes
            count = len(state)
            self._lent = (changes, _Lent(FLAGS, np.zeros(count * self.stride + SLACK),
                                         np.zeros(count + SLACK, np.uintp)))
        if ids != self._ids:  # compared as bytes: numpy's array_equal cost as much as the read
            row_of = {int(i): r for r, i in enumerate(np.frombuffer(ids, np.uintp))}
            self.rows = np.array([row_of[b.id] for b in self.bodies], int)
            self.control_rows = np.array([row_of[b.id] for b in self.controls], int)
            self._pose_index = (self.rows[:, None], np.array([self.col[F.POSITION], self.col[F.POSITION] + 1,
                                                              self.col[F.ANGLE]]))
            self._ids = ids
            self.id_array = np.frombuffer(ids, np.uintp).copy()
        self.state = state
        return self.state

    def lent(self) -> _Lent | None:
        """The arrays lent for reads, if they fit the space as it is and its ids are known; else None."""
        if chipmunk_compiled.enabled and self._lent is not None and \
                self._lent[0] == getattr(self.space, "changes", None) and len(self.id_array) == len(self.state):
            return self._lent[1]
        return None

    def keep(self, state: np.ndarray, centres: np.ndarray, headings: np.ndarray, step: int | None = None) -> None:
        """A read made elsewhere (``chipmunk_compiled``), of the bodies in the last read's order, with the robots'
        centres and headings gathered; ``step``: the physics step it is the state after, if the caller knows."""
        self.state = state
        self._gathered = (state, centres, headings)
        if step is not None:
            self._read_at = step

    def centres_headings(self) -> tuple[np.ndarray, np.ndarray]:
        """Every robot's centre (robots, 2) and heading (unwrapped), from the last read."""
        if self._gathered is None or self._gathered[0] is not self.state:
            self._gathered = (self.state, np.ascontiguousarray(self.positions()), self.angles())
        return self._gathered[1], self._gathered[2]

    def lent_push(self) -> _Lent:
        """The push array's lent struct (``push_buffer`` makes it)."""
        return self._lent_push

    def current(self, step: int) -> np.ndarray:
        """The state after physics step ``step``: read once per step, shared by the drive, the odometer
        and the IR sweeps (each used to read on its own)."""
        if self._read_at != step:
            self.read()
            self._read_at = step
        return self.state

    def moved(self) -> None:
        """A body moved outside a physics step (a robot carried by hand): read again when next asked."""
        self._read_at = None

    def angles(self) -> np.ndarray:
        return self.state[self.rows, self.col[F.ANGLE]]

    def positions(self) -> np.ndarray:
        c = self.col[F.POSITION]
        return self.state[self.rows, c:c + 2]

    def poses(self) -> np.ndarray:
        """(robots, 3): x, y and angle (unwrapped), in one gather (a population's sweep asks at every tick)."""
        return self.state[self._pose_index]

    def velocities(self) -> np.ndarray:
        c = self.col[F.VELOCITY]
        return self.state[self.rows, c:c + 2]

    def angular_velocities(self) -> np.ndarray:
        return self.state[self.rows, self.col[F.ANGULAR_VELOCITY]]

    def write_controls(self, vx: np.ndarray, vy: np.ndarray, angular: np.ndarray) -> None:
        """Set the control bodies' velocities; every other body keeps the velocity just read."""
        self.moved()  # the state read before no longer holds the control bodies' velocities
        self._write(self.control_rows, vx, vy, angular)

    def push_bodies(self, fx: np.ndarray, fy: np.ndarray, torque: np.ndarray) -> None:
        """Apply force and torque to the robot bodies for the coming step (explicit drive); none to the others.

        Chipmunk clears every body's force after a step, so nothing set before is lost."""
        out = self.push_buffer()
        f, t = self.push_col
        out[self.rows, f], out[self.rows, f + 1], out[self.rows, t] = fx, fy, torque
        self.push()

    def push_buffer(self) -> np.ndarray:
        """Zeros, one row per body in the space: ``push`` applies its force and torque columns.

        The same array every step while the space holds as many bodies, lent to pymunk once (without a
        copy: ``Buffer.set_float_buf`` keeps it, and ``chipmunk_compiled.step`` pushes it through its own
        struct), so a step allocates nothing here."""
        shape = (len(self.state), self.push_stride)
        if self._push is None or self._push[0].shape != shape:
            out = np.zeros(shape)
            buffer = batch.Buffer()
            buffer.set_float_buf(out)
            self._push = (out, buffer)
            if chipmunk_compiled.available:
                self._lent_push = _Lent(PUSH, out.reshape(-1), np.zeros(1, np.uintp))
        else:
            self._push[0].fill(0.0)
        return self._push[0]

    def push(self) -> None:
        """Apply the force and torque columns of the array ``push_buffer`` returned last."""
        batch.set_space_bodies(self.space, PUSH, self._push[1])

    def _write(self, rows: np.ndarray, vx: np.ndarray, vy: np.ndarray, angular: np.ndarray) -> None:
        v, w = self.col[F.VELOCITY], self.col[F.ANGULAR_VELOCITY]
        out = np.empty((len(self.state), self.write_stride))
        wv, ww = self.write_col[F.VELOCITY], self.write_col[F.ANGULAR_VELOCITY]
        out[:, wv:wv + 2] = self.state[:, v:v + 2]
        out[:, ww] = self.state[:, w]
        out[rows, wv], out[rows, wv + 1], out[rows, ww] = vx, vy, angular
        buffer = batch.Buffer()
        buffer.set_float_buf(out.tobytes())
        batch.set_space_bodies(self.space, WRITE, buffer)
