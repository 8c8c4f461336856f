"""Tracker -> basestation -> radio -> agent: positions reach the robots about once a second."""

import numpy as np
import pytest

from agents.api import Action, AgentInfo, Observation
from agents.position_wire import DEFAULT_LAYOUT, PositionPacket
from radio.basestation import Basestation
from radio.config import RadioConfig
from radio.network import RadioNetwork
from testbed.arena import Arena
from testbed.platforms import EPUCK
from testbed.tracking import analytic_tracker, image_tracker
from testbed.world import World
from tracker.camera import Camera
from tracker.frames import TrackerFrame
from tracker.model import AnalyticTracker, AnalyticTrackerParams
from tracker.service import PositionBroadcaster


class Listener:
    def __init__(self) -> None:
        self.fixes: list[tuple[float, PositionPacket]] = []

    def reset(self, info: AgentInfo) -> None:
        self.id = info.robot_id

    def step(self, obs: Observation) -> Action:
        for frame in obs.rx:
            self.fixes.append((obs.t_s, PositionPacket.decode(frame.payload)))
        return Action(wheels=(2.0, 2.0))


def world_with_basestation(tracker="analytic", outages=()):
    world = World(Arena(), seed=4, sensor_noise=False)
    network = RadioNetwork(world.env, RadioConfig(shadowing_sigma_db=0.0), world.streams.get)
    world.attach_radio(network)
    agents = [Listener() for _ in range(4)]
    for k, agent in enumerate(agents):
        world.add_agent(world.add_robot(EPUCK, (0.2 + 0.3 * k, 0.3 + 0.1 * k, 0.0)), agent)
    if tracker == "analytic":
        service = analytic_tracker(world, AnalyticTrackerParams(latency_s=0.15), 10.0, outages)
    else:
        service = image_tracker(world, Camera(), 10.0, 0.15, outages=outages)
    base = Basestation(network, (1.55, 0.95, 0.1))
    broadcaster = PositionBroadcaster(world.env, service, base.send, 4, world.streams.get("basestation"),
                                      DEFAULT_LAYOUT)
    return world, agents, broadcaster, base


@pytest.mark.parametrize("tracker", ["analytic", "image"])
def test_position_packets_reach_every_robot(tracker):
    world, agents, broadcaster, _ = world_with_basestation(tracker)
    truth = {}
    world.every(0.01, lambda t: truth.__setitem__(round(t, 2), world.poses().copy()))
    world.run(10.0)
    assert 9 <= broadcaster.sent <= 10
    gaps = np.diff(broadcaster.send_times)
    assert np.all((gaps > 0.85) & (gaps < 1.15))
    for agent in agents:
        assert len(agent.fixes) == broadcaster.sent  # 0 dBm across a table: nothing lost
        for t_rx, packet in agent.fixes:
            x, y = packet.positions[agent.id]
            captured = broadcaster.capture_times[packet.sequence]
            sent = broadcaster.send_times[packet.sequence]
            assert 0.15 <= sent - captured < 0.25 + 1e-9  # latency, then the next 10 Hz frame
            assert 0 < t_rx - sent < 0.064 + 0.02  # air time and MAC, then the next control tick
            past = truth[round(captured, 2)][agent.id]  # quantized to 1 cm: within 5 mm plus tracker error
            assert abs(x - past[0]) < 0.006 and abs(y - past[1]) < 0.006


def test_tracker_outage_and_basestation_off_stop_the_packets():
    world, _agents, broadcaster, base = world_with_basestation(outages=((2.0, 5.0),))
    world.at(6.5, lambda t: base.switch(False))
    world.at(8.5, lambda t: base.switch(True))
    world.run(12.0)
    times = broadcaster.send_times
    assert not any(3.2 < t < 5.0 for t in times)  # no fresh frame during the outage
    assert not any(6.6 < t < 8.5 for t in times)  # basestation off
    assert any(t > 9.0 for t in times) and broadcaster.skipped >= 3


