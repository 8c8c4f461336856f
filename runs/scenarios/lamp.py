"""Seed 002's reconfigurable table lamp: ten e-pucks build configurations from tracker packets.

A run is the paper's sequence random -> configuration -> configuration:
phase 0 is ``random_phase_s`` of obstacle avoidance from a random placement
(test class 1's randomisation), phase 1 builds ``first`` at ``anchor_m``
(its time is ``class1_time_s``), phase 2 builds ``second`` at ``anchor_m +
offset_m`` (60 cm: test class 2, ``class2_time_s``). The target is carried
in every position packet's command byte, so a robot learns of a new phase
with the first packet it receives after the switch; a phase's time runs from
the switch at the basestation to completion.

Completion: every position has a robot within ``fill_tolerance_m`` (3 cm,
three times the packets' 1 cm quantization) on ground truth, checked at
10 Hz. A phase that takes longer than ``phase_timeout_s`` ends the run with
status ``timeout``; ``class1_filled`` and ``class2_filled`` say how many
positions were filled when each phase ended.

Dissemination: ``direct``, the corner basestation broadcasts to all robots;
``relayed``, only robot ``relay`` acts on the basestation's packets and
rebroadcasts each once, the others act only on the relayed copies.
``reception_ratio`` per robot counts the tracker packets that reached the
robot by its scheme's path (from the basestation; or relayed copies, and for
the relay the packets it relayed) over the packets the basestation sent,
measured on the radio traffic. A dead robot's radio is off too.

Faults: tracker outage windows, basestation-off windows, robots that die
(stop) at given times, and the relay dying; ``handover`` lets another robot
take over the relay role after ``handover_s`` of silence.

The basestation stands where seed 002 puts it, with the tracking computer
"in the corner of the room": by default 1 m beyond a table corner, on a desk
(0.75 m high). The room's size is not given: approximate.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import TYPE_CHECKING, ClassVar, Literal

import numpy as np
from pydantic import Field, field_validator, model_validator

from agents.lamp import BASESTATION
from agents.position_wire import MAGIC, PacketLayout
from radio.basestation import Basestation
from radio.config import RadioConfig
from radio.network import MESSAGE_COLUMNS, RadioNetwork
from radio.profiles import node_config
from runs.configurations import load_configurations, place
from runs.scenarios.base import RunResult, attach_radio, check_profiles, make_agent, radio_over_profile
from runs.scenarios.collect import robot_row
from runs.scenarios.columns import METRIC, ROBOT, pick
from runs.spec import RunSpec, SpecError, Strict
from testbed.arena import Arena
from testbed.placement import capacity, random_poses
from testbed.platforms import EPUCK
from testbed.recording import TrajectoryRecorder
from testbed.tracking import analytic_tracker, image_tracker
from testbed.world import World
from tracker.camera import Camera
from tracker.model import AnalyticTrackerParams
from tracker.service import PositionBroadcaster

if TYPE_CHECKING:
    from runs.branching import Branches


class LampParams(Strict):
    scheme: Literal["direct", "relayed"] = "direct"
    """How tracker packets reach the robots: ``direct`` from the basestation, ``relayed`` by robot ``relay``."""
    first: str = "triangle"
    """The configuration of phase 1 (test class 1), a shape of ``configurations_file``."""
    second: str = "circle"
    """The configuration of phase 2 (test class 2), built ``offset_m`` from the first."""
    robots: int = Field(10, ge=1, le=255)
    """How many e-pucks (seed 002: 10)."""
    configurations_file: str | None = None
    """A TOML file of shapes (default runs/configurations.toml)."""
    anchor_m: tuple[float, float] = (0.45, 0.45)
    """Where the first configuration's anchor stands on the table (x, y)."""
    offset_m: tuple[float, float] = (0.6, 0.0)
    """How far the second configuration is moved from the first (seed 002's class 2: 60 cm)."""
    random_phase_s: float = Field(30.0, ge=0)
    """Phase 0: obstacle avoidance from a random placement (seed 002: 30 s)."""
    phase_timeout_s: float = Field(300.0, gt=0)
    """A phase not complete after this long ends the run as ``timeout``."""
    fill_tolerance_m: float = Field(0.03, gt=0)
    """A position counts as filled with a robot's centre this close to it (ground truth)."""
    tracker: Literal["analytic", "image"] = "analytic"
    """``analytic``: positions with noise and dropouts (``tracker_params``); ``image``: rendered camera
    frames through the SwisTrack-like pipeline (slower)."""
    tracker_marker: Literal["disc", "patches", "aruco"] = "disc"
    """What the image tracker sees on each robot's top (``tracker.camera``): ``disc``, a plain disc, so ids come
    from SwisTrack's nearest-neighbour tracking and a robot lost in a merged blob stays lost until it comes back
    within 5 cm of where it was last seen; ``patches``, a disc with a front patch (heading); ``aruco``, an ArUco
    marker of the robot's id (id and heading from each frame alone). The image tracker only."""
    tracker_rate_hz: float = Field(10.0, gt=0)
    """Tracker frames per second; the basestation sends the latest every ``packet_period_s``."""
    tracker_params: AnalyticTrackerParams = AnalyticTrackerParams()
    """The analytic tracker's errors (``testbed tracker calibrate`` measures them on the image tracker)."""
    tracker_file: str | None = None
    """A ``testbed tracker calibrate`` output loaded over ``tracker_params``."""
    packet_period_s: float = Field(1.0, gt=0)
    """How often the basestation broadcasts the positions (seed 002: about 1 Hz)."""
    packet_jitter_s: float = Field(0.05, ge=0)
    """Random spread of each broadcast's time (the tracking computer's timing is not exact)."""
    packet_resolution_m: float = Field(0.01, gt=0)
    """The position packet's quantization (seed 002: the tracker is down-sampled to 1 cm "in order to limit
    message size"); the basestation encodes and the robots decode with it."""
    packet_margin_m: float = Field(0.1, ge=0)
    """How far beyond the marked area a position can still be encoded (approximate: a robot pushed off the
    area by a neighbour is still sent)."""
    basestation_m: tuple[float, float, float] = (2.5, 1.9, 0.75)
    """The basestation's antenna (x, y, height): by default 1 m beyond a table corner, on a desk."""
    radio_profile: str = "epuck_board"
    """The robots' radio profile (``radio/profiles/``, or a .toml path): the e-puck radio board in seed
    002's room, calibrated to the paper's reception figures; ``generic`` for the radio's defaults."""
    basestation_radio_profile: str = "micaz"
    """The basestation's profile (its node part: power, antenna; the channel is the robots')."""
    radio: RadioConfig = RadioConfig()
    """The robots' radio: ``radio_profile``'s values, with whatever ``[params.radio]`` sets over them."""
    radio_file: str | None = None
    """A parameter file (e.g. from ``testbed radio fit``) laid over the profile; ``[params.radio]`` over it."""
    relay: int = Field(0, ge=0)
    """The relaying robot's id (``relayed``)."""
    handover: bool = False
    """Let another robot take over the relay role when relayed packets stop (not in the paper)."""
    handover_s: float = Field(3.0, gt=0)
    """Silence after which the first robot in line takes over (the k-th after k times this)."""
    tracker_outages: tuple[tuple[float, float], ...] = ()
    """(start_s, end_s) windows in which the camera captures nothing."""
    basestation_off: tuple[tuple[float, float], ...] = ()
    """(start_s, end_s) windows in which the basestation is switched off."""
    robot_deaths: tuple[tuple[int, float], ...] = ()
    """(robot, time_s) pairs: the robot stops for good at that time."""
    relay_dies_s: float | None = None
    """The relay stops for good at this time (empty: never)."""
    physics_dt_s: float = Field(0.01, gt=0, le=0.05)
    """The physics step."""

    @field_validator("tracker_outages", "basestation_off")
    @classmethod
    def _windows_run_forwards(cls, windows: tuple[tuple[float, float], ...]) -> tuple[tuple[float, float], ...]:
        for start, end in windows:
            if not 0 <= start < end:
                raise ValueError(f"window [{start:g}, {end:g}] must be [start_s, end_s] with 0 <= start_s < end_s")
        return windows

    @model_validator(mode="before")
    @classmethod
    def _radio_from_profile(cls, data):
        """``radio`` is the profile's values overridden by the fields given, so runs.csv shows what ran."""
        return radio_over_profile(data, cls.model_fields["radio_profile"].default)


