"""The agent contract: what a robot controller sees and what it may do.

An agent is any object with ``reset(info)`` and ``step(obs) -> Action``. It is
called once per control tick and must be deterministic given its observations
and the generator in ``info.rng``. This module imports only the standard
library and numpy, so a controller runs unchanged on a robot's own computer,
behind a hardware bridge, or inside the emulator.

There is deliberately no pose in ``Observation``: a robot only knows where it
is if a tracker packet reaches it over the radio (``Observation.rx``).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any, ClassVar, Protocol, Self, runtime_checkable

import numpy as np


def filled_at_once(cls: type) -> type:
    """A frozen dataclass whose ``__init__`` fills the instance's ``__dict__`` in one call: the same fields,
    defaults and instances, without the frozen ``__init__``'s ``object.__setattr__`` for every field. For the
    records made at every control tick (an ``Observation`` cost 2.3 us to make, 1.3-1.5 us so; the lamp
    makes one and an ``Action`` 156 times a simulated second). Only for plain fields with plain defaults."""
    names, defaults = [], {}
    for f in dataclasses.fields(cls):
        if f.default_factory is not dataclasses.MISSING or not f.init or f.kw_only:
            raise TypeError(f"{cls.__name__}.{f.name}: filled_at_once takes plain fields only")
        names.append(f.name if f.default is dataclasses.MISSING else f"{f.name}=_default_{f.name}")
        if f.default is not dataclasses.MISSING:
            defaults[f"_default_{f.name}"] = f.default
    fill = ", ".join(f"{f.name}={f.name}" for f in dataclasses.fields(cls))
    source = f"def __init__(self, {', '.join(names)}):\n    self.__dict__.update({fill})\n"
    exec(source, defaults)  # (how dataclasses itself makes __init__)
    init = defaults["__init__"]
    init.__qualname__ = f"{cls.__qualname__}.__init__"
    cls.__init__ = init
    return cls


BROADCAST = 0xFFFF
"""Destination address of a broadcast frame (the 802.15.4 short broadcast address)."""


@dataclass(frozen=True)
class PlatformSpec:
    """What a controller may know about its robot: geometry, limits, sensor layout.

    Physical-only properties (mass, traction, the IR response curve) live with the
    simulator in ``testbed.platforms``; a real robot's controller does not need them.
    """

    name: str
    diameter_m: float
    wheel_radius_m: float
    axle_m: float
    steps_per_revolution: int
    max_wheel_speed_rad_s: float
    control_period_s: float
    proximity_angles_rad: tuple[float, ...]
    """Direction of each IR proximity sensor, counter-clockwise from straight ahead."""
    proximity_range_m: float
    proximity_near: float
    """Reading above which an obstacle counts as close (about 2 cm for the e-puck)."""
    proximity_unit: str
    proximity_rises_near: bool
    """True for IR intensity (larger when closer), False for range readings (metres)."""
    floor_sensor_count: int
    floor_line_threshold: float
    """Floor reading below which a sensor is over a dark (boundary) line."""

    @property
    def max_speed_m_s(self) -> float:
        return self.max_wheel_speed_rad_s * self.wheel_radius_m

    def wheel_speeds(self, v_m_s: float, omega_rad_s: float) -> tuple[float, float]:
        """Left and right wheel speeds (rad/s) for a forward speed and a turn rate (counter-clockwise).

        If a wheel would exceed the limit both slow down together, so the path keeps its curvature."""
        r, half_axle = self.wheel_radius_m, self.axle_m / 2
        left, right = (v_m_s - omega_rad_s * half_axle) / r, (v_m_s + omega_rad_s * half_axle) / r
        scale = max(1.0, abs(left) / self.max_wheel_speed_rad_s, abs(right) / self.max_wheel_speed_rad_s)
        return left / scale, right / scale

    def is_near(self, reading: float) -> bool:
        """Whether a proximity reading means an obstacle is close."""
        if self.proximity_rises_near:
            return reading > self.proximity_near
        return reading < self.proximity_near


@filled_at_once
@dataclass(frozen=True)
class RxFrame:
    """A frame received over the radio."""

    payload: bytes
    source: int
    rssi_dbm: float
    t_s: float


@filled_at_once
@dataclass(frozen=True)
class TxFrame:
    """A frame to send; ``destination`` is a node address or ``BROADCAST``."""

    payload: bytes
    destination: int = BROADCAST


@filled_at_once
@dataclass(frozen=True)
class Observation:
    """One control tick's sensor readings, in the platform's documented units."""

    t_s: float
    tick: int
    proximity: tuple[float, ...]
    floor: tuple[float, ...]
    wheel_steps: tuple[int, int]
    """Cumulative encoder counts, left and right."""
    rx: tuple[RxFrame, ...] = ()
    camera: Any = None
    """An onboard camera's image (H, W, 3) BGR uint8, on robots that carry one."""
    neighbours: tuple[tuple[int, float, float], ...] = ()
    """(id, range_m, bearing_rad) of each robot a range-and-bearing sensor sees, on robots that carry one."""
    laser: tuple[float, ...] = ()
    """A laser scanner's ranges in metres, first beam rightmost (clockwise to counter-clockwise)."""
    fiducials: tuple[tuple[int, float, float, float], ...] | None = ()
    """(id, distance_m, bearing_rad, orientation_rad) of each marker a fiducial camera decodes; None when
    the camera reports a failure."""
    camera_pan_rad: float | None = None
    """Where a pan-tilt camera points, counter-clockwise from its rest direction, on robots that carry one
    (seed 004's leader: its marker camera, whose rest direction is straight back)."""