def test_recorded_fixes_are_the_newest_worlds_only():
    """A scenario that builds a world before the run's (seed 000's training chains) leaves no fixes of it:
    the watch keeps the tracker frames of the newest world, as it keeps its LEDs."""
    from runs.spec import RecordSpec, RunSpec
    from runs.watch import Watch

    def tracked_world(robots: int, duration_s: float) -> None:
        world = World(Arena(area_m=(1.0, 1.0)), seed=3)
        for k in range(robots):
            world.add_robot(EPUCK, (0.2 + 0.2 * k, 0.5, 0.0))
        analytic_tracker(world, AnalyticTrackerParams(), rate_hz=10.0)
        world.run(duration_s)

    run = RunSpec("0000", 0, "lamp", 0, 1, 1.0, None, RecordSpec(trajectories=False, fixes=True))
    with Watch(run) as watch:
        tracked_world(3, 2.0)
        assert {robot for _, _, robot, _, _ in watch.fixes} == {0, 1, 2}
        tracked_world(1, 0.5)
    assert watch.fixes and {robot for _, _, robot, _, _ in watch.fixes} == {0}
    assert max(t for t, *_ in watch.fixes) <= 0.5


class Parting:
    """Stands still, then (robot 1 only) drives straight on from ``go_s``."""

    def __init__(self, go_s: float) -> None:
        self.go_s = go_s

    def reset(self, info: AgentInfo) -> None:
        self.id = info.robot_id

    def step(self, obs: Observation) -> Action:
        return Action(wheels=(3.0, 3.0) if self.id == 1 and obs.t_s >= self.go_s else (0.0, 0.0))


def test_image_tracker_gives_a_robot_its_own_id_back_after_touching():
    """Two e-pucks touching for 2 s (20 frames: one merged blob) part: the hidden one is tracked again under
    its own id, as SwisTrack's fixed set of tracks does, and no id beyond the robots' appears."""
    world = World(Arena(), seed=4, sensor_noise=False)
    for pose in ((0.5, 0.45, np.pi), (0.5 + 0.071, 0.45, 0.0), (1.0, 0.6, 0.0)):
        world.add_agent(world.add_robot(EPUCK, pose), Parting(2.0))
    frames = []
    service = image_tracker(world, Camera(), 10.0, 0.0)
    service.listeners.append(frames.append)
    world.run(3.5)
    assert any(f.events["merged"] for f in frames[:15])
    assert {t.track_id for f in frames for t in f.tracks} == {0, 1, 2}
    poses = world.poses()
    last = {t.track_id: t for t in frames[-1].tracks}
    assert poses[1, 0] > 0.6  # parted
    for i in range(3):
        assert np.hypot(last[i].x_m - poses[i, 0], last[i].y_m - poses[i, 1]) < 0.01


def test_frames_made_when_read_are_the_frames_made_at_capture():
    """The analytic tracker hands the service its draws and a call that makes the frame (``capture``): the
    frames the broadcaster reads, and so its packets and the robots' fixes, are those of frames made at once,
    and the frames nobody reads (nine in ten) are never made."""
    made = []

    def runs(lazy):
        world, agents, broadcaster, _ = world_with_basestation()
        service = broadcaster.service
        model = AnalyticTracker(AnalyticTrackerParams(latency_s=0.15, dropout_prob=0.2),
                                world.streams.get("tracker/other"))

        def capture(t_s):
            make = model.capture(t_s, world.poses())
            if not lazy:
                return make()
            return lambda: made.append(t_s) or make()
        service.capture = capture
        world.run(10.0)
        return broadcaster.capture_times, [agent.fixes for agent in agents], service.latest
    eager, lazy = runs(False), runs(True)
    assert eager[1] == lazy[1] and eager[0] == lazy[0] and eager[2] == lazy[2]
    assert sum(len(fixes) for fixes in lazy[1]) > 30
    assert len(made) == len(lazy[0]) + 1 and len(made) < 0.15 * 100  # each packet's, and the last one read


def test_a_listener_is_handed_each_frame_made():
    world, _, broadcaster, _ = world_with_basestation()
    frames = []
    broadcaster.service.listeners.append(frames.append)
    world.run(2.0)
    assert [f.frame_number for f in frames] == list(range(len(frames))) and len(frames) >= 18
    assert all(isinstance(f, TrackerFrame) for f in frames)
    assert broadcaster.service.latest is frames[-1]