class PacketCounts:
    """Tracker packets the basestation sent and each robot received, by phase (0, 1, 2)."""

    def __init__(self, robots: int) -> None:
        self.sent = [0, 0, 0]
        self.received = {robot: [0, 0, 0] for robot in range(robots)}

    def ratio(self, robot: int, phase: int) -> float:
        """Packets received over packets sent in one phase (NaN: none sent)."""
        return self.received[robot][phase] / self.sent[phase] if self.sent[phase] else math.nan


PHASES = ("random", "class1", "class2")


def table_side(x_m: float, arena: Arena, basestation_m: tuple[float, float, float]) -> str:
    """``near`` or ``far``: the half of the table (split across its long side) nearer to the basestation."""
    middle = arena.area_m[0] / 2
    return "near" if (x_m >= middle) == (basestation_m[0] >= middle) else "far"


def _phase_columns(what: str) -> dict[str, str]:
    return {name.format(phase=phase): meaning.format(phase=label) for phase, label in
            zip(PHASES, ("phase 0 (random)", "phase 1 (class 1)", "phase 2 (class 2)"), strict=True)
            for name, meaning in what.items()}


def packet_layout(resolution_m: float, margin_m: float) -> PacketLayout:
    """The position packet's layout over the lamp's table: the basestation and the agents get the same."""
    return PacketLayout.around(Arena().area_m, resolution_m, margin_m)