@filled_at_once
@dataclass(frozen=True)
class Action:
    """What the robot does until its next tick."""

    wheels: tuple[float, float] = (0.0, 0.0)
    """Left and right wheel angular speed in rad/s; clipped to the platform's limit."""
    tx: tuple[TxFrame, ...] = ()
    leds: tuple[int, ...] | None = None
    camera_pan_rad_s: float = 0.0
    """Pan rate for a pan-tilt camera, counter-clockwise positive, held until the next tick (clipped to the
    unit's top speed; it stops at the ends of its range). Ignored on robots without one."""


STOP = Action()


@dataclass
class AgentInfo:
    """Handed to ``Agent.reset`` once, before the first tick."""

    robot_id: int
    platform: PlatformSpec
    control_period_s: float
    params: dict[str, Any] = field(default_factory=dict)
    rng: np.random.Generator = field(default_factory=lambda: np.random.default_rng(0))
    rng_seed: dict[str, Any] | None = None
    """``{"entropy": seed, "spawn_key": [...]}`` of ``rng``, so a remote agent can rebuild it."""
    radio_payload_limit_bytes: int | None = None
    """The largest ``TxFrame.payload`` the robot's radio sends; None: the robot has no radio."""


@dataclass(frozen=True)
class ControllerParams:
    """Base of every controller's parameters: a frozen dataclass (fields with their defaults and a docstring
    saying where each comes from), built from plain data by ``of``. Subclasses name their controller in
    ``controller`` for the error message."""

    controller: ClassVar[str] = "controller"

    @classmethod
    def of(cls, params: Mapping[str, Any] | None = None) -> Self:
        """From a scenario's table (``AgentInfo.params`` or the keyword arguments a controller was built
        with: JSON values, as they also travel to remote agents). A key that is not a field is an error
        naming it, and so is a required field left out: a typo must not fall back to a default in silence."""
        params = dict(params or {})
        fields = {f.name: f for f in dataclasses.fields(cls)}
        unknown = sorted(set(params) - set(fields))
        if unknown:
            raise ValueError(f"{cls.controller}: unknown parameter(s) {', '.join(unknown)}; known: "
                             + ", ".join(sorted(fields)))
        missing = [name for name, f in fields.items() if name not in params
                   and f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING]
        if missing:
            raise ValueError(f"{cls.controller}: missing parameter(s) {', '.join(missing)}")
        return cls(**params)


@runtime_checkable
class Agent(Protocol):
    """``reset`` and ``step``; and, where a scenario's metrics need what the controller knows (its
    estimates, its behaviour's history), ``report() -> dict`` of JSON values, read once after the run.
    Scenarios read agents only through ``report``, so an agent in another process (live mode) reports
    the same values over the wire."""

    def reset(self, info: AgentInfo) -> None: ...

    def step(self, obs: Observation) -> Action: ...


# --- population interface -------------------------------------------------------------------
# One call steps every robot of a kind with numpy, for swarms too large for a Python call per
# robot per tick. The contract is the per-robot one, stacked: row i of each array is robot
# ``robot_ids[i]``. All robots of a population tick together (one phase).


@dataclass(frozen=True)
class RxBatch:
    """The frames a population received since its last tick, as arrays: an entry per frame and receiver,
    in the order they arrived. On a field of 10,000 robots that is half a million a second, too many to
    hand over as one ``RxFrame`` each."""

    robots: int
    """Rows of the population (``robot`` is one of them)."""
    robot: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int64))
    """The receiving robot's row."""
    source: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int64))
    rssi_dbm: np.ndarray = field(default_factory=lambda: np.zeros(0))
    t_s: np.ndarray = field(default_factory=lambda: np.zeros(0))
    payload: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int64))
    """Index into ``payloads`` (a broadcast reaches many robots with one payload)."""
    payloads: tuple[bytes, ...] = ()

    @classmethod
    def of_frames(cls, frames: tuple[tuple[RxFrame, ...], ...]) -> RxBatch:
        """From each row's ``RxFrame``s (rows one after another: the order across rows is not kept)."""
        flat = [(row, f) for row, fs in enumerate(frames) for f in fs]
        return cls(len(frames), np.array([r for r, _ in flat], np.int64),
                   np.array([f.source for _, f in flat], np.int64), np.array([f.rssi_dbm for _, f in flat], float),
                   np.array([f.t_s for _, f in flat], float), np.arange(len(flat)),
                   tuple(f.payload for _, f in flat))

    def __len__(self) -> int:
        return len(self.robot)

    def counts(self) -> np.ndarray:
        """Frames received by each row."""
        return np.bincount(self.robot, minlength=self.robots)

    def per_robot(self) -> tuple[tuple[RxFrame, ...], ...]:
        """Each row's frames as ``RxFrame``s, in the order they arrived (for controllers written per frame)."""
        out: list[list[RxFrame]] = [[] for _ in range(self.robots)]
        for row, source, rssi, t, k in zip(self.robot.tolist(), self.source.tolist(), self.rssi_dbm.tolist(),
                                           self.t_s.tolist(), self.payload.tolist(), strict=True):
            out[row].append(RxFrame(self.payloads[k], source, rssi, t))
        return tuple(tuple(frames) for frames in out)


@dataclass(frozen=True)
class PopulationObservation:
    t_s: float
    tick: int
    proximity: np.ndarray
    """(robots, sensors) readings, as ``Observation.proximity``."""
    floor: np.ndarray
    """(robots, floor sensors)."""
    wheel_steps: np.ndarray
    """(robots, 2) cumulative encoder counts, int64."""
    rx: RxBatch | None = None
    """Frames received since the last tick (None: none)."""


@dataclass(frozen=True)
class PopulationAction:
    wheels: np.ndarray
    """(robots, 2) wheel speeds in rad/s."""
    tx: tuple[tuple[int, TxFrame], ...] = ()
    """(row, frame) pairs: robot ``robot_ids[row]`` sends ``frame``."""


@dataclass
class PopulationInfo:
    robot_ids: tuple[int, ...]
    platform: PlatformSpec
    control_period_s: float
    params: dict[str, Any] = field(default_factory=dict)
    rng: np.random.Generator = field(default_factory=lambda: np.random.default_rng(0))


@runtime_checkable
class PopulationAgent(Protocol):
    def reset(self, info: PopulationInfo) -> None: ...

    def step(self, obs: PopulationObservation) -> PopulationAction: ...