class LampScenario:
    name = "lamp"
    Params = LampParams
    metrics: ClassVar[dict[str, str]] = {
        "class1_time_s": "Phase 1's time, from the switch at the basestation to every position filled "
                         "(empty: not completed)",
        "class2_time_s": "Phase 2's time (empty: not completed)",
        "class1_complete": "Whether phase 1 completed within phase_timeout_s",
        "class2_complete": "Whether phase 2 completed",
        "class1_filled": "Positions filled when phase 1 ended",
        "class2_filled": "Positions filled when phase 2 ended (empty: not reached)",
        **pick(METRIC, "sim_time_s"),
        "packets_sent": "Tracker packets the basestation sent",
        "mean_reception_ratio": "Mean over robots of reception_ratio (robots.csv)",
        **pick(METRIC, "robot_collisions", "mean_distance_m"),
        "class1_side": "`near` or `far`: the half of the table (nearer the basestation or not) the first "
                       "configuration stands on",
        "class2_side": "The half the second configuration stands on",
        **_phase_columns({"reception_{phase}": "Mean over robots of their reception in {phase} (empty: the "
                                               "phase was not reached)",
                          "packets_sent_{phase}": "Tracker packets the basestation sent in {phase}"}),
    }
    robot_columns: ClassVar[dict[str, str]] = {
        **pick(ROBOT, "robot"),
        "is_relay": "Whether this robot was the relay (``relayed``)",
        "reception_ratio": "Tracker packets that reached this robot by its scheme's path over the packets the "
                           "basestation sent, whole run",
        "packets_received": "Those packets, counted",
        **pick(ROBOT, "distance_m", "robot_collisions", "wall_collisions", "alive"),
        "mean_x_m": "The robot's mean position over the run, x", "mean_y_m": "Its mean position, y",
        "mean_distance_to_basestation_m": "Its mean distance (on the floor) to the basestation",
        **pick(ROBOT, "final_x_m", "final_y_m", "final_heading_rad"),
        "final_side": "`near` or `far`: the half of the table it ended on",
        **_phase_columns({"reception_{phase}": "Its reception in {phase}: packets received (by its scheme's "
                                               "path) over packets sent then"}),
        **_phase_columns({"{phase}_mean_distance_to_basestation_m": "Its mean distance to the basestation in "
                                                                    "{phase}"}),
    }

    def arena(self, params: LampParams) -> Arena:
        return Arena()

    def packet_layout(self, p: LampParams) -> PacketLayout:
        return packet_layout(p.packet_resolution_m, p.packet_margin_m)

    def shapes(self, p: LampParams) -> tuple[list, list]:
        try:
            catalogue = load_configurations(p.configurations_file)
        except (OSError, ValueError) as e:
            raise SpecError("params.configurations_file", str(e)) from None
        for field in ("first", "second"):
            name = getattr(p, field)
            if name not in catalogue:
                raise SpecError(f"params.{field}", f"unknown configuration {name!r}; known: "
                                + ", ".join(sorted(catalogue)))
        first_anchor, second_anchor = self.anchors_m(p)
        return place(catalogue[p.first], first_anchor), place(catalogue[p.second], second_anchor)

    def anchors_m(self, p: LampParams) -> tuple[tuple[float, float], tuple[float, float]]:
        """Where the first and the second configuration stand (the second ``offset_m`` from the first)."""
        return p.anchor_m, (p.anchor_m[0] + p.offset_m[0], p.anchor_m[1] + p.offset_m[1])

    def targets_m(self, p: LampParams) -> list[tuple[str, list[tuple[float, float]]]]:
        """The two configurations' positions, for pictures of a run."""
        first, second = self.shapes(p)
        return [(f"class 1: {p.first}", [(x, y) for x, y, _, _ in first]),
                (f"class 2: {p.second}", [(x, y) for x, y, _, _ in second])]

    def fixed_nodes_m(self, p: LampParams) -> dict[int, tuple[str, float, float]]:
        """Radio nodes that are not robots, by node id (name, x, y): the basestation, for pictures of the radio."""
        return {BASESTATION: ("basestation", p.basestation_m[0], p.basestation_m[1])}

    def check(self, p: LampParams) -> None:
        check_profiles(("params.radio_profile", p.radio_profile),
                       ("params.basestation_radio_profile", p.basestation_radio_profile))
        first, second = self.shapes(p)
        arena = self.arena(p)
        for field, slots in (("first", first), ("second", second)):
            if len(slots) > p.robots:
                raise SpecError(f"params.{field}", f"has {len(slots)} positions for {p.robots} robots")
            for x, y, _, _ in slots:
                if arena.outside_area_m(x, y) > 0:
                    raise SpecError("params.anchor_m", f"puts {field} position ({x:.2f}, {y:.2f}) off the table")
        if p.robots > capacity((0, 0, *arena.area_m), EPUCK.radius_m):
            raise SpecError("params.robots", "too many robots for the table")
        size = self.packet_layout(p).size_bytes(p.robots)
        if size > p.radio.payload_limit_bytes:
            raise SpecError("params.robots", f"a position packet for {p.robots} robots at "
                            f"{p.packet_resolution_m} m needs {size} bytes, over the "
                            f"{p.radio.payload_limit_bytes}-byte payload limit (params.packet_resolution_m)")
        if p.relay >= p.robots:
            raise SpecError("params.relay", f"must be a robot id below {p.robots}")
        for robot, _ in p.robot_deaths:
            if not 0 <= robot < p.robots:
                raise SpecError("params.robot_deaths", f"robot {robot} does not exist")
        try:
            p.radio.with_file(p.radio_file)
            p.tracker_params.with_file(p.tracker_file)
        except (OSError, ValueError) as e:
            raise SpecError("params.radio_file" if "radio" in str(e) else "params.tracker_file", str(e)) from None

    late_params: ClassVar[tuple[str, ...]] = ("first", "second")
    """Parameters read only from a moment on (``runs.branching``): ``first`` when phase 1 starts, ``second``
    when phase 2 does. Before, runs that differ in them alone are the same run."""

    def run(self, run: RunSpec, branches: Branches | None = None) -> RunResult:
        """One run; with ``branches``, a group of runs that differ in ``late_params`` only, sharing their start
        (``runs.branching``): this process's run of them is returned."""
        p: LampParams = run.params
        first, second = self.shapes(p)
        arena = self.arena(p)
        world = World(arena, run.seed, physics_dt_s=p.physics_dt_s)
        radio = p.radio  # the profile, radio_file and [params.radio], in that order (radio_over_profile)
        network = attach_radio(world, radio, run.record.messages)
        inset = EPUCK.radius_m + 0.02
        poses = random_poses(p.robots, (inset, inset, arena.area_m[0] - inset, arena.area_m[1] - inset),
                             EPUCK.radius_m, world.streams.get("placement"))
        layout = self.packet_layout(p)
        agents = []
        for pose in poses:
            robot = world.add_robot(EPUCK, pose)
            agent = make_agent("lamp", targets={1: first, 2: second}, robots=p.robots, scheme=p.scheme,
                               relay=p.relay, basestation=BASESTATION, layout=layout.as_dict(),
                               fill_tolerance_m=p.fill_tolerance_m, handover_s=p.handover_s if p.handover else None)
            world.add_agent(robot, agent)
            agents.append(agent)
        # Tracker and basestation.
        tracker_params = p.tracker_params.with_file(p.tracker_file)
        outages = tuple(tuple(w) for w in p.tracker_outages)
        if p.tracker == "image":
            service = image_tracker(world, Camera(), p.tracker_rate_hz, tracker_params.latency_s, p.tracker_marker,
                                    outages=outages)
        else:
            service = analytic_tracker(world, tracker_params, p.tracker_rate_hz, outages)
        base = Basestation(network, p.basestation_m, BASESTATION, node_config(radio, p.basestation_radio_profile))
        broadcaster = PositionBroadcaster(world.env, service, base.send, p.robots, world.streams.get("basestation"),
                                          layout, period_s=p.packet_period_s, jitter_s=p.packet_jitter_s)
        for start, end in p.basestation_off:
            world.at(start, lambda t: base.switch(False))
            world.at(end, lambda t: base.switch(True))
        deaths = list(p.robot_deaths) + ([(p.relay, p.relay_dies_s)] if p.relay_dies_s is not None else [])
        for robot_id, t in deaths:
            world.at(t, lambda _t, r=world.robots[robot_id]: (r.stop(), network.set_enabled(r.id, False)))
        received = self._count_tracker_packets(network, p)
        shapes = [first, second]
        branch = None if branches is None else lambda phase, t: self._branch(branches, phase, t, shapes, agents)
        phases = self._phases(world, broadcaster, p, shapes, branch)
        recorder = TrajectoryRecorder(world, run.record.trajectory_rate_hz)
        limit = p.random_phase_s + 2 * p.phase_timeout_s + 1.0
        world.run(min(run.duration_s, limit))
        if branches is not None:
            run = branches.finish(world.env.now)
        return self._result(run, world, network, broadcaster, received, phases, recorder)

    def _branch(self, branches: Branches, phase: int, t_s: float, shapes: list, agents: list) -> None:
        """Phase ``phase`` starts: the group's runs part by its configuration (``first``, ``second``), and this
        process's goes into the monitor's shapes and the agents' targets."""
        name = self.late_params[phase - 1]
        branches.split(name, t_s)
        shapes[phase - 1] = self.shapes(branches.runs[0].params)[phase - 1]
        for agent in agents:
            agent.set_targets(phase, shapes[phase - 1])

    def _count_tracker_packets(self, network: RadioNetwork, p: LampParams) -> PacketCounts:
        """Tracker updates each robot got by its scheme's path, from the radio traffic alone (so it works
        with agents in other processes): direct, packets from the basestation; relayed, relayed copies from
        any robot, plus the packets a robot relayed itself (that is how the relay, or whoever took the role
        over, gets its update). Repeats of the last sequence number count once. Each packet is counted in
        the phase its command byte names (0 random walk, 1 and 2 the configurations), and so is each packet
        the basestation sends: reception by phase is exact, whatever the delays of relaying."""
        counts = PacketCounts(p.robots)
        last: dict[int, int] = {}

        def count(robot: int, payload: bytes) -> None:
            if robot in counts.received and len(payload) > 3 and payload[0] == MAGIC and last.get(robot) != payload[1]:
                last[robot] = payload[1]
                counts.received[robot][min(payload[3], 2)] += 1

        def on_receive(node: int, payload: bytes, source: int, rssi_dbm: float, t_s: float) -> None:
            if (source == BASESTATION) == (p.scheme == "direct"):
                count(node, payload)

        def on_send(source: int, payload: bytes, destination: int) -> None:
            if source == BASESTATION and len(payload) > 3 and payload[0] == MAGIC:
                counts.sent[min(payload[3], 2)] += 1
            elif p.scheme == "relayed":
                count(source, payload)
        network.receive_listeners.append(on_receive)
        network.send_listeners.append(on_send)
        return counts

    def _phases(self, world: World, broadcaster: PositionBroadcaster, p: LampParams, shapes: list,
                branch: Callable[[int, float], None] | None = None) -> dict:
        """The phases' monitor; ``branch(phase, t)``, if given, is called as phase 1 and phase 2 start, before
        anything reads their configuration."""
        state = {"phase": 0, "starts": [0.0, None, None], "times": [None, None], "filled": [0, 0], "status": "ok"}
        starts = state["starts"]  # when each phase began (None: not reached)
        tol = p.fill_tolerance_m

        made: list = [None, None]  # the slots whose coordinates were last made into an array, and the array

        def filled(slots) -> int:
            """Slots with a robot within ``tol``: one (slots, robots) array of the same distances (the slots'
            array made once a phase: the monitor asks ten times a simulated second)."""
            poses = world.poses()
            if made[0] is not slots:
                made[:] = slots, np.array([(x, y) for x, y, _, _ in slots], float).reshape(-1, 2)
            xy = made[1]
            d = np.hypot(poses[None, :, 0] - xy[:, 0:1], poses[None, :, 1] - xy[:, 1:2])
            return int((d.min(axis=1) < tol).sum())

        def monitor(t: float) -> None:
            phase = state["phase"]
            if phase == 0:
                if t >= p.random_phase_s - 1e-9:
                    if branch is not None:
                        branch(1, t)
                    state["phase"], starts[1] = 1, t
                    broadcaster.command = 1
                return
            if phase > 2:
                return
            count = filled(shapes[phase - 1])
            state["filled"][phase - 1] = count
            if count == len(shapes[phase - 1]):
                state["times"][phase - 1] = round(t - starts[phase], 6)
                if phase == 1:
                    if branch is not None:
                        branch(2, t)
                    state["phase"], starts[2] = 2, t
                    broadcaster.command = 2
                else:
                    state["phase"] = 3
                    world.stop("complete")
            elif t - starts[phase] > p.phase_timeout_s:
                state["status"] = "timeout"
                world.stop(f"phase {phase} timeout")
        world.every(0.1, monitor)
        return state

    def _result(self, run, world, network, broadcaster, received: PacketCounts, phases, recorder) -> RunResult:
        p: LampParams = run.params
        arena = self.arena(p)
        sent = broadcaster.sent
        samples = recorder.poses()
        times = np.array(recorder.times)
        starts = phases["starts"]  # a phase ends where the next begins, or with the run
        ends = [end if end is not None else world.env.now for end in (*starts[1:], None)]
        windows = [(start, end) if start is not None else None for start, end in zip(starts, ends, strict=True)]
        robots = []
        bx, by, _ = p.basestation_m
        for robot in world.robots:
            track = samples[:, robot.id, :2]
            to_base = np.hypot(track[:, 0] - bx, track[:, 1] - by)
            own = {
                "is_relay": p.scheme == "relayed" and robot.id == p.relay,
                "reception_ratio": sum(received.received[robot.id]) / sent if sent else math.nan,
                "packets_received": sum(received.received[robot.id]),
                "mean_x_m": float(track[:, 0].mean()), "mean_y_m": float(track[:, 1].mean()),
                "mean_distance_to_basestation_m": float(to_base.mean()),
                "final_side": table_side(robot.pose[0], arena, p.basestation_m)}
            for k, phase in enumerate(PHASES):
                own[f"reception_{phase}"] = received.ratio(robot.id, k)
                inside = (times >= windows[k][0]) & (times < windows[k][1]) if windows[k] else np.zeros(0, bool)
                own[f"{phase}_mean_distance_to_basestation_m"] = (float(to_base[inside].mean()) if inside.any()
                                                                  else math.nan)
            robots.append(robot_row(robot, self.robot_columns, own))
        class1, class2 = phases["times"]
        first_anchor, second_anchor = self.anchors_m(p)
        metrics = {
            "class1_time_s": class1, "class2_time_s": class2,
            "class1_complete": class1 is not None, "class2_complete": class2 is not None,
            "class1_filled": phases["filled"][0], "class2_filled": phases["filled"][1],
            "sim_time_s": world.env.now, "packets_sent": sent,
            "mean_reception_ratio": float(np.mean([r["reception_ratio"] for r in robots])) if sent else math.nan,
            "robot_collisions": world.robot_contacts,
            "mean_distance_m": float(np.mean([r["distance_m"] for r in robots])),
            "class1_side": table_side(first_anchor[0], arena, p.basestation_m),
            "class2_side": table_side(second_anchor[0], arena, p.basestation_m),
        }
        for k, phase in enumerate(PHASES):
            ratios = [r[f"reception_{phase}"] for r in robots]
            metrics[f"reception_{phase}"] = float(np.mean(ratios)) if received.sent[k] else math.nan
            metrics[f"packets_sent_{phase}"] = received.sent[k]
        return RunResult(status=phases["status"], metrics=metrics, robots=robots,
                         trajectories=recorder.rows() if run.record.trajectories else None,
                         messages=network.messages if run.record.messages else None,
                         message_columns=MESSAGE_COLUMNS, sim_time_s=world.env.now,
                         extra={"wall_s": {"physics": world.physics_wall_s, "control": world.control_wall_s},
                                "within_s": {"agents": world.agent_wall_s, "pymunk": world.pymunk_wall_s}})


LAMP = LampScenario()
